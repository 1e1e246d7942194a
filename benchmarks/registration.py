"""Registration benchmark: the simulator's whole YCB meshes into single depth views of the home.

For every YCB object of the sim, the robot stands at two or three places about 1 m from the
furniture it is on, facing it, and one 320x240 RGB-D frame is taken. Each object's mesh (the
console's model: centred in x/y, bottom at z = 0) is registered into the view, in the world
frame, and scored against the simulator's ground truth:
- found: the registration reports a confident pose;
- correct: ADD-S < 1 cm (Hinterstoisser et al. 2012: mean distance from the posed model's
  points to the nearest true-posed model point; it forgives symmetries of the shape) and the
  translation error < 2 cm;
- false alarms: the same frames with the model of an object that is *not* in view (no pixel
  of it in the frame's ground-truth instance mask).

Methods, in the same run on the same frames:
- view: object-sized segments of the view (planes removed), LRF z oriented
  towards the camera in the view and outwards on the mesh, dense keypoints, prioritised
  RANSAC, fitness on the mesh's visible side, segment coverage (RegistrationConfig.for_view
  + register_segmented);
- view+up (the console's): view, with LRF x axes aligned with gravity (`up_m`);
- view+up-16B: view+up with the 16-byte compact SBP descriptor instead of the 32-byte one
  (its bits were learned on YCB meshes that include three of these objects, the banana and
  the two cans, though not on these views: benchmarks/sbp_descriptor_study.py);
- baseline: the same segments and dense keypoints, LRF signs by the neighbour majority,
  uniform RANSAC, fitness over the whole model (what registration did before).

    python benchmarks/registration.py [--out DIR]

Writes report.json and report.md to benchmarks/results/registration/.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
OUT = ROOT / "benchmarks" / "results" / "registration"

#: the methods compared, in report order (module doc)
METHODS = ("view+up", "view+up-16B", "view", "baseline")

#: model key -> (sim object name, robot poses (x, y, yaw) about 1 m from it, facing it)
VIEWS: dict[str, tuple[str, list[tuple[float, float, float]]]] = {
    "YcbMustardBottle": ("mustard bottle", [(4.7, 3.75, math.pi / 2), (4.2, 3.7, 1.2), (5.3, 3.9, 2.2)]),
    "YcbCrackerBox": ("cracker box", [(0.3, 4.35, math.pi / 2), (0.8, 4.4, 2.0)]),
    "YcbTomatoSoupCan": ("tomato soup can", [(1.95, 4.3, math.pi / 2), (1.5, 4.4, 1.1)]),
    "YcbMasterChefCan": ("coffee can", [(2.4, 4.35, math.pi / 2), (2.0, 4.4, 1.2)]),
    "YcbBanana": ("banana", [(1.75, 4.35, math.pi / 2), (2.2, 4.4, 2.0)]),
}


def _world_from_object(obj: Any) -> np.ndarray:
    c, s = math.cos(obj.yaw_rad), math.sin(obj.yaw_rad)
    pose = np.eye(4)
    pose[:3, :3] = [[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]]
    pose[:3, 3] = (obj.x_m, obj.y_m, obj.z_m)
    return pose


def add_s(model_m: np.ndarray, estimate: np.ndarray, truth: np.ndarray) -> float:
    from scipy.spatial import cKDTree

    a = model_m @ estimate[:3, :3].T + estimate[:3, 3]
    b = model_m @ truth[:3, :3].T + truth[:3, 3]
    return float(np.mean(cKDTree(b).query(a)[0]))


def run(out_dir: Path, *, max_range_m: float = 2.5, log: Any = print) -> dict[str, Any]:
    from console.registration_feature import RegistrationFeature, scene_points_in_world
    from perception.keypoints import RegistrationConfig, pose_error, register_segmented
    from robot_io.messages import Pose2D
    from robot_io.sim import SimBackend

    load_start = os.getloadavg()[0]
    t_start = time.perf_counter()
    feature = RegistrationFeature()
    sim = SimBackend(realtime=False, people=0)
    sim.connect()
    try:
        truth = {o.name: _world_from_object(o) for o in sim.objects()}
        ids = {o.name: o.id for o in sim.objects()}
        frames = []
        for key, (name, poses) in VIEWS.items():
            for x, y, yaw in poses:
                sim.set_pose(Pose2D(x_m=x, y_m=y, yaw_rad=yaw))
                sim.step(0.05)
                frames.append((key, name, (x, y, yaw), sim.render_rgbd()))
    finally:
        sim.disconnect()

    def configs(camera: tuple[float, float, float]) -> dict[str, RegistrationConfig]:
        return {
            "view+up": RegistrationConfig.for_view(camera, min_fitness=0.5, up_m=(0.0, 0.0, 1.0)),
            "view+up-16B": RegistrationConfig.for_view(
                camera, min_fitness=0.5, up_m=(0.0, 0.0, 1.0), compact_descriptor=True
            ),
            "view": RegistrationConfig.for_view(camera, min_fitness=0.5),
            "baseline": RegistrationConfig(model_keypoints="dense", scene_keypoints="dense", min_fitness=0.5),
        }

    rows: list[dict[str, Any]] = []
    for key, name, pose, frame in frames:
        scene = scene_points_in_world(frame, max_range_m=max_range_m)
        x, y, z = (float(v) for v in frame.world_from_camera[:3, 3])
        # The object in view, and one model whose object is not in view at all (the first such
        # key after this one round the list; the counter's objects often share a view).
        keys = list(VIEWS)
        assert frame.ground_truth is not None
        seen = set(np.unique(frame.ground_truth.instance_ids).tolist())
        order = keys[keys.index(key) + 1 :] + keys[: keys.index(key)]
        absent = next(k for k in order if ids[VIEWS[k][0]] not in seen)
        for model_key, present in ((key, True), (absent, False)):
            model = feature.model(model_key).points_m
            for method, cfg in configs((x, y, z)).items():
                t0 = time.perf_counter()
                result, n_segments = register_segmented(model, scene, cfg)
                ms = (time.perf_counter() - t0) * 1e3
                row: dict[str, Any] = {
                    "object": key, "view": list(pose), "model": model_key, "present": present, "method": method,
                    "found": bool(result.found), "fitness": round(result.fitness, 3),
                    "coverage": round(result.scene_coverage, 3), "segments": n_segments, "ms": round(ms, 1),
                }  # fmt: skip
                if present:
                    dt, dr = pose_error(result.scene_from_model, truth[name])
                    err = add_s(model, result.scene_from_model, truth[name])
                    row |= {
                        "add_s_m": round(err, 4),
                        "translation_error_m": round(dt, 4),
                        "rotation_error_deg": round(dr, 1),
                    }
                    row["correct"] = bool(result.found and err < 0.01 and dt < 0.02)
                rows.append(row)
                log(
                    f"{method:8s} {model_key:17s} in view of {key:17s} {pose!s:22s} found {row['found']!s:5s} "
                    f"fit {row['fitness']:.2f} cov {row['coverage']:.2f}"
                    + (f" ADD-S {row['add_s_m'] * 1e3:.1f} mm" if present else "")
                    + f" {ms:.0f} ms"
                )
    summary: dict[str, Any] = {}
    for method in METHODS:
        mine = [r for r in rows if r["method"] == method]
        present = [r for r in mine if r["present"]]
        summary[method] = {
            "views": len(present),
            "correct": sum(r["correct"] for r in present),
            "found_but_wrong": sum(r["found"] and not r["correct"] for r in present),
            "false_alarms": sum(r["found"] for r in mine if not r["present"]),
            "absent_trials": sum(not r["present"] for r in mine),
            "median_ms": float(np.median([r["ms"] for r in mine])),
            "per_object_correct": {k: sum(r["correct"] for r in present if r["object"] == k) for k in VIEWS},
        }
    report = {
        "protocol": __doc__.split("\n\n")[1].replace("\n", " "),
        "max_range_m": max_range_m,
        "summary": summary,
        "rows": rows,
        "wall_s": time.perf_counter() - t_start,
        "load_average": {"start": load_start, "end": os.getloadavg()[0], "cpus": os.cpu_count()},
    }
    out_dir.mkdir(parents=True, exist_ok=True)
    (out_dir / "report.json").write_text(json.dumps(report, indent=1))
    (out_dir / "report.md").write_text(_markdown(report))
    log(f"wrote {out_dir}")
    return report


def _markdown(r: dict[str, Any]) -> str:
    s = r["summary"]
    lines = [
        "# Registration of whole YCB meshes into single sim depth views",
        "",
        f"{s['view']['views']} views of 5 objects, 320x240, max range {r['max_range_m']} m; wall {r['wall_s']:.0f} s, "
        f"load average {r['load_average']['start']:.1f} -> {r['load_average']['end']:.1f}. "
        "Correct: found, ADD-S < 1 cm and translation error < 2 cm. False alarms: a model of an "
        "object not in view reported found.",
        "",
        "| method | correct | found but wrong | false alarms | median ms |",
        "|---|---|---|---|---|",
    ]
    for m in s:
        v = s[m]
        lines.append(
            f"| {m} | {v['correct']} / {v['views']} | {v['found_but_wrong']} | "
            f"{v['false_alarms']} / {v['absent_trials']} | {v['median_ms']:.0f} |"
        )
    lines += ["", "| object | " + " | ".join(s) + " |", "|---|" + "---|" * len(s)]
    for k in VIEWS:
        n = len(VIEWS[k][1])
        lines.append(f"| {k} | " + " | ".join(f"{s[m]['per_object_correct'][k]} / {n}" for m in s) + " |")
    lines += ["", "Per view (method view+up, the console's):", "", "| object | robot pose | found | fitness | coverage | ADD-S mm | rot err deg |", "|---|---|---|---|---|---|---|"]  # fmt: skip
    for row in r["rows"]:
        if row["method"] == "view+up" and row["present"]:
            lines.append(
                f"| {row['object']} | {tuple(round(v, 2) for v in row['view'])} | {row['found']} | {row['fitness']:.2f} | "
                f"{row['coverage']:.2f} | {row['add_s_m'] * 1e3:.1f} | {row['rotation_error_deg']:.0f} |"
            )
    return "\n".join(lines) + "\n"


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--out", type=Path, default=OUT, help="output folder")
    parser.add_argument("--max-range-m", type=float, default=2.5, help="scene points beyond this are dropped")
    args = parser.parse_args(argv)
    run(args.out, max_range_m=args.max_range_m)


if __name__ == "__main__":
    main()
