"""Scripted people who walk in through the door, visit a few spots, and leave again.

Each walker follows A* paths on a grid inflated by a person's radius (the door is open for
them, unlike for the robot), dwells a few seconds at each spot, and waits outside in the
hallway before coming back. Everything is drawn from one seeded generator, so a run is
reproducible. Walker k (k = 1, 2, ...) wears face texture k - 1 (cycling over the
portraits in ``assets/faces``). People pause when the robot stands right in front of them (and pick another goal if it stays); they walk through
each other (crossing paths is what the people tracker has to handle).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from .meshes import TriMesh, person
from .planner import GridPlanner

PERSON_RADIUS_M = 0.2
PERSON_ID_BASE = 1000
_GIVE_WAY_S = 2.0  # instance id of person k (k = 1, 2, ...) is PERSON_ID_BASE + k

_SHIRTS = ((200, 60, 60), (60, 120, 200), (70, 160, 80), (220, 170, 50), (150, 80, 170), (240, 240, 240),
           (40, 40, 40), (230, 120, 40))  # fmt: skip


@dataclass(frozen=True)
class PersonState:
    """Ground truth for one scripted person: world position (m), heading, whether they are
    inside the room, and whether they were seen in the latest rendered camera frame."""

    id: int
    x_m: float
    y_m: float
    yaw_rad: float
    in_room: bool
    visible: bool


@dataclass
class _Walker:
    id: int
    x_m: float
    y_m: float
    yaw_rad: float
    speed_mps: float
    mesh: TriMesh
    path: list[tuple[float, float]] = field(default_factory=list)
    wait_s: float = 0.0
    visits_left: int = 0
    outside: bool = True
    paused_s: float = 0.0
    scripted: bool = False  # a visitor: walks only where it is sent (People.send), never wanders
    leaving: bool = False  # a visitor sent out: removed once outside


class People:
    """``count`` walkers. ``spots`` are (x, y) places inside the room they like to visit;
    ``outside`` is where they wait in the hallway and ``door`` a point in the doorway."""

    def __init__(
        self,
        count: int,
        *,
        seed: int,
        planner: GridPlanner,
        spots: list[tuple[float, float]],
        outside: tuple[float, float],
        door: tuple[float, float],
    ) -> None:
        self._rng = np.random.default_rng([seed, 7])
        self._planner = planner
        self._spots = [s for s in spots if planner.nearest_free(*s, max_m=0.3) is not None]
        self._outside = outside
        self._door = door
        self.walkers: list[_Walker] = []
        for k in range(count):
            pid = PERSON_ID_BASE + k + 1
            shirt = _SHIRTS[k % len(_SHIRTS)]
            w = _Walker(pid, outside[0] + 0.3 * (k % 3 - 1), outside[1], math.pi / 2,
                        float(self._rng.uniform(0.6, 1.0)), person(shirt, face=k).with_instance(pid))  # fmt: skip
            if k == 0:  # someone is already home
                w.x_m, w.y_m = self._spots[int(self._rng.integers(len(self._spots)))]
                w.outside = False
                w.visits_left = int(self._rng.integers(1, 4))
                w.wait_s = float(self._rng.uniform(0.5, 2.0))
            else:
                w.wait_s = 2.0 * k + float(self._rng.uniform(0.0, 2.0))
            self.walkers.append(w)

    def _next_leg(self, w: _Walker) -> None:
        if w.outside:  # come in
            w.outside = False
            w.visits_left = int(self._rng.integers(2, 5))
        if w.visits_left > 0:
            goal = self._spots[int(self._rng.integers(len(self._spots)))]
            w.visits_left -= 1
        else:
            goal = self._outside
        path = self._planner.plan((w.x_m, w.y_m), goal)
        w.path = path or []
        if not path:
            w.wait_s = 1.0

    # --- visitors: people the caller moves (the Welcoming-visitors scenario) ---------------

    def add_visitor(self, *, shirt_rgb: tuple[int, int, int], face: int | None) -> int:
        """A visitor waiting outside the door, facing it; they walk only where :meth:`send`
        sends them. Returns their instance id."""
        pid = max((w.id for w in self.walkers), default=PERSON_ID_BASE) + 1
        x, y = self._outside
        mesh = person(shirt_rgb, face=face).with_instance(pid)
        self.walkers.append(_Walker(pid, x, y, math.pi / 2, 0.8, mesh, scripted=True))
        return pid

    def visitor(self, pid: int) -> _Walker | None:
        return next((w for w in self.walkers if w.id == pid and w.scripted), None)

    def send(self, pid: int, goal: tuple[float, float]) -> bool:
        """Walk visitor `pid` to `goal` (A* around furniture); False when there is no path."""
        w = self.visitor(pid)
        if w is None:
            return False
        path = self._planner.plan((w.x_m, w.y_m), goal)
        if not path:
            return False
        w.path = list(path)
        return True

    def send_out(self, pid: int) -> bool:
        """Walk visitor `pid` out of the door; they are gone once outside."""
        w = self.visitor(pid)
        if w is None:
            return False
        w.leaving = True
        if math.hypot(w.x_m - self._outside[0], w.y_m - self._outside[1]) < 0.3:
            self.walkers.remove(w)
            return True
        return self.send(pid, self._outside)

    def step(self, dt_s: float, robot_xy: tuple[float, float], robot_radius_m: float) -> None:
        """Advance every walker by ``dt_s`` seconds."""
        for w in list(self.walkers):
            if w.scripted and not w.path:
                if w.leaving:
                    self.walkers.remove(w)
                else:  # a visitor standing faces the robot (the one who talks to them)
                    w.yaw_rad = math.atan2(robot_xy[1] - w.y_m, robot_xy[0] - w.x_m)
                continue
            if w.wait_s > 0:
                w.wait_s -= dt_s
                if w.wait_s <= 0:
                    self._next_leg(w)
                continue
            if not w.path:
                if (
                    math.hypot(w.x_m - self._outside[0], w.y_m - self._outside[1]) < 0.3
                    and w.visits_left == 0
                ):
                    w.outside = True
                    w.wait_s = float(self._rng.uniform(3.0, 10.0))
                else:
                    w.wait_s = float(self._rng.uniform(2.0, 6.0))
                continue
            tx, ty = w.path[0]
            dx, dy = tx - w.x_m, ty - w.y_m
            dist = math.hypot(dx, dy)
            heading = math.atan2(dy, dx) if dist > 1e-6 else w.yaw_rad
            # pause when the robot is right ahead
            rx, ry = robot_xy[0] - w.x_m, robot_xy[1] - w.y_m
            gap = math.hypot(rx, ry) - robot_radius_m - PERSON_RADIUS_M
            if gap < 0.35 and math.cos(math.atan2(ry, rx) - heading) > 0.3:
                w.paused_s += dt_s
                if w.paused_s > _GIVE_WAY_S and not w.scripted:  # the robot stays put: go elsewhere
                    w.paused_s = 0.0
                    w.visits_left += 1
                    self._next_leg(w)
                continue
            w.paused_s = 0.0
            w.yaw_rad = heading
            step = min(dist, w.speed_mps * dt_s)
            if dist > 1e-9:
                w.x_m += dx / dist * step
                w.y_m += dy / dist * step
            if dist - step < 1e-3:
                w.path.pop(0)

    def discs(self) -> list[tuple[float, float, float]]:
        """(x, y, radius) of every walker, for collisions."""
        return [(w.x_m, w.y_m, PERSON_RADIUS_M) for w in self.walkers]

    def meshes(self) -> list[TriMesh]:
        """Each walker's mesh in the world frame."""
        return [w.mesh.transformed(w.x_m, w.y_m, 0.0, w.yaw_rad) for w in self.walkers]

    def states(self, *, visible_ids: frozenset[int], in_room: list[bool]) -> list[PersonState]:
        return [
            PersonState(w.id, w.x_m, w.y_m, w.yaw_rad, inside, w.id in visible_ids)
            for w, inside in zip(self.walkers, in_room, strict=True)
        ]
