"""Voice activity detection and cutting a stream of audio chunks into utterances.

Two frame classifiers share one interface, :class:`Vad` (``is_speech(frame)`` on frames of
`frame_ms` of 16-bit mono audio):

- :class:`WebrtcVad` — Google's WebRTC VAD (GMM on sub-band energies; pip ``webrtcvad-wheels``);
- :class:`EnergyVad` — no dependency: frame energy above an adaptive noise floor.

:class:`UtteranceSegmenter` takes chunks of any size (the microphone's 30 ms blocks, the
browser's WebSocket messages: 16 kHz mono int16) and returns :class:`Utterance` objects when
speech ends: `hangover_ms` of silence after the last speech frame, with `pre_roll_ms` of audio
kept before the first so word onsets are not clipped. Times are seconds of stream audio from
the first sample pushed.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from collections import deque
from dataclasses import dataclass
from typing import Any, Literal

import numpy as np

__all__ = [
    "EnergyVad",
    "SegmenterConfig",
    "Utterance",
    "UtteranceSegmenter",
    "Vad",
    "WebrtcVad",
    "create_vad",
]


class Vad(ABC):
    """A speech / non-speech classifier of fixed-length frames (int16 mono, `frame_ms` long)."""

    def __init__(self, *, sample_rate_hz: int = 16_000, frame_ms: int = 30) -> None:
        if sample_rate_hz not in (8000, 16000, 32000, 48000):
            raise ValueError(f"VAD sample rate must be 8, 16, 32 or 48 kHz, got {sample_rate_hz}")
        if frame_ms not in (10, 20, 30):
            raise ValueError(f"VAD frames must be 10, 20 or 30 ms, got {frame_ms}")
        self.sample_rate_hz = sample_rate_hz
        self.frame_ms = frame_ms
        self.frame_samples = sample_rate_hz * frame_ms // 1000

    def _check(self, frame: np.ndarray) -> np.ndarray:
        f = np.asarray(frame)
        if f.dtype != np.int16 or f.shape != (self.frame_samples,):
            raise ValueError(f"a VAD frame is int16 ({self.frame_samples},), got {f.dtype} {f.shape}")
        return f

    @abstractmethod
    def is_speech(self, frame: np.ndarray) -> bool:
        """Whether this frame holds speech."""

    def reset(self) -> None:  # noqa: B027 - optional hook
        """Forget adaptive state (a new stream)."""


class WebrtcVad(Vad):
    """WebRTC VAD; `aggressiveness` 0 (keeps most audio) .. 3 (strictest)."""

    def __init__(self, *, aggressiveness: int = 2, sample_rate_hz: int = 16_000, frame_ms: int = 30) -> None:
        super().__init__(sample_rate_hz=sample_rate_hz, frame_ms=frame_ms)
        if aggressiveness not in (0, 1, 2, 3):
            raise ValueError(f"aggressiveness must be 0..3, got {aggressiveness}")
        try:
            import webrtcvad
        except ImportError:
            raise ImportError("WebrtcVad needs 'pip install webrtcvad-wheels' (or use EnergyVad)") from None
        self._vad: Any = webrtcvad.Vad(aggressiveness)
        self.aggressiveness = aggressiveness

    def is_speech(self, frame: np.ndarray) -> bool:
        f = self._check(frame)
        return bool(self._vad.is_speech(f.astype("<i2").tobytes(), self.sample_rate_hz))


class EnergyVad(Vad):
    """Frame RMS (dBFS) above an adaptive noise floor by `threshold_db`, and above `min_dbfs`.

    The floor starts at the first frame's level (a stream opens before the speaker talks) and
    follows quiet frames quickly (down) and loud ones slowly (up, about 6 s time constant while
    speech is detected), so a steady background (fan, hum) is learnt while speech is not.
    """

    def __init__(
        self,
        *,
        threshold_db: float = 12.0,
        min_dbfs: float = -50.0,
        sample_rate_hz: int = 16_000,
        frame_ms: int = 30,
    ) -> None:
        super().__init__(sample_rate_hz=sample_rate_hz, frame_ms=frame_ms)
        if threshold_db <= 0:
            raise ValueError("threshold_db must be > 0")
        self.threshold_db = threshold_db
        self.min_dbfs = min_dbfs
        self._floor_db: float | None = None

    @staticmethod
    def frame_dbfs(frame: np.ndarray) -> float:
        """RMS level of a frame in dB relative to int16 full scale (-120 for digital silence)."""
        rms = float(np.sqrt(np.mean(np.square(frame.astype(np.float64))))) / 32768.0
        return 20.0 * np.log10(rms) if rms > 1e-6 else -120.0

    def is_speech(self, frame: np.ndarray) -> bool:
        level = self.frame_dbfs(self._check(frame))
        if self._floor_db is None:
            self._floor_db = level
        speech = level > max(self._floor_db + self.threshold_db, self.min_dbfs)
        rate = 0.3 if level < self._floor_db else (0.05 if not speech else 0.005)
        self._floor_db += rate * (level - self._floor_db)
        return speech

    def reset(self) -> None:
        self._floor_db = None


def create_vad(
    kind: Literal["auto", "webrtc", "energy"] = "auto", *, sample_rate_hz: int = 16_000, frame_ms: int = 30
) -> Vad:
    """A VAD: WebRTC where installed ("auto"), else the energy VAD."""
    if kind not in ("auto", "webrtc", "energy"):
        raise ValueError(f"unknown VAD {kind!r}")
    if kind in ("auto", "webrtc"):
        try:
            return WebrtcVad(sample_rate_hz=sample_rate_hz, frame_ms=frame_ms)
        except ImportError:
            if kind == "webrtc":
                raise
    return EnergyVad(sample_rate_hz=sample_rate_hz, frame_ms=frame_ms)


@dataclass(frozen=True)
class Utterance:
    """One cut utterance: int16 mono `samples` (pre-roll and hangover included) at `sample_rate_hz`;
    `start_s`/`end_s` the first/last speech frame's start/end in stream time (seconds);
    `complete` is False when it was cut by `max_utterance_s` or by `flush`; `trailing_samples`
    counts the non-speech samples at the end of `samples` (the hangover that ended it)."""

    samples: np.ndarray
    sample_rate_hz: int
    start_s: float
    end_s: float
    complete: bool = True
    trailing_samples: int = 0

    @property
    def duration_s(self) -> float:
        """Length of `samples` in seconds."""
        return self.samples.size / self.sample_rate_hz


@dataclass(frozen=True, kw_only=True)
class SegmenterConfig:
    """When speech starts and ends.

    Speech starts when `start_frames` of the last `start_window` frames are speech; it ends after
    `hangover_ms` without speech. Utterances with under `min_speech_ms` of speech frames are
    dropped (clicks, coughs); none grows beyond `max_utterance_s`.
    """

    pre_roll_ms: int = 300
    hangover_ms: int = 300
    start_frames: int = 3
    start_window: int = 5
    min_speech_ms: int = 150
    max_utterance_s: float = 15.0

    def __post_init__(self) -> None:
        if self.pre_roll_ms < 0 or self.hangover_ms <= 0 or self.min_speech_ms < 0:
            raise ValueError("pre_roll_ms and min_speech_ms must be >= 0, hangover_ms > 0")
        if not 1 <= self.start_frames <= self.start_window:
            raise ValueError("need 1 <= start_frames <= start_window")
        if self.max_utterance_s <= 0:
            raise ValueError("max_utterance_s must be > 0")


class UtteranceSegmenter:
    """Chunks in (any length; int16 arrays or little-endian int16 bytes), utterances out.

    `on_speech` may be given to see every frame while speech is on (to feed a recogniser's stream
    before the utterance ends): it is called as ``on_speech(frame, started)`` where `started` is
    True for the first call of an utterance (the pre-roll is passed then as one block); during
    the call, :attr:`silence_frames` tells how many frames (this one included) have been silent.
    If it returns True during silence, the utterance ends there (before `hangover_ms`).
    """

    def __init__(
        self, vad: Vad | None = None, config: SegmenterConfig | None = None, *, on_speech: Any = None
    ):
        self.vad = vad or create_vad()
        self.config = config or SegmenterConfig()
        self.sample_rate_hz = self.vad.sample_rate_hz
        self.on_speech = on_speech
        self._frame_n = self.vad.frame_samples
        self._frame_s = self.vad.frame_ms / 1000.0
        self._pending = np.zeros(0, np.int16)
        self._n_frames = 0  # frames classified so far
        pre = max(self.config.pre_roll_ms // self.vad.frame_ms, self.config.start_window)
        self._ring: deque[tuple[np.ndarray, bool]] = deque(maxlen=pre)
        self._reset_utterance()

    def _reset_utterance(self) -> None:
        self._active = False
        self._frames: list[np.ndarray] = []
        self._speech_frames = 0
        self._silence_run = 0
        self._start_s = 0.0
        self._last_speech_end_s = 0.0

    def push(self, chunk: np.ndarray | bytes) -> list[Utterance]:
        """Add audio; returns the utterances that ended inside it (often none)."""
        data = (
            np.frombuffer(chunk, dtype="<i2") if isinstance(chunk, bytes | bytearray) else np.asarray(chunk)
        )
        if data.dtype != np.int16 or data.ndim != 1:
            raise ValueError(f"chunks are int16 mono (N,), got {data.dtype} {data.shape}")
        buf = np.concatenate([self._pending, data]) if self._pending.size else data
        out: list[Utterance] = []
        n_full = buf.size // self._frame_n
        for k in range(n_full):
            frame = np.ascontiguousarray(buf[k * self._frame_n : (k + 1) * self._frame_n])
            utt = self._frame(frame)
            if utt is not None:
                out.append(utt)
        self._pending = buf[n_full * self._frame_n :].copy()
        return out

    def _frame(self, frame: np.ndarray) -> Utterance | None:
        speech = self.vad.is_speech(frame)
        t0 = self._n_frames * self._frame_s
        self._n_frames += 1
        cfg = self.config
        if not self._active:
            self._ring.append((frame, speech))
            recent = list(self._ring)[-cfg.start_window :]
            if sum(s for _, s in recent) >= cfg.start_frames:
                self._active = True
                self._frames = [f for f, _ in self._ring]
                first = next(i for i, (_, s) in enumerate(recent) if s)
                self._start_s = t0 - (len(recent) - 1 - first) * self._frame_s
                self._speech_frames = sum(s for _, s in recent)
                self._last_speech_end_s = t0 + self._frame_s
                self._ring.clear()
                if self.on_speech is not None:
                    self.on_speech(np.concatenate(self._frames), True)
            return None
        self._frames.append(frame)
        if speech:
            self._speech_frames += 1
            self._silence_run = 0
            self._last_speech_end_s = t0 + self._frame_s
        else:
            self._silence_run += 1
        if self.on_speech is not None and self.on_speech(frame, False) and self._silence_run:
            return self._close(complete=True)  # the caller knows the utterance is over
        if self._silence_run * self.vad.frame_ms >= cfg.hangover_ms:
            return self._close(complete=True)
        if len(self._frames) * self._frame_s >= cfg.max_utterance_s:
            return self._close(complete=False)
        return None

    def _close(self, *, complete: bool) -> Utterance | None:
        enough = self._speech_frames * self.vad.frame_ms >= self.config.min_speech_ms
        utt = (
            Utterance(
                np.concatenate(self._frames),
                self.sample_rate_hz,
                self._start_s,
                self._last_speech_end_s,
                complete,
                trailing_samples=self._silence_run * self._frame_n,
            )
            if enough and self._frames
            else None
        )
        self._reset_utterance()
        return utt

    @property
    def silence_frames(self) -> int:
        """Non-speech frames since the open utterance's last speech frame (0 when none is open)."""
        return self._silence_run if self._active else 0

    @property
    def in_speech(self) -> bool:
        """Whether an utterance is open now."""
        return self._active

    def flush(self) -> Utterance | None:
        """End of input (push-to-talk released): the open utterance, if any, and a clean state."""
        if self._pending.size and self._active:
            self._frames.append(self._pending)
        self._pending = np.zeros(0, np.int16)
        utt = self._close(complete=False) if self._active else None
        self._ring.clear()
        self.vad.reset()
        self._n_frames = 0
        return utt
