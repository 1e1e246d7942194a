"""Path planning on an occupancy grid: A* over cells whose clearance exceeds a radius.

The grid covers a rectangle of the world's x/y plane; a cell is free when the distance from
its centre to the nearest obstacle (walls, furniture footprints) is more than the inflation
radius. Paths are shortened by line-of-sight checks and returned as world waypoints.
"""

from __future__ import annotations

import heapq
import math
from collections.abc import Sequence

import numpy as np
import numpy.typing as npt

from .robot import CollisionWorld

_SQRT2 = math.sqrt(2.0)
_MOVES = ((1, 0, 1.0), (-1, 0, 1.0), (0, 1, 1.0), (0, -1, 1.0),
          (1, 1, _SQRT2), (1, -1, _SQRT2), (-1, 1, _SQRT2), (-1, -1, _SQRT2))  # fmt: skip


class GridPlanner:
    """A* on a grid of ``resolution_m`` cells over ``bounds_m`` (x_min, y_min, x_max, y_max)."""

    def __init__(
        self,
        world: CollisionWorld,
        *,
        bounds_m: tuple[float, float, float, float],
        inflation_m: float,
        resolution_m: float = 0.05,
    ) -> None:
        self.x0, self.y0, x1, y1 = bounds_m
        self.res = resolution_m
        self.nx = math.ceil((x1 - self.x0) / resolution_m)
        self.ny = math.ceil((y1 - self.y0) / resolution_m)
        xs = self.x0 + (np.arange(self.nx) + 0.5) * resolution_m
        ys = self.y0 + (np.arange(self.ny) + 0.5) * resolution_m
        gx, gy = np.meshgrid(xs, ys, indexing="ij")
        clearance = world.clearance(np.stack([gx.ravel(), gy.ravel()], axis=1)).reshape(self.nx, self.ny)
        self.clearance = clearance
        self.inflation_m = inflation_m
        self._xs, self._ys = xs, ys
        self.free: npt.NDArray[np.bool_] = clearance > inflation_m

    def cell(self, x_m: float, y_m: float) -> tuple[int, int]:
        i = int(np.clip((x_m - self.x0) / self.res, 0, self.nx - 1))
        j = int(np.clip((y_m - self.y0) / self.res, 0, self.ny - 1))
        return i, j

    def center(self, i: int, j: int) -> tuple[float, float]:
        return self.x0 + (i + 0.5) * self.res, self.y0 + (j + 0.5) * self.res

    def nearest_free(self, x_m: float, y_m: float, *, max_m: float = 0.6) -> tuple[int, int] | None:
        """The free cell nearest to (x, y) within ``max_m``, or None."""
        i, j = self.cell(x_m, y_m)
        if self.free[i, j]:
            return i, j
        r = math.ceil(max_m / self.res)
        i0, i1, j0, j1 = max(i - r, 0), min(i + r + 1, self.nx), max(j - r, 0), min(j + r + 1, self.ny)
        sub = self.free[i0:i1, j0:j1]
        if not sub.any():
            return None
        ii, jj = np.nonzero(sub)
        d2 = (ii + i0 - i) ** 2 + (jj + j0 - j) ** 2
        k = int(np.argmin(d2))
        if d2[k] * self.res**2 > max_m**2:
            return None
        return int(ii[k] + i0), int(jj[k] + j0)

    def line_free(self, a: tuple[float, float], b: tuple[float, float]) -> bool:
        """Whether the straight segment a-b stays in free cells (sampled every half cell)."""
        n = max(2, int(math.hypot(b[0] - a[0], b[1] - a[1]) / (0.5 * self.res)) + 1)
        xs = np.linspace(a[0], b[0], n)
        ys = np.linspace(a[1], b[1], n)
        i = np.clip(((xs - self.x0) / self.res).astype(int), 0, self.nx - 1)
        j = np.clip(((ys - self.y0) / self.res).astype(int), 0, self.ny - 1)
        return bool(self.free[i, j].all())

    def plan(
        self,
        start: tuple[float, float],
        goal: tuple[float, float],
        *,
        avoid: Sequence[tuple[float, float, float]] = (),
    ) -> list[tuple[float, float]] | None:
        """Waypoints from ``start`` to ``goal`` (world metres; the last one is ``goal`` itself
        unless it is blocked, then the nearest free cell), or None when unreachable.
        ``avoid`` adds temporary round obstacles (x, y, radius), inflated like the rest."""
        if avoid:
            saved = self.free
            self.free = saved.copy()
            for ox, oy, r in avoid:
                d2 = (self._xs[:, None] - ox) ** 2 + (self._ys[None, :] - oy) ** 2
                self.free &= d2 > (r + self.inflation_m) ** 2
            try:
                return self.plan(start, goal)
            finally:
                self.free = saved
        s = self.nearest_free(*start)
        g = self.nearest_free(*goal)
        if s is None or g is None:
            return None
        goal_xy = goal if self.free[self.cell(*goal)] else self.center(*g)
        if self.line_free(start, goal_xy) and self.free[self.cell(*start)]:
            return [goal_xy]
        came: dict[tuple[int, int], tuple[int, int]] = {}
        cost = {s: 0.0}
        gi, gj = g
        frontier = [(0.0, s)]
        free = self.free
        while frontier:
            _, cur = heapq.heappop(frontier)
            if cur == g:
                break
            ci, cj = cur
            base = cost[cur]
            for di, dj, step in _MOVES:
                ni, nj = ci + di, cj + dj
                if not (0 <= ni < self.nx and 0 <= nj < self.ny) or not free[ni, nj]:
                    continue
                if di and dj and not (free[ci + di, cj] and free[ci, cj + dj]):
                    continue  # no corner cutting
                new = base + step
                nxt = (ni, nj)
                if new < cost.get(nxt, math.inf):
                    cost[nxt] = new
                    came[nxt] = cur
                    ddx, ddy = abs(ni - gi), abs(nj - gj)
                    h = max(ddx, ddy) + (_SQRT2 - 1) * min(ddx, ddy)
                    heapq.heappush(frontier, (new + h, nxt))
        if g not in cost:
            return None
        cells = [g]
        while cells[-1] != s:
            cells.append(came[cells[-1]])
        cells.reverse()
        points = [self.center(*c) for c in cells[1:-1]] + [goal_xy]
        return self._shorten([start, *points])[1:]

    def _shorten(self, pts: list[tuple[float, float]]) -> list[tuple[float, float]]:
        """Greedy string pulling: skip waypoints while the straight line stays free."""
        out = [pts[0]]
        i = 0
        while i < len(pts) - 1:
            j = len(pts) - 1
            while j > i + 1 and not self.line_free(pts[i], pts[j]):
                j -= 1
            out.append(pts[j])
            i = j
        return out
