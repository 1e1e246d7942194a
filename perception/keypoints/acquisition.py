"""3D model acquisition from partial views (thesis Figs. 8.2-8.3, the rotating table).

`turntable_views` renders 2.5D views of one object mesh standing on a virtual turntable in
front of a fixed depth camera (open3d's RaycastingScene, CPU); `acquire_model` registers a
sequence of partial views of one object into the first view's frame and merges them into one
cloud (a model to register later with `register_model`).

Frames: views are given in the camera frame (metres). `acquire_model` returns, per view,
`first_from_view` (4x4): view points mapped into the first view's camera frame.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from ._cloud import CloudError, FloatArray, as_points, cloud_resolution, voxel_sample
from .registration import RegistrationConfig, RegistrationResult, register_model


@dataclass(frozen=True, kw_only=True)
class TurntableConfig:
    """A virtual turntable: the object turns about its vertical (z) axis by `step_deg` between
    views, seen by a fixed pinhole camera `distance_m` away at `elevation_deg` above the table.
    `width_px` x `width_px` rays over `fov_deg`; Gaussian depth noise of `noise_m` along the ray."""

    n_views: int = 12
    step_deg: float = 30.0
    distance_m: float = 0.6
    elevation_deg: float = 30.0
    fov_deg: float = 40.0
    width_px: int = 200
    noise_m: float = 0.0
    seed: int = 0

    def __post_init__(self) -> None:
        if self.n_views < 1:
            raise ValueError("n_views must be >= 1")
        if not 0.0 < self.fov_deg < 170.0:
            raise ValueError("fov_deg must be in (0, 170)")
        if self.width_px < 8 or self.distance_m <= 0 or self.noise_m < 0:
            raise ValueError("width_px must be >= 8, distance_m > 0 and noise_m >= 0")


@dataclass(frozen=True)
class TurntableView:
    """One rendered view: points_in_camera (N, 3) metres (optical frame: z forward, x right,
    y down); camera_from_object (4, 4) ground truth; yaw_rad of the table."""

    points_in_camera: FloatArray
    camera_from_object: FloatArray
    yaw_rad: float


def _look_at(eye: FloatArray, target: FloatArray, up: FloatArray) -> FloatArray:
    """world_from_camera (4x4) of an optical-frame camera at `eye` looking at `target`."""
    z = target - eye
    z /= np.linalg.norm(z)
    x = np.cross(z, up)
    x /= np.linalg.norm(x)
    y = np.cross(z, x)
    pose = np.eye(4)
    pose[:3, :3] = np.stack([x, y, z], axis=1)
    pose[:3, 3] = eye
    return pose


def turntable_views(
    vertices_m: object, faces: object, config: TurntableConfig | None = None
) -> list[TurntableView]:
    """Render `config.n_views` partial views of a mesh (vertices (V, 3) m, faces (F, 3)) turning
    on a table; the object frame is the mesh's own, its base centred on the table axis."""
    import open3d as o3d

    core: Any = o3d.core  # its stubs do not accept numpy arrays
    cfg = config or TurntableConfig()
    verts = as_points(vertices_m, name="vertices", min_points=3)
    tris = np.asarray(faces, dtype=np.int64)
    if tris.ndim != 2 or tris.shape[1] != 3 or len(tris) == 0 or tris.min() < 0 or tris.max() >= len(verts):
        raise CloudError(f"faces must be (F, 3) vertex indices, got shape {tris.shape}")
    centre = np.array([*(verts[:, :2].max(0) + verts[:, :2].min(0)) / 2.0, verts[:, 2].min()])
    height = float(np.ptp(verts[:, 2]))
    el = math.radians(cfg.elevation_deg)
    target = np.array([0.0, 0.0, 0.5 * height])
    eye = target + cfg.distance_m * np.array([math.cos(el), 0.0, math.sin(el)])
    world_from_camera = _look_at(eye, target, np.array([0.0, 0.0, 1.0]))
    camera_from_world = np.linalg.inv(world_from_camera)
    rng = np.random.default_rng(cfg.seed)
    views = []
    for k in range(cfg.n_views):
        yaw = math.radians(cfg.step_deg * k)
        c, s = math.cos(yaw), math.sin(yaw)
        world_from_object = np.eye(4)
        world_from_object[:3, :3] = [[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]]
        world_from_object[:3, 3] = -world_from_object[:3, :3] @ centre
        moved = verts @ world_from_object[:3, :3].T + world_from_object[:3, 3]
        scene = o3d.t.geometry.RaycastingScene()
        scene.add_triangles(core.Tensor(moved.astype(np.float32)), core.Tensor(tris.astype(np.uint32)))
        rays = scene.create_rays_pinhole(
            fov_deg=cfg.fov_deg,
            center=core.Tensor(target.astype(np.float32)),
            eye=core.Tensor(eye.astype(np.float32)),
            up=core.Tensor(np.array([0.0, 0.0, 1.0], np.float32)),
            width_px=cfg.width_px,
            height_px=cfg.width_px,
        )
        t_hit = scene.cast_rays(rays)["t_hit"].numpy().ravel().astype(np.float64)
        r = rays.numpy().reshape(-1, 6).astype(np.float64)
        ok = np.isfinite(t_hit)
        direction = r[ok, 3:] / np.linalg.norm(r[ok, 3:], axis=1, keepdims=True)
        depth = t_hit[ok] * np.linalg.norm(r[ok, 3:], axis=1) + rng.normal(0.0, cfg.noise_m, int(ok.sum()))
        pts_world = r[ok, :3] + depth[:, None] * direction
        pts_cam = pts_world @ camera_from_world[:3, :3].T + camera_from_world[:3, 3]
        views.append(TurntableView(pts_cam, camera_from_world @ world_from_object, yaw))
    return views


@dataclass(frozen=True, kw_only=True)
class AcquisitionConfig:
    """Model acquisition settings. voxel_m: merge / registration voxel (default: 2x the first
    view's point spacing); min_fitness: a view whose best registration to the previous view is
    below it is skipped; keep_order_prior: also try ICP from the previous step's relative motion
    (a turntable turns by a constant step) and keep whichever fits better."""

    voxel_m: float | None = None
    min_fitness: float = 0.5
    keep_order_prior: bool = True
    ransac_iterations: int = 20000
    seed: int = 0

    def __post_init__(self) -> None:
        if self.voxel_m is not None and not (math.isfinite(self.voxel_m) and self.voxel_m > 0):
            raise ValueError("voxel_m must be a positive number of metres")
        if not 0.0 <= self.min_fitness <= 1.0:
            raise ValueError("min_fitness must be in [0, 1]")


@dataclass(frozen=True)
class AcquiredModel:
    """The merged model: points_m (M, 3) in the first view's frame; first_from_view (V, 4, 4)
    per input view (identity rows for skipped views); fitness (V,) of each view's registration
    (1 for the first); used (V,) views merged."""

    points_m: FloatArray
    first_from_view: FloatArray
    fitness: FloatArray
    used: NDArray[np.bool_]


def _icp(
    source: FloatArray, target: FloatArray, init: FloatArray, distance_m: float
) -> tuple[FloatArray, float]:
    """Point-to-plane ICP (open3d) target ~ T source from `init`; returns (T, fitness)."""
    import open3d as o3d

    src = o3d.geometry.PointCloud(o3d.utility.Vector3dVector(source))
    dst = o3d.geometry.PointCloud(o3d.utility.Vector3dVector(target))
    dst.estimate_normals(o3d.geometry.KDTreeSearchParamHybrid(radius=2.0 * distance_m, max_nn=30))
    reg = o3d.pipelines.registration
    result = reg.registration_icp(
        src,
        dst,
        distance_m,
        init,
        reg.TransformationEstimationPointToPlane(),
        reg.ICPConvergenceCriteria(max_iteration=60),
    )
    return np.asarray(result.transformation).copy(), float(result.fitness)


def acquire_model(views: Sequence[object], config: AcquisitionConfig | None = None) -> AcquiredModel:
    """Register consecutive partial views of one object (each (N_i, 3), metres) and merge them.

    View i is registered to view i-1 (SBP registration; with `keep_order_prior`, also ICP from
    the previous relative motion), chained into the first view's frame, then refined by ICP
    against the model merged so far. Raises CloudError for fewer than 2 usable views.
    """
    cfg = config or AcquisitionConfig()
    if len(views) < 2:
        raise CloudError(f"model acquisition needs at least 2 views, got {len(views)}")
    clouds = [as_points(v, name=f"view {i}", min_points=10) for i, v in enumerate(views)]
    voxel = cfg.voxel_m or 2.0 * cloud_resolution(clouds[0])
    ds = [voxel_sample(c, voxel).centroids_m for c in clouds]
    reg_cfg = RegistrationConfig(
        voxel_m=voxel, ransac_iterations=cfg.ransac_iterations, seed=cfg.seed, min_fitness=cfg.min_fitness
    )
    n = len(clouds)
    poses = np.tile(np.eye(4), (n, 1, 1))
    fitness = np.zeros(n)
    fitness[0] = 1.0
    used = np.zeros(n, dtype=bool)
    used[0] = True
    merged = ds[0]
    prev_i, prev_step = 0, np.eye(4)
    for i in range(1, n):
        candidates: list[tuple[FloatArray, float]] = []
        try:
            res: RegistrationResult = register_model(ds[i], ds[prev_i], reg_cfg)
            candidates.append((res.scene_from_model, res.fitness))
        except CloudError:
            pass
        if cfg.keep_order_prior:
            candidates.append(_icp(ds[i], ds[prev_i], prev_step, 1.5 * voxel))
        if not candidates:
            continue
        step, fit = max(candidates, key=lambda c: c[1])
        if fit < cfg.min_fitness:
            continue
        # Refine against everything merged so far: closes small drift of the chain.
        pose, _ = _icp(ds[i], merged, poses[prev_i] @ step, 1.5 * voxel)
        poses[i], fitness[i], used[i] = pose, fit, True
        prev_step = np.linalg.inv(poses[prev_i]) @ pose
        prev_i = i
        moved = ds[i] @ pose[:3, :3].T + pose[:3, 3]
        merged = voxel_sample(np.vstack([merged, moved]), voxel).centroids_m
    if used.sum() < 2:
        raise CloudError("no view could be registered to its predecessor (too little overlap?)")
    return AcquiredModel(merged, poses, fitness, used)
