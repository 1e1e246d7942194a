"""Fixtures of the speech tests: audio synthesised at test time with espeak-ng, shared engines."""

from __future__ import annotations

import json
from collections.abc import Callable
from pathlib import Path

import numpy as np
import pytest

from tests.support import SHARED_DATA

GOLDEN_JSONL = Path(__file__).parents[1] / "golden" / "commands.jsonl"
SPEECH_COMMANDS = SHARED_DATA / "speech" / "speech_commands_v0.01_sample" / "speech_commands_v0.01"

Synth = Callable[..., np.ndarray]


def golden_sentences() -> list[str]:
    """The NLU golden commands' texts (17 household commands)."""
    lines = GOLDEN_JSONL.read_text(encoding="utf-8").splitlines()
    return [json.loads(line)["text"] for line in lines if line.strip()]


def add_noise(samples: np.ndarray, *, snr_db: float, seed: int = 0) -> np.ndarray:
    """White Gaussian noise at `snr_db` relative to the signal's RMS over its voiced part."""
    x = samples.astype(np.float64)
    voiced = x[np.abs(x) > 0.02 * np.abs(x).max()]
    power = float(np.mean(np.square(voiced))) if voiced.size else 1.0
    rng = np.random.default_rng(seed)
    noisy = x + rng.normal(0.0, np.sqrt(power / 10 ** (snr_db / 10)), x.size)
    return np.clip(np.round(noisy), -32768, 32767).astype(np.int16)


@pytest.fixture(scope="session")
def tts():  # type: ignore[no-untyped-def]
    from dialogue.tts import EspeakTts

    return EspeakTts()


@pytest.fixture(scope="session")
def synth(tts) -> Synth:  # type: ignore[no-untyped-def]
    """``synth(text, voice="en-us", speed_wpm=150, snr_db=None)`` -> int16 samples at 16 kHz."""
    cache: dict[tuple[str, str, int, float | None], np.ndarray] = {}

    def make(
        text: str, voice: str = "en-us", speed_wpm: int = 150, snr_db: float | None = None
    ) -> np.ndarray:
        key = (text, voice, speed_wpm, snr_db)
        if key not in cache:
            audio = tts.synthesize(text, voice=voice, speed_wpm=speed_wpm, sample_rate_hz=16_000).samples
            cache[key] = audio if snr_db is None else add_noise(audio, snr_db=snr_db, seed=len(text))
        return cache[key]

    return make


@pytest.fixture(scope="session")
def ps_engine():  # type: ignore[no-untyped-def]
    """The default engine: pocketsphinx with the domain LM (plus two map names)."""
    from dialogue.asr.pocketsphinx_engine import PocketsphinxConfig, PocketsphinxEngine

    return PocketsphinxEngine(PocketsphinxConfig(extra_names=("coffee mug", "living room")))


@pytest.fixture(scope="session")
def speech_commands() -> Path:
    if not SPEECH_COMMANDS.is_dir():
        pytest.fail(f"Speech Commands sample not found at {SPEECH_COMMANDS} (set HRI_SHARED_DATA)")
    return SPEECH_COMMANDS
