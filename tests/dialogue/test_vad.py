"""VAD (WebRTC and energy) and the utterance segmenter on synthesised speech, silence and noise."""

from __future__ import annotations

import numpy as np
import pytest

from dialogue.tts import EspeakTts
from dialogue.vad import EnergyVad, SegmenterConfig, UtteranceSegmenter, WebrtcVad, create_vad

RATE = 16_000


@pytest.fixture(scope="module")
def scene() -> tuple[np.ndarray, list[tuple[float, float]]]:
    """1 s silence, "go to the kitchen", 1.2 s silence, "stop", 1 s silence; low noise (seeded).
    Returns the audio and the true (start, end) of each phrase in seconds."""
    tts = EspeakTts()
    rng = np.random.default_rng(7)
    parts, truth, t = [], [], 0.0
    for phrase, gap in (("go to the kitchen", 1.0), ("stop", 1.2)):
        parts.append(np.zeros(int(gap * RATE), np.int16))
        t += gap
        speech = tts.synthesize(phrase, sample_rate_hz=RATE).samples
        loud = np.flatnonzero(np.abs(speech) > 500)
        truth.append((t + loud[0] / RATE, t + loud[-1] / RATE))
        parts.append(speech)
        t += speech.size / RATE
    parts.append(np.zeros(RATE, np.int16))
    audio = np.concatenate(parts).astype(np.float64) + rng.normal(0, 40, sum(p.size for p in parts))
    return np.clip(audio, -32768, 32767).astype(np.int16), truth


@pytest.mark.parametrize("vad_kind", ["webrtc", "energy"])
def test_segmenter_finds_each_phrase(
    vad_kind: str, scene: tuple[np.ndarray, list[tuple[float, float]]]
) -> None:
    audio, truth = scene
    seg = UtteranceSegmenter(create_vad(vad_kind))  # type: ignore[arg-type]
    utts = []
    for i in range(0, audio.size, 1024):  # chunks that do not align with 30 ms frames
        utts.extend(seg.push(audio[i : i + 1024]))
    assert seg.flush() is None
    assert len(utts) == 2
    for utt, (start, end) in zip(utts, truth, strict=True):
        assert abs(utt.start_s - start) < 0.1 and abs(utt.end_s - end) < 0.15
        assert utt.complete and utt.duration_s >= (end - start)
        assert utt.samples.dtype == np.int16


def test_frame_classifiers() -> None:
    rng = np.random.default_rng(0)
    silence = np.zeros(480, np.int16)
    noise = np.clip(rng.normal(0, 30, 480), -32768, 32767).astype(np.int16)
    tone = (8000 * np.sin(2 * np.pi * 200 * np.arange(480) / RATE)).astype(np.int16)
    energy = EnergyVad()
    assert not energy.is_speech(silence)
    for _ in range(20):
        assert not energy.is_speech(noise)
    assert energy.is_speech(tone)
    assert EnergyVad.frame_dbfs(silence) == -120.0
    webrtc = WebrtcVad(aggressiveness=3)
    assert not webrtc.is_speech(silence)
    with pytest.raises(ValueError, match="int16"):
        webrtc.is_speech(np.zeros(320, np.int16))
    with pytest.raises(ValueError):
        WebrtcVad(aggressiveness=5)
    with pytest.raises(ValueError):
        EnergyVad(frame_ms=25)
    with pytest.raises(ValueError):
        create_vad("nope")  # type: ignore[arg-type]


def test_energy_vad_learns_a_steady_background() -> None:
    rng = np.random.default_rng(1)
    hum = np.clip(rng.normal(0, 600, 480 * 200), -32768, 32767).astype(np.int16)  # about -35 dBFS
    vad = EnergyVad()
    decisions = [vad.is_speech(hum[i * 480 : (i + 1) * 480]) for i in range(200)]
    assert sum(decisions[100:]) == 0  # after the floor has adapted
    loud = (hum[:480].astype(np.int32) * 8).clip(-32768, 32767).astype(np.int16)
    assert vad.is_speech(loud)


def test_short_blips_dropped_push_to_talk_flush_and_bytes() -> None:
    blip = (9000 * np.sin(2 * np.pi * 300 * np.arange(1600) / RATE)).astype(np.int16)  # 100 ms
    seg = UtteranceSegmenter(EnergyVad(), SegmenterConfig(min_speech_ms=200))
    out = seg.push(np.concatenate([np.zeros(RATE, np.int16), blip, np.zeros(RATE, np.int16)]).tobytes())
    assert out == []
    tone = (9000 * np.sin(2 * np.pi * 300 * np.arange(RATE) / RATE)).astype(np.int16)
    assert seg.push(tone) == [] and seg.in_speech  # still talking: button held
    utt = seg.flush()  # released
    assert utt is not None and not utt.complete and utt.duration_s >= 0.9
    assert not seg.in_speech
    with pytest.raises(ValueError):
        seg.push(np.zeros((10, 2), np.int16))


def test_max_utterance_and_config_validation() -> None:
    tone = (9000 * np.sin(2 * np.pi * 300 * np.arange(3 * RATE) / RATE)).astype(np.int16)
    seg = UtteranceSegmenter(EnergyVad(), SegmenterConfig(max_utterance_s=1.0))
    utts = seg.push(np.concatenate([np.zeros(RATE // 2, np.int16), tone]))
    assert len(utts) >= 2 and not utts[0].complete
    with pytest.raises(ValueError):
        SegmenterConfig(hangover_ms=0)
    with pytest.raises(ValueError):
        SegmenterConfig(start_frames=6, start_window=5)


def test_on_speech_sees_silence_and_can_end_the_utterance_early() -> None:
    tone = (9000 * np.sin(2 * np.pi * 300 * np.arange(RATE // 2) / RATE)).astype(np.int16)
    audio = np.concatenate([np.zeros(RATE // 2, np.int16), tone, np.zeros(RATE, np.int16)])
    seen: list[int] = []

    def watch(frame: np.ndarray, started: bool) -> bool:
        seen.append(0 if started else seg.silence_frames)
        return seg.silence_frames >= 4  # end after 120 ms of silence, not the 300 ms hangover

    seg = UtteranceSegmenter(EnergyVad(), SegmenterConfig(hangover_ms=300), on_speech=watch)
    (utt,) = seg.push(audio)
    assert utt.complete and utt.trailing_samples == 4 * 480 and seen[-4:] == [1, 2, 3, 4]
    assert seg.silence_frames == 0 and not seg.in_speech
    plain = UtteranceSegmenter(EnergyVad(), SegmenterConfig(hangover_ms=300))
    (full,) = plain.push(audio)
    assert full.trailing_samples == 10 * 480 and full.samples.size - utt.samples.size == 6 * 480
