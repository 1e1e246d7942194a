"""The static description of a home: walls, areas (rooms), furniture, named places, devices.

A backend that knows its map (the simulator, a robot with a saved map) exposes one so the
console can draw the floor plan, the executor can plan paths and name places, and the
dialogue can ground "the kitchen". Everything is in the world frame, metres.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True, kw_only=True)
class Box:
    """An upright box: furniture or an object's bounding box. ``size_m`` is (dx, dy, dz)."""

    name: str
    semantic_class: str
    center_m: tuple[float, float, float]
    size_m: tuple[float, float, float]
    yaw_rad: float = 0.0
    color_rgb: tuple[int, int, int] = (160, 160, 160)

    @property
    def top_m(self) -> float:
        """The height of the box's top face."""
        return self.center_m[2] + self.size_m[2] / 2

    def footprint_contains(self, x_m: float, y_m: float, margin_m: float = 0.0) -> bool:
        """Whether (x, y) lies over the box's (rotated) footprint grown by `margin_m` each side."""
        c, s = math.cos(-self.yaw_rad), math.sin(-self.yaw_rad)
        dx, dy = x_m - self.center_m[0], y_m - self.center_m[1]
        u, v = c * dx - s * dy, s * dx + c * dy
        return abs(u) <= self.size_m[0] / 2 + margin_m and abs(v) <= self.size_m[1] / 2 + margin_m


@dataclass(frozen=True, kw_only=True)
class Area:
    """A named region of the floor (a room or part of one), as a polygon (N, 2)."""

    name: str
    polygon_m: tuple[tuple[float, float], ...]

    def contains(self, x_m: float, y_m: float) -> bool:
        poly = np.asarray(self.polygon_m)
        inside = False
        j = len(poly) - 1
        for i in range(len(poly)):
            (xi, yi), (xj, yj) = poly[i], poly[j]
            if (yi > y_m) != (yj > y_m) and x_m < (xj - xi) * (y_m - yi) / (yj - yi) + xi:
                inside = not inside
            j = i
        return inside


@dataclass(frozen=True, kw_only=True)
class Place:
    """A named navigation target: where the robot stands to reach something."""

    name: str
    x_m: float
    y_m: float
    yaw_rad: float = 0.0


@dataclass(frozen=True, kw_only=True)
class Device:
    """Something in the home the robot can switch on and off (a lamp, a ceiling light): what
    it is called, where it is, and where the robot stands to work its switch."""

    name: str
    kind: str
    position_m: tuple[float, float, float]
    switch_place: Place
    names: tuple[str, ...] = ()
    """Other words for it ("floor lamp"); `name` and `kind` name it too."""

    def references(self) -> tuple[str, ...]:
        return tuple(dict.fromkeys((self.name, *self.names, self.kind)))


@dataclass(frozen=True, kw_only=True)
class DeviceState:
    """A device and whether it is on now."""

    name: str
    kind: str
    on: bool
    position_m: tuple[float, float, float]


@dataclass(frozen=True, kw_only=True)
class FloorPlan:
    """Walls as segments ((x0, y0), (x1, y1)) with a height, plus areas, furniture, places and
    the devices the robot can switch."""

    walls: tuple[tuple[tuple[float, float], tuple[float, float]], ...]
    wall_height_m: float
    areas: tuple[Area, ...]
    furniture: tuple[Box, ...]
    places: tuple[Place, ...]
    devices: tuple[Device, ...] = ()

    def area_at(self, x_m: float, y_m: float) -> str | None:
        for area in self.areas:
            if area.contains(x_m, y_m):
                return area.name
        return None

    def place(self, name: str) -> Place | None:
        key = name.strip().lower()
        return next((p for p in self.places if p.name.lower() == key), None)

    def device(self, name: str) -> Device | None:
        key = name.strip().lower().removeprefix("the ")
        return next((d for d in self.devices if d.name.lower() == key), None)

    def bounds_m(self) -> tuple[float, float, float, float]:
        """(x_min, y_min, x_max, y_max) over all walls."""
        pts = np.array([p for wall in self.walls for p in wall])
        return float(pts[:, 0].min()), float(pts[:, 1].min()), float(pts[:, 0].max()), float(pts[:, 1].max())
