"""SpeechListener: chunks (as the browser sends them) in, VAD-cut recognised utterances out."""

from __future__ import annotations

import numpy as np

from dialogue.asr.listener import SpeechListener, transcribe_chunks
from dialogue.asr.metrics import score

from .conftest import Synth


def test_browser_chunks_to_utterances(ps_engine, synth: Synth) -> None:  # type: ignore[no-untyped-def]
    sentences = ["go to the kitchen", "bring me the coffee mug"]
    rng = np.random.default_rng(3)
    parts = []
    for s in sentences:
        parts += [np.zeros(16_000, np.int16), synth(s)]
    parts.append(np.zeros(8_000, np.int16))
    audio = np.concatenate(parts).astype(np.float64) + rng.normal(0, 30, sum(p.size for p in parts))
    audio = np.clip(audio, -32768, 32767).astype(np.int16)
    listener = SpeechListener(ps_engine)
    heard = []
    for i in range(0, audio.size, 2048):  # 128 ms WebSocket messages of int16 bytes
        heard.extend(listener.push(audio[i : i + 2048].tobytes()))
    heard.extend(listener.end())
    assert len(heard) == 2
    assert score(zip(sentences, (h.result.text for h in heard), strict=True)).wer <= 0.2
    first = heard[0]
    assert 0.9 < first.utterance.start_s < 1.2 and first.utterance.end_s > first.utterance.start_s + 0.5
    assert first.hangover_s == 0.3 and first.latency_s == first.hangover_s + first.processing_s


def test_push_to_talk_release_and_silence(ps_engine, synth: Synth) -> None:  # type: ignore[no-untyped-def]
    listener = SpeechListener(ps_engine)
    speech = synth("follow the doctor")
    speech = speech[: np.flatnonzero(np.abs(speech) > 300)[-1] + 1]  # button released at the last word
    audio = np.concatenate([np.zeros(4_800, np.int16), speech])
    assert listener.push(audio) == []  # released right after the last word: no hangover yet
    (heard,) = listener.end()
    assert heard.hangover_s == 0.0 and not heard.utterance.complete
    assert "follow" in heard.result.text
    assert list(transcribe_chunks(ps_engine, [np.zeros(16_000, np.int16)] * 3)) == []
