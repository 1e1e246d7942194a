"""Audio in and out for speech: WAV files, conversion to 16-bit mono, resampling, the microphone.

Samples are numpy int16 arrays of shape (N,) (mono) unless said otherwise; rates are in Hz.
Any WAV that libsndfile (``soundfile``) or Python's ``wave`` module reads is accepted: any rate,
any channel count (averaged to mono), 8/16/24/32-bit PCM or float. Problems raise
:class:`AudioError` with the file name and the reason, never a bare library exception.
"""

from __future__ import annotations

import io
import wave
from collections.abc import Iterator
from dataclasses import dataclass
from math import gcd
from pathlib import Path
from typing import Any, BinaryIO

import numpy as np

__all__ = [
    "Audio",
    "AudioError",
    "MicrophoneUnavailable",
    "as_int16_mono",
    "check_microphone",
    "microphone_chunks",
    "read_audio",
    "record_microphone",
    "resample",
    "wav_bytes",
    "write_wav",
]

#: The rate every recogniser here decodes at.
SPEECH_RATE_HZ = 16_000


class AudioError(ValueError):
    """Audio that cannot be read or converted (the message names the file and why)."""


class MicrophoneUnavailable(AudioError):
    """No capture device (or no PortAudio) on this machine."""


@dataclass(frozen=True)
class Audio:
    """Mono 16-bit PCM: `samples` int16 (N,), `sample_rate_hz`."""

    samples: np.ndarray
    sample_rate_hz: int

    def __post_init__(self) -> None:
        if self.sample_rate_hz <= 0:
            raise AudioError(f"sample rate must be positive, got {self.sample_rate_hz}")
        if self.samples.dtype != np.int16 or self.samples.ndim != 1:
            raise AudioError(f"Audio needs int16 (N,) samples, got {self.samples.dtype} {self.samples.shape}")

    @property
    def duration_s(self) -> float:
        """Length in seconds."""
        return self.samples.size / self.sample_rate_hz


def as_int16_mono(data: np.ndarray) -> np.ndarray:
    """Samples of shape (N,) or (N, channels) — int16/int32/uint8 PCM or float in [-1, 1] —
    as int16 mono (channels averaged)."""
    x = np.asarray(data)
    if x.ndim == 2:
        if x.shape[1] == 1:
            x = x[:, 0]
        else:
            x = x.astype(np.float64).mean(axis=1) if x.dtype.kind == "f" else _pcm_to_float(x).mean(axis=1)
    elif x.ndim != 1:
        raise AudioError(f"audio must be (N,) or (N, channels), got shape {x.shape}")
    if x.dtype == np.int16:
        return x
    f = x.astype(np.float64) if x.dtype.kind == "f" else _pcm_to_float(x)
    return np.clip(np.round(f * 32767.0), -32768, 32767).astype(np.int16)


def _pcm_to_float(x: np.ndarray) -> np.ndarray:
    if x.dtype.kind == "f":
        return x.astype(np.float64)
    if x.dtype == np.uint8:
        return (x.astype(np.float64) - 128.0) / 128.0
    if x.dtype.kind in "iu":
        return x.astype(np.float64) / float(2 ** (8 * x.dtype.itemsize - 1))
    raise AudioError(f"unsupported sample type {x.dtype}")


def resample(samples: np.ndarray, from_hz: int, to_hz: int) -> np.ndarray:
    """Resample int16 mono audio by a polyphase filter (scipy); a no-op when the rates match."""
    if from_hz <= 0 or to_hz <= 0:
        raise AudioError(f"sample rates must be positive, got {from_hz} -> {to_hz}")
    if from_hz == to_hz or samples.size == 0:
        return samples
    from scipy.signal import resample_poly

    g = gcd(int(from_hz), int(to_hz))
    y = resample_poly(samples.astype(np.float64), to_hz // g, from_hz // g)
    return np.clip(np.round(y), -32768, 32767).astype(np.int16)


def _read_with_wave(source: Path | BinaryIO) -> tuple[np.ndarray, int]:
    with wave.open(str(source) if isinstance(source, Path) else source, "rb") as w:
        width, channels, rate = w.getsampwidth(), w.getnchannels(), w.getframerate()
        raw = w.readframes(w.getnframes())
    data: np.ndarray
    if width == 1:
        data = np.frombuffer(raw, np.uint8)
    elif width == 2:
        data = np.frombuffer(raw, "<i2")
    elif width == 3:
        b = np.frombuffer(raw, np.uint8).reshape(-1, 3)
        data = b[:, 0].astype(np.int32) << 8 | b[:, 1].astype(np.int32) << 16 | b[:, 2].astype(np.int32) << 24
    elif width == 4:
        data = np.frombuffer(raw, "<i4")
    else:
        raise AudioError(f"unsupported sample width {width} bytes")
    return data.reshape(-1, channels), rate


def read_audio(
    source: str | Path | bytes | BinaryIO, *, sample_rate_hz: int | None = SPEECH_RATE_HZ
) -> Audio:
    """Read a WAV (file path, bytes or binary file) as mono int16, resampled to `sample_rate_hz`
    (None keeps the file's rate). Raises AudioError naming the file and the problem."""
    name = str(source) if isinstance(source, str | Path) else "<audio bytes>"
    if isinstance(source, str | Path):
        path = Path(source)
        if not path.is_file():
            raise AudioError(f"{name}: no such file")
        src: Any = path
    else:
        src = io.BytesIO(source) if isinstance(source, bytes | bytearray) else source
    data: np.ndarray
    try:
        import soundfile

        try:
            with soundfile.SoundFile(src) as f:
                # libsndfile returns zeros for float files read as int16 unless told to scale
                dtype = "float32" if f.subtype in ("FLOAT", "DOUBLE") else "int16"
                data = f.read(dtype=dtype, always_2d=True)
                rate = f.samplerate
        except (soundfile.LibsndfileError, RuntimeError, TypeError, ValueError) as err:
            raise AudioError(f"{name}: not a readable audio file ({err})") from None
    except ImportError:
        try:
            data, rate = _read_with_wave(src)
        except (wave.Error, EOFError, ValueError) as err:
            raise AudioError(f"{name}: not a readable WAV file ({err})") from None
    if data.size == 0:
        raise AudioError(f"{name}: the file holds no audio samples")
    mono = as_int16_mono(data)
    if sample_rate_hz is None:
        return Audio(mono, int(rate))
    return Audio(resample(mono, int(rate), sample_rate_hz), sample_rate_hz)


def write_wav(target: str | Path | BinaryIO, audio: Audio) -> None:
    """Write mono 16-bit PCM WAV."""
    dest = str(target) if isinstance(target, str | Path) else target
    with wave.open(dest, "wb") as w:
        w.setnchannels(1)
        w.setsampwidth(2)
        w.setframerate(audio.sample_rate_hz)
        w.writeframes(audio.samples.astype("<i2").tobytes())


def wav_bytes(audio: Audio) -> bytes:
    """The audio as the bytes of a mono 16-bit PCM WAV file."""
    buf = io.BytesIO()
    write_wav(buf, audio)
    return buf.getvalue()


# ---------------------------------------------------------------- microphone


def _sounddevice() -> Any:
    try:
        import sounddevice
    except ImportError as err:
        raise MicrophoneUnavailable(
            "microphone input needs the 'sounddevice' package and PortAudio "
            f"(pip install sounddevice; apt-get install libportaudio2): {err}"
        ) from None
    except OSError as err:  # the PortAudio library itself is missing
        raise MicrophoneUnavailable(
            f"PortAudio is not installed (apt-get install libportaudio2): {err}"
        ) from None
    return sounddevice


def _input_device(sd: Any, device: int | str | None) -> dict[str, Any]:
    try:
        devices = [dict(d) for d in sd.query_devices()]
        info = dict(sd.query_devices(device, "input")) if device is not None or devices else None
    except (ValueError, sd.PortAudioError) as err:
        info, reason = None, str(err)
    else:
        reason = "PortAudio lists no audio devices"
    if info is None or int(info.get("max_input_channels", 0)) < 1:
        inputs = [d["name"] for d in devices if int(d.get("max_input_channels", 0)) > 0] if devices else []
        hint = f"; input devices: {', '.join(inputs)}" if inputs else ""
        raise MicrophoneUnavailable(
            f"no microphone found ({reason}){hint}. Connect one, pick it with --device, "
            "or transcribe WAV files instead (hri asr transcribe FILE.wav)"
        )
    return info


def check_microphone(device: int | str | None = None) -> str:
    """The name of the capture device that would be used; raises MicrophoneUnavailable if none."""
    sd = _sounddevice()
    return str(_input_device(sd, device).get("name", "?"))


def microphone_chunks(
    *, sample_rate_hz: int = SPEECH_RATE_HZ, chunk_ms: int = 30, device: int | str | None = None
) -> Iterator[np.ndarray]:
    """Yield int16 mono chunks of `chunk_ms` from the microphone until the caller stops.

    Raises MicrophoneUnavailable (with what to do) when there is no capture device.
    """
    sd = _sounddevice()
    _input_device(sd, device)
    frames = sample_rate_hz * chunk_ms // 1000
    try:
        with sd.InputStream(
            samplerate=sample_rate_hz, channels=1, dtype="int16", blocksize=frames, device=device
        ) as stream:
            while True:
                data, _overflowed = stream.read(frames)
                yield np.asarray(data, dtype=np.int16).reshape(-1)
    except sd.PortAudioError as err:
        raise MicrophoneUnavailable(f"the microphone could not be opened: {err}") from None


def record_microphone(
    seconds: float, *, sample_rate_hz: int = SPEECH_RATE_HZ, device: int | str | None = None
) -> Audio:
    """Record `seconds` of audio from the microphone (blocking)."""
    if not 0 < seconds <= 600:
        raise AudioError(f"recording length must be in (0, 600] s, got {seconds}")
    chunks = []
    need = int(seconds * sample_rate_hz)
    for chunk in microphone_chunks(sample_rate_hz=sample_rate_hz, device=device):
        chunks.append(chunk)
        need -= chunk.size
        if need <= 0:
            break
    samples = np.concatenate(chunks)[: int(seconds * sample_rate_hz)]
    return Audio(samples, sample_rate_hz)
