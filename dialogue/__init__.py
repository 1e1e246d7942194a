"""Words in, meaning out: ASR, VAD, the frame parser, the dialogue manager, TTS."""
