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
    clutter_clear_m: float = 0.6
    """Static cells farther than this from every track may become clutter."""
    clutter_after_s: float = 5.0
    """A static cell with no track within ``clutter_clear_m`` for this long is clutter
    (door frames, table legs) until it stops being static."""

    def __post_init__(self) -> None:
        if not (self.cell_m > 0 and self.size_m > self.cell_m and self.tau_s > 0 and self.scan_period_s > 0):
            raise PeopleInputError("cell_m, size_m, tau_s and scan_period_s must be positive")
        if not (self.clutter_clear_m > 0 and self.clutter_after_s >= 0):
            raise PeopleInputError("clutter_clear_m must be positive and clutter_after_s >= 0")
        if not 0 < self.static_fraction <= 1:
            raise PeopleInputError(f"static_fraction must be in (0, 1], got {self.static_fraction}")


_DI = np.repeat(np.arange(-1, 2), 3)
_DJ = np.tile(np.arange(-1, 2), 3)


class StaticMap:
    """Decaying hit counts per cell; :meth:`is_static` for floor positions (x, y)."""

    def __init__(self, config: StaticMapConfig | None = None) -> None:
        self.config = cfg = config or StaticMapConfig()
        self._n = math.ceil(cfg.size_m / cfg.cell_m)
        self._value = np.zeros((self._n, self._n), np.float32)
        self._stamp = np.zeros((self._n, self._n), np.float64)
        self._free_since = np.full((self._n, self._n), np.nan, np.float64)
        self._static_since = np.full((self._n, self._n), np.nan, np.float64)
        self._clutter = np.zeros((self._n, self._n), bool)
        self._last_hits = np.zeros(0, np.int64)
        self._last_stamp_s = 0.0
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
        # When each hit cell last became static (a cell that stopped being static, hit or
        # not, is static again only after a fresh run of hits: see static_since).
        level = self.config.static_fraction * self._full
        now_static = self._value[i, j] >= level
        was = self._static_since[i, j]
        self._static_since[i, j] = np.where(now_static, np.where(np.isnan(was), scan.stamp_s, was), np.nan)
        self._last_hits, self._last_stamp_s = flat, scan.stamp_s

    def mark_clutter(self, track_xy_m: npt.ArrayLike) -> None:
        """Update the clutter cells from the last scan: a hit cell that has been static with no
        track (``track_xy_m``, (N, 2)) within ``clutter_clear_m`` for ``clutter_after_s`` is
        clutter (door frames, table legs) until it stops being static. Detections on clutter
        are not people: they neither start nor feed tracks. A person who stands still makes
        static cells too, but their track is near, so those do not become clutter."""
        if self._origin is None or not self._last_hits.size:
            return
        cfg, now = self.config, self._last_stamp_s
        i, j = self._last_hits // self._n, self._last_hits % self._n
        static = self._value[i, j] >= cfg.static_fraction * self._full
        if self._first_s is not None and now - self._first_s < cfg.warmup_s:
            static[:] = False
        self._free_since[i[~static], j[~static]] = np.nan
        self._clutter[i[~static], j[~static]] = False
        i, j = i[static], j[static]
        tracks = np.asarray(track_xy_m, np.float64).reshape(-1, 2)
        free = np.ones(len(i), bool)
        if len(tracks) and len(i):
            centres = (np.stack([i, j], axis=1) - self._n // 2 + 0.5) * cfg.cell_m + self._origin
            d = np.hypot(*(centres[:, None, :] - tracks[None, :, :]).transpose(2, 0, 1)).min(axis=1)
            free = d > cfg.clutter_clear_m
        self._free_since[i[~free], j[~free]] = np.nan
        fi, fj = i[free], j[free]
        since = self._free_since[fi, fj]
        since = np.where(np.isnan(since), now, since)
        self._free_since[fi, fj] = since
        self._clutter[fi, fj] |= now - since >= cfg.clutter_after_s

    def _neighbourhood(
        self, xy_m: npt.ArrayLike, stamp_s: float
    ) -> tuple[npt.NDArray[np.int64], npt.NDArray[np.int64], npt.NDArray[np.bool_], npt.NDArray[np.float32]]:
        """The 3x3 cells around each (x, y): row and column indices (N, 9) clipped to the grid,
        which of them lie inside it, and their decayed hit counts (0 outside)."""
        xy = np.asarray(xy_m, np.float64).reshape(-1, 2)
        ij, _ = self._cells(xy)
        i = ij[:, :1] + _DI[None, :]
        j = ij[:, 1:] + _DJ[None, :]
        ok = (i >= 0) & (i < self._n) & (j >= 0) & (j < self._n)
        i, j = np.clip(i, 0, self._n - 1), np.clip(j, 0, self._n - 1)
        return i, j, ok, np.where(ok, self._decayed(i, j, stamp_s), np.float32(0.0))

    def static_since(self, xy_m: npt.ArrayLike, stamp_s: float) -> npt.NDArray[np.float64]:
        """For each (x, y) (N, 2): the earliest time since which a cell of its 3x3
        neighbourhood has been static (inf where none is static now)."""
        xy = np.asarray(xy_m, np.float64).reshape(-1, 2)
        if self._origin is None or not len(xy):
            return np.full(len(xy), np.inf)
        i, j, ok, value = self._neighbourhood(xy, stamp_s)
        since = self._static_since[i, j]
        live = ok & (value >= self.config.static_fraction * self._full) & ~np.isnan(since)
        return np.asarray(np.where(live, since, np.inf).min(axis=1), np.float64)

    def is_clutter(self, xy_m: npt.ArrayLike, stamp_s: float) -> npt.NDArray[np.bool_]:
        """True for (x, y) (N, 2) whose cell or a neighbour is clutter and still static."""
        xy = np.asarray(xy_m, np.float64).reshape(-1, 2)
        if self._origin is None or not len(xy):
            return np.zeros(len(xy), bool)
        i, j, ok, value = self._neighbourhood(xy, stamp_s)
        live = ok & self._clutter[i, j] & (value >= self.config.static_fraction * self._full)
        return np.asarray(live.any(axis=1), bool)

    def static_score(self, xy_m: npt.ArrayLike, stamp_s: float) -> npt.NDArray[np.float32]:
        """For each (x, y) (N, 2): the largest hit fraction in its 3x3 cell neighbourhood, in
        [0, 1] (1 = hit by every scan for several ``tau_s``)."""
        xy = np.asarray(xy_m, np.float64).reshape(-1, 2)
        if self._origin is None or not len(xy):
            return np.zeros(len(xy), np.float32)
        _, _, _, value = self._neighbourhood(xy, stamp_s)
        return np.asarray(np.minimum(value.max(axis=1) / np.float32(self._full), 1.0), np.float32)

    def is_static(self, xy_m: npt.ArrayLike, stamp_s: float) -> npt.NDArray[np.bool_]:
        """True where a new track must not start: static cells, and everywhere while warming up."""
        xy = np.asarray(xy_m, np.float64).reshape(-1, 2)
        if self._first_s is None:  # no scans (camera only): nothing is known to be static
            return np.zeros(len(xy), bool)
        if stamp_s - self._first_s < self.config.warmup_s:
            return np.ones(len(xy), bool)
        return self.static_score(xy, stamp_s) >= self.config.static_fraction
