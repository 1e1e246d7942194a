"""A local occupancy grid of laser returns that tells static clutter from people.

As in Leigh et al.'s leg_tracker, new tracks are only started where the laser has not seen
something for a long time: door frames, table and chair legs keep returning from the same
cells scan after scan, people move on. Each cell holds an exponentially decaying count of the
scans that hit it (time constant ``tau_s``); a cell is static when that count reaches
``static_fraction`` of what a cell hit by every scan would have. A person who stands still
long enough becomes "static" too, but only new tracks are refused there: a track that exists
keeps being updated.

The grid is a dense square of ``size_m`` around the first scan's origin in the detections'
fixed frame (``world``), cells of ``cell_m``; returns outside it are ignored (never static).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from robot_io.messages import LaserScan

from .laser_clusters import scan_points
from .types import PeopleInputError


@dataclass(frozen=True, kw_only=True)
class StaticMapConfig:
    cell_m: float = 0.1
    size_m: float = 40.0
    tau_s: float = 3.0
    static_fraction: float = 0.5
    warmup_s: float = 3.0
    """No new tracks at all until the map has seen this many seconds of scans."""
    scan_period_s: float = 0.1
    """The expected time between scans, to scale "hit by every scan"."""

    def __post_init__(self) -> None:
        if not (self.cell_m > 0 and self.size_m > self.cell_m and self.tau_s > 0 and self.scan_period_s > 0):
            raise PeopleInputError("cell_m, size_m, tau_s and scan_period_s must be positive")
        if not 0 < self.static_fraction <= 1:
            raise PeopleInputError(f"static_fraction must be in (0, 1], got {self.static_fraction}")


class StaticMap:
    """Decaying hit counts per cell; :meth:`is_static` for floor positions (x, y)."""

    def __init__(self, config: StaticMapConfig | None = None) -> None:
        self.config = cfg = config or StaticMapConfig()
        self._n = math.ceil(cfg.size_m / cfg.cell_m)
        self._value = np.zeros((self._n, self._n), np.float32)
        self._stamp = np.zeros((self._n, self._n), np.float64)
        self._origin: npt.NDArray[np.float64] | None = None
        self._first_s: float | None = None
        # Steady state of a cell hit every scan: sum_k exp(-k dt / tau) = 1 / (1 - exp(-dt / tau)).
        self._full = 1.0 / (1.0 - math.exp(-cfg.scan_period_s / cfg.tau_s))

    def _cells(self, xy: npt.NDArray[np.float64]) -> tuple[npt.NDArray[np.int64], npt.NDArray[np.bool_]]:
        assert self._origin is not None
        ij = np.floor((xy - self._origin) / self.config.cell_m).astype(np.int64) + self._n // 2
        inside = np.all((ij >= 0) & (ij < self._n), axis=1)
        return ij, inside

    def _decayed(
        self, i: npt.NDArray[np.int64], j: npt.NDArray[np.int64], stamp_s: float
    ) -> npt.NDArray[np.float32]:
        age = np.maximum(stamp_s - self._stamp[i, j], 0.0)
        return (self._value[i, j] * np.exp(-age / self.config.tau_s)).astype(np.float32)

    def add_scan(self, scan: LaserScan) -> None:
        """Count the scan's valid returns (world frame) once per cell."""
        pts, valid = scan_points(scan)
        if self._origin is None:
            self._origin = np.asarray(scan.world_from_laser[:2, 3], np.float64).copy()
            self._first_s = scan.stamp_s
        if not valid.any():
            return
        xy = pts[valid] @ scan.world_from_laser[:2, :2].T + scan.world_from_laser[:2, 3]
        ij, inside = self._cells(xy)
        flat = np.unique(ij[inside, 0] * self._n + ij[inside, 1])
        i, j = flat // self._n, flat % self._n
        self._value[i, j] = self._decayed(i, j, scan.stamp_s) + 1.0
        self._stamp[i, j] = scan.stamp_s

    def static_score(self, xy_m: npt.ArrayLike, stamp_s: float) -> npt.NDArray[np.float32]:
        """For each (x, y) (N, 2): the largest hit fraction in its 3x3 cell neighbourhood, in
        [0, 1] (1 = hit by every scan for several ``tau_s``)."""
        xy = np.asarray(xy_m, np.float64).reshape(-1, 2)
        out = np.zeros(len(xy), np.float32)
        if self._origin is None or not len(xy):
            return out
        ij, _ = self._cells(xy)
        for di in (-1, 0, 1):
            for dj in (-1, 0, 1):
                i, j = ij[:, 0] + di, ij[:, 1] + dj
                ok = (i >= 0) & (i < self._n) & (j >= 0) & (j < self._n)
                vals = np.zeros(len(xy), np.float32)
                vals[ok] = self._decayed(i[ok], j[ok], stamp_s)
                out = np.maximum(out, vals)
        return np.minimum(out / np.float32(self._full), 1.0)

    def is_static(self, xy_m: npt.ArrayLike, stamp_s: float) -> npt.NDArray[np.bool_]:
        """True where a new track must not start: static cells, and everywhere while warming up."""
        xy = np.asarray(xy_m, np.float64).reshape(-1, 2)
        if self._first_s is None:  # no scans (camera only): nothing is known to be static
            return np.zeros(len(xy), bool)
        if stamp_s - self._first_s < self.config.warmup_s:
            return np.ones(len(xy), bool)
        return self.static_score(xy, stamp_s) >= self.config.static_fraction
