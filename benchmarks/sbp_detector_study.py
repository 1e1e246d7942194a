"""SBP detector study: the detection half of benchmarks/keypoints.py, for tuning SbpConfig.

Builds exactly the benchmark's scenes and noisy clouds for a seed (same meshes, model clouds,
scene layouts, views and noise draws, in the benchmark's order, so a default-config row here
equals the benchmark's detection row for that seed) and measures, per detector variant,
Tombari's relative repeatability (eps = 2 mr) and the time per input point, against open3d's
ISS timed in the same run on the same clouds (interleaved, so both see the same load).

Variants are SbpConfig keyword overrides on top of the benchmark's SBP / SBP-noLRF calls
(`SbpConfig(radius_m=r, use_lrf=...)`). The target's summary is the mean relative
repeatability over noise <= 0.3 mr, all scales, both datasets; noise 0.5 is skipped unless
asked (its noise is still drawn, to keep the later draws identical).

    python benchmarks/sbp_detector_study.py --seeds 2 3 [--variants FILE.json] [--out DIR]

FILE.json: {"name": {"use_lrf": true, "<SbpConfig field>": value, ...}, ...}; without it the
study runs the shipped defaults (SBP, SBP-noLRF) and ISS. Writes detector_study.json and .md.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np
from scipy.spatial import cKDTree

sys.path.insert(0, str(Path(__file__).resolve().parent))
import keypoints as kb

DEFAULT_OUT = kb.DEFAULT_OUT
#: The shipped defaults (the benchmark's SBP and SBP-noLRF), the two LRF options chosen on
#: seeds 2 and 3 (symmetric types, centred saliency; off by default, see sbp.py), and the
#: previous defaults (lattice cap 6.5 points per voxel, no coarser neighbour lattice).
DEFAULT_VARIANTS: dict[str, dict[str, Any]] = {
    "SBP": {"use_lrf": True},
    "SBP-noLRF": {"use_lrf": False},
    "SBP+sym+centred": {"use_lrf": True, "symmetric_type": True, "saliency": "centred"},
    "SBP-before": {"use_lrf": True, "max_voxel_points": 6.5, "neighbour_spacing": None},
    "SBP-noLRF-before": {"use_lrf": False, "max_voxel_points": 6.5, "neighbour_spacing": None},
}


def noisy_clouds(
    cfg: kb.BenchConfig,
) -> tuple[dict[str, np.ndarray], float, list[tuple[str, float, float, list[Any]]]]:
    """Model clouds, mr and the benchmark's noisy scene clouds: (dataset, scale, noise,
    [(points, scene), ...]) in the benchmark's loop order, with its random draws."""
    data = kb.shared_data_dir()
    rng = np.random.default_rng(cfg.seed)
    meshes = kb.load_meshes(cfg, data)
    models = {n: kb.sample_surface(m, cfg.model_points, 1000 + i) for i, (n, m) in enumerate(meshes.items())}
    mr = float(np.mean([np.median(cKDTree(p).query(p, k=2)[0][:, 1]) for p in models.values()]))
    base = {
        "Retrieval": kb.make_retrieval(meshes, cfg, rng),
        "RandomViews": kb.make_views(meshes, cfg, rng, mr),
    }
    out = []
    for scale in cfg.scales_mr:
        for dataset, scenes in base.items():
            for noise in cfg.noise_mr:
                clouds = [(s.points_m + rng.normal(0.0, noise * mr, s.points_m.shape), s) for s in scenes]
                out.append((dataset, scale, noise, clouds))
    return models, mr, out


def detector(name: str, overrides: dict[str, Any] | None) -> Any:
    """A function (points, radius) -> (keypoints (K, 3), seconds)."""
    from perception.keypoints import SbpConfig, detect_keypoints

    if overrides is None:
        return lambda pts, r: kb.detect(name, pts, r)

    def run(pts: np.ndarray, r: float) -> tuple[np.ndarray, float]:
        t0 = time.perf_counter()
        kp = detect_keypoints(pts, SbpConfig(radius_m=r, **overrides)).points_m
        return kp.reshape(-1, 3), time.perf_counter() - t0

    return run


class Replay:
    """ISS results recorded in call order on a first run and replayed on later ones (tuning
    only: replayed times come from the recording run's load, so final numbers never use it)."""

    def __init__(self, fn: Any, path: Path | None) -> None:
        self.fn, self.path, self.i = fn, path, 0
        self.saved: list[tuple[np.ndarray, float]] = []
        self.replaying = path is not None and path.exists()
        if self.replaying:
            assert path is not None
            with np.load(path) as z:
                self.saved = [(z[f"k{i}"], float(z["t"][i])) for i in range(len(z["t"]))]

    def __call__(self, pts: np.ndarray, r: float) -> tuple[np.ndarray, float]:
        if self.replaying:
            self.i += 1
            return self.saved[self.i - 1]
        out = self.fn(pts, r)
        self.saved.append(out)
        return out

    def save(self) -> None:
        if self.path is not None and not self.replaying:
            self.path.parent.mkdir(parents=True, exist_ok=True)
            arrays = {f"k{i}": k for i, (k, _) in enumerate(self.saved)}
            np.savez(self.path, t=np.array([t for _, t in self.saved]), **arrays)  # type: ignore[arg-type]


def study_seed(
    seed: int,
    variants: dict[str, dict[str, Any]],
    *,
    max_noise: float = 0.3,
    iss_cache: Path | None = None,
    log: Any = print,
) -> dict[str, Any]:
    cfg = kb.BenchConfig(seed=seed)
    models, mr, clouds = noisy_clouds(cfg)
    eps = cfg.eps_mr * mr
    iss = Replay(
        detector("ISS", None), None if iss_cache is None else iss_cache / f"iss_seed{seed}_{max_noise:g}.npz"
    )
    dets = {"ISS": iss} | {k: detector(k, v) for k, v in variants.items()}
    rows: dict[str, Any] = {}
    secs = {d: 0.0 for d in dets}
    npts = 0
    secs_scale: dict[str, dict[str, float]] = {}
    model_kp: dict[tuple[str, float], dict[str, np.ndarray]] = {}
    for dataset, scale, noise, items in clouds:
        if noise > max_noise + 1e-9:
            continue
        radius = scale * mr
        for d, fn in dets.items():
            if (d, scale) not in model_kp:
                model_kp[d, scale] = {n: fn(p, radius)[0] for n, p in models.items()}
        acc = {d: [0, 0, 0, 0] for d in dets}  # repeatable, visible, instances, scene keypoints
        ts = secs_scale.setdefault(f"{scale:g}", {d: 0.0 for d in dets} | {"points": 0.0})
        for pts, scene in items:
            tree = cKDTree(pts)
            for d, fn in dets.items():  # interleaved: every detector sees the same load
                kp, dt = fn(pts, radius)
                secs[d] += dt
                ts[d] += dt
                acc[d][3] += len(kp)
                for n, pose in scene.instances:
                    r_, v_ = kb.repeatability(model_kp[d, scale][n], kp, tree, pose, eps)
                    acc[d][0] += r_
                    acc[d][1] += v_
                    acc[d][2] += 1
            npts += len(pts)
            ts["points"] += len(pts)
        key = f"{dataset}|{scale:g}|{noise:g}"
        rows[key] = {
            d: {
                "relative": a[0] / max(a[1], 1),
                "absolute": a[0] / max(a[2], 1),
                "scene_keypoints": a[3] / max(len(items), 1),
            }
            for d, a in acc.items()
        }
        log(f"seed {seed} {key:22s} " + "  ".join(f"{d} {rows[key][d]['relative']:.3f}" for d in dets))
    iss.save()
    us = {d: 1e6 * s / max(npts, 1) for d, s in secs.items()}
    low = [k for k in rows if float(k.split("|")[2]) <= 0.3 + 1e-9]
    mean_rel = {d: float(np.mean([rows[k][d]["relative"] for k in low])) for d in dets}
    return {
        "seed": seed,
        "iss_replayed": iss.replaying,
        "mesh_resolution_m": mr,
        "repeatability": rows,
        "us_per_point": us,
        "us_per_point_by_scale": {
            s: {d: 1e6 * v[d] / max(v["points"], 1) for d in dets} for s, v in secs_scale.items()
        },
        "mean_relative_noise_le_0.3": mean_rel,
        "iss_over_time_per_point": {d: us["ISS"] / max(us[d], 1e-12) for d in variants},
        "minus_iss_relative": {d: mean_rel[d] - mean_rel["ISS"] for d in variants},
    }


def markdown(result: dict[str, Any]) -> str:
    variants = result["variants"]
    lines = [
        "# SBP detector study (detection half of the keypoint benchmark)",
        "",
        f"Seeds {', '.join(str(s['seed']) for s in result['seeds'])}; noise <= {result['max_noise']} mr; "
        f"wall {result['wall_s']:.0f} s; load average {result['load_average']['start']:.2f} at the start, "
        f"{result['load_average']['end']:.2f} at the end ({result['load_average']['cpus']} CPUs). "
        "Relative repeatability: mean over noise <= 0.3 mr, all scales, both datasets. "
        "Speed: ISS time per input point over the variant's, same run, interleaved.",
        "",
        "Variants (SbpConfig overrides on SbpConfig(radius_m=r)):",
        "",
    ]
    lines += [f"- {k}: `{json.dumps(v)}`" for k, v in variants.items()]
    lines += [
        "",
        "| seed | variant | rel. rep. | ISS | minus ISS | ISS / variant time | us / point |",
        "|---|---|---|---|---|---|---|",
    ]
    for s in result["seeds"]:
        iss = s["mean_relative_noise_le_0.3"]["ISS"]
        for d in variants:
            lines.append(
                f"| {s['seed']} | {d} | {s['mean_relative_noise_le_0.3'][d]:.3f} | {iss:.3f} | "
                f"{s['minus_iss_relative'][d]:+.3f} | {s['iss_over_time_per_point'][d]:.1f}x | {s['us_per_point'][d]:.2f} |"
            )
    dets = ["ISS", *variants]
    lines += [
        "",
        "## Per set (relative repeatability)",
        "",
        "| seed | set | " + " | ".join(dets) + " |",
        "|---|---|" + "---|" * len(dets),
    ]
    for s in result["seeds"]:
        for key, v in s["repeatability"].items():
            lines.append(
                f"| {s['seed']} | {key} | " + " | ".join(f"{v[d]['relative']:.3f}" for d in dets) + " |"
            )
    lines.append("")
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--seeds", type=int, nargs="+", default=[2, 3, 0, 1])
    parser.add_argument("--variants", type=Path, default=None, help="JSON {name: SbpConfig overrides}")
    parser.add_argument("--max-noise", type=float, default=0.3)
    parser.add_argument("--out", type=Path, default=DEFAULT_OUT)
    parser.add_argument("--name", default="detector_study", help="output file stem")
    parser.add_argument(
        "--iss-cache",
        type=Path,
        default=None,
        help="record / replay ISS here (tuning only: replayed times are stale)",
    )
    args = parser.parse_args(argv)
    variants = json.loads(args.variants.read_text()) if args.variants else DEFAULT_VARIANTS
    t0 = time.perf_counter()
    load_start = os.getloadavg()[0]
    seeds = [study_seed(s, variants, max_noise=args.max_noise, iss_cache=args.iss_cache) for s in args.seeds]
    result = {
        "variants": variants,
        "max_noise": args.max_noise,
        "seeds": seeds,
        "wall_s": time.perf_counter() - t0,
        "load_average": {"start": load_start, "end": os.getloadavg()[0], "cpus": os.cpu_count()},
    }
    args.out.mkdir(parents=True, exist_ok=True)
    (args.out / f"{args.name}.json").write_text(json.dumps(result, indent=1))
    (args.out / f"{args.name}.md").write_text(markdown(result))
    print(markdown(result).split("## Per set")[0])


if __name__ == "__main__":
    main()
