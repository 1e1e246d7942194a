"""Configuration of the replay backend, optionally read from a small TOML or JSON file.

Example ``replay.toml``::

    rate = 1.0
    loop = true
    fps = 30.0              # folders without time stamps
    depth_scale_m = 0.001   # folders: metres per depth unit (TUM: 0.0002, Redwood: 0.001)

    [topics]                # any TopicMap field; unset ones are detected
    color = "/camera/rgb/image_color"
    depth = "/camera/depth/image"
    scan = "/base_scan"
    world_frame = "odom"

    [camera]                # folders: pinhole intrinsics (pixels)
    fx = 525.0
    fy = 525.0
    cx = 319.5
    cy = 239.5
    width = 640
    height = 480
"""

from __future__ import annotations

import json
import math
import tomllib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from ..backend import BackendError
from ..messages import CameraIntrinsics
from ..ros_decode import TopicMap

MIN_RATE, MAX_RATE = 0.25, 4.0


class ReplayError(BackendError):
    """A replay source could not be opened or played; the message names the file."""


@dataclass(frozen=True, kw_only=True)
class ReplayConfig:
    """How to play a source. ``topics`` overrides the detected topic map field by field."""

    source: Path
    rate: float = 1.0
    loop: bool = False
    restamp: bool = True  # stamps become time.time() at publish; originals stay in ``original_stamps``
    start_paused: bool = False
    fps: float = 30.0
    depth_scale_m: float | None = None
    topics: dict[str, Any] = field(default_factory=dict)
    camera: CameraIntrinsics | None = None

    def __post_init__(self) -> None:
        object.__setattr__(self, "source", Path(self.source))
        if not (isinstance(self.rate, int | float) and MIN_RATE <= self.rate <= MAX_RATE):
            raise ReplayError(f"rate must be in [{MIN_RATE}, {MAX_RATE}], got {self.rate!r}")
        if not (math.isfinite(self.fps) and 0 < self.fps <= 1000):
            raise ReplayError(f"fps must be in (0, 1000], got {self.fps}")
        if self.depth_scale_m is not None and not (
            math.isfinite(self.depth_scale_m) and self.depth_scale_m > 0
        ):
            raise ReplayError(f"depth_scale_m must be positive, got {self.depth_scale_m}")
        try:
            TopicMap.from_dict(self.topics)
        except (TypeError, ValueError) as exc:
            raise ReplayError(f"bad [topics] mapping: {exc}") from exc

    def topic_map(self, detected: TopicMap) -> TopicMap:
        return TopicMap.from_dict(self.topics, base=detected)


def load_config_file(path: Path) -> dict[str, Any]:
    """The keys of a TOML (``.toml``) or JSON file, as ReplayConfig keyword arguments."""
    try:
        text = path.read_text()
    except OSError as exc:
        raise ReplayError(f"cannot read replay config {path}: {exc.strerror}") from exc
    try:
        data = tomllib.loads(text) if path.suffix.lower() == ".toml" else json.loads(text)
    except (tomllib.TOMLDecodeError, json.JSONDecodeError) as exc:
        raise ReplayError(
            f"{path}: not valid {'TOML' if path.suffix.lower() == '.toml' else 'JSON'}: {exc}"
        ) from exc
    if not isinstance(data, dict):
        raise ReplayError(f"{path}: expected a table of settings")
    known = {"rate", "loop", "restamp", "start_paused", "fps", "depth_scale_m", "topics", "camera"}
    unknown = sorted(set(data) - known)
    if unknown:
        raise ReplayError(f"{path}: unknown setting(s) {unknown}; known: {sorted(known)}")
    if "camera" in data:
        try:
            data["camera"] = CameraIntrinsics(**data["camera"])
        except (TypeError, ValueError) as exc:
            raise ReplayError(f"{path}: bad [camera]: {exc}") from exc
    return data
