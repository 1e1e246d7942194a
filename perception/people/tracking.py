"""Multi-person tracking on the floor plane: one constant-velocity Kalman filter per track,
Mahalanobis gating, Hungarian assignment, birth after ``birth_hits`` hits, death after
``max_misses`` consecutive misses, stable integer ids.

State per track: (x, y, vx, vy) in metres and m/s, in the detections' fixed frame (``world``).
Process noise is white acceleration (``accel_std_mps2``); measurements are positions with
standard deviation ``measurement_std_m`` scaled by 1/sqrt(confidence).
"""

from __future__ import annotations

import dataclasses
import math
from collections import deque
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt
from scipy.optimize import linear_sum_assignment

from .types import Identity, PeopleInputError, PersonDetection, Track

_H = np.array([[1.0, 0.0, 0.0, 0.0], [0.0, 1.0, 0.0, 0.0]])


@dataclass(frozen=True, kw_only=True)
class TrackerConfig:
    """Tracker parameters (metres, seconds)."""

    accel_std_mps2: float = 1.5
    measurement_std_m: float = 0.12
    initial_speed_std_mps: float = 1.0
    gate_chi2: float = 13.8
    """Mahalanobis gate on the squared innovation (2 dof; 13.8 is the 99.9 % quantile)."""
    max_gate_distance_m: float = 1.0
    """Hard cap on the Euclidean distance between a track and a detection it may take."""
    birth_hits: int = 3
    max_misses: int = 10
    """Consecutive misses (scans) before a confirmed track dies: 1 s at 10 Hz, enough to coast
    through a crossing or a far person's missed legs (with 5, the simulator's seeds 1 and 2 had
    11-14 % more misses)."""
    tentative_max_misses: int = 1
    trail_length: int = 30
    max_speed_mps: float = 3.0
    """Velocity estimates are clipped to this (people walk at up to ~2 m/s)."""
    frame_id: str = "world"
    settle_radius_m: float = 0.3
    """A track that stays within this of where it stopped has settled there (see
    :meth:`PeopleTracker.settled`)."""

    def __post_init__(self) -> None:
        for name in (
            "accel_std_mps2",
            "measurement_std_m",
            "initial_speed_std_mps",
            "gate_chi2",
            "max_gate_distance_m",
            "max_speed_mps",
            "settle_radius_m",
        ):
            if not getattr(self, name) > 0:
                raise PeopleInputError(f"{name} must be positive, got {getattr(self, name)}")
        if self.birth_hits < 1 or self.max_misses < 0 or self.tentative_max_misses < 0:
            raise PeopleInputError("birth_hits must be >= 1 and misses >= 0")


class _KalmanTrack:
    def __init__(self, track_id: int, det: PersonDetection, cfg: TrackerConfig) -> None:
        self.track_id = track_id
        self.x = np.array([det.x_m, det.y_m, 0.0, 0.0])
        r = cfg.measurement_std_m**2
        v = cfg.initial_speed_std_mps**2
        self.p = np.diag([r, r, v, v])
        self.hits = 1
        self.misses = 0
        self.confirmed = cfg.birth_hits <= 1
        self.confidence = det.confidence
        self.stamp_s = det.stamp_s
        self.trail: deque[tuple[float, float]] = deque([(det.x_m, det.y_m)], maxlen=cfg.trail_length)
        self.identity: Identity | None = None
        self.sources = det.sources
        self.anchor_xy = (det.x_m, det.y_m)
        self.settled_since_s = det.stamp_s
        """Since when the track has stayed within ``settle_radius_m`` of ``anchor_xy``."""

    def predict(self, dt: float, cfg: TrackerConfig) -> None:
        f = np.eye(4)
        f[0, 2] = f[1, 3] = dt
        q1 = np.array([[dt**4 / 4, dt**3 / 2], [dt**3 / 2, dt**2]]) * cfg.accel_std_mps2**2
        q = np.zeros((4, 4))
        q[np.ix_([0, 2], [0, 2])] = q1
        q[np.ix_([1, 3], [1, 3])] = q1
        self.x = f @ self.x
        self.p = f @ self.p @ f.T + q

    def innovation(
        self, z: npt.NDArray[np.float64], r: float
    ) -> tuple[npt.NDArray[np.float64], npt.NDArray[np.float64]]:
        s = _H @ self.p @ _H.T + np.eye(2) * r
        return z - _H @ self.x, s

    def correct(self, det: PersonDetection, r: float, cfg: TrackerConfig) -> None:
        y, s = self.innovation(np.array([det.x_m, det.y_m]), r)
        k = self.p @ _H.T @ np.linalg.inv(s)
        self.x = self.x + k @ y
        self.p = (np.eye(4) - k @ _H) @ self.p
        self.p = 0.5 * (self.p + self.p.T)
        speed = math.hypot(self.x[2], self.x[3])
        if speed > cfg.max_speed_mps:
            self.x[2:] *= cfg.max_speed_mps / speed
        self.hits += 1
        self.misses = 0
        self.confidence = 0.7 * self.confidence + 0.3 * det.confidence
        self.stamp_s = det.stamp_s
        self.sources = det.sources
        self.trail.append((float(self.x[0]), float(self.x[1])))
        if math.hypot(self.x[0] - self.anchor_xy[0], self.x[1] - self.anchor_xy[1]) > cfg.settle_radius_m:
            self.anchor_xy = (float(self.x[0]), float(self.x[1]))
            self.settled_since_s = det.stamp_s
        if self.hits >= cfg.birth_hits:
            self.confirmed = True

    def snapshot(self, cfg: TrackerConfig) -> Track:
        return Track(
            track_id=self.track_id,
            stamp_s=self.stamp_s,
            x_m=float(self.x[0]),
            y_m=float(self.x[1]),
            vx_mps=float(self.x[2]),
            vy_mps=float(self.x[3]),
            position_std_m=float(math.sqrt(max(self.p[0, 0] + self.p[1, 1], 0.0) / 2.0)),
            confidence=float(min(max(self.confidence, 0.0), 1.0)),
            hits=self.hits,
            misses=self.misses,
            confirmed=self.confirmed,
            trail=tuple(self.trail),
            identity=self.identity,
            frame_id=cfg.frame_id,
            sources=self.sources,
        )


class PeopleTracker:
    """Track people from per-time-step detections. Call :meth:`update` once per time step
    (with an empty list when nothing was seen); it returns the confirmed tracks."""

    def __init__(self, config: TrackerConfig | None = None) -> None:
        self.config = config or TrackerConfig()
        self._tracks: list[_KalmanTrack] = []
        self._next_id = 1
        self._stamp_s: float | None = None

    def reset(self) -> None:
        self._tracks.clear()
        self._stamp_s = None

    @property
    def tracks(self) -> list[Track]:
        """Confirmed tracks as of the last update."""
        return [t.snapshot(self.config) for t in self._tracks if t.confirmed]

    def positions(self) -> npt.NDArray[np.float64]:
        """(x, y) of every track, tentative ones included, (N, 2)."""
        return np.array([t.x[:2] for t in self._tracks], dtype=np.float64).reshape(-1, 2)

    def settled(self) -> tuple[npt.NDArray[np.float64], npt.NDArray[np.float64]]:
        """(x, y) of every track (N, 2), tentative ones included, and since when (s) each has
        stayed within ``settle_radius_m`` of where it is."""
        return self.positions(), np.array([t.settled_since_s for t in self._tracks], dtype=np.float64)

    def set_identity(self, track_id: int, identity: Identity) -> bool:
        """Attach a recognised identity to a track; False when the track no longer exists."""
        for t in self._tracks:
            if t.track_id == track_id:
                t.identity = identity
                return True
        return False

    def rename_identity(self, old: str, new: str | None) -> int:
        """After an enrolled identity was renamed (``new``) or deleted (None): update the tracks
        that carry it. Returns how many tracks changed."""
        n = 0
        for t in self._tracks:
            if t.identity is not None and t.identity.name == old:
                t.identity = None if new is None else dataclasses.replace(t.identity, name=new)
                n += 1
        return n

    def update(
        self,
        detections: Sequence[PersonDetection],
        stamp_s: float,
        *,
        can_birth: Sequence[bool] | None = None,
    ) -> list[Track]:
        """Predict all tracks to ``stamp_s`` (seconds), associate ``detections``, update.

        ``can_birth[j]`` False: detection j may update a track but never starts one (it lies
        on static clutter, see :mod:`perception.people.static_map`)."""
        if can_birth is not None and len(can_birth) != len(detections):
            raise PeopleInputError("can_birth needs one flag per detection")
        cfg = self.config
        if not math.isfinite(stamp_s):
            raise PeopleInputError(f"stamp_s must be finite, got {stamp_s}")
        for det in detections:
            if not isinstance(det, PersonDetection):
                raise PeopleInputError(f"expected PersonDetection, got {type(det).__name__}")
        if self._stamp_s is not None:
            dt = stamp_s - self._stamp_s
            if dt < 0:
                raise PeopleInputError(f"time went backwards: {stamp_s} after {self._stamp_s}; call reset()")
            if dt > 0:
                for t in self._tracks:
                    t.predict(dt, cfg)
        self._stamp_s = stamp_s

        r_of = [cfg.measurement_std_m**2 / max(d.confidence, 0.05) for d in detections]
        n_t, n_d = len(self._tracks), len(detections)
        assigned: dict[int, int] = {}
        if n_t and n_d:
            cost = np.full((n_t, n_d), np.inf)
            for i, t in enumerate(self._tracks):
                for j, d in enumerate(detections):
                    y, s = t.innovation(np.array([d.x_m, d.y_m]), r_of[j])
                    if math.hypot(y[0], y[1]) > cfg.max_gate_distance_m:
                        continue
                    m2 = float(y @ np.linalg.solve(s, y))
                    if m2 <= cfg.gate_chi2:
                        # Confirmed tracks win ties with tentative ones.
                        cost[i, j] = m2 + (0.0 if t.confirmed else 1.0)
            big = 1e9
            rows, cols = linear_sum_assignment(np.where(np.isfinite(cost), cost, big))
            assigned = {int(r): int(c) for r, c in zip(rows, cols, strict=True) if np.isfinite(cost[r, c])}

        for i, t in enumerate(self._tracks):
            if i in assigned:
                t.correct(detections[assigned[i]], r_of[assigned[i]], cfg)
            else:
                t.misses += 1
        self._tracks = [
            t
            for t in self._tracks
            if t.misses <= (cfg.max_misses if t.confirmed else cfg.tentative_max_misses)
        ]
        taken = set(assigned.values())
        for j, d in enumerate(detections):
            if j not in taken and (can_birth is None or can_birth[j]):
                self._tracks.append(_KalmanTrack(self._next_id, d, cfg))
                self._next_id += 1
        for t in self._tracks:
            if not np.all(np.isfinite(t.x)) or not np.all(np.isfinite(t.p)):  # pragma: no cover
                raise RuntimeError(f"track {t.track_id} diverged to NaN")
        return self.tracks
