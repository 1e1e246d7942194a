"""The running console: a backend behind its safety gate, the world state, and the ingest loop.

Views (viser, the HTTP API) hold a reference to one ``ConsoleRuntime`` and go through it for
everything: they never talk to the backend directly, so every command passes the gate.
"""

from __future__ import annotations

import logging
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

from robot_io.backend import RobotBackend, create_backend
from robot_io.messages import AppliedCommand, Command, GoTo, RgbdFrame, Say, Stop, VelocityCommand
from robot_io.safety import SafetyGate, SafetyLimits, Source

from .features import Feature, WorkerThread
from .world_state import StatusSnapshot, WorldState

log = logging.getLogger(__name__)


@dataclass(frozen=True, kw_only=True)
class Event:
    """Something the operator should see in the log (and on the /api/events stream)."""

    stamp_s: float
    kind: str
    text: str


class EventLog:
    """A bounded, thread-safe log of recent events with a sequence number for followers."""

    def __init__(self, size: int = 500) -> None:
        self._lock = threading.Lock()
        self._events: list[tuple[int, Event]] = []
        self._size = size
        self._seq = 0

    def add(self, kind: str, text: str) -> Event:
        event = Event(stamp_s=time.time(), kind=kind, text=text)
        with self._lock:
            self._seq += 1
            self._events.append((self._seq, event))
            del self._events[: -self._size]
        return event

    def since(self, seq: int) -> tuple[int, list[Event]]:
        """Events after sequence number ``seq`` and the newest sequence number."""
        with self._lock:
            return self._seq, [e for s, e in self._events if s > seq]


class ConsoleRuntime:
    """Owns the backend, the safety gate and the world state for one console process."""

    def __init__(
        self,
        backend: RobotBackend,
        *,
        limits: SafetyLimits | None = None,
        backend_name: str | None = None,
    ) -> None:
        self.backend = backend
        self.backend_name = backend_name or backend.name
        self.gate = SafetyGate(backend, limits=limits)
        self.state = WorldState()
        self.events = EventLog()
        self._ingest_thread: threading.Thread | None = None
        self._running = threading.Event()
        self._queue = backend.subscribe(maxsize=256)
        self.viewer_stats: Callable[[], dict[str, int]] | None = None
        self.features: list[Feature] = []
        self._workers: list[WorkerThread] = []
        # Without a display, latency is measured where frames are consumed: at ingest.
        self.latency_at_ingest = True

    @classmethod
    def from_name(cls, name: str, *, limits: SafetyLimits | None = None, **options: Any) -> ConsoleRuntime:
        return cls(create_backend(name, **options), limits=limits, backend_name=name)

    # --- life cycle ----------------------------------------------------------------------

    def add_feature(self, feature: Feature) -> None:
        """Register a feature before ``start``; its worker starts with the runtime."""
        self.features.append(feature)

    def start(self) -> None:
        self.backend.connect()
        self.gate.start_watchdog()
        self._running.set()
        self._ingest_thread = threading.Thread(target=self._ingest_loop, name="ingest", daemon=True)
        self._ingest_thread.start()
        for feature in self.features:
            if feature.kinds:
                worker = WorkerThread(feature, self)
                worker.start()
                self._workers.append(worker)
        self.events.add("system", f"backend {self.backend_name} connected")

    def stop(self) -> None:
        if not self._running.is_set():
            return
        self._running.clear()
        try:
            self.gate.send(Stop(reason="console shutting down"), source="operator")
        except Exception:
            log.exception("could not stop the robot on shutdown")
        self.gate.stop_watchdog()
        for worker in self._workers:
            worker.stop()
        for feature in self.features:
            try:
                feature.close()
            except Exception:
                log.exception("feature %s failed to close", feature.name)
        self.backend.unsubscribe(self._queue)
        if self._ingest_thread is not None:
            self._ingest_thread.join(timeout=2.0)
        self.backend.disconnect()

    def _ingest_loop(self) -> None:
        while self._running.is_set():
            observation = self._queue.get(timeout_s=0.1)
            if observation is None:
                continue
            self.state.ingest(observation)
            self.state.dropped = self._queue.dropped
            if self.latency_at_ingest and isinstance(observation, RgbdFrame):
                self.state.record_delivery(observation)

    # --- commands ------------------------------------------------------------------------

    def send(self, command: Command, *, source: Source = "operator") -> AppliedCommand:
        applied = self.gate.send(command, source=source)
        if isinstance(command, Say):
            self.events.add("robot", f"says: {command.text}")
        elif isinstance(command, GoTo):
            self.events.add("command", f"go to ({command.x_m:.2f}, {command.y_m:.2f})")
        if applied.clipped and not isinstance(command, VelocityCommand):
            self.events.add("safety", applied.reason or "command changed by the safety gate")
        return applied

    def teleop(self, linear_mps: float, angular_radps: float) -> AppliedCommand:
        return self.send(VelocityCommand(linear_mps=linear_mps, angular_radps=angular_radps))

    def set_estop(self, engaged: bool, *, who: str = "operator") -> None:
        if engaged:
            if not self.gate.estop_engaged:
                self.events.add("safety", f"EMERGENCY STOP engaged by {who}")
            self.gate.engage_estop(reason=f"emergency stop ({who})")
        else:
            if self.gate.estop_engaged:
                self.events.add("safety", f"emergency stop released by {who}")
            self.gate.release_estop()

    # --- status --------------------------------------------------------------------------

    def status(self) -> dict[str, Any]:
        """The JSON body of GET /api/status."""
        snap: StatusSnapshot = self.state.snapshot()
        pose = snap.pose
        if pose is None and (odom := self.backend.latest_odometry) is not None:
            pose = (odom.pose.x_m, odom.pose.y_m, odom.pose.yaw_rad)
        velocity = snap.velocity
        last = self.gate.last_applied
        body = {
            "backend": self.backend_name,
            "connected": self.backend.is_connected,
            "frames_per_s": round(snap.frames_per_s, 2),
            "latency_ms": None if snap.latency_ms is None else round(snap.latency_ms, 1),
            "latency_p95_ms": None if snap.latency_p95_ms is None else round(snap.latency_p95_ms, 1),
            "pose": None
            if pose is None
            else {"x_m": round(pose[0], 4), "y_m": round(pose[1], 4), "yaw_rad": round(pose[2], 4)},
            "velocity": None
            if velocity is None
            else {"linear_mps": round(velocity[0], 4), "angular_radps": round(velocity[1], 4)},
            "estop": self.gate.estop_engaged,
            "estop_reason": self.gate.estop_reason,
            "room": snap.room,
            "last_command_reason": None if last is None else last.reason,
            "viewer": None if self.viewer_stats is None else self.viewer_stats(),
            "devices": self._devices(),
            "counts": {
                "observations": snap.observations,
                "frames": snap.frames,
                "scans": snap.scans,
                "odometry": snap.odometry,
                "dropped": snap.dropped,
            },
        }
        for feature in self.features:
            try:
                extra = feature.status()
            except Exception as exc:
                extra = {"error": str(exc)}
            if extra is not None:
                body[feature.name] = extra
        body["workers"] = {
            w.feature.name: {"processed": w.processed, "errors": w.errors, "last_ms": w.last_ms}
            for w in self._workers
        }
        return body

    def _devices(self) -> list[dict[str, Any]] | None:
        """The lamps and lights the backend can switch, and whether they are on; None where it
        has none to tell of."""
        devices = getattr(self.backend, "devices", None)
        if not callable(devices):
            return None
        return [{"name": d.name, "kind": d.kind, "on": d.on} for d in devices()]

    def summary(self, elapsed_s: float) -> dict[str, Any]:
        """The one-line JSON summary printed by `hri run --duration-s`."""
        counts = self.state.counts()
        mean_latency = self.state.latency.mean_ms()
        return {
            "observations": counts["observations"],
            "frames": counts["frames"],
            "scans": counts["scans"],
            "mean_fps": round(counts["frames"] / elapsed_s, 2) if elapsed_s > 0 else 0.0,
            "mean_latency_ms": None if mean_latency is None else round(mean_latency, 2),
            "duration_s": round(elapsed_s, 2),
            "dropped": self.state.dropped,
        }
