"""SpeechListener: chunks (as the browser sends them) in, VAD-cut recognised utterances out."""

from __future__ import annotations

import numpy as np

from dialogue.asr.listener import SpeechListener, looks_complete, transcribe_chunks
from dialogue.asr.metrics import score
from dialogue.vad import SegmenterConfig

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
    # ended by the 300 ms hangover, or at 200 ms when the early decode was ready and complete
    assert 0.2 <= first.hangover_s <= 0.3 and first.latency_s == first.hangover_s + first.processing_s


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


def _quiet(seconds: float) -> np.ndarray:
    return np.zeros(int(seconds * 16_000), np.int16)


def _noisy(audio: np.ndarray) -> np.ndarray:
    noise = np.random.default_rng(5).normal(0, 30, audio.size)
    return np.clip(audio + noise, -32768, 32767).astype(np.int16)


def _trim(speech: np.ndarray) -> np.ndarray:
    """The clip without espeak's own leading and trailing silence."""
    loud = np.flatnonzero(np.abs(speech) > 0.02 * np.abs(speech).max())
    return speech[loud[0] : loud[-1] + 1]


def _replay(listener: SpeechListener, audio: np.ndarray) -> list:  # type: ignore[type-arg]
    """Push 30 ms chunks, waiting for each early decode as if the audio came in real time."""
    heard = []
    for i in range(0, audio.size, 480):
        heard.extend(listener.push(audio[i : i + 480]))
        listener.wait_prepared()
    return heard + listener.end()


def test_early_decode_is_the_final_result(ps_engine, synth: Synth) -> None:  # type: ignore[no-untyped-def]
    speech = synth("bring the coffee mug to the living room")
    audio = _noisy(np.concatenate([_quiet(0.5), speech, _quiet(1.0)]))
    listener = SpeechListener(ps_engine, early_end_ms=None)  # decoded early, ended by the hangover
    (heard,) = _replay(listener, audio)
    assert heard.utterance.complete and heard.hangover_s == 0.3
    assert heard.result.final_s < 0.05  # nothing left to decode when the hangover ended
    # the early decode covered the speech and 60 ms (two frames) of the silence after it
    kept = heard.utterance.samples[: heard.utterance.samples.size - heard.utterance.trailing_samples + 960]
    assert heard.result.text == ps_engine.transcribe(kept, 16_000).text
    assert score([("bring the coffee mug to the living room", heard.result.text)]).wer <= 0.15
    late = SpeechListener(ps_engine, tail_ms=None)  # the old way: decode after the hangover
    (old,) = _replay(late, audio)
    assert late.tail_frames is None and old.result.final_s > heard.result.final_s


def test_early_end_of_utterance_only_for_a_complete_command(ps_engine, synth: Synth) -> None:  # type: ignore[no-untyped-def]
    assert looks_complete("go to the kitchen") and looks_complete("turn it on")
    assert not looks_complete("bring me the") and not looks_complete("go to") and not looks_complete("")
    done = _noisy(np.concatenate([_quiet(0.5), synth("go to the kitchen"), _quiet(1.0)]))
    (heard,) = _replay(SpeechListener(ps_engine), done)
    assert heard.result.text == "go to the kitchen" and heard.hangover_s < 0.3  # ended at ~200 ms
    # a 400 ms pause after "bring me the" (the VAD sees ~300 ms: it holds speech ~100 ms longer):
    # the rule waits and a 500 ms hangover is not reached
    paused = _noisy(
        np.concatenate(
            [_quiet(0.5), _trim(synth("bring me the")), _quiet(0.4), _trim(synth("coffee mug")), _quiet(1.0)]
        )
    )
    patient = SegmenterConfig(hangover_ms=500)
    (whole,) = _replay(SpeechListener(ps_engine, config=patient), paused)
    assert "coffee mug" in whole.result.text and whole.result.text.startswith("bring me")
    # a rule that accepts anything cuts the sentence at the pause
    eager = _replay(SpeechListener(ps_engine, config=patient, is_complete=lambda text: True), paused)
    assert len(eager) == 2
    never = _replay(SpeechListener(ps_engine, is_complete=lambda text: False), done)
    assert [h.hangover_s for h in never] == [0.3]
