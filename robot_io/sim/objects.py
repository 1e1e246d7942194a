"""Household objects of the simulated home: their meshes, where they are, who holds them."""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np

from ..world import Box
from . import meshes
from .home import OBJECTS, ObjectSpec, Surface, surface_of
from .meshes import TriMesh

_BUILDERS: dict[str, Callable[[], TriMesh]] = {
    "mug": meshes.mug,
    "water_bottle": meshes.water_bottle,
    "laptop": meshes.laptop,
    "book": meshes.book,
}


@dataclass(frozen=True)
class ObjectState:
    """A household object in the world frame: ``z_m`` is its bottom, ``on`` the furniture it
    stands on (None while held), ``box`` its upright bounding box."""

    id: int
    name: str
    semantic_class: str
    x_m: float
    y_m: float
    z_m: float
    yaw_rad: float
    on: str | None
    held: bool
    box: Box


@dataclass
class SimObject:
    """Mutable simulator state of one object; ``mesh`` is in the object's local frame
    (centred in x/y, bottom at z = 0)."""

    id: int
    name: str
    semantic_class: str
    mesh: TriMesh
    x_m: float
    y_m: float
    z_m: float
    yaw_rad: float
    on: str | None
    held: bool = False

    @property
    def radius_m(self) -> float:
        """Horizontal radius of the object about its origin."""
        return float(np.linalg.norm(self.mesh.vertices[:, :2], axis=1).max())

    def world_mesh(self) -> TriMesh:
        return self.mesh.transformed(self.x_m, self.y_m, self.z_m, self.yaw_rad)

    def state(self) -> ObjectState:
        v = self.mesh.vertices
        lo, hi = v.min(axis=0), v.max(axis=0)
        height = float(hi[2] - lo[2])
        box = Box(
            name=self.name,
            semantic_class=self.semantic_class,
            center_m=(self.x_m, self.y_m, self.z_m + height / 2),
            size_m=(float(hi[0] - lo[0]), float(hi[1] - lo[1]), height),
            yaw_rad=self.yaw_rad,
            color_rgb=tuple(int(c) for c in (np.median(self.mesh.colors, axis=0) * 255)),  # type: ignore[arg-type]
        )
        return ObjectState(self.id, self.name, self.semantic_class, self.x_m, self.y_m, self.z_m,
                           self.yaw_rad, self.on, self.held, box)  # fmt: skip


def _build(spec: ObjectSpec) -> TriMesh:
    return _BUILDERS[spec.model]() if spec.model in _BUILDERS else meshes.ycb(spec.model)


def initial_objects() -> list[SimObject]:
    """The household objects at their initial places, instance ids 1, 2, ..."""
    out = []
    for k, spec in enumerate(OBJECTS, start=1):
        surface = surface_of(spec.furniture)[spec.level]
        out.append(
            SimObject(
                k,
                spec.name,
                spec.semantic_class,
                _build(spec).with_instance(k),
                spec.x_m,
                spec.y_m,
                surface.z_m,
                spec.yaw_rad,
                spec.furniture,
            )
        )
    return out


def free_spot_on(
    surfaces: Sequence[Surface],
    obj: SimObject,
    others: Sequence[SimObject],
    *,
    robot_xy: tuple[float, float],
    prefer_xy: tuple[float, float],
    reach_m: float,
) -> tuple[str, float, float, float] | None:
    """The free spot (furniture, x, y, z) on one of ``surfaces`` within ``reach_m`` of
    ``robot_xy`` and nearest to ``prefer_xy``, clear of ``others``; None when there is none."""
    best: tuple[float, tuple[str, float, float, float]] | None = None
    r = obj.radius_m
    for s in surfaces:
        hx, hy = s.size_xy_m[0] / 2 - r, s.size_xy_m[1] / 2 - r
        if hx < 0 or hy < 0:
            continue
        c, sn = math.cos(s.yaw_rad), math.sin(s.yaw_rad)
        for u in np.linspace(-hx, hx, max(2, int(2 * hx / 0.05) + 1)):
            for v in np.linspace(-hy, hy, max(2, int(2 * hy / 0.05) + 1)):
                x = s.center_xy_m[0] + c * u - sn * v
                y = s.center_xy_m[1] + sn * u + c * v
                d = math.hypot(x - prefer_xy[0], y - prefer_xy[1])
                if math.hypot(x - robot_xy[0], y - robot_xy[1]) > reach_m or (
                    best is not None and d >= best[0]
                ):
                    continue
                clear = all(
                    o.held
                    or abs(o.z_m - s.z_m) > 0.05
                    or math.hypot(o.x_m - x, o.y_m - y) > o.radius_m + r + 0.02
                    for o in others
                    if o is not obj
                )
                if clear:
                    best = (d, (s.furniture, float(x), float(y), s.z_m))
    return None if best is None else best[1]
