"""The explicit, lazily imported registry of speech recognisers."""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

from .base import AsrEngine, AsrUnavailable

__all__ = ["DEFAULT_ENGINE", "ENGINES", "create_engine"]

#: Engine name -> "module:Class" (the module is imported only by create_engine).
ENGINES: dict[str, str] = {
    "pocketsphinx": "dialogue.asr.pocketsphinx_engine:PocketsphinxEngine",
    "whisper": "dialogue.asr.whisper_engine:WhisperEngine",
    "vosk": "dialogue.asr.vosk_engine:VoskEngine",
}
DEFAULT_ENGINE = "pocketsphinx"


def create_engine(
    name: str = DEFAULT_ENGINE,
    *,
    extra_names: Sequence[str] = (),
    extra_sentences: Sequence[str] = (),
    vosk_model: Path | None = None,
    whisper_model: Path | None = None,
    whisper_sha256: str | None = None,
) -> AsrEngine:
    """Create an engine by name.

    `extra_names`: the semantic map's object/place names (pocketsphinx's domain LM; a prompt for
    whisper). `extra_sentences`: sentences said in this home, the console's command labels
    (pocketsphinx's domain LM; the other engines have no LM to add them to). `vosk_model`: the Vosk model directory (required for vosk). `whisper_model` /
    `whisper_sha256`: another CTranslate2 Whisper directory and its ``model.bin`` digest.
    Raises ValueError for an unknown name, AsrUnavailable when a package or model is missing.
    """
    if name not in ENGINES:
        raise ValueError(f"unknown ASR engine {name!r}; choose one of {', '.join(ENGINES)}")
    if name == "pocketsphinx":
        from .pocketsphinx_engine import PocketsphinxConfig, PocketsphinxEngine

        return PocketsphinxEngine(
            PocketsphinxConfig(extra_names=tuple(extra_names), extra_sentences=tuple(extra_sentences))
        )
    if name == "whisper":
        from .whisper_engine import WhisperConfig, WhisperEngine

        prompt = ", ".join(extra_names) if extra_names else None
        return WhisperEngine(
            WhisperConfig(model_dir=whisper_model, expected_sha256=whisper_sha256, initial_prompt=prompt)
        )
    if vosk_model is None:
        raise AsrUnavailable(
            "the vosk engine needs a model directory: --vosk-model DIR (e.g. an unpacked "
            "vosk-model-small-en-us-0.15; see docs/speech.md)"
        )
    from .vosk_engine import VoskConfig, VoskEngine

    return VoskEngine(VoskConfig(model_dir=vosk_model))
