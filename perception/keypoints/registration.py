"""Pose of a known 3D object model in a scene cloud: SBP matches, RANSAC, ICP.

`register_model(model, scene)` returns `scene_from_model` (4x4, metres) such that
`scene_from_model[:3, :3] @ p_model + scene_from_model[:3, 3]` lies on the scene surface.

Pipeline: voxel-downsample both clouds; SBP keypoints (with LRF) and SBP descriptors on
both; Hamming nearest neighbours model -> scene (the best `k_matches` per model keypoint);
a vectorised RANSAC over triplets of correspondences (edge-length pre-check, batched Kabsch);
then point-to-plane ICP (open3d) on the downsampled clouds.

Known limit (measured, not solved): a *whole* mesh model against a *partial* depth view of a
small smooth object. For the sim's mustard bottle seen from 1 m (320x240), at the scene points
that lie on the bottle (1.1 mm from the true model surface), the LRF computed on the view and
on the posed model disagree: z flips sign at 24% of them and the x axis is within 20 degrees at
only 29% (a TOLDI-style x axis: 28%; both axes are ill-defined on near-quadric patches). The
descriptor of the true counterpart is then about as far as a random one (median Hamming 58 vs
73 of 256 bits), so RANSAC sees almost no correct correspondence, with or without dropping the
table first, and with descriptors pooled from 20-40 rendered views of the model. Models
acquired from the same kind of views (`hri model-acquire`, the thesis's turntable) and
structured scenes (the real Kinect and fragment tests) register well.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from typing import Literal

import numpy as np
from scipy.spatial import cKDTree

from ._cloud import CloudError, FloatArray, as_points, cloud_resolution, voxel_sample
from .descriptor import DescriptorConfig, compute_descriptors
from .matching import knn_hamming
from .sbp import SbpConfig, detect_keypoints


@dataclass(frozen=True, kw_only=True)
class RegistrationConfig:
    """Registration settings. Lengths in metres; None derives them from the model.

    voxel_m: downsampling voxel (default: 1/60 of the model's bounding-box diagonal, at least
    the model's point spacing). radius_m: SBP support radius (default 8 voxels).
    k_matches: nearest descriptors kept per query keypoint. ransac_iterations: hypotheses.
    model_keypoints: "sbp" detects SBP keypoints on the model too and matches model -> scene;
    "dense" describes the model at a voxel subsample of `dense_spacing` voxels and matches scene
    keypoints -> model, which copes with a whole model against a partial view (keypoints on
    the view's silhouette have no detected twin on the complete model).
    inlier_m: RANSAC inlier distance (default 1.5 voxels). icp_distance_m: ICP correspondence
    distance (default 1.5 voxels). min_fitness: below it the pose is reported as not found.
    """

    voxel_m: float | None = None
    radius_m: float | None = None
    k_matches: int = 3
    ransac_iterations: int = 20000
    inlier_m: float | None = None
    icp_distance_m: float | None = None
    icp_iterations: int = 50
    min_fitness: float = 0.3
    rare_fraction: float = 0.6
    model_keypoints: Literal["sbp", "dense"] = "sbp"
    dense_spacing: float = 2.0
    seed: int = 0

    def __post_init__(self) -> None:
        for name in ("voxel_m", "radius_m", "inlier_m", "icp_distance_m"):
            v = getattr(self, name)
            if v is not None and not (np.isfinite(v) and v > 0):
                raise ValueError(f"{name} must be a positive number of metres or None, got {v!r}")
        if self.k_matches < 1 or self.ransac_iterations < 1 or self.icp_iterations < 0:
            raise ValueError("k_matches and ransac_iterations must be >= 1, icp_iterations >= 0")
        if not 0.0 <= self.min_fitness <= 1.0:
            raise ValueError("min_fitness must be in [0, 1]")
        if self.model_keypoints not in ("sbp", "dense") or self.dense_spacing <= 0:
            raise ValueError("model_keypoints must be 'sbp' or 'dense', dense_spacing > 0")


@dataclass(frozen=True)
class RegistrationResult:
    """scene_from_model: (4, 4); fitness: fraction of model points with a scene point within the
    ICP distance; inlier_rmse_m: RMSE of those; inlier_ratio: RANSAC inliers / correspondences;
    found: fitness >= min_fitness; timing_ms: per stage."""

    scene_from_model: FloatArray
    fitness: float
    inlier_rmse_m: float
    inlier_ratio: float
    n_correspondences: int
    n_model_keypoints: int
    n_scene_keypoints: int
    found: bool
    timing_ms: dict[str, float] = field(default_factory=dict)


def kabsch(src: FloatArray, dst: FloatArray) -> tuple[FloatArray, FloatArray]:
    """Batched least-squares rigid fit dst ~ R src + t for (H, K, 3) point sets -> R (H,3,3), t (H,3)."""
    cs = src.mean(axis=1, keepdims=True)
    cd = dst.mean(axis=1, keepdims=True)
    h = np.einsum("hki,hkj->hij", src - cs, dst - cd)
    u, _, vt = np.linalg.svd(h)
    d = np.sign(np.linalg.det(np.einsum("hij,hjk->hik", u, vt)))
    fix = np.ones((len(h), 3))
    fix[:, 2] = d
    rot = np.einsum("hji,hj,hkj->hik", vt, fix, u)
    t = cd[:, 0] - np.einsum("hij,hj->hi", rot, cs[:, 0])
    return rot, t


def ransac_pose(
    src: FloatArray,
    dst: FloatArray,
    *,
    inlier_m: float,
    iterations: int,
    seed: int = 0,
    batch: int = 4000,
    edge_tolerance: float = 0.1,
) -> tuple[FloatArray, np.ndarray]:
    """Rigid transform (4x4) dst ~ T src from putative correspondences src[i] <-> dst[i] (K, 3).

    Hypotheses come from random triplets whose three pairwise distances agree within
    `edge_tolerance` (relative); each is scored by its inlier count over all correspondences.
    Returns the pose refitted on the best inlier set, and that inlier mask.
    """
    n = len(src)
    best_mask = np.zeros(n, dtype=bool)
    pose = np.eye(4)
    if n < 3:
        return pose, best_mask
    rng = np.random.default_rng(seed)
    for _ in range(0, iterations, batch):
        idx = rng.integers(0, n, size=(batch, 3))
        s, d = src[idx], dst[idx]
        es = np.linalg.norm(s - np.roll(s, 1, axis=1), axis=2)
        ed = np.linalg.norm(d - np.roll(d, 1, axis=1), axis=2)
        ok = (np.abs(es - ed) <= edge_tolerance * np.maximum(es, ed)).all(axis=1)
        ok &= (es > inlier_m).all(axis=1)
        if not ok.any():
            continue
        rot, t = kabsch(s[ok], d[ok])
        residual = np.linalg.norm(np.einsum("hij,kj->hki", rot, src) + t[:, None, :] - dst[None], axis=2)
        inliers = residual < inlier_m
        counts = inliers.sum(axis=1)
        b = int(np.argmax(counts))
        if counts[b] > best_mask.sum():
            best_mask = inliers[b]
    if best_mask.sum() >= 3:
        rot, t = kabsch(src[best_mask][None], dst[best_mask][None])
        pose[:3, :3] = rot[0]
        pose[:3, 3] = t[0]
    return pose, best_mask


def register_model(
    model_points: object, scene_points: object, config: RegistrationConfig | None = None
) -> RegistrationResult:
    """Find the pose of the object `model_points` (N, 3) in `scene_points` (M, 3), metres.

    Raises CloudError for empty, non-finite or wrongly shaped clouds, and when the model is
    much larger than the scene. A pose is always returned; `found` says whether it is
    confident (fitness >= config.min_fitness).
    """
    import open3d as o3d

    cfg = config or RegistrationConfig()
    timing: dict[str, float] = {}
    t0 = time.perf_counter()
    model = as_points(model_points, name="model", min_points=10)
    scene = as_points(scene_points, name="scene", min_points=10)
    model_diag = float(np.linalg.norm(np.ptp(model, axis=0)))
    scene_diag = float(np.linalg.norm(np.ptp(scene, axis=0)))
    if model_diag > 1.5 * scene_diag:
        raise CloudError(
            f"model ({model_diag:.3f} m across) is larger than the scene ({scene_diag:.3f} m across)"
        )
    voxel = cfg.voxel_m or max(model_diag / 60.0, cloud_resolution(model))
    radius = cfg.radius_m or 8.0 * voxel
    inlier_m = cfg.inlier_m or 1.5 * voxel
    icp_m = cfg.icp_distance_m or 1.5 * voxel
    model_ds = voxel_sample(model, voxel).centroids_m
    scene_ds = voxel_sample(scene, voxel).centroids_m
    timing["downsample"] = (time.perf_counter() - t0) * 1e3

    t1 = time.perf_counter()
    det = SbpConfig(radius_m=radius, rare_fraction=cfg.rare_fraction, nms_radius=0.5)
    desc = DescriptorConfig(radius_m=radius)
    if cfg.model_keypoints == "dense":
        model_kp = voxel_sample(model_ds, cfg.dense_spacing * voxel).centroids_m
    else:
        model_kp = detect_keypoints(model_ds, det).points_m
    scene_kp = detect_keypoints(scene_ds, det).points_m
    dm = compute_descriptors(model_ds, model_kp, desc)
    ds = compute_descriptors(scene_ds, scene_kp, desc)
    timing["features"] = (time.perf_counter() - t1) * 1e3

    t2 = time.perf_counter()
    src = np.zeros((0, 3))
    dst = np.zeros((0, 3))
    if len(model_kp) and len(scene_kp):
        if cfg.model_keypoints == "dense":
            idx, _ = knn_hamming(ds.packed, dm.packed, cfg.k_matches)
            src = model_kp[idx.ravel()]
            dst = np.repeat(scene_kp, idx.shape[1], axis=0)
        else:
            idx, _ = knn_hamming(dm.packed, ds.packed, cfg.k_matches)
            src = np.repeat(model_kp, idx.shape[1], axis=0)
            dst = scene_kp[idx.ravel()]
    timing["matching"] = (time.perf_counter() - t2) * 1e3

    t3 = time.perf_counter()
    pose, mask = ransac_pose(src, dst, inlier_m=inlier_m, iterations=cfg.ransac_iterations, seed=cfg.seed)
    timing["ransac"] = (time.perf_counter() - t3) * 1e3

    t4 = time.perf_counter()
    if int(mask.sum()) < 3:
        # No consensus: ICP from an arbitrary pose would only wander off; report "not found".
        timing["icp"] = 0.0
        timing["total"] = (time.perf_counter() - t0) * 1e3
        return RegistrationResult(
            scene_from_model=pose, fitness=0.0, inlier_rmse_m=float("inf"), inlier_ratio=0.0,
            n_correspondences=len(src), n_model_keypoints=len(model_kp), n_scene_keypoints=len(scene_kp),
            found=False, timing_ms=timing,
        )  # fmt: skip
    source = o3d.geometry.PointCloud(o3d.utility.Vector3dVector(model_ds))
    target = o3d.geometry.PointCloud(o3d.utility.Vector3dVector(scene_ds))
    target.estimate_normals(o3d.geometry.KDTreeSearchParamHybrid(radius=3 * voxel, max_nn=30))
    reg = o3d.pipelines.registration
    icp = reg.registration_icp(
        source,
        target,
        icp_m,
        pose,
        reg.TransformationEstimationPointToPlane(),
        reg.ICPConvergenceCriteria(max_iteration=cfg.icp_iterations),
    )
    pose = np.asarray(icp.transformation).copy()
    timing["icp"] = (time.perf_counter() - t4) * 1e3
    timing["total"] = (time.perf_counter() - t0) * 1e3
    fitness = float(icp.fitness)
    return RegistrationResult(
        scene_from_model=pose,
        fitness=fitness,
        inlier_rmse_m=float(icp.inlier_rmse),
        inlier_ratio=float(mask.mean()) if len(mask) else 0.0,
        n_correspondences=len(src),
        n_model_keypoints=len(model_kp),
        n_scene_keypoints=len(scene_kp),
        found=fitness >= cfg.min_fitness and int(mask.sum()) >= 3,
        timing_ms=timing,
    )


def pose_error(estimate: FloatArray, truth: FloatArray) -> tuple[float, float]:
    """Translation error (m) and rotation error (deg) between two 4x4 poses."""
    dt = float(np.linalg.norm(estimate[:3, 3] - truth[:3, 3]))
    r = estimate[:3, :3].T @ truth[:3, :3]
    angle = np.degrees(np.arccos(np.clip((np.trace(r) - 1.0) / 2.0, -1.0, 1.0)))
    return dt, float(angle)


def nearest_distance(points_m: FloatArray, reference_m: FloatArray) -> FloatArray:
    """Distance (m) from each point to its nearest reference point."""
    return np.asarray(cKDTree(reference_m).query(points_m)[0])
