"""Record a running backend: every observation and every command the robot receives.

:class:`RecordingBackend` wraps any backend. It forwards everything to it, so the console
and the safety gate use it like the backend itself, and hands a copy of each observation and
each applied command to its sinks on a writer thread: :class:`McapSink` (ROS 2 messages in
MCAP, see :mod:`robot_io.ros_msgs`) and :class:`robot_io.recording.rerun_log.RerunSink`.
Recording never slows the robot: observations queue in a bounded latest-wins queue, and a
failing sink logs and is dropped, the robot goes on.
"""

from __future__ import annotations

import logging
import threading
import time
from pathlib import Path
from typing import Any, Protocol

from .. import ros_msgs as rm
from ..backend import RobotBackend
from ..messages import Command, Observation, Odometry, RgbdFrame
from ..streams import LatestQueue
from ..world import FloorPlan
from .mcap_io import McapConfig, McapWriter
from .perception import (
    MAP_OBJECTS_SCHEMA,
    MAP_OBJECTS_TOPIC,
    PEOPLE_SCHEMA,
    PEOPLE_TOPIC,
    SCENE_SCHEMA,
    SCENE_TOPIC,
    PerceptionSnapshot,
    marker_array,
)

log = logging.getLogger(__name__)

SCENE_LABEL_TOPIC = "/hri/scene_label"
PERCEPTION_TOPIC_PREFIX = "/hri/perception/"

SCENE_LABEL_SCHEMA: dict[str, Any] = {
    "title": "hri.SceneLabel",
    "description": "The room (scene class) of a camera frame and where the label came from.",
    "type": "object",
    "properties": {
        "stamp_s": {"type": "number", "description": "seconds since the epoch"},
        "room": {"type": "string"},
        "source": {"type": "string", "enum": ["ground_truth", "classifier"]},
        "confidence": {"type": ["number", "null"]},
    },
    "required": ["stamp_s", "room", "source"],
}

PERCEPTION_SCHEMA: dict[str, Any] = {
    "title": "hri.PerceptionStatus",
    "description": "The status a console perception feature reports (people tracks, map objects, ...).",
    "type": "object",
    "properties": {
        "stamp_s": {"type": "number", "description": "seconds since the epoch"},
        "feature": {"type": "string"},
        "status": {"type": "object"},
    },
    "required": ["stamp_s", "feature", "status"],
}


class Sink(Protocol):
    def observation(self, observation: Observation) -> None: ...
    def command(self, command: Command, stamp_s: float) -> None: ...
    def perception(self, feature: str, status: dict[str, Any], stamp_s: float) -> None: ...
    def snapshot(self, snapshot: PerceptionSnapshot) -> None: ...
    def close(self) -> None: ...


class McapSink:
    """ROS 2 messages into an MCAP file (chunked, compressed, schemas embedded)."""

    def __init__(self, path: str | Path, *, config: McapConfig | None = None) -> None:
        self.writer = McapWriter(path, config=config)

    def observation(self, observation: Observation) -> None:
        for message in rm.observation_messages(observation):
            self.writer.write_ros(message)
        if isinstance(observation, RgbdFrame) and observation.ground_truth is not None:
            payload = {
                "stamp_s": observation.stamp_s,
                "room": observation.ground_truth.room,
                "source": "ground_truth",
                "confidence": None,
            }
            self.writer.write_json(
                SCENE_LABEL_TOPIC, "hri.SceneLabel", SCENE_LABEL_SCHEMA, observation.stamp_s, payload
            )

    def command(self, command: Command, stamp_s: float) -> None:
        for message in rm.command_messages(command, stamp_s):
            self.writer.write_ros(message)

    def perception(self, feature: str, status: dict[str, Any], stamp_s: float) -> None:
        payload = {"stamp_s": stamp_s, "feature": feature, "status": status}
        self.writer.write_json(
            PERCEPTION_TOPIC_PREFIX + feature, "hri.PerceptionStatus", PERCEPTION_SCHEMA, stamp_s, payload
        )

    def snapshot(self, snapshot: PerceptionSnapshot) -> None:
        """The typed perception channels (see :mod:`robot_io.recording.perception`)."""
        t = snapshot.stamp_s
        if snapshot.scene_probabilities is not None:
            self.writer.write_json(SCENE_TOPIC, "hri.SceneEstimate", SCENE_SCHEMA, t, snapshot.scene_json())
        if snapshot.objects is not None:
            self.writer.write_json(
                MAP_OBJECTS_TOPIC, "hri.MapObjects", MAP_OBJECTS_SCHEMA, t, snapshot.objects_json()
            )
        if snapshot.people is not None:
            self.writer.write_json(PEOPLE_TOPIC, "hri.PeopleTracks", PEOPLE_SCHEMA, t, snapshot.people_json())
        if snapshot.objects is not None or snapshot.people is not None:
            self.writer.write_ros(marker_array(snapshot))

    def close(self) -> None:
        self.writer.close()


class RecordingBackend(RobotBackend):
    """A backend that records what passes through it (see the module docstring)."""

    def __init__(self, inner: RobotBackend, sinks: list[Sink], *, queue_size: int = 512) -> None:
        super().__init__()
        self.inner = inner
        self.name = inner.name
        self.sinks = list(sinks)
        self._queue = inner.subscribe(maxsize=queue_size)
        self._commands: LatestQueue[tuple[Command, float]] = LatestQueue(queue_size)
        self._running = threading.Event()
        self._thread: threading.Thread | None = None
        self.recorded = 0
        self.errors = 0

    # Subscribers talk to the inner backend's hub directly: no extra hop for live data.
    def subscribe(
        self, *, kinds: tuple[type, ...] | None = None, maxsize: int = 4
    ) -> LatestQueue[Observation]:
        return self.inner.subscribe(kinds=kinds, maxsize=maxsize)

    def unsubscribe(self, queue: LatestQueue[Observation]) -> None:
        self.inner.unsubscribe(queue)

    def __getattr__(self, name: str) -> Any:
        # Backend-specific extras (sim objects, replay controls) stay reachable.
        if name == "inner":
            raise AttributeError(name)
        return getattr(self.inner, name)

    def connect(self) -> None:
        self._running.set()
        self._thread = threading.Thread(target=self._loop, name="recorder", daemon=True)
        self._thread.start()
        self.inner.connect()

    def disconnect(self) -> None:
        self.inner.disconnect()
        self._running.clear()
        if self._thread is not None:
            self._thread.join(timeout=5.0)
            self._thread = None
        self._drain()
        for sink in self.sinks:
            try:
                sink.close()
            except Exception:
                log.exception("closing recording sink %s failed", type(sink).__name__)
        self.sinks = []

    @property
    def is_connected(self) -> bool:
        return self.inner.is_connected

    @property
    def floor_plan(self) -> FloorPlan | None:
        return self.inner.floor_plan

    @property
    def latest_odometry(self) -> Odometry | None:
        return self.inner.latest_odometry

    @property
    def goal_status(self) -> str | None:
        return getattr(self.inner, "goal_status", None)

    def send(self, command: Command) -> Command:
        applied = self.inner.send(command)
        self._commands.put((applied, time.time()))
        return applied

    def record_perception(
        self, feature: str, status: dict[str, Any], *, stamp_s: float | None = None
    ) -> None:
        """Write a perception feature's status (a JSON-able dict) into the recording."""
        self._each(lambda sink: sink.perception(feature, status, time.time() if stamp_s is None else stamp_s))

    def record_snapshot(self, snapshot: PerceptionSnapshot) -> None:
        """Write what perception knows now (scene, map objects, people) as typed messages."""
        self._each(lambda sink: sink.snapshot(snapshot))

    def _each(self, action: Any) -> None:
        for sink in list(self.sinks):
            try:
                action(sink)
            except Exception as exc:  # a failing sink must never stop the robot
                self.errors += 1
                if self.errors <= 3 or self.errors % 100 == 0:
                    log.warning("recording to %s failed: %s", type(sink).__name__, exc)

    def _drain(self) -> None:
        while (item := self._commands.get(timeout_s=0)) is not None:
            command, stamp_s = item
            self._each(lambda sink, c=command, t=stamp_s: sink.command(c, t))
        while (obs := self._queue.get(timeout_s=0)) is not None:
            self._each(lambda sink, o=obs: sink.observation(o))
            self.recorded += 1

    def _loop(self) -> None:
        while self._running.is_set():
            observation = self._queue.get(timeout_s=0.05)
            while (item := self._commands.get(timeout_s=0)) is not None:
                command, stamp_s = item
                self._each(lambda sink, c=command, t=stamp_s: sink.command(c, t))
            if observation is not None:
                self._each(lambda sink, o=observation: sink.observation(o))
                self.recorded += 1

    @property
    def dropped(self) -> int:
        return self._queue.dropped


def recording_backend(
    inner: RobotBackend,
    *,
    mcap_path: str | Path | None = None,
    rerun_path: str | Path | None = None,
    mcap_config: McapConfig | None = None,
) -> RobotBackend:
    """``inner`` wrapped to record into the given files; ``inner`` itself when none is given."""
    sinks: list[Sink] = []
    if mcap_path is not None:
        sinks.append(McapSink(mcap_path, config=mcap_config))
    if rerun_path is not None:
        from .rerun_log import RerunSink

        sinks.append(RerunSink(rerun_path))
    return RecordingBackend(inner, sinks) if sinks else inner
