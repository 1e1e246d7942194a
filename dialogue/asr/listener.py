"""Listening: a stream of audio chunks in, recognised utterances out (VAD + a streaming recogniser).

Used for the microphone and for the browser's push-to-talk audio (16 kHz mono int16 chunks over
the WebSocket): the console calls :meth:`SpeechListener.push` with each chunk and
:meth:`SpeechListener.end` when the button is released. While speech is on, audio goes straight
into the engine's stream, so when the speaker stops only the engine's final step is left.

That final step is taken early: once the speaker has been silent for `tail_ms` (60 ms), the
engine is asked (:meth:`AsrStream.prepare`) to decode the utterance up to there in the
background, while the VAD waits out its hangover (300 ms). If the hangover passes with no more
speech, the utterance is finished on exactly that audio (speech + `tail_ms`; the rest of the
hangover is silence) and the result is already there; if the speaker goes on, the early decode
is dropped and a later pause starts another.

An utterance may also end before the hangover: after `early_end_ms` (200 ms) of silence, if the
early decode is done and `is_complete(text)` says the words make a whole command. The default
rule, :func:`looks_complete`, refuses a text that ends in a word that cannot end a command
("bring me the", "go to", "... and"); callers with a parser can also require frames. So a
speaker who pauses mid-sentence still gets the full hangover.

>>> listener = SpeechListener(create_engine())                      # doctest: +SKIP
>>> for heard in listener.push(chunk): print(heard.result.text)    # doctest: +SKIP
"""

from __future__ import annotations

import time
from collections.abc import Callable, Iterable, Iterator
from dataclasses import dataclass

import numpy as np

from ..vad import SegmenterConfig, Utterance, UtteranceSegmenter, Vad, create_vad
from .base import AsrEngine, AsrResult, AsrStream

__all__ = ["DANGLING_WORDS", "Heard", "SpeechListener", "looks_complete", "transcribe_chunks"]


@dataclass(frozen=True)
class Heard:
    """A recognised utterance: the audio cut by the VAD and what the engine made of it.

    `processing_s` is the wall time from receiving the chunk that ended the utterance to the
    result; `hangover_s` the silence waited after the last speech frame (0 when the input ended);
    the end-of-speech latency is ``hangover_s + processing_s``."""

    utterance: Utterance
    result: AsrResult
    processing_s: float
    hangover_s: float

    @property
    def latency_s(self) -> float:
        """From the end of speech to the transcript, assuming chunks arrive in real time."""
        return self.hangover_s + self.processing_s


#: Words a spoken command does not end with: the speaker paused mid-sentence.
DANGLING_WORDS = frozenset(
    [
        "the",
        "a",
        "an",
        "my",
        "your",
        "his",
        "her",
        "our",
        "their",
        "every",
        "each",
        "to",
        "in",
        "at",
        "from",
        "of",
        "with",
        "for",
        "into",
        "onto",
        "near",
        "by",
        "under",
        "behind",
        "towards",
        "toward",
        "through",
        "and",
        "or",
        "but",
        "then",
        "also",
        "so",
        "if",
        "is",
        "are",
        "robot",
    ]
)


def looks_complete(text: str) -> bool:
    """Whether a transcript can be a whole command: not empty, not ending in a dangling word."""
    words = text.lower().split()
    return bool(words) and words[-1] not in DANGLING_WORDS


class SpeechListener:
    """VAD-cut, incrementally decoded utterances from pushed chunks (int16 mono at the engine's rate)."""

    def __init__(
        self,
        engine: AsrEngine,
        *,
        vad: Vad | None = None,
        config: SegmenterConfig | None = None,
        tail_ms: int | None = 60,
        early_end_ms: int | None = 200,
        is_complete: Callable[[str], bool] = looks_complete,
    ) -> None:
        self.engine = engine
        vad = vad or create_vad(sample_rate_hz=engine.sample_rate_hz)
        if vad.sample_rate_hz != engine.sample_rate_hz:
            raise ValueError(f"VAD at {vad.sample_rate_hz} Hz, engine at {engine.sample_rate_hz} Hz")
        self.segmenter = UtteranceSegmenter(vad, config, on_speech=self._on_speech)
        hangover_frames = self.segmenter.config.hangover_ms // vad.frame_ms
        tail_frames = None if tail_ms is None else max(1, -(-tail_ms // vad.frame_ms))
        #: silent frames after which the final decode starts early (None: decode at the end)
        self.tail_frames = tail_frames if tail_frames is not None and tail_frames < hangover_frames else None
        early = None if early_end_ms is None or self.tail_frames is None else -(-early_end_ms // vad.frame_ms)
        #: silent frames after which a complete-looking early transcript ends the utterance
        self.early_frames = (
            early if early is not None and self.tail_frames is not None and early < hangover_frames else None
        )
        self.is_complete = is_complete
        self._stream: AsrStream | None = None
        self._fed = 0  # samples given to the stream
        self._end_sample: int | None = None  # where the early decode cut the utterance

    def _on_speech(self, frames: np.ndarray, started: bool) -> bool:
        """Feed the stream; True ends the utterance now (an early, complete transcript)."""
        if started:
            self._discard()
            self._stream = self.engine.stream()
            self._fed = 0
        if self._stream is None:
            return False
        self._stream.accept(frames)
        self._fed += frames.size
        silent = self.segmenter.silence_frames
        if started or silent == 0:
            self._end_sample = None
        elif silent == self.tail_frames:
            self._end_sample = self._fed
            self._stream.prepare(self._fed)
        elif self.early_frames is not None and silent >= self.early_frames and self._end_sample is not None:
            text = self._stream.prepared(self._end_sample)
            return text is not None and self.is_complete(text)
        return False

    def wait_prepared(self, timeout_s: float = 10.0) -> bool:
        """Block until the early decode of the current pause is done (offline replays and tests,
        which push audio faster than real time); False if there is none or it timed out."""
        stream, end = self._stream, self._end_sample
        if stream is None or end is None:
            return False
        deadline = time.perf_counter() + timeout_s
        while stream.prepared(end) is None:
            if time.perf_counter() > deadline:
                return False
            time.sleep(0.005)
        return True

    def _discard(self) -> None:
        self._end_sample = None
        if self._stream is not None:
            self._stream.close()
            self._stream = None

    def _finish(self, utterance: Utterance, t_received: float) -> Heard:
        stream, self._stream = self._stream, None
        if stream is None:  # no stream was opened (cannot happen with on_speech): decode whole
            result = self.engine.transcribe(utterance.samples, utterance.sample_rate_hz)
        elif utterance.complete and self._end_sample is not None:
            result = stream.finish(self._end_sample)  # speech + tail_ms: decoded during the hangover
        else:
            result = stream.finish()
        self._end_sample = None
        hangover = utterance.trailing_samples / utterance.sample_rate_hz if utterance.complete else 0.0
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
