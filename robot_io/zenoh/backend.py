"""The console's side of the Zenoh link: a robot on another machine as a RobotBackend.

Subscribes to the agent's sensor keys (raw or compressed images, whichever arrive), turns
the CDR messages back into observations (:class:`robot_io.ros_decode.RosDecoder`). Stamps
stay the robot's, so the console's latency figure is the real capture-to-display time (the
two machines' clocks must agree, e.g. by NTP; on one machine they do). Commands go out with this console's id as the Zenoh
attachment; the agent runs only the lease holder's.

The link is up while the robot is heard: the agent's status (5 Hz) or any sensor sample, so
a ROS 2 robot behind zenoh-bridge-ros2dds, which has no agent, is watched and driven the
same way (no lease then: the bridge forwards every command). Down after ``link_timeout_s``.
The session reconnects by itself: Zenoh retries the connect endpoint, and when the link stays
down for ``reopen_after_s`` the session is reopened.
"""

from __future__ import annotations

import contextlib
import json
import logging
import threading
import time
import uuid
from typing import Any

from .. import ros_msgs as rm
from ..backend import BackendError, RobotBackend
from ..messages import Command, Odometry, Stop
from ..ros_decode import RosDecoder, TopicMap
from .keys import HEARTBEAT, LEASE, SENSOR_TOPICS, STATUS, check_namespace, key, zenoh_config

log = logging.getLogger(__name__)

# compressed streams are decoded as if on the raw topic: one decoder pairs them either way
_AS_TOPIC = {rm.TOPIC_COLOR_COMPRESSED: rm.TOPIC_COLOR, rm.TOPIC_DEPTH_COMPRESSED: rm.TOPIC_DEPTH}


class ZenohBackend(RobotBackend):
    """A robot behind ``hri robot-agent`` (see the module docstring)."""

    name = "zenoh"

    def __init__(
        self,
        *,
        connect: str = "tcp/127.0.0.1:7447",
        namespace: str = "robot1",
        console_id: str | None = None,
        link_timeout_s: float = 1.0,
        reopen_after_s: float = 3.0,
    ) -> None:
        super().__init__()
        if not connect or "/" not in connect:
            raise BackendError(f"--connect must be an endpoint like tcp/HOST:7447, got {connect!r}")
        self.endpoint = connect
        try:
            self.namespace = check_namespace(namespace)
        except ValueError as exc:
            raise BackendError(str(exc)) from exc
        self.console_id = console_id or f"console-{uuid.uuid4().hex[:8]}"
        self.link_timeout_s = link_timeout_s
        self.reopen_after_s = reopen_after_s
        self._decoder = RosDecoder(
            TopicMap(
                color=rm.TOPIC_COLOR,
                depth=rm.TOPIC_DEPTH,
                camera_info=rm.TOPIC_CAMERA_INFO,
                scan=rm.TOPIC_SCAN,
                odom=rm.TOPIC_ODOM,
                tf=(rm.TOPIC_TF,),
                audio=rm.TOPIC_AUDIO,
                world_frame=rm.WORLD_FRAME,
            )
        )
        self._decode_lock = threading.Lock()
        self._lock = threading.Lock()
        self._session: Any = None
        self._declared: list[Any] = []
        self._connected = False
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None
        self._agent_status: dict[str, Any] = {}
        self._status_seen: float | None = None  # the agent's last status
        self._heard: float | None = None  # anything from the robot: status or a sensor sample
        self._latest_odometry: Odometry | None = None
        self._hold = False
        self.reconnects = 0
        self.received = 0
        self.decode_errors = 0
        self.link_changes = 0
        self._was_up = False

    # --- session -----------------------------------------------------------------------------

    def _open(self) -> None:
        import zenoh

        conf = zenoh_config(connect=self.endpoint, mode="client")
        conf.insert_json5("connect/timeout_ms", "0")  # open now; connect in the background
        try:
            session = zenoh.open(conf)
        except Exception:
            # older behaviour: a client refuses to open without a reachable router
            conf = zenoh_config(connect=self.endpoint, mode="peer")
            session = zenoh.open(conf)
        declared = [session.declare_subscriber(key(self.namespace, STATUS), self._on_status)]
        for topic, msgtype in SENSOR_TOPICS.items():
            declared.append(
                session.declare_subscriber(key(self.namespace, topic), self._sensor_handler(topic, msgtype))
            )
        with self._lock:
            self._session, self._declared = session, declared

    def _close_session(self) -> None:
        with self._lock:
            session, declared = self._session, self._declared
            self._session, self._declared = None, []
        for item in declared:
            with contextlib.suppress(Exception):
                item.undeclare()
        if session is not None:
            try:
                session.close()
            except Exception:
                log.debug("closing the zenoh session failed", exc_info=True)

    def connect(self) -> None:
        if self._connected:
            return
        try:
            self._open()
        except Exception as exc:
            raise BackendError(f"cannot open a Zenoh session to {self.endpoint}: {exc}") from exc
        self._connected = True
        self._stop.clear()
        self._thread = threading.Thread(target=self._keepalive, name="zenoh-link", daemon=True)
        self._thread.start()
        log.info("zenoh link %s to %s namespace %s", self.console_id, self.endpoint, self.namespace)

    def disconnect(self) -> None:
        if not self._connected:
            return
        with contextlib.suppress(Exception):
            self.release_control()
        self._stop.set()
        if self._thread is not None:
            self._thread.join(timeout=2.0)
        self._close_session()
        self._connected = False

    @property
    def is_connected(self) -> bool:
        return self._connected and self.link_up

    @property
    def link_up(self) -> bool:
        """Heard from the robot within ``link_timeout_s``: the agent's status, or any sensor
        sample (a ROS 2 robot behind zenoh-bridge-ros2dds has no agent, only its topics)."""
        heard = self._heard
        return heard is not None and time.monotonic() - heard < self.link_timeout_s

    @property
    def agent_up(self) -> bool:
        seen = self._status_seen
        return seen is not None and time.monotonic() - seen < self.link_timeout_s

    @property
    def latest_odometry(self) -> Odometry | None:
        return self._latest_odometry

    def _keepalive(self) -> None:
        """Heartbeat at 10 Hz; reopen the session when the link stays down."""
        down_since: float | None = None
        while not self._stop.wait(0.1):
            up = self.link_up
            if up != self._was_up:
                self.link_changes += 1
                log.warning("robot link %s", "up" if up else "DOWN")
                self._was_up = up
            now = time.monotonic()
            if up:
                down_since = None
            else:
                down_since = down_since or now
                if now - down_since > self.reopen_after_s:
                    log.info("reopening the zenoh session to %s", self.endpoint)
                    self._close_session()
                    try:
                        self._open()
                        self.reconnects += 1
                    except Exception as exc:
                        log.warning("reconnect to %s failed: %s", self.endpoint, exc)
                    down_since = time.monotonic()
            self._put_json(
                key(self.namespace, HEARTBEAT) + "/" + self.console_id,
                {"console": self.console_id, "hold": self._hold},
            )

    def _put_json(self, key_expr: str, body: dict[str, Any]) -> None:
        session = self._session
        if session is None:
            return
        try:
            session.put(key_expr, json.dumps(body))
        except Exception as exc:
            log.debug("put %s failed: %s", key_expr, exc)

    # --- receiving -------------------------------------------------------------------------

    def _on_status(self, sample: Any) -> None:
        try:
            self._agent_status = json.loads(sample.payload.to_bytes())
            self._status_seen = self._heard = time.monotonic()
        except Exception as exc:
            log.warning("bad agent status: %s", exc)

    def _sensor_handler(self, topic: str, msgtype: str) -> Any:
        as_topic = _AS_TOPIC.get(topic, topic)

        def handle(sample: Any) -> None:
            self._heard = time.monotonic()
            try:
                msg = rm.deserialize(sample.payload.to_bytes(), msgtype)
                with self._decode_lock:
                    observations = self._decoder.decode(as_topic, msgtype, msg, log_time_s=time.time())
            except Exception as exc:  # a bad message is dropped, the link goes on
                self.decode_errors += 1
                if self.decode_errors <= 3 or self.decode_errors % 100 == 0:
                    log.warning("cannot decode %s from the robot: %s", topic, exc)
                return
            self.received += 1
            for obs in observations:
                if isinstance(obs, Odometry):
                    self._latest_odometry = obs
                self._publish(obs)

        return handle

    # --- commands and the lease ------------------------------------------------------------------

    def holder(self) -> str | None:
        if not self.agent_up:
            return None
        holder = self._agent_status.get("holder")
        return None if holder is None else str(holder)

    def send(self, command: Command) -> Command:
        """Send ``command`` to the agent. Returns a Stop naming the holder when another console
        holds control (the agent would drop it), else the command as sent."""
        holder = self.holder()
        if holder is not None and holder != self.console_id and not isinstance(command, Stop):
            return Stop(reason=f"control is held by {holder}")
        session = self._session
        if session is None:
            return Stop(reason="robot link down")
        for message in rm.command_messages(command, time.time()):
            try:
                session.put(
                    key(self.namespace, message.topic),
                    rm.serialize(message.msg, message.msgtype),
                    attachment=self.console_id.encode(),
                )
            except Exception as exc:
                log.warning("could not send %s: %s", message.topic, exc)
                return Stop(reason=f"robot link error: {exc}")
        return command

    def _lease_request(self, action: str, timeout_s: float = 1.0) -> dict[str, Any]:
        session = self._session
        if session is None:
            return {"granted": False, "holder": None, "error": "no session"}
        body = json.dumps({"console": self.console_id, "action": action})
        try:
            for reply in session.get(key(self.namespace, LEASE), payload=body, timeout=timeout_s):
                if reply.ok is not None:
                    result: dict[str, Any] = json.loads(reply.ok.payload.to_bytes())
                    return result
        except Exception as exc:
            return {"granted": False, "holder": None, "error": str(exc)}
        return {"granted": False, "holder": None, "error": "no answer from the robot agent"}

    def acquire_control(self) -> dict[str, Any]:
        """Ask for the lease and keep it while this console runs (until released)."""
        result = self._lease_request("acquire")
        self._hold = bool(result.get("granted"))
        return result

    def release_control(self) -> dict[str, Any]:
        self._hold = False
        return self._lease_request("release", timeout_s=0.5)

    def link_status(self) -> dict[str, Any]:
        """For the console's status: link state, agent, who holds control."""
        seen = self._heard
        status = self._agent_status if self.agent_up else {}
        holder = self.holder()
        return {
            "link_up": self.link_up,
            "peer": "hri-agent" if self.agent_up else ("ros2" if self.link_up else None),
            "endpoint": self.endpoint,
            "namespace": self.namespace,
            "console_id": self.console_id,
            "agent": status.get("agent"),
            "holder": holder,
            "in_control": holder == self.console_id,
            "lease_left_s": status.get("lease_left_s"),
            "watchers": status.get("watchers", []),
            "compressed": status.get("compressed"),
            "last_seen_s": None if seen is None else round(time.monotonic() - seen, 3),
            "received": self.received,
            "decode_errors": self.decode_errors,
            "reconnects": self.reconnects,
        }
