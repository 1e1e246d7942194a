"""People in the console: tracks from the laser and the camera, faces, enrolment, the 3D view.

One worker thread owns the :class:`perception.people.PeoplePipeline` (it is not thread-safe).
It gets latest-wins observations of both kinds from one queue of one, so whatever arrives
while it is busy replaces what was waiting: every laser scan is tracked at once (~10 ms) and
camera frames are only remembered (instant), so the worker is rarely busy when a scan comes.
After a scan, the depth and colour detectors run on the newest frame at most every
``frame_period_s`` and faces on every ``face_every_n_frames``-th of those: a slow face step
(~0.4 s) loses the scans of that moment and never builds a backlog. Observations older than the
tracker's clock (the two sensors' stamps interleave) are tracked at the tracker's clock.

API: ``GET /api/people`` (tracks), ``GET /api/people/identities``, and, with the token,
``POST /api/people/enroll {"name"}`` (the largest face the camera sees now),
``POST /api/people/identities/{name}/rename {"new_name"}``, ``DELETE /api/people/identities/{name}``.
Enrolled faces stay in ``<data dir>/faces.db`` (SQLite, mode 0600).
"""

from __future__ import annotations

import dataclasses
import logging
import math
import threading
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

from pydantic import BaseModel, ConfigDict, Field

from dialogue.grounding import Entity
from perception.people import PeoplePipeline, PipelineConfig, Track
from perception.people.types import PeopleInputError
from robot_io.messages import LaserScan, Observation, RgbdFrame

from .features import Feature

if TYPE_CHECKING:
    import viser
    from fastapi import APIRouter

    from perception.people.face_store import FaceStore
    from perception.people.faces import FaceDetector, FaceEmbedder, FaceRecognizer

    from .runtime import ConsoleRuntime

log = logging.getLogger(__name__)

TRACK_ENTITY_PREFIX = "person:track:"


@dataclass(frozen=True, kw_only=True)
class PeopleFeatureConfig:
    """Rates (seconds) and face settings of the people feature."""

    frame_period_s: float = 0.5
    """Depth + colour detectors run on the newest camera frame at most this often."""
    face_every_n_frames: int = 3
    """Faces run on every n-th processed frame (so every ~1.5 s by default)."""
    face_threshold: float = 0.5
    """Embedding distance for a match (dlib's 0.6 confuses the two simulated faces at 30 px)."""
    enroll_frames: int = 3
    enroll_timeout_s: float = 3.0
    colour: bool = True
    """Run the colour people detectors (``colour_detectors``) on frames (the slowest ones)."""
    colour_detectors: tuple[str, ...] = ("hog",)
    """Which: "hog" (OpenCV's HOG, ~40 ms at 320x240) and/or "yolo" (YOLOv3-tiny's person
    class, ~130 ms); their boxes are lifted to 3D with the depth and fused with the laser's."""

    def __post_init__(self) -> None:
        if not (self.frame_period_s >= 0 and self.face_every_n_frames >= 1 and self.enroll_frames >= 1):
            raise ValueError("frame_period_s >= 0, face_every_n_frames >= 1 and enroll_frames >= 1 needed")
        if not (0 < self.face_threshold < 2 and self.enroll_timeout_s > 0):
            raise ValueError("face_threshold must be in (0, 2) and enroll_timeout_s positive")
        if not set(self.colour_detectors) <= {"hog", "yolo"}:
            raise ValueError(f"colour_detectors must be 'hog' and/or 'yolo', got {self.colour_detectors}")


class EnrollRequest(BaseModel):
    model_config = ConfigDict(extra="forbid")
    name: str = Field(min_length=1, max_length=100, description="who the camera sees now, e.g. 'Annie'")


class RenameRequest(BaseModel):
    model_config = ConfigDict(extra="forbid")
    new_name: str = Field(min_length=1, max_length=100)


def _r(v: float, nd: int = 3) -> float | None:
    return round(v, nd) if math.isfinite(v) else None


def track_to_dict(track: Track) -> dict[str, Any]:
    """The JSON of one track (world frame, metres, m/s); never NaN or inf."""
    ident = track.identity
    return {
        "id": track.track_id,
        "name": ident.name if ident is not None else "unknown",
        "identity": None
        if ident is None
        else {"name": ident.name, "confidence": _r(ident.confidence), "distance": _r(ident.distance)},
        "position": {"x_m": _r(track.x_m), "y_m": _r(track.y_m), "frame_id": track.frame_id},
        "velocity": {
            "vx_mps": _r(track.vx_mps),
            "vy_mps": _r(track.vy_mps),
            "speed_mps": _r(track.speed_mps),
        },
        "confidence": _r(track.confidence),
        "position_std_m": _r(track.position_std_m),
        "sources": list(track.sources),
        "stamp_s": track.stamp_s,
        "trail": [
            [round(x, 3), round(y, 3)] for x, y in track.trail if math.isfinite(x) and math.isfinite(y)
        ],
    }


class PeopleFeature(Feature):
    """Tracks people, recognises enrolled faces, lets the operator enrol them."""

    name = "people"
    kinds = (LaserScan, RgbdFrame)

    def __init__(
        self,
        runtime: ConsoleRuntime,
        *,
        data_dir: Path,
        pipeline: PeoplePipeline | None = None,
        faces: bool = True,
        config: PeopleFeatureConfig | None = None,
    ) -> None:
        self._runtime = runtime
        self.config = cfg = config or PeopleFeatureConfig()
        self.faces_error: str | None = None
        self.store: FaceStore | None = None
        self.recognizer: FaceRecognizer | None = None
        self._detector: FaceDetector | None = None
        self._embedder: FaceEmbedder | None = None
        face_pipeline = None
        if faces:
            face_pipeline = self._load_faces(data_dir / "faces.db")
        if pipeline is None:
            from perception.people import ColourPeopleDetector, DepthPeopleDetector, LegDetector
            from perception.people.colour import HogPeopleDetector, YoloPersonBoxes

            colour = [
                ColourPeopleDetector(HogPeopleDetector() if name == "hog" else YoloPersonBoxes())
                for name in (cfg.colour_detectors if cfg.colour else ())
            ]
            pipeline = PeoplePipeline(
                scan_detectors=[LegDetector.load()],
                frame_detectors=[DepthPeopleDetector(), *colour],
                faces=face_pipeline,
                config=PipelineConfig(face_every_n_frames=cfg.face_every_n_frames),
            )
        elif face_pipeline is not None and pipeline.faces is None:
            pipeline.faces = face_pipeline
        self.pipeline = pipeline
        self._tracks: list[Track] = []
        self._clock_s: float | None = None
        self._frame: RgbdFrame | None = None
        self._frame_done_s = -math.inf
        self._frames_seen = 0
        self._new_frame = threading.Condition()
        self.scans = self.frames = 0
        self.last_scan_ms: float | None = None

    def _load_faces(self, db_path: Path) -> Any:
        try:
            from perception.people.face_store import FaceStore
            from perception.people.faces import FaceDetector, FaceEmbedder, FacePipeline, FaceRecognizer

            self._detector = FaceDetector.for_robot_camera()
            self._embedder = FaceEmbedder()
            self.store = FaceStore(db_path)
            self.recognizer = FaceRecognizer(self.store.embeddings(), threshold=self.config.face_threshold)
            return FacePipeline(self.recognizer, detector=self._detector, embedder=self._embedder)
        except (ImportError, OSError, PeopleInputError) as exc:
            self.faces_error = f"face recognition is off: {exc}"
            log.warning(self.faces_error)
            return None

    # --- worker thread ---------------------------------------------------------------------

    def _stamp(self, stamp_s: float) -> float:
        clock = stamp_s if self._clock_s is None else max(stamp_s, self._clock_s)
        self._clock_s = clock
        return clock

    def process(self, observation: Observation) -> None:
        if isinstance(observation, RgbdFrame):
            with self._new_frame:
                self._frame = observation
                self._frames_seen += 1
                self._new_frame.notify_all()
            # Frames are only kept here (so a frame never pushes a scan out of the queue while
            # the worker is busy); the detectors run after the next scan. Without a laser, here.
            if self.scans == 0 and observation.stamp_s - self._frame_done_s >= self.config.frame_period_s:
                self._step_frame(observation)
            return
        if isinstance(observation, LaserScan):
            start = time.perf_counter()
            self._tracks = self.pipeline.step(self._stamp(observation.stamp_s), scan=observation)
            self.scans += 1
            self.last_scan_ms = (time.perf_counter() - start) * 1000.0
            frame = self._frame
            if frame is not None and frame.stamp_s - self._frame_done_s >= self.config.frame_period_s:
                self._step_frame(frame)

    def _step_frame(self, frame: RgbdFrame) -> None:
        self._frame_done_s = frame.stamp_s
        self._tracks = self.pipeline.step(self._stamp(frame.stamp_s), frame=frame)
        self.frames += 1

    # --- what others read ------------------------------------------------------------------

    @property
    def tracks(self) -> list[Track]:
        """Confirmed tracks as of the last processed observation (world frame)."""
        return list(self._tracks)

    def people(self) -> list[dict[str, Any]]:
        return [track_to_dict(t) for t in self.tracks]

    def status(self) -> dict[str, Any]:
        return {
            "count": len(self._tracks),
            "people": self.people(),
            "scans": self.scans,
            "frames": self.frames,
            "last_scan_ms": None if self.last_scan_ms is None else round(self.last_scan_ms, 2),
            "faces": self.faces_error or "on",
        }

    def entities(self) -> Sequence[Entity]:
        """Each tracked person as a dialogue entity: type "person", named once recognised."""
        out = []
        for t in self.tracks:
            name = t.identity.name if t.identity is not None and t.identity.known else None
            out.append(
                Entity(
                    f"{TRACK_ENTITY_PREFIX}{t.track_id}",
                    "person",
                    (name,) if name else (),
                    (t.x_m, t.y_m, 0.0),
                )
            )
        return out

    # --- enrolment -------------------------------------------------------------------------

    def _faces(self) -> tuple[FaceStore, FaceRecognizer]:
        if self.store is None or self.recognizer is None:
            raise PeopleInputError(self.faces_error or "face recognition is off")
        return self.store, self.recognizer

    def enroll(self, name: str) -> dict[str, Any]:
        """Enrol the largest face in the next ``enroll_frames`` camera frames (at least one)."""
        store, recognizer = self._faces()
        assert self._detector is not None and self._embedder is not None
        deadline = time.monotonic() + self.config.enroll_timeout_s
        embeddings: list[Any] = []
        with self._new_frame:
            seen = self._frames_seen - 1  # the newest frame counts
        while len(embeddings) < self.config.enroll_frames and time.monotonic() < deadline:
            with self._new_frame:
                if self._frames_seen == seen or self._frame is None:
                    self._new_frame.wait(timeout=max(deadline - time.monotonic(), 0.0))
                    continue
                seen, frame = self._frames_seen, self._frame
            boxes = self._detector.detect(frame.rgb)
            if boxes:
                box = max(boxes, key=lambda b: (b.u1 - b.u0) * (b.v1 - b.v0))
                embeddings.append(self._embedder.embed(frame.rgb, box))
        if not embeddings:
            if self._frame is None:
                raise PeopleInputError("no camera frame yet")
            raise PeopleInputError("no face in view: stand in front of the camera, facing it")
        identity = store.enroll(name, embeddings)
        recognizer.set_identities(store.embeddings())
        self._runtime.events.add("people", f"enrolled {identity.name} ({len(embeddings)} views)")
        return {"name": identity.name, "n_embeddings": identity.n_embeddings, "added": len(embeddings)}

    def _relabel(self, old: str, new: str | None) -> None:
        # Python assignments are atomic: the worker may snapshot the tracker meanwhile; either
        # way the next step shows the new name.
        self.pipeline.tracker.rename_identity(old, new)
        self._tracks = [
            t
            if t.identity is None or t.identity.name != old
            else dataclasses.replace(
                t, identity=None if new is None else dataclasses.replace(t.identity, name=new)
            )
            for t in self._tracks
        ]

    def identities(self) -> list[dict[str, Any]]:
        store, _ = self._faces()
        return [
            {"name": i.name, "n_embeddings": i.n_embeddings, "created_s": round(i.created_s, 3)}
            for i in store.list()
        ]

    def rename(self, old: str, new: str) -> dict[str, Any]:
        store, recognizer = self._faces()
        ident = store.rename(old, new)
        recognizer.set_identities(store.embeddings())
        self._relabel(old, ident.name)
        self._runtime.events.add("people", f"renamed {old} to {ident.name}")
        return {"name": ident.name, "n_embeddings": ident.n_embeddings}

    def delete(self, name: str) -> None:
        store, recognizer = self._faces()
        store.delete(name)
        recognizer.set_identities(store.embeddings())
        self._relabel(name, None)
        self._runtime.events.add("people", f"forgot {name}")

    # --- API and views ---------------------------------------------------------------------

    def router(self, require_token: Callable[..., None]) -> APIRouter:
        from fastapi import APIRouter, Depends, HTTPException

        router = APIRouter()
        auth = [Depends(require_token)]

        def refused(exc: PeopleInputError) -> HTTPException:
            return HTTPException(status_code=409 if "exists" in str(exc) else 400, detail=str(exc))

        @router.get("/api/people")
        def people() -> dict[str, Any]:
            """Tracked people: id, name (or "unknown"), position, velocity, confidence, trail."""
            return {"people": self.people(), "faces": self.faces_error or "on"}

        @router.get("/api/people/identities")
        def identities() -> dict[str, Any]:
            """Enrolled names with their number of stored face views (never the embeddings)."""
            try:
                return {"identities": self.identities()}
            except PeopleInputError as exc:
                raise refused(exc) from exc

        @router.post("/api/people/enroll", dependencies=auth)
        def enroll(body: EnrollRequest) -> dict[str, Any]:
            """Enrol the face the camera sees now under ``name`` (adds views to a known name)."""
            try:
                return self.enroll(body.name)
            except PeopleInputError as exc:
                raise refused(exc) from exc

        @router.post("/api/people/identities/{name}/rename", dependencies=auth)
        def rename(name: str, body: RenameRequest) -> dict[str, Any]:
            try:
                return self.rename(name, body.new_name)
            except PeopleInputError as exc:
                status = 404 if "no enrolled" in str(exc) else 409 if "exists" in str(exc) else 400
                raise HTTPException(status_code=status, detail=str(exc)) from exc

        @router.delete("/api/people/identities/{name}", dependencies=auth)
        def delete(name: str) -> dict[str, Any]:
            try:
                self.delete(name)
            except PeopleInputError as exc:
                raise HTTPException(status_code=404, detail=str(exc)) from exc
            return {"deleted": name}

        return router

    def panel(self, server: viser.ViserServer) -> PeopleScene:
        return PeopleScene(server, self)

    def controls(self, gui: viser.GuiApi) -> EnrolmentControls:
        return EnrolmentControls(gui, self)

    def close(self) -> None:
        if self.store is not None:
            self.store.close()


_COLOURS = ((230, 80, 60), (60, 130, 220), (60, 170, 90), (230, 170, 40), (160, 90, 200), (40, 180, 190))


class PeopleScene:
    """People in the 3D view at ``/world/people/<track_id>``: a body, an "id: name" label, the
    trail of recent positions and a velocity arrow; plus a "People" list in the GUI."""

    def __init__(self, server: viser.ViserServer, feature: PeopleFeature) -> None:
        self._scene = server.scene
        self._feature = feature
        self._shown: dict[int, tuple[Any, Any]] = {}
        self._last: list[Track] | None = None
        with server.gui.add_folder("People", order=5):
            self.list = server.gui.add_markdown("nobody in view")

    def refresh(self) -> None:
        import numpy as np

        tracks = self._feature._tracks
        if tracks is self._last:
            return
        self._last = tracks
        alive = set()
        for t in tracks:
            alive.add(t.track_id)
            root = f"/world/people/{t.track_id}"
            colour = _COLOURS[t.track_id % len(_COLOURS)]
            name = t.identity.name if t.identity is not None else "unknown"
            if t.track_id not in self._shown:
                body = self._scene.add_cylinder(
                    f"{root}/body", radius=0.2, height=1.7, color=colour, opacity=0.6, position=(0, 0, 0.85)
                )
                label = self._scene.add_label(f"{root}/label", "", position=(0, 0, 1.95))
                self._shown[t.track_id] = (body, label)
            body, label = self._shown[t.track_id]
            body.position = (t.x_m, t.y_m, 0.85)
            label.position = (t.x_m, t.y_m, 1.95)
            label.text = f"{t.track_id}: {name}"
            trail = np.array([(x, y, 0.02) for x, y in t.trail], dtype=np.float32)
            if len(trail) >= 2:
                segs = np.stack([trail[:-1], trail[1:]], axis=1)
                self._scene.add_line_segments(f"{root}/trail", segs, colour, thickness=0.03)
            tip = (t.x_m + t.vx_mps, t.y_m + t.vy_mps, 0.05)
            self._scene.add_line_segments(
                f"{root}/velocity", np.array([[(t.x_m, t.y_m, 0.05), tip]], np.float32), (20, 20, 20)
            )
        for gone in set(self._shown) - alive:
            self._shown.pop(gone)
            self._scene.remove_by_name(f"/world/people/{gone}")
        lines = [
            f"- **{t.track_id}**: {t.identity.name if t.identity else 'unknown'} at "
            f"({t.x_m:.2f}, {t.y_m:.2f}) m, {t.speed_mps:.2f} m/s"
            for t in tracks
        ]
        self.list.content = "\n".join(lines) or "nobody in view"


class EnrolmentControls:
    """Per unlocked tab: enrol the face in view under a name; list, rename, delete identities."""

    def __init__(self, gui: viser.GuiApi, feature: PeopleFeature) -> None:
        self._feature = feature
        with gui.add_folder("Faces", order=6):
            self.name = gui.add_text("Name", initial_value="", hint="who the camera sees now")
            self.enrol = gui.add_button("Enrol the face in view")
            self.known = gui.add_dropdown("Enrolled", options=["(none)"])
            self.new_name = gui.add_text("New name", initial_value="")
            self.rename = gui.add_button("Rename")
            self.delete = gui.add_button("Delete", color="red")
            self.message = gui.add_markdown(feature.faces_error or "")
        self.enrol.on_click(lambda _e: self._do(lambda: feature.enroll(self.name.value)["name"], "enrolled"))
        self.rename.on_click(
            lambda _e: self._do(
                lambda: feature.rename(self.known.value, self.new_name.value)["name"], "renamed"
            )
        )
        self.delete.on_click(lambda _e: self._do(lambda: self._delete(self.known.value), "deleted"))
        self._names: list[str] = []
        self._next_s = 0.0
        self.refresh()

    def _delete(self, name: str) -> str:
        self._feature.delete(name)
        return name

    def _do(self, action: Callable[[], str], verb: str) -> None:
        try:
            result = action()
            self.message.content = f"{verb} {result}".strip()
        except PeopleInputError as exc:
            self.message.content = f"**{exc}**"
        self._next_s = 0.0
        self.refresh()

    def refresh(self) -> None:
        if self._feature.store is None or time.monotonic() < self._next_s:
            return
        self._next_s = time.monotonic() + 1.0
        names = [i.name for i in self._feature.store.list()]
        if names != self._names:
            self._names = names
            self.known.options = names or ["(none)"]


def people_features(runtime: ConsoleRuntime, options: Any) -> list[Feature]:
    """The people feature for ``build_features``; faces.db lives in the options' data dir."""
    from .auth import default_data_dir

    data_dir = getattr(options, "data_dir", None) or default_data_dir()
    return [PeopleFeature(runtime, data_dir=Path(data_dir))]


FOLLOW_KEEP_M = 1.0
FOLLOW_LOST_S = 2.0
FOLLOW_PERIOD_S = 0.2
FOLLOW_TIMEOUT_S = 600.0


def follow_entity(
    runtime: ConsoleRuntime,
    entities: Callable[[], Sequence[Entity]],
    entity_id: str,
    cancel: threading.Event,
    *,
    keep_m: float = FOLLOW_KEEP_M,
    lost_s: float = FOLLOW_LOST_S,
    timeout_s: float = FOLLOW_TIMEOUT_S,
) -> str:
    """Follow a tracked person (``entity_id`` of :meth:`PeopleFeature.entities`) keeping about
    ``keep_m`` metres: a ``GoTo`` through the runtime (so the safety gate) to the point
    ``keep_m`` short of them, facing them, re-sent when they moved. Returns why it ended:
    "cancelled", "estop", "lost" (no track for ``lost_s``) or "timeout"; the base is stopped."""
    from robot_io.messages import GoTo, Stop

    start = last_seen = time.monotonic()
    goal: tuple[float, float] | None = None
    while True:
        now = time.monotonic()
        if cancel.is_set():
            runtime.send(Stop(reason="stopped following"), source="executor")
            return "cancelled"
        if runtime.gate.estop_engaged:
            return "estop"
        if now - start > timeout_s:
            runtime.send(Stop(reason="follow timeout"), source="executor")
            return "timeout"
        person = next((e for e in entities() if e.id == entity_id and e.position_m is not None), None)
        odom = runtime.backend.latest_odometry
        if person is None or person.position_m is None:
            if now - last_seen > lost_s:
                runtime.send(Stop(reason="lost the person"), source="executor")
                return "lost"
        elif odom is not None:
            last_seen = now
            px, py = person.position_m[0], person.position_m[1]
            dx, dy = px - odom.pose.x_m, py - odom.pose.y_m
            dist = math.hypot(dx, dy)
            if dist > keep_m + 0.15:
                gx, gy = px - keep_m * dx / dist, py - keep_m * dy / dist
                if goal is None or math.hypot(gx - goal[0], gy - goal[1]) > 0.2:
                    runtime.send(GoTo(x_m=gx, y_m=gy, yaw_rad=math.atan2(dy, dx)), source="executor")
                    goal = (gx, gy)
            elif goal is not None:  # close enough: wait here
                runtime.send(Stop(reason="keeping distance"), source="executor")
                goal = None
        cancel.wait(FOLLOW_PERIOD_S)
