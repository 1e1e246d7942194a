"""Pose of a known 3D object model in a scene cloud: SBP matches, RANSAC, ICP.

`register_model(model, scene)` returns `scene_from_model` (4x4, metres) such that
`scene_from_model[:3, :3] @ p_model + scene_from_model[:3, 3]` lies on the scene surface.

Pipeline: voxel-downsample both clouds; SBP keypoints (with LRF) and SBP descriptors on
both; Hamming nearest neighbours model -> scene (the best `k_matches` per model keypoint);
a vectorised RANSAC over triplets of correspondences (edge-length pre-check, batched Kabsch);
then point-to-plane ICP (open3d) on the downsampled clouds.

Whole mesh models against one partial depth view (the console's case) need more than that:
on the sim's mustard bottle seen from 1 m, the majority-sign LRFs of the view and of the posed
mesh disagree (z flips at 24% of the bottle's points, x within 20 deg at only 29%), so the true
counterpart's descriptor is about as far as a random one (median Hamming 58 vs 73 of 256
bits); with the LRF of the mesh the view's descriptor finds it first 54% of the time. So for
a view (`RegistrationConfig.for_view`, `register_segmented`): z is oriented (to the camera,
outwards on the mesh; 98% agree), keypoints are dense, the scene is cut into object-sized
segments (planes removed), RANSAC prefers close matches, and fitness counts the mesh's visible
side; with `up_m`, x follows gravity on tilted surfaces (24% first-rank instead of 7%).
benchmarks/results/registration: 7 of 11 sim views right (ADD-S < 1 cm), none before; the
coffee can and the banana still fail (a merged segment; LRFs of cylinders and thin curved
shapes).
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field, replace
from typing import Any, Literal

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
    prioritised: RANSAC draws correspondences with small Hamming distances more often.
    model_keypoints: "sbp" detects SBP keypoints on the model too and matches model -> scene;
    "dense" describes the model at a voxel subsample of `dense_spacing` voxels and matches scene
    keypoints -> model, which copes with a whole model against a partial view (keypoints on
    the view's silhouette have no detected twin on the complete model).
    inlier_m: RANSAC inlier distance (default 1.5 voxels). icp_distance_m: ICP correspondence
    distance (default 1.5 voxels). min_fitness: below it the pose is reported as not found.
    scene_keypoints: "sbp" detects them, "dense" takes a voxel subsample (`dense_spacing`
    voxels), for small segmented scenes where detection leaves too few.
    viewpoint_m: the scene's sensor origin in the scene frame, for a scene that is one depth
    view. Then the scene's LRFs face the sensor and the model's face outwards (away from its
    centroid), which makes z agree between a partial view and a whole model, and the fitness
    counts only the posed model points visible from the viewpoint (hidden point removal), so a
    correct pose of a whole model can reach 1.
    up_m: the up direction, when the object stands upright in the scene as in the model frame
    (the sim's and the console's models: z up in both). LRF x axes are then aligned with it
    (lrf.py), which makes them agree between a view and a whole model.
    compact_descriptor: the 16-byte SBP layout (DescriptorConfig.compact, learned bits) instead
    of the 32-byte default: matching about 1.7x faster, as distinctive on the keypoint
    benchmark (descriptor.py). On the sim views it registered 8 of 11 objects against the
    default's 7, with no wrong pose or false alarm (benchmarks/results/registration); its bits
    were learned on meshes that include three of those five objects, so that comparison is not
    clean, and the default stays 32 bytes until a cleaner one says otherwise.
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
    scene_keypoints: Literal["sbp", "dense"] = "sbp"
    dense_spacing: float = 2.0
    viewpoint_m: tuple[float, float, float] | None = None
    up_m: tuple[float, float, float] | None = None
    prioritised: bool = False
    compact_descriptor: bool = False
    seed: int = 0

    def descriptor(self, radius_m: float) -> DescriptorConfig:
        """The SBP descriptor settings at support radius `radius_m`."""
        if self.compact_descriptor:
            return DescriptorConfig.compact(radius_m)
        return DescriptorConfig(radius_m=radius_m)

    @classmethod
    def for_view(cls, viewpoint_m: tuple[float, float, float], **overrides: Any) -> RegistrationConfig:
        """Settings for a whole object model against one depth view seen from `viewpoint_m`:
        dense keypoints on both (a segment of a view has too few detected ones), oriented LRFs,
        RANSAC preferring close matches, with 100k hypotheses (the inlier ratio of a partial view
        against a whole model is a few percent)."""
        settings: dict[str, Any] = {
            "model_keypoints": "dense", "scene_keypoints": "dense", "prioritised": True,
            "ransac_iterations": 100_000,
        }  # fmt: skip
        return cls(**(settings | overrides | {"viewpoint_m": tuple(float(v) for v in viewpoint_m)}))

    def __post_init__(self) -> None:
        for name in ("voxel_m", "radius_m", "inlier_m", "icp_distance_m"):
            v = getattr(self, name)
            if v is not None and not (np.isfinite(v) and v > 0):
                raise ValueError(f"{name} must be a positive number of metres or None, got {v!r}")
        if self.k_matches < 1 or self.ransac_iterations < 1 or self.icp_iterations < 0:
            raise ValueError("k_matches and ransac_iterations must be >= 1, icp_iterations >= 0")
        if not 0.0 <= self.min_fitness <= 1.0:
            raise ValueError("min_fitness must be in [0, 1]")
        if self.model_keypoints not in ("sbp", "dense") or self.scene_keypoints not in ("sbp", "dense"):
            raise ValueError("model_keypoints and scene_keypoints must be 'sbp' or 'dense'")
        if self.dense_spacing <= 0:
            raise ValueError("dense_spacing must be > 0")
        for name, direction in (("viewpoint_m", False), ("up_m", True)):
            v = getattr(self, name)
            arr = None if v is None else np.asarray(v, dtype=float)
            if arr is not None and (
                arr.shape != (3,) or not np.isfinite(arr).all() or (direction and not arr.any())
            ):
                what = "three finite coordinates" + (", not all zero" if direction else "")
                raise ValueError(f"{name} must be {what}, got {v!r}")


@dataclass(frozen=True)
class RegistrationResult:
    """scene_from_model: (4, 4); fitness: fraction of model points with a scene point within the
    ICP distance; inlier_rmse_m: RMSE of those; inlier_ratio: RANSAC inliers / correspondences;
    found: fitness >= min_fitness; scene_coverage: fraction of the (downsampled) scene points
    within the ICP distance of the posed model, which tells whether a segment *is* the object
    (register_segmented); timing_ms: per stage."""

    scene_from_model: FloatArray
    fitness: float
    inlier_rmse_m: float
    inlier_ratio: float
    n_correspondences: int
    n_model_keypoints: int
    n_scene_keypoints: int
    found: bool
    timing_ms: dict[str, float] = field(default_factory=dict)
    scene_coverage: float = 0.0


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
    quality: FloatArray | None = None,
) -> tuple[FloatArray, np.ndarray]:
    """Rigid transform (4x4) dst ~ T src from putative correspondences src[i] <-> dst[i] (K, 3).

    Hypotheses come from random triplets whose three pairwise distances agree within
    `edge_tolerance` (relative); each is scored by its inlier count over all correspondences.
    With `quality` (K,), higher is better (e.g. minus the descriptor distance), triplets are
    drawn preferring good matches, as PROSAC does (Chum & Matas 2005): correspondence of rank
    k (0 = best) is drawn with probability proportional to (1 - k / K)^3. Scoring still
    counts every correspondence. Returns the pose refitted on the best inlier set, and that
    inlier mask.
    """
    n = len(src)
    best_mask = np.zeros(n, dtype=bool)
    pose = np.eye(4)
    if n < 3:
        return pose, best_mask
    rng = np.random.default_rng(seed)
    p = None
    if quality is not None:
        rank = np.empty(n)
        rank[np.argsort(-np.asarray(quality, dtype=np.float64), kind="stable")] = np.arange(n)
        p = (1.0 - rank / n) ** 3
        p /= p.sum()
    for _ in range(0, iterations, batch):
        idx = rng.choice(n, size=(batch, 3), p=p) if p is not None else rng.integers(0, n, size=(batch, 3))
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


@dataclass(frozen=True)
class _ModelFeatures:
    """What registration needs of the model alone: computed once per model and settings, and
    shared by every segment `register_segmented` tries."""

    points: FloatArray
    diag_m: float
    voxel_m: float
    radius_m: float
    downsampled: FloatArray
    keypoints: FloatArray
    descriptors: Any  # descriptor.Descriptors
    ms: float


def _model_features(model: FloatArray, cfg: RegistrationConfig) -> _ModelFeatures:
    t0 = time.perf_counter()
    diag = float(np.linalg.norm(np.ptp(model, axis=0)))
    voxel = cfg.voxel_m or max(diag / 60.0, cloud_resolution(model))
    radius = cfg.radius_m or 8.0 * voxel
    model_ds = voxel_sample(model, voxel).centroids_m
    if cfg.model_keypoints == "dense":
        model_kp = voxel_sample(model_ds, cfg.dense_spacing * voxel).centroids_m
    else:
        model_kp = detect_keypoints(model_ds, _detector(cfg, radius)).points_m
    up = None if cfg.up_m is None else np.asarray(cfg.up_m, dtype=np.float64)
    # With a viewpoint, the model's LRFs face outwards (away from its centroid).
    outward = None if cfg.viewpoint_m is None else model_kp - model_ds.mean(axis=0)
    dm = compute_descriptors(model_ds, model_kp, cfg.descriptor(radius), z_toward=outward, up=up)
    return _ModelFeatures(
        model, diag, voxel, radius, model_ds, model_kp, dm, (time.perf_counter() - t0) * 1e3
    )


def _detector(cfg: RegistrationConfig, radius_m: float) -> SbpConfig:
    # Registration clouds are voxel-downsampled already, and its NMS is dense (0.5 r), where
    # mean-shift refinement would draw neighbouring keypoints onto one mode: one plain step.
    return SbpConfig(
        radius_m=radius_m,
        rare_fraction=cfg.rare_fraction,
        nms_radius=0.5,
        max_voxel_points=None,
        refine_iterations=1,
        refine_radius=1.5,
        # Registration is tuned on the point-centred saliency and the signed types.
        symmetric_type=False,
        saliency="variation",
    )


def register_model(
    model_points: object, scene_points: object, config: RegistrationConfig | None = None
) -> RegistrationResult:
    """Find the pose of the object `model_points` (N, 3) in `scene_points` (M, 3), metres.

    Raises CloudError for empty, non-finite or wrongly shaped clouds, and when the model is
    much larger than the scene. A pose is always returned; `found` says whether it is
    confident (fitness >= config.min_fitness).
    """
    cfg = config or RegistrationConfig()
    t0 = time.perf_counter()
    model = _model_features(as_points(model_points, name="model", min_points=10), cfg)
    return _register(model, as_points(scene_points, name="scene", min_points=10), cfg, t0)


def _register(
    model: _ModelFeatures, scene: FloatArray, cfg: RegistrationConfig, t0: float
) -> RegistrationResult:
    """register_model on prepared model features; `t0` is when the work started (timing)."""
    import open3d as o3d

    timing: dict[str, float] = {"model_features": model.ms}
    t_scene = time.perf_counter()
    scene_diag = float(np.linalg.norm(np.ptp(scene, axis=0)))
    if model.diag_m > 1.5 * scene_diag:
        raise CloudError(
            f"model ({model.diag_m:.3f} m across) is larger than the scene ({scene_diag:.3f} m across)"
        )
    voxel, radius = model.voxel_m, model.radius_m
    inlier_m = cfg.inlier_m or 1.5 * voxel
    icp_m = cfg.icp_distance_m or 1.5 * voxel
    model_ds, model_kp, dm = model.downsampled, model.keypoints, model.descriptors
    scene_ds = voxel_sample(scene, voxel).centroids_m
    timing["downsample"] = (time.perf_counter() - t_scene) * 1e3

    t1 = time.perf_counter()
    if cfg.scene_keypoints == "dense":
        scene_kp = voxel_sample(scene_ds, cfg.dense_spacing * voxel).centroids_m
    else:
        scene_kp = detect_keypoints(scene_ds, _detector(cfg, radius)).points_m
    viewpoint = None if cfg.viewpoint_m is None else np.asarray(cfg.viewpoint_m, dtype=np.float64)
    up = None if cfg.up_m is None else np.asarray(cfg.up_m, dtype=np.float64)
    facing = None if viewpoint is None else viewpoint - scene_kp
    ds = compute_descriptors(scene_ds, scene_kp, cfg.descriptor(radius), z_toward=facing, up=up)
    timing["features"] = (time.perf_counter() - t1) * 1e3

    t2 = time.perf_counter()
    src = np.zeros((0, 3))
    dst = np.zeros((0, 3))
    hamming = np.zeros(0)
    if len(model_kp) and len(scene_kp):
        if cfg.model_keypoints == "dense":
            idx, dist = knn_hamming(ds.packed, dm.packed, cfg.k_matches)
            src = model_kp[idx.ravel()]
            dst = np.repeat(scene_kp, idx.shape[1], axis=0)
        else:
            idx, dist = knn_hamming(dm.packed, ds.packed, cfg.k_matches)
            src = np.repeat(model_kp, idx.shape[1], axis=0)
            dst = scene_kp[idx.ravel()]
        hamming = dist.ravel().astype(np.float64)
    timing["matching"] = (time.perf_counter() - t2) * 1e3

    t3 = time.perf_counter()
    pose, mask = ransac_pose(
        src, dst, inlier_m=inlier_m, iterations=cfg.ransac_iterations, seed=cfg.seed,
        quality=-hamming if cfg.prioritised else None,
    )  # fmt: skip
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

    scene_tree = cKDTree(scene_ds)

    def score(candidate: FloatArray) -> float:
        """The fitness of a pose: of the visible side with a viewpoint."""
        if viewpoint is not None:
            return visible_fitness(model_ds, scene_ds, candidate, viewpoint, icp_m, scene_tree=scene_tree)
        return float(reg.evaluate_registration(source, target, icp_m, candidate).fitness)

    # Point-to-plane ICP, then point-to-point if that lost fitness, else the RANSAC pose: on
    # near-cylindrical patches point-to-plane is degenerate (sliding along the axis is free)
    # and can jump far from a good RANSAC pose (sim soup can: ADD-S 2.8 mm -> 45 mm).
    ransac_fit = score(pose)
    chosen, fitness = pose, ransac_fit
    for estimation in (
        reg.TransformationEstimationPointToPlane(),
        reg.TransformationEstimationPointToPoint(),
    ):
        icp = reg.registration_icp(
            source,
            target,
            icp_m,
            pose,
            estimation,
            reg.ICPConvergenceCriteria(max_iteration=cfg.icp_iterations),
        )
        refined = np.asarray(icp.transformation).copy()
        refined_fit = score(refined)
        if refined_fit >= ransac_fit - 0.02:
            chosen, fitness = refined, refined_fit
            break
    pose = chosen
    rmse = float(reg.evaluate_registration(source, target, icp_m, pose).inlier_rmse)
    posed = model_ds @ pose[:3, :3].T + pose[:3, 3]
    coverage = float(np.mean(cKDTree(posed).query(scene_ds, distance_upper_bound=icp_m)[0] <= icp_m))
    timing["icp"] = (time.perf_counter() - t4) * 1e3
    timing["total"] = (time.perf_counter() - t0) * 1e3
    return RegistrationResult(
        scene_from_model=pose,
        fitness=fitness,
        inlier_rmse_m=rmse,
        inlier_ratio=float(mask.mean()) if len(mask) else 0.0,
        n_correspondences=len(src),
        n_model_keypoints=len(model_kp),
        n_scene_keypoints=len(scene_kp),
        found=fitness >= cfg.min_fitness and int(mask.sum()) >= 3,
        timing_ms=timing,
        scene_coverage=coverage,
    )


def candidate_segments(
    scene_m: FloatArray,
    model_diag_m: float,
    *,
    plane_distance_m: float = 0.012,
    min_plane_fraction: float = 0.05,
    cluster_voxel_m: float = 0.01,
    min_points: int = 50,
    local_plane_fraction: float = 0.25,
) -> list[FloatArray]:
    """Parts of a scene that could be the object: RANSAC planes of at least `min_plane_fraction`
    of the scene removed (floor, walls, table and counter tops), the rest split into connected
    `cluster_voxel_m` voxel components, and those kept whose extent is within 1.5x of the
    model's, largest first (the segmentation of the semantic map's RGS method). 1 cm voxels
    keep objects that stand a few centimetres apart separate (2 cm merged the sim's cracker box
    with its neighbours) and still connect the points of a 320x240 view out to about 2.9 m,
    where their spacing reaches 1 cm. A component up to 4x the model's extent (an object
    touching a surface that was too small a part of the scene to be removed as a plane) loses
    its own planes of at least `local_plane_fraction` of its points and is split again."""
    from perception.objects.segmentation import remove_planes

    pts = as_points(scene_m, name="scene", min_points=10)
    keep = remove_planes(
        pts.astype(np.float32),
        distance_m=plane_distance_m,
        min_fraction=min_plane_fraction,
        max_planes=8,
        seed=0,
    )
    rest = pts[keep]
    if len(rest) < min_points:
        return []
    out = []
    for part, oversized in _components(rest, model_diag_m, cluster_voxel_m, min_points):
        if not oversized:
            out.append(part)
            continue
        # An object against a wall or a cupboard side too small to be one of the scene's
        # planes: remove the part's own dominant planes and split what is left again.
        local = remove_planes(
            part.astype(np.float32),
            distance_m=plane_distance_m,
            min_fraction=local_plane_fraction,
            max_planes=2,
            seed=0,
        )
        out += [
            p for p, big in _components(part[local], model_diag_m, cluster_voxel_m, min_points) if not big
        ]
    return sorted(out, key=len, reverse=True)


def _components(
    points: FloatArray, model_diag_m: float, voxel_m: float, min_points: int
) -> list[tuple[FloatArray, bool]]:
    """Connected voxel components of at least `min_points` whose extent could hold the model:
    (points, oversized), oversized meaning up to 4x the model's diagonal (so possibly the
    object merged with a surface), the others within 1.5x of it."""
    from perception.objects.cloud import voxel_components

    if len(points) < min_points:
        return []
    labels = voxel_components(points, voxel_m)
    out = []
    for k in np.unique(labels):
        part = points[labels == k]
        if len(part) < min_points:
            continue
        diag = float(np.linalg.norm(np.ptp(part, axis=0)))
        if model_diag_m / 1.5 <= diag <= 1.5 * model_diag_m:
            out.append((part, False))
        elif 1.5 * model_diag_m < diag <= 4.0 * model_diag_m:
            out.append((part, True))
    return out


def register_segmented(
    model_points: object,
    scene_points: object,
    config: RegistrationConfig | None = None,
    *,
    max_segments: int = 8,
    min_coverage: float = 0.7,
) -> tuple[RegistrationResult, int]:
    """Register a model into each candidate segment of the scene (:func:`candidate_segments`)
    and keep the best fit; returns it and the number of segments tried. With no candidate
    segment the whole scene is used. Small objects are a few percent of a room view, too few
    correct correspondences for RANSAC; their segment is mostly the object.

    In a segment, `found` also needs the posed model to explain `min_coverage` of the
    segment's points: a smaller model that fits onto part of another object (a soup can on
    the side of the sim's mustard bottle: fitness 0.62 but coverage 0.48) is not found, while
    the right models cover their segments fully (1.00 for the sim's mustard bottle and cracker
    box)."""
    cfg = config or RegistrationConfig()
    t0 = time.perf_counter()
    model = _model_features(as_points(model_points, name="model", min_points=10), cfg)
    scene = as_points(scene_points, name="scene", min_points=10)
    segments = candidate_segments(scene, model.diag_m)[:max_segments]
    if not segments:
        return _register(model, scene, cfg, t0), 0
    best: RegistrationResult | None = None
    for part in segments:
        result = _register(model, part, cfg, time.perf_counter())
        if result.found and result.scene_coverage < min_coverage:
            result = replace(result, found=False)
        if best is None or (result.found, result.fitness) > (best.found, best.fitness):
            best = result
    assert best is not None
    return best, len(segments)


def visible_fitness(
    model_m: FloatArray,
    scene_m: FloatArray,
    scene_from_model: FloatArray,
    viewpoint_m: FloatArray,
    distance_m: float,
    *,
    scene_tree: cKDTree | None = None,
) -> float:
    """Fraction of the posed model's points visible from `viewpoint_m` (open3d's hidden point
    removal) that have a scene point within `distance_m` (`scene_tree`: a KD-tree of
    `scene_m`, to reuse across calls)."""
    import open3d as o3d

    posed = model_m @ scene_from_model[:3, :3].T + scene_from_model[:3, 3]
    if len(posed) < 4:
        return 0.0
    cloud = o3d.geometry.PointCloud(o3d.utility.Vector3dVector(posed))
    diameter = float(np.linalg.norm(np.ptp(posed, axis=0)))
    try:
        _, visible = cloud.hidden_point_removal(viewpoint_m, 100.0 * max(diameter, 1e-6))
    except RuntimeError:  # degenerate (flat or collinear) hull: count every point
        visible = list(range(len(posed)))
    if not visible:
        return 0.0
    tree = scene_tree if scene_tree is not None else cKDTree(scene_m)
    d = tree.query(posed[np.asarray(visible)], distance_upper_bound=distance_m)[0]
    return float(np.mean(d <= distance_m))


def pose_error(estimate: FloatArray, truth: FloatArray) -> tuple[float, float]:
    """Translation error (m) and rotation error (deg) between two 4x4 poses."""
    dt = float(np.linalg.norm(estimate[:3, 3] - truth[:3, 3]))
    r = estimate[:3, :3].T @ truth[:3, :3]
    angle = np.degrees(np.arccos(np.clip((np.trace(r) - 1.0) / 2.0, -1.0, 1.0)))
    return dt, float(angle)


def nearest_distance(points_m: FloatArray, reference_m: FloatArray) -> FloatArray:
    """Distance (m) from each point to its nearest reference point."""
    return np.asarray(cKDTree(reference_m).query(points_m)[0])
