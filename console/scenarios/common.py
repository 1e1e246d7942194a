"""What the scenarios share: their report, their errors, and how the robot is driven and heard."""

from __future__ import annotations

import logging
import threading
import time
from collections.abc import Callable, Sequence
from dataclasses import asdict, dataclass, field
from typing import TYPE_CHECKING, Any, TypeVar

from robot_io.messages import GoTo, Stop

if TYPE_CHECKING:
    from pathlib import Path

    from robot_io.world import Place

    from ..runtime import ConsoleRuntime

log = logging.getLogger(__name__)
Part = TypeVar("Part")
Context = TypeVar("Context")
Result = TypeVar("Result", bound="Scored")


class ScenarioError(ValueError):
    """The scenario cannot run here (no ground truth, a bad task list); the message says why."""


@dataclass(kw_only=True)
class Scored:
    """One scored part of a run (a request, a visitor): what the robot said, the achievements
    and penalties it scored, and how long it took."""

    robot_said: list[str] = field(default_factory=list)
    achievements: list[str] = field(default_factory=list)
    penalties: list[str] = field(default_factory=list)
    max_achievements: int = 0
    seconds: float = 0.0
    note: str = ""

    def row(self) -> tuple[str, str]:
        """Its two columns in the report's table: what it is, and what happened."""
        raise NotImplementedError

    def summary(self) -> str:
        """ "3/3 (understood, picked up, delivered)", with the penalties after a semicolon."""
        lost = f"; penalties: {', '.join(self.penalties)}" if self.penalties else ""
        return f"{len(self.achievements)}/{self.max_achievements} ({', '.join(self.achievements) or 'nothing'}{lost})"


@dataclass
class ScenarioReport:
    """The whole run: one scored part per request or visitor, and the totals."""

    name: str
    spoken: bool
    columns: tuple[str, str] = ("request", "heard")
    tasks: list[Any] = field(default_factory=list)
    state: str = "running"  # running | done | failed | cancelled
    error: str | None = None
    seconds: float = 0.0
    setup: dict[str, Any] = field(default_factory=dict)
    """How the run was set up, where it differs by more than its tasks: what the robot knew the
    objects from ("knowledge"), what was moved before it began ("moved": thing -> furniture)."""

    @property
    def achievements(self) -> int:
        return sum(len(t.achievements) for t in self.tasks)

    @property
    def max_achievements(self) -> int:
        return sum(t.max_achievements for t in self.tasks)

    @property
    def penalties(self) -> int:
        return sum(len(t.penalties) for t in self.tasks)

    def to_dict(self) -> dict[str, Any]:
        return {
            "name": self.name,
            "state": self.state,
            "spoken": self.spoken,
            "achievements": self.achievements,
            "max_achievements": self.max_achievements,
            "penalties": self.penalties,
            "seconds": round(self.seconds, 1),
            "error": self.error,
            "setup": dict(self.setup),
            "tasks": [asdict(t) | {"seconds": round(t.seconds, 1)} for t in self.tasks],
        }

    def table(self) -> str:
        """The report as a plain-text table (what `hri scenario ...` prints)."""
        first, second = self.columns
        lines = [f"{key}: {_setup_text(value)}" for key, value in self.setup.items()]
        lines.append(f"{first:<34} {second:<34} {'score':>5}  achievements / penalties")
        for t in self.tasks:
            label, detail = t.row()
            got = ", ".join(t.achievements) or "-"
            lost = "; penalties: " + ", ".join(t.penalties) if t.penalties else ""
            note = f" ({t.note})" if t.note else ""
            score = f"{len(t.achievements)}/{t.max_achievements}"
            lines.append(f"{label[:34]:<34} {detail[:34]:<34} {score:<5}  {got}{lost}{note}")
        lines.append(
            f"{self.name}: {self.achievements} of {self.max_achievements} achievements, "
            f"{self.penalties} penalties, {self.seconds:.0f} s ({self.state})"
        )
        return "\n".join(lines)


def _setup_text(value: Any) -> str:
    if isinstance(value, dict):
        return ", ".join(f"{k} -> {v}" for k, v in value.items()) or "none"
    return str(value)


def words(text: str) -> str:
    """`text` lower-cased, letters and digits only, padded with spaces (for whole-word search)."""
    return " " + " ".join("".join(c if c.isalnum() else " " for c in text.lower()).split()) + " "


def names(text: str, name: str) -> bool:
    """Whether `text` says `name` as whole words ("the kitchen counter" names "kitchen counter")."""
    return words(name) in words(text)


def drive_to(runtime: ConsoleRuntime, place: Place, timeout_s: float, cancel: threading.Event) -> bool:
    """GoTo `place` through the safety gate and wait: True once reached; False when the way is
    blocked, the time is up or `cancel` is set (the base is then stopped)."""
    backend = runtime.backend
    applied = runtime.send(GoTo(x_m=place.x_m, y_m=place.y_m, yaw_rad=place.yaw_rad), source="executor")
    if applied.applied is None or isinstance(applied.applied, Stop):
        return False
    deadline = time.monotonic() + timeout_s
    time.sleep(0.05)
    while time.monotonic() < deadline and not cancel.is_set():
        if runtime.gate.estop_engaged:
            return False
        status = backend.goal_status
        if status == "reached":
            return True
        if status in ("blocked", "unreachable"):
            return False
        time.sleep(0.05)
    why = "cancelled" if cancel.is_set() else f"could not reach the {place.name} in time"
    runtime.send(Stop(reason=f"scenario: {why}"), source="executor")
    return False


def read_json_list(path: Path, what: str) -> list[Any]:
    """The non-empty JSON list in file `path` (of `what`: "tasks", "visitors")."""
    import json

    try:
        data = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, ValueError) as exc:
        raise ScenarioError(f"{path}: cannot read the list of {what} ({exc})") from None
    if not isinstance(data, list) or not data:
        raise ScenarioError(f"{path}: expected a non-empty JSON list of {what}")
    return data


def place_named(runtime: ConsoleRuntime, name: str) -> Place:
    plan = runtime.backend.floor_plan
    found = next((p for p in plan.places if p.name == name), None) if plan is not None else None
    if found is None:
        raise ScenarioError(f"the home has no {name!r} place")
    return found


def run_scored(
    report: ScenarioReport,
    runtime: ConsoleRuntime,
    parts: Sequence[Part],
    setup: Callable[[], Context],
    score: Callable[[Part, Context], Result],
    *,
    title: str,
    label: Callable[[Part], str],
    cancel: threading.Event,
    progress: Callable[[Result], None] | None = None,
) -> ScenarioReport:
    """The loop every scenario runs: `setup` once, then `score` each part in turn into `report`,
    with an event per part and `progress` told of each result, until done, `cancel` is set or
    the emergency stop is engaged.
    Never raises: what went wrong is the report's ``error`` (the console stays up)."""
    start = time.monotonic()
    try:
        context = setup()
        for part in parts:
            if cancel.is_set():
                report.state = "cancelled"
                break
            if runtime.gate.estop_engaged:  # nothing more is asked of a robot that was stopped
                report.state, report.error = "failed", "the emergency stop is engaged"
                break
            result = score(part, context)
            report.tasks.append(result)
            lost = f", penalties: {', '.join(result.penalties)}" if result.penalties else ""
            runtime.events.add(
                "scenario",
                f"{title}: {label(part)}: {len(result.achievements)}/{result.max_achievements}{lost}",
            )
            if progress is not None:
                progress(result)
        else:  # a cancel during the last part ends the loop too
            report.state = "cancelled" if cancel.is_set() else "done"
    except Exception as exc:
        log.exception("scenario failed")
        report.state, report.error = "failed", str(exc)
    report.seconds = time.monotonic() - start
    return report
