"""Data types of object recognition: 2D detections and 3D object hypotheses."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import numpy.typing as npt


@dataclass(frozen=True)
class Detection2D:
    """A box in pixel coordinates of the image it came from (x0, y0 inclusive, x1, y1
    exclusive), the model's ``label`` (COCO name, ImageNet synset, ...) and its ``score`` in
    [0, 1]. ``objectness``: a class-agnostic proposal's "some object is here" score (YOLO's
    objectness; None for labelled detections)."""

    x0: float
    y0: float
    x1: float
    y1: float
    label: str
    score: float
    objectness: float | None = None

    def __post_init__(self) -> None:
        if not (self.x1 > self.x0 and self.y1 > self.y0):
            raise ValueError(f"empty box ({self.x0}, {self.y0}, {self.x1}, {self.y1})")
        if not 0.0 <= self.score <= 1.0:
            raise ValueError(f"score must be in [0, 1], got {self.score}")
        if self.objectness is not None and not 0.0 <= self.objectness <= 1.0:
            raise ValueError(f"objectness must be in [0, 1], got {self.objectness}")

    @property
    def area_px(self) -> float:
        return (self.x1 - self.x0) * (self.y1 - self.y0)

    def iou(self, other: Detection2D) -> float:
        ix = max(0.0, min(self.x1, other.x1) - max(self.x0, other.x0))
        iy = max(0.0, min(self.y1, other.y1) - max(self.y0, other.y0))
        inter = ix * iy
        return inter / (self.area_px + other.area_px - inter) if inter > 0 else 0.0


@dataclass(frozen=True)
class ObjectHypothesis:
    """A recognised object in 3D, in the world frame (metres).

    ``points_in_world`` float32 (N, 3) is the segment; ``centroid_m`` its mean and
    ``extent_m`` the axis-aligned size (dx, dy, dz). ``semantic_class`` is a map class (see
    ``labels.SemanticTable``); ``probability`` in [0, 1]; ``label`` the model's own label;
    ``box`` the image region it came from (None for purely 3D methods); ``stamp_s`` the
    frame's stamp.
    """

    semantic_class: str
    probability: float
    points_in_world: npt.NDArray[np.float32]
    centroid_m: tuple[float, float, float]
    extent_m: tuple[float, float, float]
    label: str = ""
    box: Detection2D | None = None
    stamp_s: float = 0.0
    method: str = ""
    pixel_count: int = field(default=0)

    @staticmethod
    def from_points(
        points_in_world: npt.NDArray[np.floating],
        *,
        semantic_class: str,
        probability: float,
        label: str = "",
        box: Detection2D | None = None,
        stamp_s: float = 0.0,
        method: str = "",
    ) -> ObjectHypothesis:
        """Build from a non-empty (N, 3) segment; centroid and extent from robust percentiles."""
        p = np.asarray(points_in_world, np.float32)
        if p.ndim != 2 or p.shape[1] != 3 or len(p) == 0:
            raise ValueError(f"points must be a non-empty (N, 3) array, got {p.shape}")
        lo, hi = np.percentile(p, [2, 98], axis=0) if len(p) >= 20 else (p.min(axis=0), p.max(axis=0))
        c = p.mean(axis=0)
        return ObjectHypothesis(
            semantic_class=semantic_class,
            probability=float(min(max(probability, 0.0), 1.0)),
            points_in_world=p,
            centroid_m=(float(c[0]), float(c[1]), float(c[2])),
            extent_m=tuple(float(v) for v in (hi - lo)),  # type: ignore[arg-type]
            label=label,
            box=box,
            stamp_s=stamp_s,
            method=method,
            pixel_count=len(p),
        )
