"""Object registration in the console: `POST /api/register {model}` finds a known object model
in the latest RGB-D cloud (SBP registration, perception.keypoints) and the 3D view shows the
model mesh at the estimated pose under ``/world/registered/<name>``, labelled with its fitness.

Model frame (as the simulator's objects): the mesh centred in x/y with its bottom at z = 0, so
for a sim object the true ``world_from_model`` is its yaw about z and (x_m, y_m, z_m).
Known models: the YCB meshes in robot_io/sim/assets/ycb (keys such as ``YcbMustardBottle``,
or the lower-case words ``mustard bottle``), plus any given to the feature by path.
"""

from __future__ import annotations

import logging
import re
import threading
import time
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from functools import cached_property
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import NDArray
from pydantic import BaseModel, ConfigDict, Field

from robot_io.messages import Observation, RgbdFrame

from .features import Feature

if TYPE_CHECKING:
    import viser
    from fastapi import APIRouter

log = logging.getLogger(__name__)

YCB_ASSETS = Path(__file__).resolve().parents[1] / "robot_io" / "sim" / "assets" / "ycb"


def _words(key: str) -> str:
    """'YcbMustardBottle' -> 'mustard bottle'."""
    return re.sub(r"(?<!^)(?=[A-Z])", " ", key.removeprefix("Ycb")).lower()


def default_models() -> dict[str, Path]:
    """Known model meshes: the simulator's YCB assets, keyed by folder name."""
    return {p.parent.name: p for p in sorted(YCB_ASSETS.glob("*/model.obj"))}


@dataclass(frozen=True)
class ObjectModel:
    """A model mesh in its model frame: vertices (V, 3) float32 m, faces (F, 3), colour, and
    points_m (N, 3) sampled evenly on its surface for registration."""

    name: str
    vertices: NDArray[np.float32]
    faces: NDArray[np.int32]
    points_m: NDArray[np.float64]
    color_rgb: tuple[int, int, int] = (90, 200, 255)


def load_object_model(name: str, path: Path, *, samples: int = 6000, seed: int = 0) -> ObjectModel:
    """Load a mesh, centre it in x/y with its bottom at z = 0, and sample its surface; a point
    cloud file (PLY without faces) is used as it is, in its own frame."""
    import trimesh

    loaded: Any = trimesh.load(path, process=False)
    if isinstance(loaded, trimesh.PointCloud) or len(getattr(loaded, "faces", ())) == 0:
        # A point-cloud model (e.g. from `hri model-acquire`), used as given: no mesh to show.
        pts = np.asarray(loaded.vertices, dtype=np.float64)
        if len(pts) < 10:
            raise RegistrationError(f"model {path.name} holds fewer than 10 points")
        return ObjectModel(name, pts.astype(np.float32), np.zeros((0, 3), np.int32), pts)
    mesh: Any = trimesh.load(path, force="mesh", process=False)
    v = np.asarray(mesh.vertices, dtype=np.float64)
    lo, hi = v.min(axis=0), v.max(axis=0)
    mesh.apply_translation(-np.array([(lo[0] + hi[0]) / 2, (lo[1] + hi[1]) / 2, lo[2]]))
    pts = np.asarray(trimesh.sample.sample_surface_even(mesh, samples, seed=seed)[0], dtype=np.float64)
    return ObjectModel(name, np.asarray(mesh.vertices, np.float32), np.asarray(mesh.faces, np.int32), pts)


@dataclass(frozen=True)
class RegisteredObject:
    """One registration: world_from_model (4, 4) metres; fitness and inlier_ratio in [0, 1];
    found (confident); ms (wall time); stamp_s of the frame used; version (increments)."""

    name: str
    world_from_model: NDArray[np.float64]
    fitness: float
    inlier_ratio: float
    found: bool
    ms: float
    stamp_s: float
    version: int

    def as_json(self) -> dict[str, Any]:
        return {
            "model": self.name,
            "found": self.found,
            "pose": np.round(self.world_from_model, 6).tolist(),
            "frame": "world",
            "fitness": round(self.fitness, 4),
            "inlier_ratio": round(self.inlier_ratio, 4),
            "ms": round(self.ms, 1),
            "stamp_s": self.stamp_s,
        }


class RegisterRequest(BaseModel):
    model_config = ConfigDict(extra="forbid")
    model: str = Field(
        max_length=100, description="a known model, e.g. 'YcbMustardBottle' or 'mustard bottle'"
    )
    max_range_m: float = Field(default=2.5, gt=0.2, le=10.0, description="ignore depth beyond this (m)")
    min_fitness: float = Field(default=0.5, ge=0.0, le=1.0)


class RegistrationError(ValueError):
    """Registration cannot run: unknown model, or no usable camera frame yet."""


def scene_points_in_world(frame: RgbdFrame, *, max_range_m: float) -> NDArray[np.float64]:
    """The frame's valid depth points up to `max_range_m`, in the world frame (N, 3) metres."""
    from perception.geometry import depth_to_points

    pts, valid = depth_to_points(frame.depth_m, frame.intrinsics)
    pts = pts[valid].astype(np.float64)
    pts = pts[pts[:, 2] <= max_range_m]
    rot, t = frame.world_from_camera[:3, :3], frame.world_from_camera[:3, 3]
    return np.asarray(pts @ rot.T + t)


class RegistrationFeature(Feature):
    """Keeps the latest RgbdFrame; registers known models into it on request."""

    name = "registration"
    kinds = (RgbdFrame,)

    def __init__(self, *, models: Mapping[str, Path] | None = None) -> None:
        self._paths = dict(default_models() if models is None else models)
        self._loaded: dict[str, ObjectModel] = {}
        self._lock = threading.Lock()
        self._frame: RgbdFrame | None = None
        self._results: dict[str, RegisteredObject] = {}
        self._version = 0

    # --- models and frames ---------------------------------------------------------------

    def resolve(self, model: str) -> str:
        """The model key for a key or its words ('mustard bottle'); RegistrationError if unknown."""
        k = model.strip()
        for key in self._paths:
            if k == key or k.lower() in (key.lower(), _words(key)):
                return key
        raise RegistrationError(f"unknown model {model!r}; known: {', '.join(self._paths) or 'none'}")

    def model(self, key: str) -> ObjectModel:
        with self._lock:
            cached = self._loaded.get(key)
        if cached is None:
            cached = load_object_model(key, self._paths[key])
            with self._lock:
                self._loaded[key] = cached
        return cached

    def process(self, observation: Observation) -> None:
        if isinstance(observation, RgbdFrame):
            with self._lock:
                self._frame = observation

    @property
    def latest_frame(self) -> RgbdFrame | None:
        with self._lock:
            return self._frame

    # --- registration ----------------------------------------------------------------------

    def register(self, model: str, *, max_range_m: float = 2.5, min_fitness: float = 0.5) -> RegisteredObject:
        """Register `model` into the latest frame's cloud (world frame). Raises RegistrationError
        (unknown model, no frame) or perception.keypoints.CloudError (unusable cloud).

        A mesh model (a whole object) goes into each object-sized segment of the view in turn,
        with the camera as the viewpoint (perception.keypoints.register_segmented): LRFs face
        the camera in the view and outwards on the mesh, and the fitness counts the mesh's
        visible side. A point-cloud model (e.g. acquired from views) goes into the whole view
        as it is."""
        from perception.keypoints import RegistrationConfig, register_model, register_segmented

        key = self.resolve(model)
        frame = self.latest_frame
        if frame is None:
            raise RegistrationError("no camera frame received yet")
        obj = self.model(key)
        scene = scene_points_in_world(frame, max_range_m=max_range_m)
        start = time.perf_counter()
        if len(obj.faces):
            x, y, z = (float(v) for v in frame.world_from_camera[:3, 3])
            # World and model frames are both z up, and the objects stand upright on furniture.
            config = RegistrationConfig.for_view((x, y, z), min_fitness=min_fitness, up_m=(0.0, 0.0, 1.0))
            result, _ = register_segmented(obj.points_m, scene, config)
        else:
            result = register_model(obj.points_m, scene, RegistrationConfig(min_fitness=min_fitness))
        ms = (time.perf_counter() - start) * 1e3
        with self._lock:
            self._version += 1
            registered = RegisteredObject(
                key, result.scene_from_model, result.fitness, result.inlier_ratio, result.found,
                ms, frame.stamp_s, self._version,
            )  # fmt: skip
            self._results[key] = registered
        return registered

    def results(self) -> list[RegisteredObject]:
        with self._lock:
            return list(self._results.values())

    def status(self) -> dict[str, Any]:
        return {
            "models": list(self._paths),
            "has_frame": self.latest_frame is not None,
            "registered": [r.as_json() for r in self.results()],
        }

    def router(self, require_token: Callable[..., None]) -> APIRouter:
        from fastapi import APIRouter, Depends, HTTPException

        from perception.keypoints import CloudError

        router = APIRouter()

        @router.post("/api/register", dependencies=[Depends(require_token)])
        def register(request: RegisterRequest) -> dict[str, Any]:
            """Register a known model into the latest camera cloud; pose is world_from_model."""
            try:
                key = self.resolve(request.model)
            except RegistrationError as exc:
                raise HTTPException(status_code=404, detail=str(exc)) from exc
            try:
                out = self.register(key, max_range_m=request.max_range_m, min_fitness=request.min_fitness)
            except RegistrationError as exc:
                raise HTTPException(status_code=409, detail=str(exc)) from exc
            except CloudError as exc:
                raise HTTPException(status_code=422, detail=str(exc)) from exc
            return out.as_json()

        @router.get("/api/register")
        def registered() -> dict[str, Any]:
            return self.status()

        return router

    def panel(self, server: viser.ViserServer) -> RegisteredPanel:
        return RegisteredPanel(self, server)


def wxyz_of(rotation: NDArray[np.float64]) -> NDArray[np.float64]:
    """Unit quaternion (w, x, y, z) of a 3x3 rotation matrix."""
    from scipy.spatial.transform import Rotation

    x, y, z, w = Rotation.from_matrix(rotation).as_quat()
    return np.array([w, x, y, z])


class RegisteredPanel:
    """The registered objects in the 3D view: model mesh at the pose plus a fitness label."""

    def __init__(self, feature: RegistrationFeature, server: viser.ViserServer) -> None:
        self._feature = feature
        self._scene = server.scene
        self._shown: dict[str, int] = {}
        self.handles: dict[str, Any] = {}

    @cached_property
    def root(self) -> str:
        return "/world/registered"

    def refresh(self) -> None:
        for result in self._feature.results():
            if self._shown.get(result.name) == result.version:
                continue
            self._shown[result.name] = result.version
            path = f"{self.root}/{result.name}"
            label = f"{_words(result.name)}: fitness {result.fitness:.2f}" + (
                "" if result.found else " (not found)"
            )
            pose = result.world_from_model
            obj = self._feature.model(result.name)
            frame = self._scene.add_frame(
                path, wxyz=wxyz_of(pose[:3, :3]), position=pose[:3, 3], show_axes=False
            )
            color = (80, 200, 120) if result.found else (230, 90, 70)
            if len(obj.faces):
                mesh: Any = self._scene.add_mesh_simple(
                    f"{path}/mesh", obj.vertices, obj.faces, color=color, opacity=0.85
                )
            else:
                mesh = self._scene.add_point_cloud(
                    f"{path}/mesh", obj.vertices, colors=color, point_size=0.005
                )
            top = float(obj.vertices[:, 2].max()) + 0.05
            text = self._scene.add_label(f"{path}/label", label, position=(0.0, 0.0, top))
            self.handles[result.name] = (frame, mesh, text)
