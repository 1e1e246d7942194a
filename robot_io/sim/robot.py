"""The PeopleBot-like base: differential-drive kinematics, sensor mounts and collisions.

The base is a disc of radius ``robot_radius_m`` in the world's x/y plane. Obstacles are wall
segments and upright boxes (furniture footprints) plus, per step, other discs (people).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from ..world import Box

Segment = tuple[tuple[float, float], tuple[float, float]]


@dataclass(frozen=True)
class CollisionWorld:
    """Static obstacles for discs: wall segments and (oriented) box footprints."""

    segments: npt.NDArray[np.float64]  # (S, 2, 2): endpoints in metres
    box_centers: npt.NDArray[np.float64]  # (B, 2)
    box_half: npt.NDArray[np.float64]  # (B, 2) half extents in the box frame
    box_yaw: npt.NDArray[np.float64]  # (B,)

    @staticmethod
    def build(segments: Sequence[Segment], boxes: Sequence[Box]) -> CollisionWorld:
        segs = np.asarray(segments, np.float64).reshape(-1, 2, 2)
        return CollisionWorld(
            segments=segs,
            box_centers=np.array([b.center_m[:2] for b in boxes], np.float64).reshape(-1, 2),
            box_half=np.array([(b.size_m[0] / 2, b.size_m[1] / 2) for b in boxes], np.float64).reshape(-1, 2),
            box_yaw=np.array([b.yaw_rad for b in boxes], np.float64),
        )

    def clearance(self, points_m: npt.ArrayLike) -> npt.NDArray[np.float64]:
        """Distance (m) from each of the (N, 2) points to the nearest obstacle; 0 inside a box."""
        p = np.asarray(points_m, np.float64).reshape(-1, 2)
        best = np.full(len(p), np.inf)
        if len(self.segments):
            a, b = self.segments[:, 0], self.segments[:, 1]
            ab = b - a
            denom = np.maximum((ab**2).sum(axis=1), 1e-12)
            t = np.clip(((p[:, None, :] - a) * ab).sum(axis=2) / denom, 0.0, 1.0)
            closest = a + t[..., None] * ab
            best = np.minimum(best, np.linalg.norm(p[:, None, :] - closest, axis=2).min(axis=1))
        if len(self.box_centers):
            d = p[:, None, :] - self.box_centers
            c, s = np.cos(self.box_yaw), np.sin(self.box_yaw)
            local = np.stack([c * d[..., 0] + s * d[..., 1], -s * d[..., 0] + c * d[..., 1]], axis=-1)
            outside = np.maximum(np.abs(local) - self.box_half, 0.0)
            best = np.minimum(best, np.linalg.norm(outside, axis=2).min(axis=1))
        return best


def disc_hits(
    world: CollisionWorld,
    x_m: float,
    y_m: float,
    radius_m: float,
    others: Sequence[tuple[float, float, float]] = (),
) -> bool:
    """Whether a disc at (x, y) overlaps a static obstacle or one of the ``others`` (x, y, r)."""
    if float(world.clearance((x_m, y_m))[0]) < radius_m:
        return True
    return any(math.hypot(x_m - ox, y_m - oy) < radius_m + r for ox, oy, r in others)


def wrap_angle(a: float) -> float:
    """``a`` wrapped to [-pi, pi)."""
    return (a + math.pi) % (2 * math.pi) - math.pi


@dataclass
class BaseState:
    """The base's pose (world frame) and the commanded body velocity."""

    x_m: float
    y_m: float
    yaw_rad: float
    linear_mps: float = 0.0
    angular_radps: float = 0.0


def integrate(
    state: BaseState,
    dt_s: float,
    world: CollisionWorld,
    radius_m: float,
    others: Sequence[tuple[float, float, float]] = (),
) -> str | None:
    """Advance ``state`` by ``dt_s`` (unicycle model). On contact the base stops at the obstacle
    (found by bisection to ~1 mm), its velocity is zeroed, and what it hit is returned:
    "static" (wall, furniture) or "other" (one of ``others``); None when it moved freely."""
    v, w = state.linear_mps, state.angular_radps
    if v == 0.0 and w == 0.0:
        return None
    # Someone who already overlaps the base (walked into it) does not trap it.
    others = [o for o in others if math.hypot(state.x_m - o[0], state.y_m - o[1]) >= radius_m + o[2]]
    yaw_mid = state.yaw_rad + 0.5 * w * dt_s
    dx, dy = v * dt_s * math.cos(yaw_mid), v * dt_s * math.sin(yaw_mid)
    new_yaw = wrap_angle(state.yaw_rad + w * dt_s)
    if v == 0.0 or not disc_hits(world, state.x_m + dx, state.y_m + dy, radius_m, others):
        state.x_m += dx
        state.y_m += dy
        state.yaw_rad = new_yaw
        return None
    what = "static" if float(world.clearance((state.x_m + dx, state.y_m + dy))[0]) < radius_m else "other"
    lo, hi = 0.0, 1.0
    if disc_hits(world, state.x_m, state.y_m, radius_m, others):
        hi = 0.0  # already touching: do not move further in
    while hi - lo > 1e-3 / max(abs(v) * dt_s, 1e-9) and hi > 0.0:
        mid = 0.5 * (lo + hi)
        if disc_hits(world, state.x_m + mid * dx, state.y_m + mid * dy, radius_m, others):
            hi = mid
        else:
            lo = mid
    state.x_m += lo * dx
    state.y_m += lo * dy
    state.yaw_rad = wrap_angle(state.yaw_rad + lo * w * dt_s)
    state.linear_mps = 0.0
    state.angular_radps = 0.0
    return what


def world_from_base(x_m: float, y_m: float, yaw_rad: float) -> npt.NDArray[np.float64]:
    """The 4x4 transform of ``base_link`` in the world frame."""
    c, s = math.cos(yaw_rad), math.sin(yaw_rad)
    t = np.eye(4)
    t[:2, :2] = [[c, -s], [s, c]]
    t[0, 3], t[1, 3] = x_m, y_m
    return t


def base_from_camera(*, forward_m: float, height_m: float, pitch_down_rad: float) -> npt.NDArray[np.float64]:
    """The optical camera frame (z forward, x right, y down) in ``base_link``, pitched down."""
    cp, sp = math.cos(pitch_down_rad), math.sin(pitch_down_rad)
    z_opt = np.array([cp, 0.0, -sp])
    x_opt = np.array([0.0, -1.0, 0.0])
    y_opt = np.cross(z_opt, x_opt)
    t = np.eye(4)
    t[:3, :3] = np.stack([x_opt, y_opt, z_opt], axis=1)
    t[:3, 3] = (forward_m, 0.0, height_m)
    return t


def base_from_laser(*, forward_m: float, height_m: float) -> npt.NDArray[np.float64]:
    """The laser frame (x forward, z up) in ``base_link``."""
    t = np.eye(4)
    t[:3, 3] = (forward_m, 0.0, height_m)
    return t
