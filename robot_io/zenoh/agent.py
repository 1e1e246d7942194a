"""The robot agent: runs next to the robot, owns its backend and the safety gate, and serves
it over Zenoh (see :mod:`robot_io.zenoh.keys` and docs/zenoh.md).

- Sensor streams go out as CDR ROS 2 messages; camera frames on their own thread (latest
  wins, so a slow link drops frames, never odometry), compressed unless told not to.
- Commands come in on ``cmd_vel`` / ``goal_pose`` / ``say`` / ``stop`` / ``hri/command``. Only the
  lease holder's are executed; a command while nobody holds the lease takes it. The lease
  expires ``lease_s`` after its holder's last command (or "hold" heartbeat).
- The gate's watchdog stops the base ``watchdog_s`` after the last velocity command: a killed
  console or a cut network stops the robot by itself.
- ``hri/agent/status`` (JSON, 5 Hz) tells every console who holds control.
"""

from __future__ import annotations

import contextlib
import json
import logging
import threading
import time
import uuid
from dataclasses import dataclass, field
from typing import Any

from .. import ros_msgs as rm
from ..backend import RobotBackend
from ..messages import Command, RgbdFrame, Stop
from ..safety import SafetyGate, SafetyLimits
from .keys import COMMAND_TOPICS, HEARTBEAT, LEASE, STATUS, WireConfig, check_namespace, key, zenoh_config

log = logging.getLogger(__name__)

ANONYMOUS = "ros2"  # commands without our attachment (a plain ROS 2 node through a bridge)


@dataclass(frozen=True, kw_only=True)
class AgentConfig:
    listen: str = "tcp/127.0.0.1:7447"
    namespace: str = "robot1"
    lease_s: float = 1.0
    watchdog_s: float = 0.2
    status_hz: float = 5.0
    wire: WireConfig = field(default_factory=WireConfig)

    def __post_init__(self) -> None:
        object.__setattr__(self, "namespace", check_namespace(self.namespace))
        if not 0.1 <= self.lease_s <= 60:
            raise ValueError(f"lease_s must be in [0.1, 60], got {self.lease_s}")
        if not 0.05 <= self.watchdog_s <= 5:
            raise ValueError(f"watchdog_s must be in [0.05, 5], got {self.watchdog_s}")


class RobotAgent:
    """See the module docstring. ``start()`` connects the backend and opens the session."""

    def __init__(self, backend: RobotBackend, config: AgentConfig | None = None) -> None:
        self.backend = backend
        self.config = config or AgentConfig()
        self.gate = SafetyGate(backend, limits=SafetyLimits(watchdog_timeout_s=self.config.watchdog_s))
        self.agent_id = f"agent-{uuid.uuid4().hex[:8]}"
        self._lock = threading.Lock()
        self.holder: str | None = None
        self._holder_seen = 0.0
        self.watchers: dict[str, float] = {}
        self._running = threading.Event()
        self._stopping = threading.Event()
        self._threads: list[threading.Thread] = []
        self._session: Any = None
        self._declared: list[Any] = []
        self.sent = 0
        self.commands = 0
        self.refused = 0

    # --- life cycle ------------------------------------------------------------------------

    def start(self) -> None:
        import zenoh

        ns = self.config.namespace
        self._session = zenoh.open(zenoh_config(listen=self.config.listen))
        for topic, msgtype in COMMAND_TOPICS.items():
            self._declared.append(
                self._session.declare_subscriber(key(ns, topic), self._command_handler(topic, msgtype))
            )
        self._declared.append(self._session.declare_subscriber(key(ns, HEARTBEAT) + "/*", self._on_heartbeat))
        self._declared.append(self._session.declare_queryable(key(ns, LEASE), self._on_lease_query))
        self._frames = self.backend.subscribe(kinds=(RgbdFrame,), maxsize=1)
        self._others = self.backend.subscribe(kinds=None, maxsize=256)
        self.backend.connect()
        self.gate.start_watchdog(period_s=0.01)
        self._running.set()
        for name, target in (
            ("frames", self._frames_loop),
            ("sensors", self._sensors_loop),
            ("status", self._status_loop),
        ):
            thread = threading.Thread(target=target, name=f"agent-{name}", daemon=True)
            thread.start()
            self._threads.append(thread)
        log.info("robot agent %s listening on %s, namespace %s", self.agent_id, self.config.listen, ns)

    def stop(self) -> None:
        if not self._running.is_set():
            return
        self._running.clear()
        self._stopping.set()
        try:
            self.gate.send(Stop(reason="robot agent shutting down"), source="operator")
        except Exception:
            log.exception("could not stop the robot")
        self.gate.stop_watchdog()
        self.backend.unsubscribe(self._frames)
        self.backend.unsubscribe(self._others)
        for thread in self._threads:
            thread.join(timeout=2.0)
        for item in self._declared:
            with contextlib.suppress(Exception):
                item.undeclare()
        if self._session is not None:
            self._session.close()
        self.backend.disconnect()

    # --- lease -------------------------------------------------------------------------------

    def _lease_state(self, now: float) -> tuple[str | None, float]:
        """(holder, seconds left); drops an expired lease."""
        if self.holder is not None and now - self._holder_seen > self.config.lease_s:
            log.info("control lease of %s expired", self.holder)
            self.holder = None
        left = 0.0 if self.holder is None else self.config.lease_s - (now - self._holder_seen)
        return self.holder, left

    def _claim(self, who: str) -> bool:
        """True when ``who`` holds (or now takes) the lease; renews it."""
        now = time.monotonic()
        with self._lock:
            holder, _ = self._lease_state(now)
            if holder is None or holder == who:
                if holder is None:
                    log.info("control lease taken by %s", who)
                self.holder, self._holder_seen = who, now
                return True
            return False

    def _on_lease_query(self, query: Any) -> None:
        try:
            body = json.loads(query.payload.to_bytes()) if query.payload is not None else {}
            who, action = str(body["console"]), str(body.get("action", "acquire"))
        except Exception as exc:
            query.reply_err(json.dumps({"error": f"bad lease request: {exc}"}))
            return
        if action == "release":
            with self._lock:
                if self.holder == who:
                    self.holder = None
            granted = False
        else:
            granted = self._claim(who)
        with self._lock:
            holder = self.holder
        query.reply(query.key_expr, json.dumps({"granted": granted, "holder": holder}))

    def _on_heartbeat(self, sample: Any) -> None:
        try:
            body = json.loads(sample.payload.to_bytes())
            who = str(body["console"])
        except Exception:
            return
        now = time.monotonic()
        with self._lock:
            self.watchers[who] = now
            if body.get("hold") and self.holder == who:
                self._holder_seen = now

    # --- commands ---------------------------------------------------------------------------

    def _command_handler(self, topic: str, msgtype: str) -> Any:
        def handle(sample: Any) -> None:
            attachment = sample.attachment
            who = attachment.to_bytes().decode(errors="replace") if attachment is not None else ANONYMOUS
            try:
                command = rm.command_from_ros(topic, rm.deserialize(sample.payload.to_bytes(), msgtype))
            except Exception as exc:
                log.warning("bad command on %s from %s: %s", topic, who, exc)
                return
            if command is not None:
                self.execute(command, who)

        return handle

    def execute(self, command: Command, who: str) -> None:
        """Run ``command`` from console ``who`` through the gate if ``who`` holds control."""
        self.commands += 1
        if not (isinstance(command, Stop) or self._claim(who)):
            self.refused += 1  # a stop is always obeyed, whoever sends it
            return
        self.gate.send(command, source="operator")

    # --- publishing -------------------------------------------------------------------------

    def _put(self, messages: list[rm.RosMessage]) -> None:
        ns = self.config.namespace
        for message in messages:
            self._session.put(key(ns, message.topic), rm.serialize(message.msg, message.msgtype))
            self.sent += 1

    def _frames_loop(self) -> None:
        wire = self.config.wire
        while self._running.is_set():
            frame = self._frames.get_latest(timeout_s=0.1)
            if frame is None:
                continue
            try:
                self._put(
                    rm.observation_messages(frame, compressed=wire.compressed, jpeg_quality=wire.jpeg_quality)
                )
            except Exception as exc:  # the link must outlive one bad frame
                log.warning("could not send a camera frame: %s", exc)

    def _sensors_loop(self) -> None:
        while self._running.is_set():
            obs = self._others.get(timeout_s=0.1)
            if obs is None or isinstance(obs, RgbdFrame):
                continue
            try:
                self._put(rm.observation_messages(obs))
            except Exception as exc:
                log.warning("could not send %s: %s", type(obs).__name__, exc)

    def status(self) -> dict[str, Any]:
        now = time.monotonic()
        with self._lock:
            holder, left = self._lease_state(now)
            watchers = sorted(w for w, seen in self.watchers.items() if now - seen < 2.0)
        odom = self.backend.latest_odometry
        return {
            "agent": self.agent_id,
            "backend": self.backend.name,
            "stamp_s": time.time(),
            "holder": holder,
            "lease_left_s": round(left, 3),
            "lease_s": self.config.lease_s,
            "watchers": watchers,
            "estop": self.gate.estop_engaged,
            "compressed": self.config.wire.compressed,
            "watchdog_s": self.config.watchdog_s,
            "moving": odom is not None and (odom.linear_mps != 0.0 or odom.angular_radps != 0.0),
            "commands": self.commands,
            "refused": self.refused,
        }

    def _status_loop(self) -> None:
        period = 1.0 / self.config.status_hz
        status_key = key(self.config.namespace, STATUS)
        while self._running.is_set():
            try:
                self._session.put(status_key, json.dumps(self.status()))
            except Exception as exc:
                log.warning("could not publish the agent status: %s", exc)
            self._stopping.wait(period)
