"""The speech-recogniser interface: `AsrEngine` (whole utterances and streams) and `AsrResult`.

Every engine decodes 16-bit mono PCM at its own `sample_rate_hz` (16 kHz for all three);
:meth:`AsrEngine.transcribe` accepts any rate and resamples. A stream (:meth:`AsrEngine.stream`)
takes chunks as they arrive (the microphone, the browser) so that most decoding is done before
the speaker stops and :meth:`AsrStream.finish` only has the last step left; the time of that
step is `AsrResult.final_s`, the recogniser's share of the end-of-speech latency.
"""

from __future__ import annotations

import time
from abc import ABC, abstractmethod
from dataclasses import dataclass
from typing import Any, ClassVar

import numpy as np

from ..audio import as_int16_mono, resample

__all__ = ["AsrEngine", "AsrError", "AsrResult", "AsrStream", "AsrUnavailable", "BufferedStream"]


class AsrError(RuntimeError):
    """A recogniser failed on this input or is in a state where it cannot decode."""


class AsrUnavailable(AsrError):
    """An engine cannot be created here: a missing package or model. The message says what to install."""


@dataclass(frozen=True)
class AsrResult:
    """One recognised utterance.

    `text` is what the engine heard (its own casing/punctuation; "" for silence), `confidence` in
    [0, 1] when the engine gives one, `audio_s` the utterance length, `decode_s` the processing
    time spent on it (streaming: all chunks plus the final step), `final_s` the time of the
    final step alone (from the end of the audio to the result).
    """

    text: str
    engine: str
    confidence: float | None = None
    audio_s: float = 0.0
    decode_s: float = 0.0
    final_s: float = 0.0

    @property
    def rtf(self) -> float:
        """Real-time factor: processing time / audio time (0 for empty audio)."""
        return self.decode_s / self.audio_s if self.audio_s > 0 else 0.0

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready: text, engine, confidence, audio_s, decode_s, final_s, rtf."""
        return {
            "text": self.text,
            "engine": self.engine,
            "confidence": self.confidence,
            "audio_s": round(self.audio_s, 4),
            "decode_s": round(self.decode_s, 4),
            "final_s": round(self.final_s, 4),
            "rtf": round(self.rtf, 4),
        }


class AsrStream(ABC):
    """An utterance being decoded: `accept` chunks (int16 mono at the engine's rate), then `finish`.

    A stream is used once; `close` (or a `with` block) gives its engine back without a result.
    """

    def __init__(self, *, engine: str, sample_rate_hz: int) -> None:
        self.engine = engine
        self.sample_rate_hz = sample_rate_hz
        self._n_samples = 0
        self._busy_s = 0.0
        self._done = False
        self._end_sample: int | None = None  # set by finish(end_sample) for _finish

    def accept(self, samples: np.ndarray | bytes) -> None:
        """Feed the next chunk: an int16 array of shape (N,) or little-endian int16 bytes."""
        if self._done:
            raise AsrError("this stream is finished; open a new one")
        chunk = np.frombuffer(samples, dtype="<i2") if isinstance(samples, bytes | bytearray) else samples
        chunk = as_int16_mono(np.asarray(chunk))
        if chunk.size == 0:
            return
        t0 = time.perf_counter()
        self._accept(np.ascontiguousarray(chunk, dtype=np.int16))
        self._busy_s += time.perf_counter() - t0
        self._n_samples += chunk.size

    def partial(self) -> str:
        """The hypothesis so far ("" where the engine gives none before the end)."""
        return ""

    def prepare(self, end_sample: int) -> None:
        """A hint that the utterance may end after its first `end_sample` samples (the speaker
        paused). Engines that decode the final result from buffered audio (pocketsphinx) start
        that decode now, in the background, so that ``finish(end_sample)`` has nothing left to
        do if the speaker says nothing more. The default does nothing."""
        if self._done:
            raise AsrError("this stream is finished; open a new one")
        self._prepare(max(0, min(int(end_sample), self._n_samples)))

    def prepared(self, end_sample: int) -> str | None:
        """The text of a finished :meth:`prepare` decode up to `end_sample` (None: not ready)."""
        return None

    def finish(self, end_sample: int | None = None) -> AsrResult:
        """End the utterance and return what was recognised. With `end_sample`, engines that
        decode buffered audio decode only the first `end_sample` samples (the rest being the
        silence that ended the utterance); streaming engines (vosk) have decoded it all."""
        if self._done:
            raise AsrError("this stream is finished; open a new one")
        t0 = time.perf_counter()
        self._end_sample = None if end_sample is None else max(0, min(int(end_sample), self._n_samples))
        try:
            text, confidence = self._finish()
        finally:
            self._done = True
            self._release()
        final_s = time.perf_counter() - t0
        return AsrResult(
            text=text.strip(),
            engine=self.engine,
            confidence=confidence,
            audio_s=self._n_samples / self.sample_rate_hz,
            decode_s=self._busy_s + final_s,
            final_s=final_s,
        )

    def close(self) -> None:
        """Abandon the utterance (no result) and release the engine."""
        if not self._done:
            self._done = True
            self._release()

    def __enter__(self) -> AsrStream:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    @abstractmethod
    def _accept(self, chunk: np.ndarray) -> None: ...

    @abstractmethod
    def _finish(self) -> tuple[str, float | None]: ...

    def _prepare(self, end_sample: int) -> None:  # noqa: B027 - optional hook
        """Start decoding the first `end_sample` samples as the final result (optional)."""

    def _release(self) -> None:  # noqa: B027 - optional hook
        """Free what the stream holds (a decoder lock); called once."""


class BufferedStream(AsrStream):
    """A stream for engines that decode whole utterances: chunks are kept, decoded at `finish`."""

    def __init__(self, decode: Any, *, engine: str, sample_rate_hz: int) -> None:
        super().__init__(engine=engine, sample_rate_hz=sample_rate_hz)
        self._decode = decode
        self._chunks: list[np.ndarray] = []

    def _accept(self, chunk: np.ndarray) -> None:
        self._chunks.append(chunk)

    def _finish(self) -> tuple[str, float | None]:
        audio = np.concatenate(self._chunks) if self._chunks else np.zeros(0, np.int16)
        text, confidence = self._decode(audio)
        return str(text), confidence


class AsrEngine(ABC):
    """A speech recogniser. Subclasses set `name` and implement :meth:`stream`."""

    name: ClassVar[str] = "asr"
    #: The rate the engine decodes at (Hz); input at other rates is resampled.
    sample_rate_hz: int = 16_000

    @abstractmethod
    def stream(self) -> AsrStream:
        """Open a stream for one utterance (chunks at `sample_rate_hz`)."""

    def transcribe(self, samples: np.ndarray, sample_rate_hz: int) -> AsrResult:
        """Recognise one utterance: int16 (or float in [-1, 1]) samples, shape (N,) or (N, channels),
        at `sample_rate_hz`. The result's timing covers resampling and decoding."""
        return self._transcribe_with(None, samples, sample_rate_hz)

    def _transcribe_with(self, st: AsrStream | None, samples: np.ndarray, sample_rate_hz: int) -> AsrResult:
        """`transcribe` through a given stream (None: a new :meth:`stream`)."""
        t0 = time.perf_counter()
        try:
            audio = resample(as_int16_mono(np.asarray(samples)), sample_rate_hz, self.sample_rate_hz)
        except BaseException:
            if st is not None:
                st.close()
            raise
        prep_s = time.perf_counter() - t0
        st = st if st is not None else self.stream()
        try:
            st.accept(audio)
            result = st.finish()
        finally:
            st.close()
        return AsrResult(
            text=result.text,
            engine=result.engine,
            confidence=result.confidence,
            audio_s=audio.size / self.sample_rate_hz,
            decode_s=result.decode_s + prep_s,
            final_s=result.final_s,
        )

    def close(self) -> None:  # noqa: B027 - optional hook
        """Free the model (optional; engines also free it when garbage-collected)."""
