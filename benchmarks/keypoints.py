"""3D keypoint benchmark (Tombari et al. form): SBP vs SBP without LRF vs ISS, and SBP vs FPFH.

Datasets built from real meshes in ../shared/data/meshes (Stanford bunny, YCB objects via
pybullet-object-models, common 3D test models; licences in each folder's README/LICENSE):
- Retrieval: each scene holds `models_per_scene` whole models with random poses, every model
  resampled independently of its model cloud, plus Gaussian noise of 0.1/0.3/0.5 mesh
  resolutions (mr, the model clouds' median point spacing).
- Random Views: 2.5D views of such scenes, ray cast with open3d's RaycastingScene from a
  random viewpoint, same noise levels.
Ground truth: scene_from_model for every instance. Scales: support radius in mr.

Measures, in one run: absolute and relative repeatability (a model keypoint transformed by
the ground truth is repeatable when its nearest scene keypoint is within eps = 2 mr;
relative = repeatable / model keypoints visible in the scene), time per input point of each
detector, precision-recall of SBP descriptors vs FPFH on the same SBP keypoints (model
keypoints matched to scene keypoints; correct when within eps of the ground truth; recall over
the model keypoints that have a scene keypoint within eps; descriptor radius 2x the support
radius for both), and time per correspondence. Writes report.json, report.md and PNG plots to the output folder.

    python benchmarks/keypoints.py [--quick] [--out DIR]     (or: hri keypoints bench)
"""

from __future__ import annotations

import argparse
import json
import os
import time
from dataclasses import asdict, dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np
from scipy.spatial import cKDTree
from scipy.spatial.transform import Rotation

REPO = Path(__file__).resolve().parents[1]
DEFAULT_OUT = REPO / "benchmarks" / "results" / "keypoints"
MODEL_FILES = {
    "bunny": "stanford_bunny/bun_zipper.ply",
    "mustard": "ycb/pybullet_object_models/ycb_objects/YcbMustardBottle/textured_simple_reoriented.obj",
    "drill": "ycb/pybullet_object_models/ycb_objects/YcbPowerDrill/textured_simple_reoriented.obj",
    "cracker": "ycb/pybullet_object_models/ycb_objects/YcbCrackerBox/textured_simple_reoriented.obj",
    "teapot": "common_3d_test_models/data/teapot.obj",
    "cow": "common_3d_test_models/data/cow.obj",
    "spot": "common_3d_test_models/data/spot.obj",
}
DETECTORS = ("SBP", "SBP-noLRF", "ISS")


def shared_data_dir() -> Path:
    """The shared data folder: $HRI_SHARED_DATA, else ../shared/data next to the repository."""
    env = os.environ.get("HRI_SHARED_DATA")
    path = Path(env) if env else REPO / ".." / "shared" / "data"
    if not (path / "meshes").is_dir():
        raise FileNotFoundError(
            f"shared data not found at {path.resolve()} (expected a meshes/ folder); set HRI_SHARED_DATA"
        )
    return path.resolve()


@dataclass(frozen=True, kw_only=True)
class BenchConfig:
    """Benchmark size. scales_mr: support radii in mesh resolutions; noise_mr: noise sigmas."""

    models: tuple[str, ...] = tuple(MODEL_FILES)
    model_points: int = 6000
    scales_mr: tuple[float, ...] = (6.0, 9.0, 12.0, 15.0)
    noise_mr: tuple[float, ...] = (0.1, 0.3, 0.5)
    n_scenes: int = 8
    n_views: int = 8
    models_per_scene: int = 3
    eps_mr: float = 2.0
    pr_scale_mr: float = 9.0
    #: SBP descriptor layouts besides the default one whose precision-recall is measured too
    #: (descriptor size against distinctiveness, thesis Table 5.2): (occupancy grid, height bits)
    #: (8, 8, 1) + height bits is the earlier hand-made 16-byte layout, beside the learned one
    sbp_grids: tuple[tuple[tuple[int, int, int], bool], ...] = (
        ((8, 8, 1), True),
        ((8, 8, 2), True),
        ((8, 8, 4), True),
    )
    diagonal_m: float = 0.2
    seed: int = 0

    @staticmethod
    def quick() -> BenchConfig:
        return BenchConfig(
            models=("bunny", "mustard", "teapot"),
            model_points=3000,
            scales_mr=(6.0, 10.0),
            n_scenes=2,
            n_views=2,
            pr_scale_mr=6.0,
            sbp_grids=(),
        )


@dataclass
class Scene:
    """A benchmark scene: points (N, 3) and its instances (model name, scene_from_model 4x4)."""

    points_m: np.ndarray
    instances: list[tuple[str, np.ndarray]] = field(default_factory=list)


def load_meshes(cfg: BenchConfig, data: Path, files: dict[str, str] | None = None) -> dict[str, Any]:
    """Meshes `cfg.models` (paths under data/meshes in `files`, default MODEL_FILES) scaled to
    `diagonal_m` and centred at the origin."""
    import trimesh

    files = MODEL_FILES if files is None else files
    meshes = {}
    for name in cfg.models:
        mesh = trimesh.load(data / "meshes" / files[name], force="mesh")
        mesh.apply_translation(-mesh.bounds.mean(axis=0))
        mesh.apply_scale(cfg.diagonal_m / float(np.linalg.norm(mesh.extents)))
        meshes[name] = mesh
    return meshes


def sample_surface(mesh: Any, n: int, seed: int) -> np.ndarray:
    import trimesh

    pts, _ = trimesh.sample.sample_surface_even(mesh, n, seed=seed)
    return np.asarray(pts, dtype=np.float64)


def random_pose(rng: np.random.Generator, offset_m: np.ndarray) -> np.ndarray:
    pose = np.eye(4)
    pose[:3, :3] = Rotation.random(random_state=int(rng.integers(1 << 31))).as_matrix()
    pose[:3, 3] = offset_m
    return pose


def layout(rng: np.random.Generator, cfg: BenchConfig) -> list[tuple[str, np.ndarray]]:
    names = rng.choice(cfg.models, size=min(cfg.models_per_scene, len(cfg.models)), replace=False)
    spacing = 1.2 * cfg.diagonal_m
    return [(str(n), random_pose(rng, np.array([i * spacing, 0.0, 0.0]))) for i, n in enumerate(names)]


def make_retrieval(meshes: dict[str, Any], cfg: BenchConfig, rng: np.random.Generator) -> list[Scene]:
    scenes = []
    for _ in range(cfg.n_scenes):
        inst = layout(rng, cfg)
        parts = [
            sample_surface(meshes[n], cfg.model_points, int(rng.integers(1 << 31))) @ T[:3, :3].T + T[:3, 3]
            for n, T in inst
        ]
        scenes.append(Scene(np.vstack(parts), inst))
    return scenes


def make_views(meshes: dict[str, Any], cfg: BenchConfig, rng: np.random.Generator, mr: float) -> list[Scene]:
    import open3d as o3d

    scenes = []
    for _ in range(cfg.n_views):
        inst = layout(rng, cfg)
        rc = o3d.t.geometry.RaycastingScene()
        for n, T in inst:
            mesh = meshes[n].copy()
            mesh.apply_transform(T)
            rc.add_triangles(
                o3d.core.Tensor(np.asarray(mesh.vertices, np.float32)),
                o3d.core.Tensor(np.asarray(mesh.faces, np.uint32)),
            )
        centre = np.mean([T[:3, 3] for _, T in inst], axis=0)
        direction = rng.normal(size=3)
        direction[2] = abs(direction[2]) + 0.3
        distance = 1.0
        eye = centre + distance * direction / np.linalg.norm(direction)
        fov_deg = 40.0
        # One ray per mr at the scene: pixel footprint ~ mr.
        width = int(np.ceil(2 * distance * np.tan(np.radians(fov_deg / 2)) / mr))
        rays = rc.create_rays_pinhole(
            fov_deg=fov_deg,
            center=o3d.core.Tensor(centre.astype(np.float32)),
            eye=o3d.core.Tensor(eye.astype(np.float32)),
            up=o3d.core.Tensor(np.array([0, 0, 1], np.float32)),
            width_px=width,
            height_px=width,
        )
        hit = rc.cast_rays(rays)
        t = hit["t_hit"].numpy().ravel()
        r = rays.numpy().reshape(-1, 6)
        ok = np.isfinite(t)
        pts = r[ok, :3] + t[ok, None] * r[ok, 3:]
        scenes.append(Scene(pts.astype(np.float64), inst))
    return scenes


def detect(name: str, points: np.ndarray, radius_m: float) -> tuple[np.ndarray, float]:
    """Keypoint positions (K, 3) and seconds taken by detector `name`."""
    from perception.keypoints import SbpConfig, detect_keypoints

    t0 = time.perf_counter()
    if name == "ISS":
        import open3d as o3d

        pc = o3d.geometry.PointCloud(o3d.utility.Vector3dVector(points))
        kp = o3d.geometry.keypoint.compute_iss_keypoints(pc, salient_radius=radius_m, non_max_radius=radius_m)
        out = np.asarray(kp.points)
    else:
        out = detect_keypoints(points, SbpConfig(radius_m=radius_m, use_lrf=name == "SBP")).points_m
    return out.reshape(-1, 3), time.perf_counter() - t0


def repeatability(
    model_kp: np.ndarray, scene_kp: np.ndarray, scene_tree: cKDTree, pose: np.ndarray, eps_m: float
) -> tuple[int, int]:
    """(repeatable, visible) model keypoints for one instance (Tombari et al. 2013)."""
    moved = model_kp @ pose[:3, :3].T + pose[:3, 3]
    visible = scene_tree.query(moved, distance_upper_bound=eps_m)[0] < eps_m
    if len(scene_kp) == 0 or not visible.any():
        return 0, int(visible.sum())
    d = cKDTree(scene_kp).query(moved[visible])[0]
    return int((d < eps_m).sum()), int(visible.sum())


def fpfh(points: np.ndarray, keypoints: np.ndarray, radius_m: float, mr: float) -> tuple[np.ndarray, float]:
    """FPFH (K, 33) at the input points nearest to `keypoints`, and seconds (normals excluded)."""
    import open3d as o3d

    reg = o3d.pipelines.registration
    pc = o3d.geometry.PointCloud(o3d.utility.Vector3dVector(points))
    pc.estimate_normals(o3d.geometry.KDTreeSearchParamRadius(4 * mr))
    pc.normals = o3d.utility.Vector3dVector(_oriented(points, np.asarray(pc.normals), 4 * mr))
    idx = cKDTree(points).query(keypoints)[1] if len(keypoints) else np.zeros(0, int)
    # open3d returns the features of the *sorted unique* indices, not in the order given.
    uniq, back = np.unique(idx, return_inverse=True)
    t0 = time.perf_counter()
    feat = reg.compute_fpfh_feature(pc, o3d.geometry.KDTreeSearchParamRadius(radius_m), uniq.tolist())
    data = np.asarray(feat.data).T
    return data[back.ravel()].copy(), time.perf_counter() - t0


def _oriented(points: np.ndarray, normals: np.ndarray, radius_m: float) -> np.ndarray:
    """Flip normals to point away from their neighbourhood's centroid (outwards on convex parts).

    Unoriented normals give FPFH a random sign per point; the same local rule on model and
    scene makes the baseline's normals consistent without knowing the viewpoint.
    """
    from perception.keypoints._cloud import radius_neighbours

    nb = radius_neighbours(points, cKDTree(points), radius_m)
    cnt = np.maximum(np.bincount(nb.query, minlength=len(points)), 1)
    centroid = np.stack(
        [np.bincount(nb.query, weights=points[nb.support, k], minlength=len(points)) for k in range(3)], 1
    )
    outward = points - centroid / cnt[:, None]
    sign = np.where(np.einsum("nk,nk->n", outward, normals) < 0, -1.0, 1.0)
    return normals * sign[:, None]


def pr_curve(ratio: np.ndarray, correct: np.ndarray, n_positive: int) -> dict[str, list[float] | float]:
    """Recall and 1-precision as the NNDR threshold grows; AUC of precision over recall."""
    order = np.argsort(ratio, kind="stable")
    tp = np.cumsum(correct[order])
    n = np.arange(1, len(order) + 1)
    recall = tp / max(n_positive, 1)
    precision = tp / n
    auc = float(np.trapezoid(precision, recall)) if len(order) > 1 else 0.0
    step = max(len(order) // 50, 1)
    return {
        "recall": recall[::step].round(4).tolist(),
        "one_minus_precision": (1 - precision[::step]).round(4).tolist(),
        "auc": auc,
        "max_recall": float(recall[-1]) if len(recall) else 0.0,
    }


def run(cfg: BenchConfig, out_dir: Path, *, log: Any = print) -> dict[str, Any]:
    """Run the whole benchmark and write report.json, report.md and plots to `out_dir`."""
    from perception.keypoints import FPFH_BYTES, SHOT_BYTES, DescriptorConfig

    t_start = time.perf_counter()
    load_start = os.getloadavg()[0]
    data = shared_data_dir()
    rng = np.random.default_rng(cfg.seed)
    meshes = load_meshes(cfg, data)
    models = {n: sample_surface(m, cfg.model_points, 1000 + i) for i, (n, m) in enumerate(meshes.items())}
    mr = float(np.mean([np.median(cKDTree(p).query(p, k=2)[0][:, 1]) for p in models.values()]))
    log(f"models {list(models)}  mr = {mr * 1e3:.2f} mm")
    base = {"Retrieval": make_retrieval(meshes, cfg, rng), "RandomViews": make_views(meshes, cfg, rng, mr)}
    eps = cfg.eps_mr * mr
    rep: dict[str, Any] = {}
    timing: dict[str, dict[str, list[float]]] = {d: {"seconds": [], "points": []} for d in DETECTORS}
    timing_by_scale: dict[str, dict[str, list[float]]] = {}
    pr: dict[str, Any] = {}
    match_time: dict[str, Any] = {}
    desc_time = {k: [0.0, 0] for k in TIMED_DESCRIPTORS}
    model_desc: dict[tuple[str, str, float], np.ndarray] = {}  # (model, method, radius) -> descriptors
    grid_bytes = {_grid_name(g): _variant_config(g, 1.0).n_bytes for g in cfg.sbp_grids}
    dcfg_bytes = DescriptorConfig(radius_m=1.0).n_bytes
    compact_bytes = DescriptorConfig.compact(1.0).n_bytes
    for scale in cfg.scales_mr:
        radius = scale * mr
        model_kp = {d: {n: detect(d, p, radius)[0] for n, p in models.items()} for d in DETECTORS}
        tscale = timing_by_scale.setdefault(str(scale), {d: 0.0 for d in DETECTORS} | {"points": 0.0})
        for dataset, scenes in base.items():
            for noise in cfg.noise_mr:
                key = f"{dataset}|{scale:g}|{noise:g}"
                acc = {d: [0, 0, 0] for d in DETECTORS}  # repeatable, visible, instances
                pr_acc: dict[str, list[np.ndarray]] = {k: [] for k in _pr_methods(cfg)}
                n_pos = 0
                do_pr = scale == cfg.pr_scale_mr
                for scene in scenes:
                    pts = scene.points_m + rng.normal(0.0, noise * mr, scene.points_m.shape)
                    tree = cKDTree(pts)
                    for d in DETECTORS:
                        kp, dt = detect(d, pts, radius)
                        timing[d]["seconds"].append(dt)
                        timing[d]["points"].append(len(pts))
                        tscale[d] += dt
                        for n, pose in scene.instances:
                            r_, v_ = repeatability(model_kp[d][n], kp, tree, pose, eps)
                            acc[d][0] += r_
                            acc[d][1] += v_
                            acc[d][2] += 1
                        if d == "SBP" and do_pr:
                            n_pos += _pr_scene(
                                pts, kp, scene, models, model_kp["SBP"], radius, mr, pr_acc,
                                match_time, desc_time, cfg.sbp_grids, model_desc,
                            )  # fmt: skip
                    tscale["points"] += len(pts)
                rep[key] = {
                    d: {
                        "absolute": a[0] / max(a[2], 1),
                        "relative": a[0] / max(a[1], 1),
                        "visible": a[1] / max(a[2], 1),
                    }
                    for d, a in acc.items()
                }
                if do_pr:
                    pr[f"{dataset}|{noise:g}"] = {
                        k: pr_curve(v[0], v[1].astype(bool), n_pos)
                        if v
                        else pr_curve(np.zeros(0), np.zeros(0), 1)
                        for k, v in ((k, _cat(vv)) for k, vv in pr_acc.items())
                    }
                log(
                    f"{key:24s} "
                    + "  ".join(
                        f"{d} {rep[key][d]['relative']:.3f} ({rep[key][d]['absolute']:.1f})"
                        for d in DETECTORS
                    )
                )
    us_per_point = {d: 1e6 * sum(t["seconds"]) / max(sum(t["points"]), 1) for d, t in timing.items()}
    us_by_scale = {
        s: {d: 1e6 * v[d] / max(v["points"], 1) for d in DETECTORS} for s, v in timing_by_scale.items()
    }
    us_per_corr = _time_matching(match_time)
    us_per_desc = {k: 1e6 * v[0] / max(v[1], 1) for k, v in desc_time.items()}
    report = _summarise(
        cfg, mr, rep, pr, us_per_point, us_by_scale, us_per_corr, us_per_desc,
        {"SBP": dcfg_bytes, "SBP-16": compact_bytes, "FPFH": FPFH_BYTES, "SHOT": SHOT_BYTES} | grid_bytes,
    )  # fmt: skip
    report["wall_s"] = time.perf_counter() - t_start
    report["load_average"] = {"start": load_start, "end": os.getloadavg()[0], "cpus": os.cpu_count()}
    out_dir.mkdir(parents=True, exist_ok=True)
    (out_dir / "report.json").write_text(json.dumps(report, indent=1))
    (out_dir / "report.md").write_text(_markdown(report))
    _plots(report, out_dir)
    log(f"wrote {out_dir} in {report['wall_s']:.1f} s")
    return report


#: descriptors whose matching is timed (SBP: the default layout, SBP-16: the compact one)
TIMED_DESCRIPTORS = ("SBP", "SBP-16", "FPFH")


def _grid_name(variant: tuple[tuple[int, int, int], bool]) -> str:
    grid, height_bits = variant
    return "SBP " + "x".join(map(str, grid)) + ("+h" if height_bits else "")


def _variant_config(variant: tuple[tuple[int, int, int], bool], radius_m: float) -> Any:
    from perception.keypoints import DescriptorConfig

    grid, height_bits = variant
    return DescriptorConfig(radius_m=radius_m, grid=grid, height_bits=height_bits)


def _pr_methods(cfg: BenchConfig) -> list[str]:
    return ["SBP", "SBP-16", "FPFH"] + [_grid_name(g) for g in cfg.sbp_grids]


def _numpy_hamming_two(query: np.ndarray, train: np.ndarray, *, max_ratio: float) -> None:
    """The reference brute force in numpy (all-pairs distances, two smallest per row)."""
    from perception.keypoints.matching import hamming_matrix

    dist = hamming_matrix(query, train)
    two = np.partition(dist, 1, axis=1)[:, :2] if dist.shape[1] > 1 else dist
    _ = two[:, 0] <= max_ratio * two[:, -1]


def _faiss_l2_two(query: np.ndarray, train: np.ndarray, *, max_ratio: float) -> Any:
    """Exact brute-force L2 (faiss IndexFlatL2, BLAS), the fastest exact float matcher here,
    returning ratio-tested Matches as the library's matchers do."""
    import faiss

    from perception.keypoints.matching import Matches

    index = faiss.IndexFlatL2(query.shape[1])
    index.add(np.ascontiguousarray(train, dtype=np.float32))
    dist, idx = index.search(np.ascontiguousarray(query, dtype=np.float32), 2)
    d = np.sqrt(np.maximum(dist, 0.0)).astype(np.float64)
    return Matches(
        np.arange(len(query), dtype=np.int64), idx[:, 0].astype(np.int64), d[:, 0], d[:, 1]
    ).filtered(max_ratio)


def _time_matching(sets: dict[str, Any], *, repeats: int = 15) -> dict[str, dict[str, float]]:
    """Microseconds per correspondence (nearest and second nearest neighbour for the ratio
    test), on the same keypoints for every method, by two protocols:
    - "pooled" (the target's): all model descriptors of the run against all scene descriptors
      of the run in one call (thousands each), where the matching itself dominates;
    - "pairs": the benchmark's own matching calls, each model instance's keypoint descriptors
      (queries) against its scene's (train), tens each, as registration matches one model into
      one scene; the time of all calls over all their queries. At these sizes each call's fixed
      overhead (index set-up, result arrays) dominates for every matcher.
    Any index is built inside the timed call. Everything runs on one thread (faiss/OpenMP and
    BLAS pinned to 1). Best of `repeats` interleaved repeats (the intrinsic cost; the median is
    kept beside it as `<method>_median`, which includes the machine's background load). Methods:
    SBP: exact Hamming in faiss (perception.keypoints.match_hamming);
    SBP-16: the same on the 16-byte compact layout (DescriptorConfig.compact, learned bits);
    SBP-numpy: the same distances by numpy popcount, the reference brute force;
    FPFH: scipy's KD-tree, the classic way (PCL/open3d use FLANN KD-trees);
    FPFH-flat: exact brute-force L2 in faiss (BLAS), which beats the KD-tree in 33 dimensions.
    """
    import faiss
    from threadpoolctl import threadpool_limits

    from perception.keypoints.matching import match_float, match_hamming

    methods = {
        "SBP": ("SBP", match_hamming),
        "SBP-16": ("SBP-16", match_hamming),
        "SBP-numpy": ("SBP", _numpy_hamming_two),
        "FPFH": ("FPFH", match_float),
        "FPFH-flat": ("FPFH", _faiss_l2_two),
    }
    calls: dict[str, dict[str, list[tuple[np.ndarray, np.ndarray]]]] = {"pairs": {}, "pooled": {}}
    for kind in TIMED_DESCRIPTORS:
        pairs = [p for p in sets.get(kind + "_sets", []) if len(p[0]) and len(p[1])]
        if pairs:
            seen: dict[int, np.ndarray] = {}
            for p in pairs:
                seen.setdefault(id(p[1]), p[1])
            calls["pairs"][kind] = pairs
            calls["pooled"][kind] = [
                (np.concatenate([p[0] for p in pairs]), np.concatenate(list(seen.values())))
            ]
    out: dict[str, dict[str, float]] = {}
    threads = faiss.omp_get_max_threads()
    faiss.omp_set_num_threads(1)
    try:
        with threadpool_limits(1):
            for protocol, by_kind in calls.items():
                times: dict[str, list[float]] = {n: [] for n, (kind, _) in methods.items() if kind in by_kind}
                # Interleaved repeats: every method sees the same background load.
                for _ in range(repeats):
                    for name in times:
                        kind, fn = methods[name]
                        t0 = time.perf_counter()
                        for q, t in by_kind[kind]:
                            fn(q, t, max_ratio=0.8)
                        times[name].append(time.perf_counter() - t0)
                res: dict[str, float] = {}
                for name, (kind, _) in methods.items():
                    if name not in times:
                        res[name] = float("nan")
                        continue
                    n_q = sum(len(q) for q, _ in by_kind[kind])
                    res[name] = 1e6 * min(times[name]) / n_q
                    res[name + "_median"] = 1e6 * float(np.median(times[name])) / n_q
                    res[name + "_queries"] = float(n_q)
                    res[name + "_train"] = float(np.mean([len(t) for _, t in by_kind[kind]]))
                    res[name + "_calls"] = float(len(by_kind[kind]))
                out[protocol] = res
    finally:
        faiss.omp_set_num_threads(threads)
    return out


def _cat(parts: list[np.ndarray]) -> tuple[np.ndarray, np.ndarray] | None:
    if not parts:
        return None
    arr = np.concatenate(parts, axis=0)
    return arr[:, 0], arr[:, 1]


def _pr_scene(pts, kp, scene, models, model_kp, radius, mr, pr_acc, match_time, desc_time,
              grids, model_desc) -> int:  # fmt: skip
    """Match each present model's keypoints against the scene's keypoints, SBP and FPFH on the
    same keypoints and the same descriptor radius (2x the support radius); SBP also with the
    other occupancy `grids`. A match is correct when the matched scene keypoint lies within eps
    (2 mr) of the ground-truth-transformed model keypoint; returns the possible correspondences
    (model keypoints with a scene keypoint within eps), the denominator of recall.
    `model_desc` caches each model's descriptors, keyed by (model, method, radius): they do
    not depend on the scene."""
    from perception.keypoints import DescriptorConfig, compute_descriptors
    from perception.keypoints.matching import match_float, match_hamming

    if len(kp) == 0:
        return 0
    eps = 2.0 * mr
    d_radius = 2.0 * radius
    dcfg = DescriptorConfig(radius_m=d_radius)
    ccfg = DescriptorConfig.compact(d_radius)
    t0 = time.perf_counter()
    ds = compute_descriptors(pts, kp, dcfg).packed
    desc_time["SBP"][0] += time.perf_counter() - t0
    desc_time["SBP"][1] += len(kp)
    t0 = time.perf_counter()
    ds16 = compute_descriptors(pts, kp, ccfg).packed
    desc_time["SBP-16"][0] += time.perf_counter() - t0
    desc_time["SBP-16"][1] += len(kp)
    fs, tf = fpfh(pts, kp, d_radius, mr)
    desc_time["FPFH"][0] += tf
    desc_time["FPFH"][1] += len(kp)
    variants = {_grid_name(g): _variant_config(g, d_radius) for g in grids}
    ds_var = {k: compute_descriptors(pts, kp, c).packed for k, c in variants.items()}
    kp_tree = cKDTree(kp)
    n_pos = 0
    for n, pose in scene.instances:
        if len(model_kp[n]) == 0:
            continue
        moved = model_kp[n] @ pose[:3, :3].T + pose[:3, 3]
        n_pos += int((kp_tree.query(moved)[0] < eps).sum())
        if (n, "SBP", d_radius) not in model_desc:
            model_desc[n, "SBP", d_radius] = compute_descriptors(models[n], model_kp[n], dcfg).packed
            model_desc[n, "SBP-16", d_radius] = compute_descriptors(models[n], model_kp[n], ccfg).packed
            model_desc[n, "FPFH", d_radius] = fpfh(models[n], model_kp[n], d_radius, mr)[0]
            for k, c in variants.items():
                model_desc[n, k, d_radius] = compute_descriptors(models[n], model_kp[n], c).packed
        dm, fm = model_desc[n, "SBP", d_radius], model_desc[n, "FPFH", d_radius]
        runs: list[tuple[str, Any, np.ndarray, np.ndarray]] = [
            ("SBP", match_hamming, dm, ds), ("SBP-16", match_hamming, model_desc[n, "SBP-16", d_radius], ds16),
            ("FPFH", match_float, fm, fs),
        ]  # fmt: skip
        runs += [(k, match_hamming, model_desc[n, k, d_radius], ds_var[k]) for k in variants]
        for key, fn, q, t in runs:
            m = fn(q, t, max_ratio=None)
            if key in TIMED_DESCRIPTORS:
                match_time.setdefault(key + "_sets", []).append((q, t))
            correct = np.linalg.norm(kp[m.train] - moved[m.query], axis=1) < eps
            pr_acc[key].append(np.stack([m.ratio, correct.astype(float)], axis=1))
    return n_pos


def _summarise(cfg, mr, rep, pr, us_pt, us_scale, us_corr, us_desc, sizes) -> dict[str, Any]:  # fmt: skip
    low_noise = [k for k in rep if float(k.split("|")[2]) <= 0.3]

    # The target compares SBP with the faster of the two exact FPFH matchers on the pooled
    # call, where matching dominates; on the benchmark's own calls ("pairs", tens of train
    # descriptors each) every matcher's per-call overhead dominates (reported beside it).
    def over_fpfh(protocol: str, sbp: str) -> float:
        t = us_corr[protocol]
        return min(t["FPFH"], t.get("FPFH-flat", np.inf)) / max(t.get(sbp, np.nan), 1e-12)

    matching_ratio = over_fpfh("pooled", "SBP")
    compact_ratio = over_fpfh("pooled", "SBP-16")
    mean_auc = (
        {k: float(np.mean([v[k]["auc"] for v in pr.values()])) for k in ("SBP", "SBP-16", "FPFH")}
        if pr
        else {}
    )
    mean_rel = {d: float(np.mean([rep[k][d]["relative"] for k in low_noise])) for d in DETECTORS}
    return {
        "config": asdict(cfg),
        "mesh_resolution_m": mr,
        "eps_m": cfg.eps_mr * mr,
        "repeatability": rep,
        "precision_recall": pr,
        "detector_us_per_point": us_pt,
        "detector_us_per_point_by_scale": us_scale,
        "descriptor_us_per_keypoint": us_desc,
        "matching_us_per_correspondence": us_corr,
        "descriptor_bytes": sizes,
        "ratios": {
            "iss_over_sbp_time_per_point": us_pt["ISS"] / max(us_pt["SBP"], 1e-12),
            "iss_over_sbp_nolrf_time_per_point": us_pt["ISS"] / max(us_pt["SBP-noLRF"], 1e-12),
            "iss_over_sbp_time_per_point_by_scale": {
                s: v["ISS"] / max(v["SBP"], 1e-12) for s, v in us_scale.items()
            },
            "mean_relative_repeatability_noise_le_0.3": mean_rel,
            "sbp_minus_iss_relative_repeatability": mean_rel["SBP"] - mean_rel["ISS"],
            "fpfh_kdtree_over_sbp_time_per_correspondence": us_corr["pooled"]["FPFH"]
            / max(us_corr["pooled"]["SBP"], 1e-12),
            "fpfh_flat_over_sbp_time_per_correspondence": us_corr["pooled"].get("FPFH-flat", np.nan)
            / max(us_corr["pooled"]["SBP"], 1e-12),
            "fpfh_best_over_sbp_time_per_correspondence": matching_ratio,
            "fpfh_best_over_sbp16_time_per_correspondence": compact_ratio,
            "fpfh_best_over_sbp_time_per_correspondence_pairs": over_fpfh("pairs", "SBP"),
            "fpfh_best_over_sbp16_time_per_correspondence_pairs": over_fpfh("pairs", "SBP-16"),
            "mean_pr_auc": mean_auc,
            "sbp_numpy_over_sbp_time_per_correspondence": us_corr["pooled"].get("SBP-numpy", np.nan)
            / max(us_corr["pooled"]["SBP"], 1e-12),
            "fpfh_over_sbp_descriptor_time": us_desc["FPFH"] / max(us_desc["SBP"], 1e-12),
            "fpfh_over_sbp_bytes": sizes["FPFH"] / sizes["SBP"],
            "shot_over_sbp_bytes": sizes["SHOT"] / sizes["SBP"],
        },
        "targets": {
            "detection_5x_faster_than_iss": us_pt["ISS"] / max(us_pt["SBP"], 1e-12) >= 5.0,
            "repeatability_at_least_iss_noise_le_0.3": mean_rel["SBP"] >= mean_rel["ISS"],
            "nolrf_detection_5x_faster_than_iss": us_pt["ISS"] / max(us_pt["SBP-noLRF"], 1e-12) >= 5.0,
            "nolrf_repeatability_at_least_iss_noise_le_0.3": mean_rel["SBP-noLRF"] >= mean_rel["ISS"],
            "matching_5x_faster_than_fpfh": matching_ratio >= 5.0,
            "compact_matching_5x_faster_than_fpfh": compact_ratio >= 5.0,
            "compact_more_distinctive_than_fpfh": bool(mean_auc) and mean_auc["SBP-16"] > mean_auc["FPFH"],
        },
    }


def _markdown(r: dict[str, Any]) -> str:
    lines = [
        "# 3D keypoint benchmark (SBP vs ISS, SBP descriptor vs FPFH)",
        "",
        f"Mesh resolution mr = {r['mesh_resolution_m'] * 1e3:.2f} mm, eps = {r['config']['eps_mr']} mr; "
        f"wall {r.get('wall_s', 0):.0f} s, seed {r['config']['seed']}, load average "
        f"{r.get('load_average', {}).get('start', float('nan')):.1f} at the start and "
        f"{r.get('load_average', {}).get('end', float('nan')):.1f} at the end. "
        f"Models: {', '.join(r['config']['models'])}.",
        "",
        "## Relative repeatability (absolute in parentheses)",
        "",
        "| dataset | scale (mr) | noise (mr) | " + " | ".join(DETECTORS) + " |",
        "|---|---|---|" + "---|" * len(DETECTORS),
    ]
    for key, v in r["repeatability"].items():
        ds, s, n = key.split("|")
        cells = " | ".join(f"{v[d]['relative']:.3f} ({v[d]['absolute']:.1f})" for d in DETECTORS)
        lines.append(f"| {ds} | {s} | {n} | {cells} |")
    lines += ["", "## Time", "", "| detector | us / input point |", "|---|---|"]
    lines += [f"| {d} | {t:.2f} |" for d, t in r["detector_us_per_point"].items()]
    lines += ["", "| scale (mr) | " + " | ".join(DETECTORS) + " | ISS / SBP |", "|---|" + "---|" * 4]
    for s, v in r["detector_us_per_point_by_scale"].items():
        lines.append(
            f"| {s} | "
            + " | ".join(f"{v[d]:.2f}" for d in DETECTORS)
            + f" | {v['ISS'] / max(v['SBP'], 1e-12):.1f}x |"
        )
    corr = r["matching_us_per_correspondence"]
    pairs, pooled = corr["pairs"], corr["pooled"]
    lines += [
        "",
        f"Matching, one thread, index build included, best of 15 interleaved repeats (the median, "
        "with the machine's background load, is in report.json). Pairs: the benchmark's "
        f"{pairs.get('SBP_calls', 0):.0f} model-into-scene calls, {pairs.get('SBP_queries', 0):.0f} "
        f"queries in all, {pairs.get('SBP_train', 0):.0f} train descriptors per call on average. "
        f"Pooled: all {pooled.get('SBP_queries', 0):.0f} model descriptors against all "
        f"{pooled.get('SBP_train', 0):.0f} scene descriptors in one call.",
        "",
        "| descriptor | bytes | us / keypoint | matcher | us / correspondence, pairs | pooled |",
        "|---|---|---|---|---|---|",
    ]
    matchers = (
        ("SBP", "SBP", "faiss binary flat (exact)"),
        ("SBP-16", "SBP-16", "faiss binary flat (exact)"),
        ("SBP", "SBP-numpy", "numpy popcount (exact)"),
        ("FPFH", "FPFH", "scipy KD-tree (exact)"),
        ("FPFH", "FPFH-flat", "faiss flat L2 (exact)"),
    )
    for d, k, how in matchers:
        if k in pairs:
            lines.append(
                f"| {d} | {r['descriptor_bytes'][d]} | {r['descriptor_us_per_keypoint'][d]:.1f} | {how} | "
                f"{pairs[k]:.2f} | {pooled[k]:.2f} |"
            )
    lines.append(f"| SHOT (size only) | {r['descriptor_bytes']['SHOT']} | | | | |")
    methods = [k for k in next(iter(r["precision_recall"].values()), {})] if r["precision_recall"] else []
    lines += [
        "",
        "## Precision-recall (AUC, max recall)",
        "",
        f"SBP is the default {r['descriptor_bytes']['SBP']}-byte descriptor, SBP-16 the "
        f"{r['descriptor_bytes'].get('SBP-16', '?')}-byte compact layout (bits selected from a candidate "
        "pool, learned on other meshes: benchmarks/sbp_descriptor_study.py); the other SBP columns are "
        "grid layouts, occupancy grid +h with height bits (8x8x1+h is the earlier 16-byte layout; bytes: "
        + ", ".join(f"{k} {r['descriptor_bytes'].get(k, '?')}" for k in methods if k.startswith("SBP "))
        + ").",
        "",
        "| set | " + " | ".join(methods) + " |",
        "|---|" + "---|" * len(methods),
    ]
    for key, v in r["precision_recall"].items():
        lines.append(
            f"| {key} | " + " | ".join(f"{v[k]['auc']:.3f}, {v[k]['max_recall']:.3f}" for k in methods) + " |"
        )
    if methods:
        mean_auc = {k: float(np.mean([v[k]["auc"] for v in r["precision_recall"].values()])) for k in methods}
        lines.append("| mean AUC | " + " | ".join(f"{mean_auc[k]:.3f}" for k in methods) + " |")
    lines += [
        "",
        "## Ratios and targets",
        "",
        "```",
        json.dumps(r["ratios"], indent=1),
        json.dumps(r["targets"], indent=1),
        "```",
        "",
    ]
    return "\n".join(lines)


def _plots(r: dict[str, Any], out: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    cfg = r["config"]
    datasets = sorted({k.split("|")[0] for k in r["repeatability"]})
    mid_noise = 0.3 if 0.3 in cfg["noise_mr"] else cfg["noise_mr"][0]
    mid_scale = cfg["pr_scale_mr"]
    fig, axes = plt.subplots(2, len(datasets), figsize=(5 * len(datasets), 8), squeeze=False)
    for j, ds in enumerate(datasets):
        for d in DETECTORS:
            ys = [r["repeatability"][f"{ds}|{s:g}|{mid_noise:g}"][d]["relative"] for s in cfg["scales_mr"]]
            axes[0, j].plot(cfg["scales_mr"], ys, marker="o", label=d)
            ys = [r["repeatability"][f"{ds}|{mid_scale:g}|{n:g}"][d]["relative"] for n in cfg["noise_mr"]]
            axes[1, j].plot(cfg["noise_mr"], ys, marker="o", label=d)
        axes[0, j].set(
            title=f"{ds}, noise {mid_noise} mr", xlabel="support radius (mr)", ylabel="relative repeatability"
        )
        axes[1, j].set(
            title=f"{ds}, scale {mid_scale:g} mr", xlabel="noise sigma (mr)", ylabel="relative repeatability"
        )
        axes[0, j].legend()
    fig.tight_layout()
    fig.savefig(out / "repeatability.png", dpi=90)
    plt.close(fig)

    fig, axes = plt.subplots(1, len(datasets), figsize=(5 * len(datasets), 4), squeeze=False)
    for j, ds in enumerate(datasets):
        for key, v in r["precision_recall"].items():
            if key.startswith(ds + "|"):
                for k, style in (("SBP", "-"), ("FPFH", "--")):
                    axes[0, j].plot(
                        v[k]["one_minus_precision"],
                        v[k]["recall"],
                        style,
                        label=f"{k} noise {key.split('|')[1]}",
                    )
        axes[0, j].set(title=f"{ds}, scale {mid_scale:g} mr", xlabel="1 - precision", ylabel="recall")
        axes[0, j].legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(out / "precision_recall.png", dpi=90)
    plt.close(fig)

    fig, ax = plt.subplots(figsize=(5, 4))
    scales = list(r["detector_us_per_point_by_scale"])
    for d in DETECTORS:
        ax.plot(
            [float(s) for s in scales],
            [r["detector_us_per_point_by_scale"][s][d] for s in scales],
            marker="o",
            label=d,
        )
    ax.set(xlabel="support radius (mr)", ylabel="us per input point", yscale="log", title="detector time")
    ax.legend()
    fig.tight_layout()
    fig.savefig(out / "time_per_point.png", dpi=90)
    plt.close(fig)


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--quick", action="store_true", help="small configuration, < 2 minutes")
    parser.add_argument("--out", type=Path, default=DEFAULT_OUT, help="output folder")
    parser.add_argument("--seed", type=int, default=None, help="scenes, poses and noise (default 0)")
    args = parser.parse_args(argv)
    cfg = BenchConfig.quick() if args.quick else BenchConfig()
    run(cfg if args.seed is None else replace(cfg, seed=args.seed), args.out)


if __name__ == "__main__":
    main()
