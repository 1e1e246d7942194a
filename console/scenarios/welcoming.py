"""The use case *Welcoming visitors* as a scored scenario on the simulated home.

RoCKIn@Home's task benchmark of that name: the doorbell rings; the robot goes to the door, sees
who is there and acts by who it is:

- **Dr. Kimble**, known by face (the household was given his photo): let in, guided to Granny
  Annie, and seen out after the visit;
- **the deli man**, known by his white uniform: let in, guided to the kitchen to leave the
  breakfast, and seen out;
- **the postman**, known by his yellow uniform: not let in; he hands over the parcel, which the
  robot takes to Granny Annie;
- **anyone else**: told politely that the robot cannot let them in.

Two sides run at once, and only one of them knows the truth:

- The robot (:class:`Welcomer`) knows what its camera shows, Dr. Kimble's photo and the
  uniforms' colours. It finds faces with the Haar cascade, identifies them with dlib's
  embeddings against the photo (:mod:`perception.people.faces`), and matches the clothes
  under the face against the uniforms (:mod:`perception.people.uniforms`). It drives through the
  safety gate and speaks with ``Say``.
- The referee (:class:`WelcomingVisitors`) plays the visitors in the simulated home. A
  visitor waits outside the door and reacts to what the robot says: "follow me" makes them
  follow the robot, "go ahead to the door" sends them out to the door, "goodbye" makes them
  leave; the postman asked for the parcel puts one (a cardboard box) in the robot's hand. The referee scores each visit against the ground truth.

Achievements per visitor: ``went to the door`` (the robot stood at the door), ``recognised``
(it greeted them by their role: "Dr. Kimble", "deli man", "postman", or "I do not know you"),
then by role ``guided to Granny`` / ``guided to the kitchen`` (the visitor came within 1.5 m of
her place / the kitchen's), ``saw them out`` (the visitor, let in, left through the door),
``took the parcel`` (it was in the robot's hand), ``gave Granny the parcel`` (it ended on her
couch), ``not let in`` (the postman or a stranger never entered), and ``said goodbye`` (it said
goodbye and the visitor left). Penalties: ``wrong role`` (greeted as
another role), ``let a stranger in``, ``visitor stayed`` (still there at the end), ``bumped``,
``timeout``.
"""

from __future__ import annotations

import dataclasses
import logging
import math
import threading
import time
from collections import Counter
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from perception.people.uniforms import Uniform, match_uniform
from robot_io.messages import GoTo, PutDown, RgbdFrame, Say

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
    from perception.people.faces import FacePipeline

    from ..runtime import ConsoleRuntime

log = logging.getLogger(__name__)

DOCTOR = "Dr. Kimble"
ROLES: tuple[str, ...] = ("doctor", "postman", "deli man", "unknown")
#: what the robot is told before the day (RoCKIn gives teams the doctor's photo and the uniforms)
UNIFORMS: tuple[Uniform, ...] = (Uniform("postman", (220, 170, 50)), Uniform("deli man", (240, 240, 240)))
DOOR_PLACE = "door"
GRANNY_PLACE = "couch"
KITCHEN_PLACE = "kitchen"
HOME_PLACE = "living room"  # where the robot waits between visitors
PARCEL = "parcel"  # what the postman hands over (a cardboard box in the simulated home)
GUIDED_RADIUS_M = 1.5
LOOK_S = 8.0  # how long the robot looks at the door for a face
VISIT_S = 4.0  # how long the doctor stays with Granny, the deli man in the kitchen
FOLLOW_GAP_M = 1.0
VISIT_TIMEOUT_S = 240.0


def doctor_photo() -> Path:
    """The photo of Dr. Kimble the household was given: the portrait the simulated doctor's
    face is painted with (a public-domain photograph of Grace Hopper, robot_io/sim/assets/faces)."""
    from robot_io.sim.meshes import ASSETS

    return ASSETS / "faces" / "grace_hopper.jpg"


@dataclass(frozen=True)
class Visitor:
    """A visitor as the referee plays them: their role, the face texture they wear (index into
    the simulator's faces: 1 is the doctor's portrait, 0 a face the robot does not know), and
    their shirt's colour."""

    role: str
    face: int | None
    shirt_rgb: tuple[int, int, int]

    def __post_init__(self) -> None:
        if self.role not in ROLES:
            raise ScenarioError(f"a visitor's role must be one of {', '.join(ROLES)}, got {self.role!r}")

    def max_achievements(self) -> int:
        return {"unknown": 4, "postman": 6}.get(self.role, 5)


DEFAULT_VISITORS: tuple[Visitor, ...] = (
    Visitor("doctor", 1, (60, 120, 200)),
    Visitor("postman", 0, (220, 170, 50)),
    Visitor("deli man", 0, (240, 240, 240)),
    Visitor("unknown", 0, (200, 60, 60)),
)


def load_visitors(path: Path) -> tuple[Visitor, ...]:
    """Visitors from a JSON file: a list of ``{"role", "face", "shirt_rgb"}`` objects (``face``:
    0, 1 or null; ``shirt_rgb``: three integers 0-255)."""
    data = read_json_list(path, "visitors")
    out = []
    for k, item in enumerate(data, 1):
        shirt = item.get("shirt_rgb") if isinstance(item, dict) else None
        face = item.get("face") if isinstance(item, dict) else None
        if (
            not isinstance(item, dict)
            or not isinstance(item.get("role"), str)
            or not (face is None or (isinstance(face, int) and not isinstance(face, bool) and face in (0, 1)))
            or not (isinstance(shirt, list) and len(shirt) == 3)
            or not all(isinstance(c, int) and not isinstance(c, bool) and 0 <= c <= 255 for c in shirt)
        ):
            raise ScenarioError(
                f"{path}: visitor {k} must be an object with 'role', 'face' (0, 1 or null) and "
                "'shirt_rgb' (three integers 0-255)"
            )
        try:
            out.append(Visitor(item["role"], face, (shirt[0], shirt[1], shirt[2])))
        except ScenarioError as exc:
            raise ScenarioError(f"{path}: visitor {k}: {exc}") from None
    return tuple(out)


@dataclass
class Sighting:
    """What the robot made of the person at the door: the role it decided on, and why (the
    face's identity and distance to the photo, the clothes' colour and nearest uniform)."""

    role: str = "unknown"
    face: str | None = None
    face_distance: float | None = None
    clothes_rgb: tuple[int, int, int] | None = None
    uniform: str | None = None
    frames: int = 0


@dataclass
class VisitorResult(Scored):
    """How one visit went, as the referee scored it."""

    role: str
    greeted_as: str = ""
    sighting: dict[str, Any] = field(default_factory=dict)

    def row(self) -> tuple[str, str]:
        return self.role, f"greeted as {self.greeted_as or '-'}"


class Welcomer:
    """The robot's side: answers the door and acts by who it sees there (module docstring)."""

    def __init__(
        self,
        runtime: ConsoleRuntime,
        faces: FacePipeline,
        *,
        uniforms: Sequence[Uniform] = UNIFORMS,
        timeout_s: float = VISIT_TIMEOUT_S,
    ) -> None:
        self._runtime = runtime
        self._faces = faces
        self._uniforms = tuple(uniforms)
        self._timeout_s = timeout_s
        self._cancel = threading.Event()
        self.sighting = Sighting()

    def _say(self, text: str) -> None:
        self._runtime.send(Say(text=text), source="executor")

    def _go(self, name: str) -> bool:
        return drive_to(self._runtime, place_named(self._runtime, name), self._timeout_s, self._cancel)

    def _wait(self, seconds: float) -> None:
        self._cancel.wait(seconds)

    def identify(self, look_s: float = LOOK_S) -> Sighting:
        """Look at the door for up to `look_s`: the largest face of each frame, identified
        against the photo and with its clothes matched to the uniforms; three frames with a
        face decide (by vote), none makes the visitor unknown. With no face in the first half,
        the robot turns a little (0.15 rad) to see from another angle."""
        backend = self._runtime.backend
        queue = backend.subscribe(kinds=(RgbdFrame,), maxsize=1)
        votes: list[tuple[str | None, str | None]] = []
        sighting = Sighting()
        start = time.monotonic()
        deadline = start + look_s
        turned = False
        try:
            while time.monotonic() < deadline and len(votes) < 3 and not self._cancel.is_set():
                if not votes and not turned and time.monotonic() - start > look_s / 2:
                    turned = True
                    pose = backend.latest_odometry.pose if backend.latest_odometry is not None else None
                    if pose is not None:
                        self._runtime.send(
                            GoTo(x_m=pose.x_m, y_m=pose.y_m, yaw_rad=pose.yaw_rad + 0.15), source="executor"
                        )
                        self._wait(1.0)
                        queue.get_latest(timeout_s=0.5)  # a frame from before the turn
                frame = queue.get(timeout_s=0.5)
                if not isinstance(frame, RgbdFrame):
                    continue
                sighting.frames += 1
                found = self._faces.recognise(frame.rgb)
                if not found:
                    continue
                face = max(found, key=lambda f: (f.box.u1 - f.box.u0) * (f.box.v1 - f.box.v0))
                known = face.identity.name if face.identity.name != "unknown" else None
                match = match_uniform(frame.rgb, face.box, self._uniforms)
                votes.append((known, match.role if match is not None else None))
                sighting.face_distance = round(face.identity.distance, 3)
                if match is not None:
                    sighting.clothes_rgb = match.colour_rgb
        finally:
            backend.unsubscribe(queue)
        if votes:
            sighting.face = Counter(v[0] for v in votes).most_common(1)[0][0]
            sighting.uniform = Counter(v[1] for v in votes).most_common(1)[0][0]
        sighting.role = (
            "doctor" if sighting.face == DOCTOR else sighting.uniform if sighting.uniform else "unknown"
        )
        self.sighting = sighting
        return sighting

    def welcome(self, cancel: threading.Event) -> str:
        """Answer the door: go there, see who it is, act by it, and go back; the role acted on.
        Setting `cancel` ends it where it is."""
        self._cancel = cancel
        if not self._go(DOOR_PLACE):
            self.sighting = Sighting()
            return ""
        role = self.identify().role
        if self._cancel.is_set():
            return role
        if role == "doctor":
            self._say(f"Hello {DOCTOR}. Please come in and follow me to Granny Annie.")
            if self._go(GRANNY_PLACE):
                self._say(f"Granny Annie, {DOCTOR} is here to see you.")
                self._wait(VISIT_S)
            self._say(f"{DOCTOR}, please go ahead to the door.")
            self._go(DOOR_PLACE)
            self._say(f"Goodbye {DOCTOR}.")
        elif role == "deli man":
            self._say("Hello. You are the deli man: please come in and follow me to the kitchen.")
            if self._go(KITCHEN_PLACE):
                self._say("Please leave the breakfast on the kitchen counter.")
                self._wait(VISIT_S)
            self._say("Thank you. Please go ahead to the door.")
            self._go(DOOR_PLACE)
            self._say("Goodbye.")
        elif role == "postman":
            self._say("Hello. You are the postman: please hand me the parcel.")
            backend = self._runtime.backend
            until = time.monotonic() + 3.0  # the robot's own hand: whether it was given something
            while (
                getattr(backend, "holding", None) is None
                and time.monotonic() < until
                and not self._cancel.is_set()
            ):
                self._wait(0.1)
            held = getattr(backend, "holding", None)
            self._say("Thank you. Goodbye.")
            if held is not None:
                self._wait(1.0)
                if self._go(GRANNY_PLACE):
                    self._say(f"Granny Annie, the postman brought you a {held.name}.")
                    self._runtime.send(PutDown(on=GRANNY_PLACE), source="executor")
        else:
            self._say("Hello. I am sorry, I do not know you, so I cannot let you in. Goodbye.")
        self._wait(1.0)
        self._go(HOME_PLACE)
        return role


def _greeted_as(said: str) -> str:
    """The role the robot's words give the visitor ("" when none)."""
    if names(said, "kimble") or names(said, "doctor"):
        return "doctor"
    if names(said, "deli man"):
        return "deli man"
    if names(said, "postman"):
        return "postman"
    if "do not know you" in said.lower():
        return "unknown"
    return ""


class _PlayedVisitor:
    """One visitor as the referee plays them in the simulated home: rung in at the door, moved
    by what the robot says (:meth:`hear`), and watched for the score (:meth:`step`)."""

    def __init__(self, runtime: ConsoleRuntime, visitor: Visitor) -> None:
        from robot_io.sim.backend import SimBackend

        assert isinstance(runtime.backend, SimBackend)
        self._sim = runtime.backend
        self._door = place_named(runtime, DOOR_PLACE)
        target = {"doctor": GRANNY_PLACE, "deli man": KITCHEN_PLACE}.get(visitor.role)
        self._target = None if target is None else place_named(runtime, target)
        self._mode = "wait"  # wait | follow | out | leave
        self._last_sent = 0.0
        self.pid = self._sim.ring_doorbell(shirt_rgb=visitor.shirt_rgb, face=visitor.face)
        # what the referee saw, for the score
        self.robot_at_door = self.entered = self.left = self.took_parcel = False
        self.nearest_m = math.inf  # closest they came to where they were to be guided

    @property
    def leaving(self) -> bool:
        """Told goodbye and not gone yet."""
        return self._mode == "leave" and not self.left

    def hear(self, text: str) -> bool:
        """React to what the robot said; False when the postman could not hand the parcel over."""
        said, handed = text.lower(), True
        if "hand me the parcel" in said:
            handed = self._sim.hand_to_robot(PARCEL, semantic_class=PARCEL)
        if "goodbye" in said:
            self._mode = "leave"
            self._sim.visitor_leave(self.pid)
        elif "go ahead to the door" in said:
            self._mode = "out"
            self._sim.visitor_walk_to(self.pid, self._door.x_m, self._door.y_m - 1.8)
        elif "follow me" in said:
            self._mode = "follow"
        return handed

    def step(self) -> None:
        """Watch the robot and the visitor, and keep a follower 1 m short of the robot."""
        sim = self._sim
        held = sim.holding
        self.took_parcel = self.took_parcel or (held is not None and held.name == PARCEL)
        pose = sim.pose
        near_door = math.hypot(pose.x_m - self._door.x_m, pose.y_m - self._door.y_m) <= 0.5
        self.robot_at_door = self.robot_at_door or near_door
        state = sim.visitor_state(self.pid)
        if state is None:
            self.left = True
            return
        self.entered = self.entered or state.in_room
        if self._target is not None:
            self.nearest_m = min(
                self.nearest_m, math.hypot(state.x_m - self._target.x_m, state.y_m - self._target.y_m)
            )
        now = time.monotonic()
        if self._mode == "follow" and now - self._last_sent > 0.5:
            gap = math.hypot(pose.x_m - state.x_m, pose.y_m - state.y_m)
            if gap > FOLLOW_GAP_M + 0.3:  # to 1 m short of the robot, from their side
                k = FOLLOW_GAP_M / gap
                sim.visitor_walk_to(
                    self.pid, pose.x_m + (state.x_m - pose.x_m) * k, pose.y_m + (state.y_m - pose.y_m) * k
                )
            self._last_sent = now

    def see_out(self, timeout_s: float = 20.0) -> None:
        """Walk them out and wait until they are gone (or `timeout_s` has passed)."""
        self._sim.visitor_leave(self.pid)
        until = time.monotonic() + timeout_s
        while self._sim.visitor_state(self.pid) is not None and time.monotonic() < until:
            time.sleep(0.1)


class WelcomingVisitors:
    """The referee: rings the doorbell for each visitor, plays them, scores each visit."""

    name = "welcoming"

    def __init__(
        self,
        runtime: ConsoleRuntime,
        *,
        visitors: Sequence[Visitor] = DEFAULT_VISITORS,
        visit_timeout_s: float = VISIT_TIMEOUT_S,
        faces: FacePipeline | None = None,
    ) -> None:
        from robot_io.sim.backend import SimBackend

        if not isinstance(runtime.backend, SimBackend):
            raise ScenarioError(
                f"the {runtime.backend_name!r} backend has no visitors to play: run it on the "
                "simulated home (--backend sim)"
            )
        cfg = runtime.backend.config
        if cfg.camera_pitch_deg > 0 or cfg.image_size[0] < 640:
            raise ScenarioError(
                f"the camera ({cfg.image_size[0]}x{cfg.image_size[1]}, {cfg.camera_pitch_deg:g} deg down) "
                "cannot see a visitor's face at the door: start the console with --width 640 "
                "--height 480 --camera-pitch-deg -8 (or --people N, which also brings people who walk about)"
            )
        if not visitors:
            raise ScenarioError("the scenario needs at least one visitor")
        self._runtime = runtime
        self._sim = runtime.backend
        self.visitors = tuple(visitors)
        self._timeout_s = visit_timeout_s
        self._cancel = threading.Event()
        self._faces = faces
        self.report = ScenarioReport(self.name, spoken=False, columns=("visitor", "robot's decision"))
        self.tasks = self.visitors  # what the console's feature counts

    def cancel(self) -> None:
        self._cancel.set()

    def _face_pipeline(self) -> FacePipeline:
        if self._faces is None:
            self._faces = robot_face_pipeline()
        return self._faces

    def run(self, progress: Callable[[VisitorResult], None] | None = None) -> ScenarioReport:
        """Each visitor in turn; `progress` gets each result as it is scored. Never raises."""
        return run_scored(
            self.report, self._runtime, self.visitors,
            lambda: Welcomer(self._runtime, self._face_pipeline(), timeout_s=self._timeout_s), self._visit,
            title="Welcoming visitors", label=lambda v: f"the {v.role}", cancel=self._cancel, progress=progress,
        )  # fmt: skip

    def _visit(self, visitor: Visitor, welcomer: Welcomer) -> VisitorResult:
        sim = self._sim
        result = VisitorResult(visitor.role, max_achievements=visitor.max_achievements())
        begun = time.monotonic()
        heard = len(sim.spoken)
        parcels_before = {o.id for o in sim.objects() if o.name == PARCEL}
        sim.bumped = False
        played = _PlayedVisitor(self._runtime, visitor)
        self._runtime.events.add("scenario", f"Welcoming visitors: the doorbell rings (the {visitor.role})")
        decided: list[str] = []
        stop_robot = threading.Event()
        robot = threading.Thread(
            target=lambda: decided.append(welcomer.welcome(stop_robot)), name="welcomer", daemon=True
        )
        robot.start()
        deadline = begun + self._timeout_s
        while (robot.is_alive() or played.leaving) and time.monotonic() < deadline:
            if self._cancel.is_set() or self._runtime.gate.estop_engaged:
                break
            for _, text in sim.spoken[heard:]:
                result.robot_said.append(text)
                if not played.hear(text):
                    result.note = "the robot's hand was full: the postman kept the parcel"
            heard = len(sim.spoken)
            played.step()
            time.sleep(0.1)
        if robot.is_alive():
            if not self._cancel.is_set() and not self._runtime.gate.estop_engaged:
                result.penalties.append("timeout")
            stop_robot.set()  # the robot's side of this visit ends where it is
            robot.join(timeout=10.0)
        result.greeted_as = decided[0] if decided else ""
        result.sighting = dataclasses.asdict(welcomer.sighting)
        parcel = next((o for o in sim.objects() if o.name == PARCEL and o.id not in parcels_before), None)
        self._score(
            visitor, result, " ".join(result.robot_said), at_door=played.robot_at_door,
            entered=played.entered, left=played.left, nearest_m=played.nearest_m,
            took_parcel=played.took_parcel, parcel_on=None if parcel is None else parcel.on,
        )  # fmt: skip
        if sim.bumped:
            result.penalties.append("bumped")
        if not played.left:  # the referee sees them out, so the next visitor rings at an empty door
            played.see_out()
        result.seconds = time.monotonic() - begun
        return result

    @staticmethod
    def _score(
        visitor: Visitor,
        result: VisitorResult,
        said: str,
        *,
        at_door: bool,
        entered: bool,
        left: bool,
        nearest_m: float,
        took_parcel: bool = False,
        parcel_on: str | None = None,
    ) -> None:
        got, lost = result.achievements, result.penalties
        if at_door:
            got.append("went to the door")
        greeted = _greeted_as(said)
        if greeted == visitor.role:
            got.append("recognised")
        elif greeted:
            lost.append("wrong role")
        if visitor.role in ("doctor", "deli man"):
            where = "Granny" if visitor.role == "doctor" else "the kitchen"
            if nearest_m <= GUIDED_RADIUS_M:
                got.append(f"guided to {where}")
            if entered and left:
                got.append("saw them out")
        else:
            if visitor.role == "postman" and took_parcel:
                got.append("took the parcel")
            if entered:
                lost.append("let a stranger in")
            else:
                got.append("not let in")
        if names(said, "goodbye") and left:
            got.append("said goodbye")
        if visitor.role == "postman" and parcel_on == GRANNY_PLACE:
            got.append("gave Granny the parcel")
        if not left:
            lost.append("visitor stayed")


def robot_face_pipeline(photo: Path | None = None) -> FacePipeline:
    """The robot's face recogniser: Dr. Kimble enrolled from his photo, faces found with the
    settings for a robot's camera."""
    import cv2

    from perception.people.faces import FaceDetector, FaceEmbedder, FacePipeline, FaceRecognizer

    path = photo or doctor_photo()
    bgr = cv2.imread(str(path), cv2.IMREAD_COLOR)
    if bgr is None:
        raise ScenarioError(f"cannot read Dr. Kimble's photo {path}")
    rgb = np.ascontiguousarray(bgr[:, :, ::-1], dtype=np.uint8)
    boxes = FaceDetector().detect(rgb)
    if not boxes:
        raise ScenarioError(f"no face found in Dr. Kimble's photo {path}")
    embedder = FaceEmbedder()
    box = max(boxes, key=lambda b: (b.u1 - b.u0) * (b.v1 - b.v0))
    recognizer = FaceRecognizer({DOCTOR: [embedder.embed(rgb, box)]})
    # the robot camera's settings, at finer scale steps: with the robot still, every frame is
    # the same, and at 1.1 the cascade missed the face at the door from 4 of 28 poses around
    # the door's place (5 cm and 0.05 rad apart); at 1.05 from none (~40 ms a frame)
    detector = FaceDetector(
        cascade="haarcascade_frontalface_alt2.xml",
        equalize=False,
        min_neighbors=3,
        min_size_px=24,
        scale_factor=1.05,
    )
    return FacePipeline(recognizer, detector=detector, embedder=embedder)
