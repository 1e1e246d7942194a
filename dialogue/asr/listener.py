"""Listening: a stream of audio chunks in, recognised utterances out (VAD + a streaming recogniser).

Used for the microphone and for the browser's push-to-talk audio (16 kHz mono int16 chunks over
the WebSocket): the console calls :meth:`SpeechListener.push` with each chunk and
:meth:`SpeechListener.end` when the button is released. While speech is on, audio goes straight
into the engine's stream, so when the speaker stops only the engine's final step is left.

>>> listener = SpeechListener(create_engine())                      # doctest: +SKIP
>>> for heard in listener.push(chunk): print(heard.result.text)    # doctest: +SKIP
"""

from __future__ import annotations

import time
from collections.abc import Iterable, Iterator
from dataclasses import dataclass

import numpy as np

from ..vad import SegmenterConfig, Utterance, UtteranceSegmenter, Vad, create_vad
from .base import AsrEngine, AsrResult, AsrStream

__all__ = ["Heard", "SpeechListener", "transcribe_chunks"]


@dataclass(frozen=True)
class Heard:
    """A recognised utterance: the audio cut by the VAD and what the engine made of it.

    `processing_s` is the wall time from receiving the chunk that ended the utterance to the
    result; the end-of-speech latency is ``hangover_s + processing_s``."""

    utterance: Utterance
    result: AsrResult
    processing_s: float
    hangover_s: float

    @property
    def latency_s(self) -> float:
        """From the end of speech to the transcript, assuming chunks arrive in real time."""
        return self.hangover_s + self.processing_s


class SpeechListener:
    """VAD-cut, incrementally decoded utterances from pushed chunks (int16 mono at the engine's rate)."""

    def __init__(
        self, engine: AsrEngine, *, vad: Vad | None = None, config: SegmenterConfig | None = None
    ) -> None:
        self.engine = engine
        vad = vad or create_vad(sample_rate_hz=engine.sample_rate_hz)
        if vad.sample_rate_hz != engine.sample_rate_hz:
            raise ValueError(f"VAD at {vad.sample_rate_hz} Hz, engine at {engine.sample_rate_hz} Hz")
        self.segmenter = UtteranceSegmenter(vad, config, on_speech=self._on_speech)
        self._stream: AsrStream | None = None

    def _on_speech(self, frames: np.ndarray, started: bool) -> None:
        if started:
            self._discard()
            self._stream = self.engine.stream()
        if self._stream is not None:
            self._stream.accept(frames)

    def _discard(self) -> None:
        if self._stream is not None:
            self._stream.close()
            self._stream = None

    def _finish(self, utterance: Utterance, t_received: float) -> Heard:
        stream, self._stream = self._stream, None
        if stream is None:  # no stream was opened (cannot happen with on_speech): decode whole
            result = self.engine.transcribe(utterance.samples, utterance.sample_rate_hz)
        else:
            result = stream.finish()
        hangover = self.segmenter.config.hangover_ms / 1000.0 if utterance.complete else 0.0
        return Heard(utterance, result, time.perf_counter() - t_received, hangover)

    def push(self, chunk: np.ndarray | bytes) -> list[Heard]:
        """Feed a chunk; returns the utterances it completed (usually none)."""
        t_received = time.perf_counter()
        heard = [self._finish(u, t_received) for u in self.segmenter.push(chunk)]
        if not self.segmenter.in_speech and self._stream is not None:
            self._discard()  # the segmenter dropped a too-short blip
        return heard

    def end(self) -> list[Heard]:
        """End of input (push-to-talk released): the utterance still open, if any."""
        t_received = time.perf_counter()
        utt = self.segmenter.flush()
        if utt is None:
            self._discard()
            return []
        return [self._finish(utt, t_received)]

    def close(self) -> None:
        """Drop any open utterance."""
        self._discard()


def transcribe_chunks(engine: AsrEngine, chunks: Iterable[np.ndarray | bytes]) -> Iterator[Heard]:
    """All utterances in a chunk stream (e.g. :func:`dialogue.audio.microphone_chunks`)."""
    listener = SpeechListener(engine)
    try:
        for chunk in chunks:
            yield from listener.push(chunk)
        yield from listener.end()
    finally:
        listener.close()
