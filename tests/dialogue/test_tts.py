"""espeak-ng TTS: audio shape, voices, speeds, errors, and a round trip through the recogniser."""

from __future__ import annotations

import io

import numpy as np
import pytest

from dialogue.audio import read_audio
from dialogue.tts import EspeakConfig, EspeakTts, TtsError, TtsUnavailable


@pytest.fixture(scope="module")
def tts() -> EspeakTts:
    return EspeakTts()


def test_synthesize_int16_at_native_and_requested_rates(tts: EspeakTts) -> None:
    audio = tts.synthesize("I will bring the coffee mug to the kitchen")
    assert audio.samples.dtype == np.int16 and audio.samples.ndim == 1
    assert audio.sample_rate_hz == 22_050
    assert 1.5 < audio.duration_s < 6.0
    assert np.abs(audio.samples).max() > 3000  # audible, not silence
    at16 = tts.synthesize("I will bring the coffee mug to the kitchen", sample_rate_hz=16_000)
    assert at16.sample_rate_hz == 16_000
    assert at16.duration_s == pytest.approx(audio.duration_s, abs=0.01)


def test_speed_and_voices_change_the_audio(tts: EspeakTts) -> None:
    text = "please follow the doctor to the living room"
    slow = tts.synthesize(text, speed_wpm=110)
    fast = tts.synthesize(text, speed_wpm=250)
    assert slow.duration_s > 1.6 * fast.duration_s
    us = tts.synthesize(text, voice="en-us")
    gb = tts.synthesize(text, voice="en-gb")
    female = tts.synthesize(text, voice="en-us+f3")
    assert len({us.samples.tobytes(), gb.samples.tobytes(), female.samples.tobytes()}) == 3
    names = {v.name for v in tts.voices("en")}
    assert {"en-us", "en-gb"} <= names
    assert all(v.gender in ("M", "F", "-") for v in tts.voices("en"))


def test_wav_bytes_and_option_like_text(tts: EspeakTts) -> None:
    wav = tts.wav("-v xx --help")  # text on stdin: never taken for options
    assert wav[:4] == b"RIFF"
    back = read_audio(io.BytesIO(wav), sample_rate_hz=None)
    assert back.sample_rate_hz == 22_050 and back.duration_s > 0.5


def test_errors(tts: EspeakTts) -> None:
    with pytest.raises(TtsError, match="empty"):
        tts.synthesize("   ")
    with pytest.raises(TtsError, match="does not exist"):
        tts.synthesize("hello", voice="xx-nonexistent")
    with pytest.raises(ValueError, match="voice"):
        tts.synthesize("hello", voice="en; rm -rf /")
    with pytest.raises(ValueError, match="speed"):
        tts.synthesize("hello", speed_wpm=20)
    with pytest.raises(ValueError):
        EspeakConfig(pitch=120)
    with pytest.raises(TtsUnavailable, match="apt-get install espeak-ng"):
        EspeakTts(EspeakConfig(executable="espeak-ng-not-installed"))
    long = tts.synthesize("go " * 3000, speed_wpm=450)  # cut to MAX_TTS_CHARS, still spoken
    assert long.duration_s > 10


def test_round_trip_through_the_recogniser(tts: EspeakTts) -> None:
    from dialogue.asr import create_engine

    engine = create_engine("pocketsphinx")
    audio = tts.synthesize("go to the kitchen", speed_wpm=150)
    assert engine.transcribe(audio.samples, audio.sample_rate_hz).text == "go to the kitchen"
