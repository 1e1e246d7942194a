"""The robot boundary: one interface for the simulated home, replays and real robots.

A backend produces observations on its own threads and publishes them to latest-wins
subscriber queues; the console consumes them at its own pace. Commands go through
``send``, which returns the command as the backend applied it. Nobody calls a backend's
``send`` directly: the console wraps every backend in :class:`robot_io.safety.SafetyGate`.
"""

from __future__ import annotations

import importlib
from abc import ABC, abstractmethod
from typing import Any

from .messages import Command, Observation, Odometry
from .streams import Hub, LatestQueue
from .world import FloorPlan


class BackendError(RuntimeError):
    """A backend could not be created, connected or used."""


class RobotBackend(ABC):
    """A robot, real or simulated. Subclasses call ``_publish`` for every observation."""

    name: str = "backend"

    def __init__(self) -> None:
        self._hub: Hub[Observation] = Hub()

    @abstractmethod
    def connect(self) -> None:
        """Start producing observations. Raises BackendError with a reason on failure."""

    @abstractmethod
    def disconnect(self) -> None:
        """Stop the robot and release everything; safe to call twice."""

    @property
    @abstractmethod
    def is_connected(self) -> bool: ...

    @abstractmethod
    def send(self, command: Command) -> Command:
        """Execute ``command``; return what was actually applied (possibly clipped)."""

    @property
    def floor_plan(self) -> FloorPlan | None:
        """The static map when the backend knows one."""
        return None

    @property
    def goal_status(self) -> str | None:
        """The last GoTo: "idle", "active", "reached", "blocked", "unreachable"; None if the
        backend cannot tell."""
        return None

    @property
    def latest_odometry(self) -> Odometry | None:
        """The newest odometry, for status displays; None before the first one."""
        return None

    def subscribe(
        self, *, kinds: tuple[type, ...] | None = None, maxsize: int = 4
    ) -> LatestQueue[Observation]:
        """A latest-wins queue of observations, optionally only of the given message types."""
        accept = None if kinds is None else (lambda obs: isinstance(obs, kinds))
        return self._hub.subscribe(maxsize=maxsize, accept=accept)

    def unsubscribe(self, queue: LatestQueue[Observation]) -> None:
        self._hub.unsubscribe(queue)

    def _publish(self, observation: Observation) -> None:
        self._hub.publish(observation)

    def __enter__(self) -> RobotBackend:
        self.connect()
        return self

    def __exit__(self, *exc: object) -> None:
        self.disconnect()


# Explicit and lazy: importing robot_io never imports a backend's heavy dependencies.
BACKENDS: dict[str, str] = {
    "sim": "robot_io.sim:SimBackend",
    "replay": "robot_io.replay:ReplayBackend",
    "zenoh": "robot_io.zenoh:ZenohBackend",
}


def create_backend(name: str, **options: Any) -> RobotBackend:
    """Instantiate the backend registered as ``name`` with keyword ``options``."""
    try:
        target = BACKENDS[name]
    except KeyError:
        known = ", ".join(sorted(BACKENDS))
        raise BackendError(f"unknown backend {name!r}; known backends: {known}") from None
    module_name, _, class_name = target.partition(":")
    try:
        module = importlib.import_module(module_name)
    except ImportError as exc:
        raise BackendError(f"backend {name!r} needs a missing dependency: {exc}") from exc
    cls = getattr(module, class_name)
    return cls(**options)
