"""GoTo for the simulated base: plan with A*, then follow the waypoints, then turn.

The follower turns on the spot toward the next waypoint when it is far off, drives with a
proportional heading correction otherwise, takes a waypoint as passed within 15 cm of it
(5 cm where heading on from there would cut the corner into the plan's clearance), stops
within 5 cm of the goal, and finally turns to the requested heading. It waits while a person stands right ahead, re-plans around people
every 1.5 s of waiting, and gives up (status "blocked") when it bumps into furniture or a
wall or has waited 15 s in all.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

from ..messages import GoTo
from .planner import GridPlanner
from .robot import BaseState, wrap_angle

GOAL_TOLERANCE_M = 0.05
WAYPOINT_TOLERANCE_M = 0.15
YAW_TOLERANCE_RAD = 0.03
MAX_WAIT_S = 15.0
REPLAN_AFTER_S = 1.5


class Navigator:
    """Owns the current goal; ``control`` sets the base's velocity every substep."""

    def __init__(self, planner: GridPlanner, *, linear_mps: float, angular_radps: float) -> None:
        self._planner = planner
        self._v_max = linear_mps
        self._w_max = angular_radps
        self._path: list[tuple[float, float]] = []
        self._goal: GoTo | None = None
        self._waited_s = 0.0
        self._replanned_at_s = 0.0
        self.status = "idle"
        self.reason: str | None = None  # why the last goal failed

    @property
    def path(self) -> list[tuple[float, float]]:
        """Remaining waypoints (world, m)."""
        return list(self._path)

    def start(self, base: BaseState, goal: GoTo) -> bool:
        """Plan from the base to ``goal``; False (status "unreachable") when there is no path."""
        path = self._planner.plan((base.x_m, base.y_m), (goal.x_m, goal.y_m))
        if path is None:
            self.cancel()
            self.status = "unreachable"
            self.reason = f"no path to ({goal.x_m:.2f}, {goal.y_m:.2f})"
            return False
        self._goal, self._path, self._waited_s, self._replanned_at_s = goal, path, 0.0, 0.0
        self.status = "active"
        self.reason = None
        return True

    def cancel(self) -> None:
        if self.status == "active":
            self.status = "idle"
        self._goal, self._path = None, []

    def bumped(self, reason: str = "bumped into an obstacle") -> None:
        if self.status == "active":
            self._goal, self._path = None, []
            self.status = "blocked"
            self.reason = reason

    def control(
        self, base: BaseState, dt_s: float, people: Sequence[tuple[float, float, float]], radius_m: float
    ) -> None:
        if self._goal is None:
            return
        if not self._path:  # final heading
            if self._goal.yaw_rad is None:
                self._finish(base)
                return
            err = wrap_angle(self._goal.yaw_rad - base.yaw_rad)
            if abs(err) < YAW_TOLERANCE_RAD:
                self._finish(base)
                return
            base.linear_mps = 0.0
            base.angular_radps = math.copysign(min(self._w_max, max(0.2, 2.0 * abs(err))), err)
            return
        tx, ty = self._path[0]
        dx, dy = tx - base.x_m, ty - base.y_m
        dist = math.hypot(dx, dy)
        last = len(self._path) == 1
        # a waypoint counts as reached near it, unless heading for the next one from here
        # would cut the corner it turns round closer to furniture than the plan allows
        if dist < GOAL_TOLERANCE_M or (
            not last
            and dist < WAYPOINT_TOLERANCE_M
            and self._planner.line_free((base.x_m, base.y_m), self._path[1])
        ):
            self._path.pop(0)
            base.linear_mps = 0.0
            return
        err = wrap_angle(math.atan2(dy, dx) - base.yaw_rad)
        w = max(-self._w_max, min(self._w_max, 2.5 * err))
        if abs(err) > 0.35:
            base.linear_mps, base.angular_radps = 0.0, w
            return
        v = min(self._v_max, 0.8 * dist + 0.05) * math.cos(err)
        if self._person_ahead(base, people, radius_m, dist):
            self._waited_s += dt_s
            if self._waited_s > MAX_WAIT_S:
                self.bumped(f"waited {MAX_WAIT_S:.0f} s for a person to clear the way")
                base.linear_mps = base.angular_radps = 0.0
                return
            v = 0.0
            if self._waited_s - self._replanned_at_s > REPLAN_AFTER_S:  # try to go round them
                self._replanned_at_s = self._waited_s
                goal = self._path[-1]
                path = self._planner.plan((base.x_m, base.y_m), goal, avoid=people)
                if path is not None and path[-1] == goal:
                    self._path = path
        base.linear_mps, base.angular_radps = v, w

    @staticmethod
    def _person_ahead(
        base: BaseState, people: Sequence[tuple[float, float, float]], radius_m: float, dist_m: float
    ) -> bool:
        """Whether someone stands in the corridor the base sweeps over the next ``dist_m``
        (at most 0.3 m beyond contact)."""
        hx, hy = math.cos(base.yaw_rad), math.sin(base.yaw_rad)
        for px, py, pr in people:
            dx, dy = px - base.x_m, py - base.y_m
            along, lateral = dx * hx + dy * hy, abs(dx * hy - dy * hx)
            if 0.0 < along < radius_m + pr + min(0.3, dist_m + 0.05) and lateral < radius_m + pr + 0.05:
                return True
        return False

    def _finish(self, base: BaseState) -> None:
        base.linear_mps = base.angular_radps = 0.0
        self._goal, self._path = None, []
        self.status = "reached"
