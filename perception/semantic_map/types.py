"""Data of the lifelong semantic map (world frame, metres, seconds)."""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Literal

Event = Literal["created", "seen", "missed", "forgotten", "labelled"]


@dataclass(frozen=True)
class MapObject:
    """One candidate location of a semantic class: ``position_m`` its centroid, ``extent_m``
    its axis-aligned size, ``probability`` that the object is there now."""

    id: int
    semantic_class: str
    position_m: tuple[float, float, float]
    extent_m: tuple[float, ...]
    probability: float
    first_seen_s: float
    last_seen_s: float
    n_seen: int
    detected_as: str | None = None
    """The class the detector gives it, where an operator corrected ``semantic_class``: its
    detections still find it."""

    def distance_xy_m(self, x_m: float, y_m: float) -> float:
        return math.hypot(self.position_m[0] - x_m, self.position_m[1] - y_m)

    def as_json(self, now_s: float | None = None) -> dict[str, object]:
        """The shape ``GET /api/map/objects`` serves."""
        d: dict[str, object] = {
            "id": self.id,
            "class": self.semantic_class,
            "position": [round(v, 4) for v in self.position_m],
            "extent": [round(v, 4) for v in self.extent_m],
            "probability": round(self.probability, 4),
            "last_seen_s": self.last_seen_s,
            "n_seen": self.n_seen,
        }
        if now_s is not None:
            d["age_s"] = round(max(now_s - self.last_seen_s, 0.0), 3)
        if self.detected_as is not None:
            d["detected_as"] = self.detected_as
        return d


@dataclass(frozen=True)
class HistoryEvent:
    object_id: int
    stamp_s: float
    event: str
    probability: float
    position_m: tuple[float, float, float]


@dataclass(frozen=True)
class MapUpdate:
    """What one frame changed: ids created, seen (raised), missed (lowered), forgotten."""

    created: tuple[int, ...] = ()
    seen: tuple[int, ...] = ()
    missed: tuple[int, ...] = ()
    forgotten: tuple[int, ...] = ()
    pending: int = 0
    skipped: str | None = None
