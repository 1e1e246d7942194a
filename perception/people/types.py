"""Typed results of people perception: detections from each sensor, fused people, tracks.

All positions are metres in the frame named by ``frame_id`` (``world`` unless the caller
chose another fixed frame, e.g. ``laser`` when no localisation is available).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Literal

DetectionSource = Literal["laser", "depth", "colour", "fused"]


class PeopleInputError(ValueError):
    """Input to a people detector or tracker has the wrong shape, type or values."""


def _check_finite(name: str, *values: float) -> None:
    for v in values:
        if not math.isfinite(v):
            raise PeopleInputError(f"{name} must be finite, got {v}")


@dataclass(frozen=True, kw_only=True)
class PersonDetection:
    """One person seen at one time step.

    ``x_m``, ``y_m`` locate the person on the floor plane of ``frame_id``; ``z_m`` is the
    height of the detection's reference point (0 for laser, the top of the head for depth,
    NaN-free always). ``confidence`` is in [0, 1]. ``sources`` lists the detectors that
    contributed (one for a raw detection, several after fusion).
    """

    stamp_s: float
    x_m: float
    y_m: float
    z_m: float = 0.0
    confidence: float = 1.0
    sources: tuple[DetectionSource, ...] = ("laser",)
    frame_id: str = "world"
    height_m: float | None = None
    """Height of the person (top of head above the floor), when the sensor measures it."""

    def __post_init__(self) -> None:
        _check_finite("PersonDetection position", self.x_m, self.y_m, self.z_m, self.stamp_s)
        if not 0.0 <= self.confidence <= 1.0:
            raise PeopleInputError(f"confidence must be in [0, 1], got {self.confidence}")


@dataclass(frozen=True, kw_only=True)
class LegDetection:
    """One scan cluster classified as a leg: centroid in the laser frame, leg probability."""

    x_m: float
    y_m: float
    probability: float
    n_points: int


@dataclass(frozen=True, kw_only=True)
class Identity:
    """Who a person is: an enrolled ``name`` (or ``"unknown"``) and a confidence in [0, 1].

    ``distance`` is the face-embedding distance to the nearest enrolled face (smaller is more
    similar; dlib's models separate people at about 0.6).
    """

    name: str
    confidence: float
    distance: float
    stamp_s: float

    @property
    def known(self) -> bool:
        return self.name != "unknown"


@dataclass(frozen=True, kw_only=True)
class Track:
    """A tracked person: stable ``track_id``, state in ``frame_id`` (metres, m/s).

    ``trail`` holds recent (x_m, y_m) positions, oldest first. ``identity`` is None until a
    face was recognised for this track. ``confirmed`` is False until the track had enough
    hits to be reported.
    """

    track_id: int
    stamp_s: float
    x_m: float
    y_m: float
    vx_mps: float
    vy_mps: float
    position_std_m: float
    confidence: float
    hits: int
    misses: int
    confirmed: bool
    trail: tuple[tuple[float, float], ...] = ()
    identity: Identity | None = None
    frame_id: str = "world"
    sources: tuple[DetectionSource, ...] = field(default_factory=tuple)

    @property
    def speed_mps(self) -> float:
        return math.hypot(self.vx_mps, self.vy_mps)
