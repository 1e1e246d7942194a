"""Vosk (Kaldi) recogniser with a model from a directory the user gives.

Vosk models are directories (``am/``, ``conf/``, ``graph/``, ``ivector/``) unpacked from the
archives on the Vosk model page, e.g. ``vosk-model-small-en-us-0.15`` (see docs/speech.md).
Decoding is incremental (``KaldiRecognizer.AcceptWaveform`` per chunk); a stream can be given a
phrase list (Vosk's runtime grammar) where the model supports it.
"""

from __future__ import annotations

import json
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any, ClassVar

import numpy as np

from .base import AsrEngine, AsrError, AsrStream, AsrUnavailable

__all__ = ["VoskConfig", "VoskEngine"]

_REQUIRED = ("am", "conf")


@dataclass(frozen=True, kw_only=True)
class VoskConfig:
    """`model_dir`: an unpacked Vosk model. `phrases`: restrict recognition to these (lower-case
    words/phrases; "[unk]" is added) — needs a model with a dynamic graph (small models)."""

    model_dir: Path
    phrases: tuple[str, ...] = ()

    def __post_init__(self) -> None:
        if not str(self.model_dir):
            raise ValueError("model_dir is required")


def check_model_dir(path: str | Path) -> Path:
    """`path` (user home expanded) if it looks like an unpacked Vosk model, else AsrUnavailable
    saying what is wrong. Cheap: nothing is loaded (the console checks its options with it)."""
    model_dir = Path(path).expanduser()
    if not model_dir.is_dir():
        raise AsrUnavailable(
            f"Vosk model directory not found: {model_dir} (download and unpack a model, e.g. "
            "vosk-model-small-en-us-0.15, and pass it with --vosk-model DIR; see docs/speech.md)"
        )
    missing = [d for d in _REQUIRED if not (model_dir / d).exists()]
    if missing:
        raise AsrUnavailable(f"{model_dir} is not a Vosk model directory (missing {', '.join(missing)}/)")
    return model_dir


class _VoskStream(AsrStream):
    def __init__(self, engine: VoskEngine) -> None:
        super().__init__(engine=engine.name, sample_rate_hz=engine.sample_rate_hz)
        vosk = engine._vosk
        if engine.config.phrases:
            grammar = json.dumps([*engine.config.phrases, "[unk]"])
            self._rec = vosk.KaldiRecognizer(engine._model, float(engine.sample_rate_hz), grammar)
        else:
            self._rec = vosk.KaldiRecognizer(engine._model, float(engine.sample_rate_hz))
        self._rec.SetWords(True)
        self._texts: list[str] = []
        self._confs: list[float] = []

    def _take(self, raw: str) -> None:
        try:
            result = json.loads(raw)
        except ValueError:
            raise AsrError(f"vosk returned malformed JSON: {raw[:200]!r}") from None
        text = str(result.get("text", "")).strip()
        if text:
            self._texts.append(text)
            self._confs.extend(float(w.get("conf", 0.0)) for w in result.get("result", []))

    def _accept(self, chunk: np.ndarray) -> None:
        if self._rec.AcceptWaveform(chunk.tobytes()):
            self._take(self._rec.Result())  # an endpoint inside the stream: keep that part

    def partial(self) -> str:
        try:
            part = str(json.loads(self._rec.PartialResult()).get("partial", ""))
        except ValueError:
            part = ""
        return " ".join([*self._texts, part]).strip()

    def _finish(self) -> tuple[str, float | None]:
        self._take(self._rec.FinalResult())
        conf = sum(self._confs) / len(self._confs) if self._confs else None
        return " ".join(self._texts), conf


class VoskEngine(AsrEngine):
    """Vosk / Kaldi with a user-given model directory."""

    name: ClassVar[str] = "vosk"

    def __init__(self, config: VoskConfig) -> None:
        self.config = config
        try:
            import vosk
        except ImportError as err:
            raise AsrUnavailable(f"the vosk engine needs 'pip install vosk' ({err})") from None
        model_dir = check_model_dir(config.model_dir)
        vosk.SetLogLevel(-1)
        self._vosk: Any = vosk
        try:
            self._model = vosk.Model(str(model_dir))
        except Exception as err:  # vosk raises a bare Exception when Kaldi fails to load
            raise AsrError(f"vosk could not load the model in {model_dir}: {err}") from None
        self.model_dir = model_dir

    def stream(self) -> AsrStream:
        """An incremental stream (one KaldiRecognizer per utterance; streams may run concurrently)."""
        return _VoskStream(self)

    @classmethod
    def for_phrases(cls, model_dir: Path, phrases: Sequence[str]) -> VoskEngine:
        """An engine restricted to `phrases`."""
        return cls(VoskConfig(model_dir=model_dir, phrases=tuple(phrases)))
