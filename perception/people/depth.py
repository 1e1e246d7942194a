"""People in an RGB-D frame from the depth alone (the thesis's InLiDa-style pipeline).

Back-project the depth image to the world frame with ``world_from_camera``, drop the floor
(everything below ``floor_z_m + floor_margin_m``), downsample to a voxel grid, split it into
connected components (26-connectivity), and keep the components with a person's size and shape:
top 1.0-2.1 m above the floor, reaching down near the floor, horizontal width 0.2-1.0 m, and a
head-like top (the top slice markedly narrower than the torso below it).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import numpy.typing as npt
from scipy import ndimage

from robot_io.messages import RgbdFrame

from ..geometry import depth_to_points, transform_points
from .types import PeopleInputError, PersonDetection


@dataclass(frozen=True, kw_only=True)
class DepthDetectorConfig:
    """Lengths in metres, world frame (z up)."""

    floor_z_m: float = 0.0
    floor_margin_m: float = 0.08
    min_depth_m: float = 0.4
    max_depth_m: float = 6.0
    voxel_m: float = 0.05
    min_voxels: int = 40
    min_height_m: float = 1.0
    max_height_m: float = 2.1
    max_bottom_m: float = 0.6
    """The lowest voxel must be at most this high: people stand on the floor."""
    min_width_m: float = 0.2
    max_width_m: float = 1.0
    head_slice_m: float = 0.22
    max_head_width_m: float = 0.38
    max_head_to_torso_ratio: float = 0.8
    min_confidence: float = 0.3

    def __post_init__(self) -> None:
        if not 0 < self.voxel_m <= 0.2:
            raise PeopleInputError(f"voxel_m must be in (0, 0.2], got {self.voxel_m}")
        if not self.min_height_m < self.max_height_m or not self.min_width_m < self.max_width_m:
            raise PeopleInputError("min_* must be below max_*")


@dataclass(frozen=True, kw_only=True)
class DepthCandidate:
    """One connected component above the floor and why it was kept or not (for debugging)."""

    centroid_xy_m: tuple[float, float]
    height_m: float
    bottom_m: float
    width_m: float
    head_width_m: float
    torso_width_m: float
    n_voxels: int
    accepted: bool
    reason: str
    confidence: float


def _extent(xy: npt.NDArray[np.float64]) -> float:
    """Horizontal width: the spread of points along their principal axis (5-95 %), metres."""
    if xy.shape[0] < 2:
        return 0.0
    c = xy - xy.mean(axis=0)
    _, vecs = np.linalg.eigh(c.T @ c)
    proj = c @ vecs[:, -1]
    lo, hi = np.percentile(proj, [5, 95])
    return float(hi - lo)


class DepthPeopleDetector:
    """``detect(frame)`` -> people (world frame, z = top of the head)."""

    def __init__(self, config: DepthDetectorConfig | None = None) -> None:
        self.config = config or DepthDetectorConfig()

    def points_above_floor(self, frame: RgbdFrame) -> npt.NDArray[np.float64]:
        """World-frame points (N, 3) of valid depth within range, floor removed."""
        if not isinstance(frame, RgbdFrame):
            raise PeopleInputError(f"expected a robot_io RgbdFrame, got {type(frame).__name__}")
        cfg = self.config
        pts_cam, valid = depth_to_points(frame.depth_m, frame.intrinsics)
        z = pts_cam[:, 2]
        valid &= (z >= cfg.min_depth_m) & (z <= cfg.max_depth_m)
        pts = np.asarray(transform_points(frame.world_from_camera, pts_cam[valid].astype(np.float64)))
        return pts[pts[:, 2] > cfg.floor_z_m + cfg.floor_margin_m]

    def candidates(self, frame: RgbdFrame) -> list[DepthCandidate]:
        """All connected components above the floor, each with the verdict of the shape test."""
        cfg = self.config
        pts = self.points_above_floor(frame)
        if pts.shape[0] == 0:
            return []
        ijk = np.floor(pts / cfg.voxel_m).astype(np.int64)
        origin = ijk.min(axis=0)
        shape = tuple(int(v) + 1 for v in ijk.max(axis=0) - origin)
        if np.prod(shape) > 60_000_000:
            raise PeopleInputError(f"point cloud spans too large a volume for the voxel grid: {shape}")
        # Unique voxels through a flat index (much faster than np.unique over rows).
        flat, counts = np.unique(np.ravel_multi_index(tuple((ijk - origin).T), shape), return_counts=True)
        grid_idx = np.stack(np.unravel_index(flat, shape), axis=1)
        vox = grid_idx + origin
        grid = np.zeros(shape, dtype=bool)
        grid[tuple(grid_idx.T)] = True
        labels, n = ndimage.label(grid, structure=np.ones((3, 3, 3), dtype=bool))
        vox_label = labels[tuple(grid_idx.T)]
        centres = (vox + 0.5) * cfg.voxel_m
        out: list[DepthCandidate] = []
        for lab in range(1, n + 1):
            sel = vox_label == lab
            if sel.sum() < cfg.min_voxels:
                continue
            out.append(self._judge(centres[sel], counts[sel]))
        return out

    def _judge(self, c: npt.NDArray[np.float64], weight: npt.NDArray[np.int64]) -> DepthCandidate:
        cfg = self.config
        top = float(c[:, 2].max()) + cfg.voxel_m / 2 - cfg.floor_z_m
        bottom = float(c[:, 2].min()) - cfg.voxel_m / 2 - cfg.floor_z_m
        width = _extent(c[:, :2])
        head = c[c[:, 2] >= c[:, 2].max() - cfg.head_slice_m]
        torso_lo, torso_hi = cfg.floor_z_m + 0.55 * top, cfg.floor_z_m + 0.8 * top
        torso = c[(c[:, 2] >= torso_lo) & (c[:, 2] <= torso_hi)]
        head_w = _extent(head[:, :2]) + cfg.voxel_m
        torso_w = _extent(torso[:, :2]) + cfg.voxel_m if torso.shape[0] else 0.0
        xy = np.average(c[:, :2], axis=0, weights=weight)
        reason = "person"
        if not cfg.min_height_m <= top <= cfg.max_height_m:
            reason = f"height {top:.2f} m outside [{cfg.min_height_m}, {cfg.max_height_m}]"
        elif bottom > cfg.max_bottom_m:
            reason = f"floats {bottom:.2f} m above the floor"
        elif not cfg.min_width_m <= width <= cfg.max_width_m:
            reason = f"width {width:.2f} m outside [{cfg.min_width_m}, {cfg.max_width_m}]"
        elif head_w > cfg.max_head_width_m or torso_w <= 0 or head_w > cfg.max_head_to_torso_ratio * torso_w:
            reason = f"no head-like top (top {head_w:.2f} m wide, torso {torso_w:.2f} m)"
        accepted = reason == "person"
        conf = 0.0
        if accepted:
            # Tall-enough, narrow-headed and well-sampled clusters score higher.
            h_score = 1.0 - min(abs(top - 1.7) / 0.7, 1.0) * 0.5
            head_score = 1.0 - 0.5 * head_w / max(torso_w, 1e-6)
            n_score = min(1.0, c.shape[0] / 200.0)
            conf = float(np.clip(h_score * head_score * (0.5 + 0.5 * n_score) + 0.2, 0.0, 1.0))
            accepted = conf >= cfg.min_confidence
            if not accepted:
                reason = f"confidence {conf:.2f} below {cfg.min_confidence}"
        return DepthCandidate(
            centroid_xy_m=(float(xy[0]), float(xy[1])),
            height_m=top,
            bottom_m=bottom,
            width_m=width,
            head_width_m=head_w,
            torso_width_m=torso_w,
            n_voxels=int(c.shape[0]),
            accepted=accepted,
            reason=reason,
            confidence=conf,
        )

    def detect(self, frame: RgbdFrame) -> list[PersonDetection]:
        """People in the frame: floor position (x, y), z = top of the head, world frame."""
        return [
            PersonDetection(
                stamp_s=frame.stamp_s,
                x_m=cand.centroid_xy_m[0],
                y_m=cand.centroid_xy_m[1],
                z_m=self.config.floor_z_m + cand.height_m,
                confidence=cand.confidence,
                sources=("depth",),
                height_m=cand.height_m,
            )
            for cand in self.candidates(frame)
            if cand.accepted
        ]
