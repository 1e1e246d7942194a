"""Audio input: WAVs of any rate/channels/format resampled to 16 kHz, bad files, no microphone."""

from __future__ import annotations

import io
import wave
from pathlib import Path

import numpy as np
import pytest

from dialogue.audio import (
    Audio,
    AudioError,
    MicrophoneUnavailable,
    as_int16_mono,
    check_microphone,
    read_audio,
    record_microphone,
    resample,
    wav_bytes,
    write_wav,
)

from .conftest import Synth


def _write(path: Path, data: np.ndarray, rate: int, subtype: str | None = None) -> Path:
    import soundfile

    soundfile.write(str(path), data, rate, subtype=subtype)
    return path


@pytest.mark.parametrize(
    ("rate", "channels", "subtype"),
    [
        (8000, 1, "PCM_16"),
        (11025, 2, "PCM_16"),
        (22050, 1, "PCM_24"),
        (44100, 2, "FLOAT"),
        (48000, 6, "PCM_U8"),
    ],
)
def test_any_rate_and_channel_count(tmp_path: Path, rate: int, channels: int, subtype: str) -> None:
    t = np.arange(int(0.5 * rate)) / rate
    tone = 0.5 * np.sin(2 * np.pi * 440 * t)
    data = np.repeat(tone[:, None], channels, axis=1) if channels > 1 else tone
    audio = read_audio(_write(tmp_path / "x.wav", data, rate, subtype))
    assert audio.sample_rate_hz == 16_000 and audio.samples.dtype == np.int16
    assert audio.samples.size == pytest.approx(8000, abs=2)
    spectrum = np.abs(np.fft.rfft(audio.samples.astype(float)))
    assert np.argmax(spectrum) * 16_000 / audio.samples.size == pytest.approx(440, abs=4)
    assert 0.4 * 32767 < np.abs(audio.samples).max() < 0.6 * 32767  # level kept (channels averaged)
    native = read_audio(tmp_path / "x.wav", sample_rate_hz=None)
    assert native.sample_rate_hz == rate


def test_stereo_44k_speech_is_recognised(tmp_path: Path, synth: Synth, ps_engine) -> None:  # type: ignore[no-untyped-def]
    mono16 = synth("go to the kitchen")
    up = resample(mono16, 16_000, 44_100)
    stereo = np.stack([up, (up * 0.8).astype(np.int16)], axis=1)
    audio = read_audio(_write(tmp_path / "s.wav", stereo, 44_100, "PCM_16"))
    assert ps_engine.transcribe(audio.samples, 16_000).text == "go to the kitchen"
    # the engine resamples by itself too (any rate given with the samples)
    assert ps_engine.transcribe(stereo, 44_100).text == "go to the kitchen"


def test_bad_files(tmp_path: Path) -> None:
    (tmp_path / "text.wav").write_text("this is not audio")
    (tmp_path / "empty.wav").write_bytes(b"")
    good = wav_bytes(Audio(np.ones(1600, np.int16), 16_000))
    (tmp_path / "cut.wav").write_bytes(good[:30])
    buf = io.BytesIO()
    with wave.open(buf, "wb") as w:
        w.setnchannels(1)
        w.setsampwidth(2)
        w.setframerate(16_000)
    (tmp_path / "nosamples.wav").write_bytes(buf.getvalue())
    for name in ("text.wav", "empty.wav", "cut.wav", "nosamples.wav", "missing.wav"):
        with pytest.raises(AudioError) as err:
            read_audio(tmp_path / name)
        assert name in str(err.value)
    with pytest.raises(AudioError):
        Audio(np.zeros(10, np.float32), 16_000)
    with pytest.raises(AudioError):
        as_int16_mono(np.zeros((2, 2, 2)))


def test_write_and_read_back(tmp_path: Path) -> None:
    samples = (np.random.default_rng(0).normal(0, 3000, 4000)).astype(np.int16)
    write_wav(tmp_path / "w.wav", Audio(samples, 8000))
    back = read_audio(tmp_path / "w.wav", sample_rate_hz=None)
    assert back.sample_rate_hz == 8000 and np.array_equal(back.samples, samples)
    assert np.array_equal(read_audio(wav_bytes(back), sample_rate_hz=None).samples, samples)


def _has_input_device() -> bool:
    try:
        import sounddevice

        return any(int(d["max_input_channels"]) > 0 for d in sounddevice.query_devices())
    except (ImportError, OSError):
        return False


@pytest.mark.skipif(_has_input_device(), reason="this machine has a microphone")
def test_no_microphone_message() -> None:
    with pytest.raises(MicrophoneUnavailable, match="no microphone found") as err:
        check_microphone()
    assert "hri asr transcribe" in str(err.value)
    with pytest.raises(MicrophoneUnavailable):
        record_microphone(1.0)
    with pytest.raises(MicrophoneUnavailable):
        check_microphone(3)
