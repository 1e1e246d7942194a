"""The console's latest view of the world, and the telemetry the status panel shows.

Written by the ingest thread, read by the views and the API. Readers get immutable
snapshots; nothing here blocks for longer than a dictionary update.
"""

from __future__ import annotations

import threading
import time
from collections import deque
from dataclasses import dataclass

import numpy as np

from robot_io.messages import AudioChunk, LaserScan, Observation, Odometry, RgbdFrame


class RateMeter:
    """Events per second over a sliding window of the last ``window_s`` seconds."""

    def __init__(self, window_s: float = 2.0) -> None:
        self.window_s = window_s
        self._times: deque[float] = deque()

    def tick(self, now_s: float) -> None:
        self._times.append(now_s)
        self._trim(now_s)

    def rate_hz(self, now_s: float) -> float:
        self._trim(now_s)
        if len(self._times) < 2:
            return 0.0
        span = self._times[-1] - self._times[0]
        return (len(self._times) - 1) / span if span > 0 else 0.0

    def _trim(self, now_s: float) -> None:
        while self._times and now_s - self._times[0] > self.window_s:
            self._times.popleft()


class LatencyStats:
    """Mean and percentiles of the last ``size`` latencies, in milliseconds."""

    def __init__(self, size: int = 300) -> None:
        self._values: deque[float] = deque(maxlen=size)
        self._count = 0
        self._sum_ms = 0.0

    def add(self, latency_ms: float) -> None:
        self._values.append(latency_ms)
        self._count += 1
        self._sum_ms += latency_ms

    @property
    def count(self) -> int:
        return self._count

    def recent_ms(self, q: float) -> float | None:
        return float(np.percentile(self._values, q)) if self._values else None

    def mean_ms(self) -> float | None:
        """Mean over everything ever added (for the run summary)."""
        return self._sum_ms / self._count if self._count else None


@dataclass(frozen=True, kw_only=True)
class StatusSnapshot:
    observations: int
    frames: int
    scans: int
    odometry: int
    audio: int
    dropped: int
    frames_per_s: float
    latency_ms: float | None
    latency_p95_ms: float | None
    pose: tuple[float, float, float] | None
    velocity: tuple[float, float] | None
    room: str | None


class WorldState:
    """Latest observations plus counters. Thread-safe."""

    def __init__(self) -> None:
        self._lock = threading.Lock()
        self.latest_rgbd: RgbdFrame | None = None
        self.latest_scan: LaserScan | None = None
        self.latest_odometry: Odometry | None = None
        self._counts = {"observations": 0, "frames": 0, "scans": 0, "odometry": 0, "audio": 0}
        self.dropped = 0
        self._frame_rate = RateMeter()
        self.latency = LatencyStats()
        self.started_s = time.monotonic()

    def ingest(self, observation: Observation) -> None:
        now = time.monotonic()
        with self._lock:
            self._counts["observations"] += 1
            if isinstance(observation, RgbdFrame):
                self._counts["frames"] += 1
                self.latest_rgbd = observation
                self._frame_rate.tick(now)
            elif isinstance(observation, LaserScan):
                self._counts["scans"] += 1
                self.latest_scan = observation
            elif isinstance(observation, Odometry):
                self._counts["odometry"] += 1
                self.latest_odometry = observation
            elif isinstance(observation, AudioChunk):
                self._counts["audio"] += 1

    def record_delivery(self, frame: RgbdFrame, *, sent_s: float | None = None) -> float:
        """Note that ``frame`` reached its consumer; returns the stamp-to-send latency in ms."""
        latency_ms = ((sent_s if sent_s is not None else time.time()) - frame.stamp_s) * 1000.0
        with self._lock:
            self.latency.add(latency_ms)
        return latency_ms

    def counts(self) -> dict[str, int]:
        with self._lock:
            return dict(self._counts)

    def snapshot(self) -> StatusSnapshot:
        now = time.monotonic()
        with self._lock:
            odom = self.latest_odometry
            frame = self.latest_rgbd
            return StatusSnapshot(
                **self._counts,
                dropped=self.dropped,
                frames_per_s=self._frame_rate.rate_hz(now),
                latency_ms=self.latency.recent_ms(50),
                latency_p95_ms=self.latency.recent_ms(95),
                pose=None if odom is None else (odom.pose.x_m, odom.pose.y_m, odom.pose.yaw_rad),
                velocity=None if odom is None else (odom.linear_mps, odom.angular_radps),
                room=None if frame is None or frame.ground_truth is None else frame.ground_truth.room,
            )
