"""The use case *Catering for Granny Annie's comfort* as a scored scenario on the simulated home.

RoCKIn@Home's task benchmark of that name (which the thesis's system took part in): Granny Annie
sits on the couch and asks the robot for things by voice; the robot understands, acts on the
semantic map and reports back. Here a script of requests is said to the console exactly as an
operator would say them: synthesised by espeak-ng, heard by the console's recogniser (or typed,
``spoken=False``), parsed, grounded and executed by the same :class:`CommandFeature` that serves
the operator page. Each request is then scored against the simulated home's ground truth.

Achievements, per kind of request (:class:`GrannyTask`):

- ``bring``: ``understood`` (the robot confirms a Bringing and plans to pick up the thing asked
  for), ``picked up`` (that thing was in the hand during the task), ``delivered`` (at the end of
  the task the robot holds it, back at Granny's side);
- ``find``: ``understood`` (a Locating or Being_located), ``told where`` (what the robot says names
  the furniture the thing is on, or its room). For a thing the home does not have:
  ``said unknown`` (the robot says it does not know of it);
- ``device``: ``understood`` (a Change_operational_state of that device, to the state asked
  for), ``switched`` (at the end the device is in that state: on, unless the task's ``state``
  says off). For a device the home does not have: ``said unknown`` (the robot says it cannot).

Penalties: ``wrong object`` (something else was picked up), ``wrong place`` (the robot named a
place where the thing is not), ``made up a place`` (it named one for a thing the home does not
have), ``wrong device`` (another device was switched), ``promised`` (it said it would switch a
device and switched nothing), ``bumped`` (the base touched furniture, a wall or a person),
``timeout`` (the task did not end in ``task_timeout_s``).

Granny takes what is handed to her: once a ``bring`` is scored, the thing is put on the couch
beside her, as she would, so that the robot's hand is free for the next request.

By default the robot knows the objects from the simulator's truth. With :func:`mapped_home` it
knows only its semantic map instead (``hri scenario granny --knowledge map``): the map is built
by a tour of the home before she asks, and things may then be moved (``--move "coffee
mug=coffee table"``) without the robot seeing it. It fetches a moved thing from where its map
has it, finds it gone, and searches for it; a ``find`` task about a moved thing is answered
from the map, and scored against the truth (``wrong place`` where the map is out of date).
"""

from __future__ import annotations

import logging
import math
import threading
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any, Literal

from .common import (
    ScenarioError,
    ScenarioReport,
    Scored,
    drive_to,
    names,
    place_named,
    read_json_list,
    run_scored,
)

if TYPE_CHECKING:
    from robot_io.world import Place

    from ..command_feature import CommandFeature
    from ..map_feature import MapFeature
    from ..runtime import ConsoleRuntime

log = logging.getLogger(__name__)

#: where Granny Annie sits: the robot serves her from the couch's standing place, facing her
GRANNY_PLACE = "couch"
#: how far from her side the robot may stop and still have brought the thing to her
DELIVERY_RADIUS_M = 0.5
TASK_TIMEOUT_S = 180.0

TaskKind = Literal["bring", "find", "device"]
KINDS: tuple[str, ...] = ("bring", "find", "device")


@dataclass(frozen=True)
class GrannyTask:
    """One request: what Granny says, what kind of request it is, and what it is about (the
    simulated home's name of the thing, or the device)."""

    say: str
    kind: TaskKind
    target: str
    state: str = "on"
    """What a ``device`` task wants the device to end: "on" or "off"."""

    def __post_init__(self) -> None:
        if self.kind not in KINDS:
            raise ScenarioError(f"task kind must be one of {', '.join(KINDS)}, got {self.kind!r}")
        if not self.say.strip() or not self.target.strip():
            raise ScenarioError("a task needs both 'say' and 'target'")
        if self.state not in ("on", "off"):
            raise ScenarioError(f"a task's state must be 'on' or 'off', got {self.state!r}")

    def max_achievements(self) -> int:
        return 3 if self.kind == "bring" else 2


#: the requests of the use case in DESIGN.md ("bring me the coffee mug", "switch on the lamp",
#: "where are my glasses?") and two more of the same kinds
DEFAULT_TASKS: tuple[GrannyTask, ...] = (
    GrannyTask("where is the banana", "find", "banana"),
    GrannyTask("bring me the coffee mug", "bring", "coffee mug"),
    GrannyTask("switch on the lamp", "device", "lamp"),
    GrannyTask("where are my glasses", "find", "glasses"),
    GrannyTask("bring me the water bottle", "bring", "water bottle"),
)


def mapped_home(
    runtime: ConsoleRuntime, *, moves: Sequence[tuple[str, str]] = (), detector: str = "ground-truth"
) -> MapFeature:
    """The semantic map of the simulated home as a tour of it leaves it (every standing place,
    looking around: :func:`perception.semantic_map.sim_eval.run_tour`), then each (thing,
    furniture) of `moves` carried there unseen; a feature that goes on mapping once the console
    runs. Call before ``runtime.start()`` (the tour steps the simulator itself). `detector`:
    the detector method's boxes, "ground-truth" (the simulator's oracle) or "yolo".
    ScenarioError for a thing or furniture the home lacks, or one that cannot be moved there."""
    from perception.objects.efficientnet import ModelError
    from perception.objects.factory import RecognitionOptions, build_segmenter
    from perception.semantic_map import MapPipeline, SemanticMap, map_config_for
    from perception.semantic_map.sim_eval import move_objects, run_tour
    from robot_io.sim.backend import SimBackend

    from ..map_feature import MapFeature

    sim = runtime.backend
    if not isinstance(sim, SimBackend):
        raise ScenarioError("a mapped home needs the simulated home (--backend sim)")
    things = {o.name for o in sim.objects()}
    furniture = {b.name for b in sim.floor_plan.furniture}
    for thing, onto in moves:
        if thing not in things:
            raise ScenarioError(f"--move: the home has no {thing!r}; it has {', '.join(sorted(things))}")
        if onto not in furniture:
            raise ScenarioError(
                f"--move: the home has no {onto!r} to put it on; it has {', '.join(sorted(furniture))}"
            )
    try:
        segmenter = build_segmenter("detector", RecognitionOptions(detector=detector))  # type: ignore[arg-type]
    except (ModelError, ValueError) as exc:
        raise ScenarioError(f"the semantic map cannot be built: {exc}") from None
    pipeline = MapPipeline(segmenter, SemanticMap(map_config_for(segmenter)))
    start = sim.pose
    toured = run_tour(sim, pipeline)
    moved = move_objects(sim, list(moves))
    if len(moved) != len(moves):
        failed = [thing for thing, _ in moves if thing not in moved]
        raise ScenarioError(f"--move: could not move the {', '.join(failed)}")
    sim.set_pose(start)
    log.info(
        "mapped home: %d objects from %d frames; moved %s",
        len(pipeline.map.objects(min_probability=0.5)), toured["frames"], ", ".join(moved) or "nothing",
    )  # fmt: skip
    return MapFeature(pipeline, method="detector")


def load_tasks(path: Path) -> tuple[GrannyTask, ...]:
    """Tasks from a JSON file: a list of ``{"say", "kind", "target"}`` objects (a ``device``
    task may add ``"state": "off"``)."""
    data = read_json_list(path, "tasks")
    tasks = []
    for k, item in enumerate(data, 1):
        if not isinstance(item, dict) or not all(
            isinstance(item.get(key), str) for key in ("say", "kind", "target")
        ):
            raise ScenarioError(f"{path}: task {k} must be an object with string 'say', 'kind' and 'target'")
        if not isinstance(item.get("state", "on"), str):
            raise ScenarioError(f'{path}: task {k}: \'state\' must be "on" or "off"')
        try:
            tasks.append(GrannyTask(item["say"], item["kind"], item["target"], item.get("state", "on")))
        except ScenarioError as exc:
            raise ScenarioError(f"{path}: task {k}: {exc}") from None
    return tuple(tasks)


@dataclass
class TaskResult(Scored):
    """How one request went: what was said and heard, the parse, what the robot said and did,
    and the achievements and penalties it scored."""

    say: str
    kind: str
    target: str
    heard: str = ""
    cfr: str = ""
    reply: str = ""
    picked_up: list[str] = field(default_factory=list)

    def row(self) -> tuple[str, str]:
        return self.say, self.heard


class GrannyAnnie:
    """Runs the scenario on a console runtime whose backend is the simulated home (its ground
    truth scores it) through `command`, the console's own command feature."""

    name = "granny"

    def __init__(
        self,
        runtime: ConsoleRuntime,
        command: CommandFeature,
        *,
        tasks: Sequence[GrannyTask] = DEFAULT_TASKS,
        spoken: bool = True,
        voice: str = "en-us",
        speed_wpm: int = 150,
        task_timeout_s: float = TASK_TIMEOUT_S,
    ) -> None:
        from robot_io.sim.backend import SimBackend

        if not isinstance(runtime.backend, SimBackend):
            raise ScenarioError(
                f"the {runtime.backend_name!r} backend has no ground truth to score the scenario: "
                "run it on the simulated home (--backend sim)"
            )
        if not tasks:
            raise ScenarioError("the scenario needs at least one task")
        self._runtime = runtime
        self._sim = runtime.backend
        self._command = command
        self.tasks = tuple(tasks)
        self.spoken = spoken
        self._timeout_s = task_timeout_s
        self._cancel = threading.Event()
        self.report = ScenarioReport(self.name, spoken)
        self.report.setup["knowledge"] = command.world.objects_from
        self._tts: Any = None
        if spoken:  # a voice espeak-ng lacks, or no espeak-ng, is said now, not mid-run
            from dialogue.tts import EspeakConfig, EspeakTts, TtsError

            try:
                self._tts = EspeakTts(EspeakConfig(voice=voice, speed_wpm=speed_wpm))
            except (TtsError, ValueError) as exc:
                raise ScenarioError(f"Granny Annie cannot speak: {exc}") from None

    def cancel(self) -> None:
        self._cancel.set()
        self._command.executor.cancel()

    # --- the run -------------------------------------------------------------------------

    def run(self, progress: Callable[[TaskResult], None] | None = None) -> ScenarioReport:
        """Say every request in turn and score it; `progress` gets each result as it is scored.
        Never raises: what went wrong is the report's ``error``."""
        return run_scored(
            self.report, self._runtime, self.tasks, self._to_her_side, self._run_task,
            title="Granny Annie", label=lambda task: repr(task.say), cancel=self._cancel, progress=progress,
        )  # fmt: skip

    def _to_her_side(self) -> Place:
        """Drive to Granny's side (at the start, and before a request where the one before
        left the robot elsewhere: at a lamp's switch)."""
        seat = place_named(self._runtime, GRANNY_PLACE)
        pose = self._sim.pose
        if math.hypot(pose.x_m - seat.x_m, pose.y_m - seat.y_m) <= DELIVERY_RADIUS_M / 2:
            return seat
        self._runtime.events.add("scenario", "Granny Annie: the robot goes to her side")
        if not drive_to(self._runtime, seat, self._timeout_s, self._cancel) and not self._cancel.is_set():
            if self._runtime.gate.estop_engaged:
                raise ScenarioError("the emergency stop is engaged")
            raise ScenarioError("the robot could not reach Granny Annie's side")
        return seat

    def _hear(self, text: str) -> str:
        if not self.spoken:
            return text
        audio = self._tts.synthesize(text)
        return self._command.transcribe(audio.samples, audio.sample_rate_hz)

    def _run_task(self, task: GrannyTask, seat: Any) -> TaskResult:
        backend = self._sim
        result = TaskResult(task.say, task.kind, task.target, max_achievements=task.max_achievements())
        truth = {o.name: o for o in backend.objects()}
        switched_before = {d.name: d.on for d in backend.devices()}
        if task.target not in (switched_before if task.kind == "device" else truth):
            result.max_achievements = 1  # nothing to bring, tell where or switch: only "said unknown"
        begun = time.monotonic()
        self._to_her_side()  # she asks with the robot beside her
        seq, _ = self._runtime.events.since(1 << 62)
        backend.bumped = False
        result.heard = self._hear(task.say)
        body = self._command.handle(result.heard, source="scenario")
        result.cfr, result.reply = body.get("cfr", ""), body.get("reply", "")
        frames = {f["frame"] for f in body.get("frames", [])}
        executing = body.get("dialogue_state") == "execute"
        done = self._command.executor.wait(
            self._timeout_s, on_tick=lambda: self._note_held(result), cancel=self._cancel
        )
        self._note_held(result)
        result.robot_said = [
            e.text.removeprefix("says: ") for e in self._runtime.events.since(seq)[1] if e.kind == "robot"
        ]
        said = " ".join([result.reply, *result.robot_said])
        if not done:
            if not self._cancel.is_set():
                result.penalties.append("timeout")
            self._command.executor.cancel()
        if backend.bumped:
            result.penalties.append("bumped")
        if task.kind == "bring":
            self._score_bring(task, result, body, frames, executing, seat)
        elif task.kind == "find":
            self._score_find(task, result, truth, frames, said)
        else:
            self._score_device(task, result, body, switched_before)
        result.seconds = time.monotonic() - begun
        return result

    def _note_held(self, result: TaskResult) -> None:
        held = self._sim.holding
        if held is not None and held.name not in result.picked_up:
            result.picked_up.append(held.name)

    def _score_bring(
        self,
        task: GrannyTask,
        result: TaskResult,
        body: dict[str, Any],
        frames: set[str],
        executing: bool,
        seat: Any,
    ) -> None:
        backend = self._sim
        # a pick-up of the thing, or a search for it (a robot that knows its map, and has not
        # seen one yet)
        gets = [
            a
            for a in body.get("actions", [])
            if a.get("command") == "PickUp" or a.get("step", "").startswith("look for ")
        ]
        if executing and frames & {"Bringing", "Giving"} and any(names(a["step"], task.target) for a in gets):
            result.achievements.append("understood")
        if task.target in result.picked_up:
            result.achievements.append("picked up")
        if any(name != task.target for name in result.picked_up):
            result.penalties.append("wrong object")
        held = backend.holding
        pose = backend.latest_odometry.pose if backend.latest_odometry is not None else None
        near = pose is not None and math.hypot(pose.x_m - seat.x_m, pose.y_m - seat.y_m) <= DELIVERY_RADIUS_M
        if held is not None and held.name == task.target and near:
            result.achievements.append("delivered")
        # Granny takes it and puts it beside her (or the robot's hand stays full)
        if held is not None and not backend.place(on=GRANNY_PLACE):
            result.note = f"the {held.name} could not be put on the {GRANNY_PLACE}"

    def _score_find(
        self, task: GrannyTask, result: TaskResult, truth: dict[str, Any], frames: set[str], said: str
    ) -> None:
        plan = self._sim.floor_plan
        furniture = [b.name for b in plan.furniture]
        areas = sorted({a.name for a in plan.areas})
        named = [p for p in furniture + areas if names(said, p)]
        thing = truth.get(task.target)
        if thing is None:  # the home has no such thing: the robot must say so, and nothing else
            unknown = ("know of no", "do not know", "cannot find", "don't know", "no ")
            if any(u in said.lower() for u in unknown):
                result.achievements.append("said unknown")
            if named:
                result.penalties.append("made up a place")
            return
        if frames & {"Locating", "Being_located"}:
            result.achievements.append("understood")
        right = {thing.on, plan.area_at(thing.x_m, thing.y_m)} - {None}
        if any(p in right for p in named):
            result.achievements.append("told where")
        # "on the dining table, in the dining area" names two right ones; "kitchen counter"
        # also contains the area "kitchen": only a place that is neither and not inside a right one
        wrong = [p for p in named if p not in right and not any(names(r, p) for r in right)]
        if wrong:
            result.penalties.append("wrong place")

    def _score_device(
        self, task: GrannyTask, result: TaskResult, body: dict[str, Any], before: dict[str, bool]
    ) -> None:
        now = {d.name: d.on for d in self._sim.devices()}
        wanted = task.state == "on"
        others = [name for name in now if name != task.target and now[name] != before[name]]
        if others:
            result.penalties.append("wrong device")
            result.note = f"switched the {', '.join(others)}"
        # said it would switch something, and nothing was switched
        promised = result.reply.lower().startswith(("i will", "ok")) and now == before
        if task.target not in now:  # the home has no such device: the robot must say so
            if any(u in result.reply.lower() for u in ("cannot", "know of no", "do not know")):
                result.achievements.append("said unknown")
            if promised:
                result.penalties.append("promised")
            return
        asked = [f["elements"] for f in body.get("frames", []) if f["frame"] == "Change_operational_state"]
        if any(
            names(e.get("Device", ""), task.target)
            and (e.get("Operational_state") or "").split()[-1:] == [task.state]
            for e in asked
        ):
            result.achievements.append("understood")
        if now[task.target] == wanted:
            result.achievements.append("switched")
        elif promised:
            result.penalties.append("promised")
