"""Text to speech: the `Tts` interface and the default engine, espeak-ng (Debian ``espeak-ng``).

``EspeakTts().synthesize("I will bring the mug")`` returns an :class:`dialogue.audio.Audio`
(int16 mono, espeak-ng's native 22 050 Hz unless a rate is asked for); ``.wav()`` gives WAV bytes
for the browser or a file. Voices are espeak-ng voice names with an optional variant
(``en-us``, ``en-gb``, ``en-us+f3``); speed is in words per minute (80..450).
"""

from __future__ import annotations

import re
import shutil
import subprocess
from abc import ABC, abstractmethod
from dataclasses import dataclass
from pathlib import Path
from typing import ClassVar

from .audio import Audio, AudioError, read_audio, wav_bytes

__all__ = ["EspeakConfig", "EspeakTts", "Tts", "TtsError", "TtsUnavailable", "Voice"]

#: Longest text spoken in one call (a reply is a sentence or two).
MAX_TTS_CHARS = 2000


class TtsError(RuntimeError):
    """Synthesis failed (bad voice, engine error)."""


class TtsUnavailable(TtsError):
    """The TTS engine is not installed; the message says what to install."""


@dataclass(frozen=True)
class Voice:
    """A voice the engine offers: its name (what `voice=` takes), language and gender ("M"/"F"/"-")."""

    name: str
    language: str
    gender: str


class Tts(ABC):
    """A speech synthesiser."""

    name: ClassVar[str] = "tts"

    @abstractmethod
    def synthesize(
        self,
        text: str,
        *,
        voice: str | None = None,
        speed_wpm: int | None = None,
        sample_rate_hz: int | None = None,
    ) -> Audio:
        """Speak `text`: int16 mono audio (at `sample_rate_hz`, or the engine's native rate)."""

    @abstractmethod
    def voices(self, language: str | None = None) -> list[Voice]:
        """The voices installed (those of `language`, e.g. "en", when given)."""

    def wav(self, text: str, **kwargs: object) -> bytes:
        """`synthesize` as WAV file bytes."""
        return wav_bytes(self.synthesize(text, **kwargs))  # type: ignore[arg-type]


_VOICE_RE = re.compile(r"^[A-Za-z0-9_\-]+(\+[A-Za-z0-9_\-]+)?$")


@dataclass(frozen=True, kw_only=True)
class EspeakConfig:
    """Defaults of :class:`EspeakTts`: voice, speed (words per minute), pitch (0..99),
    amplitude (0..200), executable (found on PATH when not absolute)."""

    voice: str = "en-us"
    speed_wpm: int = 160
    pitch: int = 50
    amplitude: int = 100
    executable: str = "espeak-ng"
    timeout_s: float = 30.0

    def __post_init__(self) -> None:
        _check_voice(self.voice)
        _check_speed(self.speed_wpm)
        if not 0 <= self.pitch <= 99:
            raise ValueError(f"pitch must be 0..99, got {self.pitch}")
        if not 0 <= self.amplitude <= 200:
            raise ValueError(f"amplitude must be 0..200, got {self.amplitude}")
        if self.timeout_s <= 0:
            raise ValueError("timeout_s must be > 0")


def _check_voice(voice: str) -> None:
    if not _VOICE_RE.match(voice):
        raise ValueError(f"not an espeak-ng voice name: {voice!r} (e.g. en-us, en-gb, en-us+f3)")


def _check_speed(speed_wpm: int) -> None:
    if not 80 <= speed_wpm <= 450:
        raise ValueError(f"speed must be 80..450 words per minute, got {speed_wpm}")


class EspeakTts(Tts):
    """espeak-ng run as a subprocess (text on stdin, WAV on stdout)."""

    name: ClassVar[str] = "espeak-ng"

    def __init__(self, config: EspeakConfig | None = None) -> None:
        self.config = config or EspeakConfig()
        exe = self.config.executable
        found = exe if Path(exe).is_absolute() and Path(exe).is_file() else shutil.which(exe)
        if not found:
            raise TtsUnavailable(f"espeak-ng not found ({exe}); install it: apt-get install espeak-ng")
        self.executable = found

    def _run(self, args: list[str], stdin: bytes | None = None) -> bytes:
        try:
            proc = subprocess.run(
                [self.executable, *args],
                input=stdin,
                capture_output=True,
                timeout=self.config.timeout_s,
                check=False,
            )
        except (OSError, subprocess.TimeoutExpired) as err:
            raise TtsError(f"espeak-ng failed: {err}") from None
        if proc.returncode != 0:
            raise TtsError(
                f"espeak-ng exited {proc.returncode}: {proc.stderr.decode(errors='replace').strip()}"
            )
        return proc.stdout

    def synthesize(
        self,
        text: str,
        *,
        voice: str | None = None,
        speed_wpm: int | None = None,
        sample_rate_hz: int | None = None,
    ) -> Audio:
        cfg = self.config
        voice = voice or cfg.voice
        speed = cfg.speed_wpm if speed_wpm is None else speed_wpm
        _check_voice(voice)
        _check_speed(speed)
        clean = " ".join(str(text).split())[:MAX_TTS_CHARS]
        if not clean:
            raise TtsError("nothing to say: empty text")
        args = [
            "-v",
            voice,
            "-s",
            str(speed),
            "-p",
            str(cfg.pitch),
            "-a",
            str(cfg.amplitude),
            "--stdout",
            "--stdin",
        ]
        out = self._run(args, clean.encode("utf-8"))
        if out[:4] != b"RIFF":  # espeak-ng prints errors (unknown voice) as text on stdout
            raise TtsError(f"espeak-ng: {out[:200].decode(errors='replace').strip() or 'no audio'}")
        try:
            return read_audio(out, sample_rate_hz=sample_rate_hz)
        except AudioError as err:
            raise TtsError(f"espeak-ng produced unreadable audio: {err}") from None

    def voices(self, language: str | None = None) -> list[Voice]:
        args = [f"--voices={language}"] if language else ["--voices"]
        out: list[Voice] = []
        for line in self._run(args).decode(errors="replace").splitlines()[1:]:
            parts = line.split()
            if len(parts) < 5:
                continue
            gender = parts[2].split("/")[-1] if "/" in parts[2] else "-"
            if parts[4].startswith("mb/"):  # MBROLA voices need separate data files
                continue
            out.append(Voice(name=parts[1], language=parts[1], gender=gender))
        seen: dict[str, Voice] = {}
        for v in out:
            seen.setdefault(v.name, v)
        return list(seen.values())
