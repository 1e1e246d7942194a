"""Scene classification benchmark (thesis Table 3.2 form): accuracy and time per frame.

Data: the simulated home (``hri scene dataset --sim``; generated into artifacts/scene_sim if
missing: 24 sequences x 120 frames, 320x240, each sequence under its own room lighting).
Protocol: train on the 21 sequences seq00-04 and seq08-23 (every 2nd frame), test on all
frames of the unseen sequences seq05-seq07 (other trajectories, other lighting). Choices (the best single
descriptor, the best combination) by block-fold CV accuracy on the training set.

Measures, in one run:
- accuracy of each configuration (single descriptors and DLC / CLC pairs) on the held-out
  sequences; the error of each relative to the best single descriptor (the baseline);
- time per frame (descriptor + classification, median over frames) at 320x240 and at
  640x480 (frames rendered by the sim at that size), on one and on two cores: each in a
  child process pinned with sched_setaffinity, with OpenMP/BLAS (threadpoolctl) and OpenCV
  threads limited to the same count;
- the same models on the real RGB-D frames of ../shared/data/rgbd/open3d_testdata (640x480,
  Open3D test data): time per frame and the predicted labels (they carry no room labels of
  this home, so no accuracy).

Writes report.json and report.md to benchmarks/results/scene/.

    python benchmarks/scene.py [--data DIR] [--out DIR] [--quick]
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

import numpy as np

REPO = Path(__file__).resolve().parents[1]
DEFAULT_OUT = REPO / "benchmarks" / "results" / "scene"
DEFAULT_DATA = REPO / "artifacts" / "scene_sim"
TEST_SEQUENCES = ("seq05", "seq06", "seq07")
#: single descriptors: one mid-size configuration per local feature and source (fixed before the full
#: study finished; see benchmarks/results/scene/study for the whole grid on this same protocol and
#: the best per size interval), the 3D baseline and the CNN; ORB, BRISK, OpenCV SIFT and 3DSP rows
#: are in study/
SINGLES = (
    "rgb-dsift-D200-L1-xy",
    "depth-dsift-D200-L1-xy",
    "cloud-vfh",
    "rgb-cnn",
    "rgb-cnn192",
    "rgb-cnn160",
)
PAIRS = (
    ("rgb-dsift-D200-L1-xy", "depth-dsift-D200-L1-xy"),
    ("rgb-cnn", "depth-dsift-D200-L1-xy"),
    ("rgb-cnn192", "depth-dsift-D200-L1-xy"),
    ("rgb-cnn160", "depth-dsift-D200-L1-xy"),
)
N_SEQUENCES = 24
QUICK_SINGLES = ("rgb-dsift-D50-L1-xy", "depth-dsift-D50-L1-xy", "cloud-vfh")
QUICK_PAIRS = (("rgb-dsift-D50-L1-xy", "depth-dsift-D50-L1-xy"),)


def shared_data_dir() -> Path:
    env = os.environ.get("HRI_SHARED_DATA")
    return (Path(env) if env else REPO / ".." / "shared" / "data").resolve()


def ensure_dataset(path: Path, *, log: Any = print) -> Path:
    from perception.scene.simdata import SimDatasetConfig, generate_sim_dataset

    if (path / "labels.csv").is_file():
        n = json.loads((path / "dataset.json").read_text())["sequences"]
        if n < N_SEQUENCES:
            raise SystemExit(
                f"{path} holds {n} sequences, this benchmark needs {N_SEQUENCES}: delete it to regenerate"
            )
        return path
    log(f"generating the simulated-home dataset in {path} (a few minutes)")
    return generate_sim_dataset(path, SimDatasetConfig(frames=120 * N_SEQUENCES, frames_per_sequence=120))


def render_frames_640(dataset: Any, n: int) -> list[Any]:
    """RGB-D frames at 640x480 from the sim at the poses of the first held-out frames."""
    import csv

    from robot_io.messages import Pose2D
    from robot_io.sim import SimBackend

    rows = [
        r for r in csv.DictReader((dataset.root / "labels.csv").open()) if r["sequence"] in TEST_SEQUENCES
    ]
    sim = SimBackend(realtime=False, image_size=(640, 480))
    frames = []
    for r in rows[:: max(1, len(rows) // n)][:n]:
        sim.set_pose(Pose2D(x_m=float(r["x_m"]), y_m=float(r["y_m"]), yaw_rad=float(r["yaw_rad"])))
        frames.append(sim.render_rgbd())
    return frames


def timing_worker(job: Path) -> None:
    """Child process: pin to N cores, load models and frames, time predictions."""
    spec = json.loads(job.read_text())
    cores = int(spec["cores"])
    os.sched_setaffinity(0, set(sorted(os.sched_getaffinity(0))[:cores]))
    import cv2
    from threadpoolctl import threadpool_limits

    cv2.setNumThreads(cores)
    from perception.scene.dataset import LoadedFrame
    from perception.scene.model import SceneModel
    from robot_io.messages import CameraIntrinsics

    out: dict[str, Any] = {}
    with threadpool_limits(limits=cores):
        sets = {}
        for name, path in spec["frames"].items():
            z = np.load(path)
            k = json.loads(str(z["intrinsics"]))
            sets[name] = [LoadedFrame(rgb=z["rgb"][i], depth_m=z["depth"][i], intrinsics=CameraIntrinsics(**k))
                          for i in range(len(z["rgb"]))]  # fmt: skip
        for model_name, model_path in spec["models"].items():
            model = SceneModel.load(model_path)
            res = {}
            for set_name, frames in sets.items():
                model.predict(frames[0])  # warm-up (first-call costs of open3d / OpenCV)
                times, cpu, labels = [], [], []
                for f in frames:
                    t0, c0 = time.perf_counter(), time.process_time()
                    labels.append(model.predict(f).label)
                    times.append((time.perf_counter() - t0) * 1000)
                    cpu.append((time.process_time() - c0) * 1000)
                res[set_name] = {
                    "median_ms": float(np.median(times)),
                    "mean_ms": float(np.mean(times)),
                    "cpu_ms": float(np.median(cpu)),
                    "labels": labels,
                }
            out[model_name] = res
    Path(spec["result"]).write_text(json.dumps(out))


def save_frames(path: Path, frames: list[Any]) -> Path:
    k = frames[0].intrinsics
    np.savez(path, rgb=np.stack([f.rgb for f in frames]), depth=np.stack([f.depth_m for f in frames]),
             intrinsics=json.dumps({"fx": k.fx, "fy": k.fy, "cx": k.cx, "cy": k.cy, "width": k.width, "height": k.height}))  # fmt: skip
    return path


def real_frames() -> list[Any]:
    from perception.scene.dataset import LoadedFrame, read_depth_mm, read_rgb
    from robot_io.messages import CameraIntrinsics

    root = shared_data_dir() / "rgbd" / "open3d_testdata" / "RGBD"
    if not root.is_dir():
        return []
    k = CameraIntrinsics(fx=525.0, fy=525.0, cx=319.5, cy=239.5, width=640, height=480)
    return [LoadedFrame(rgb=read_rgb(c), depth_m=read_depth_mm(root / "depth" / (c.stem + ".png")), intrinsics=k)
            for c in sorted((root / "color").glob("*.jpg"))]  # fmt: skip


def run(data: Path, out: Path, *, quick: bool = False, log: Any = print) -> dict[str, Any]:
    from perception.scene.dataset import load_dataset, load_frame
    from perception.scene.descriptors import DescriptorSpec
    from perception.scene.model import train_model
    from perception.scene.study import StudyConfig, benchmark_split, run_study

    singles, pairs = (QUICK_SINGLES, QUICK_PAIRS) if quick else (SINGLES, PAIRS)
    full = load_dataset(ensure_dataset(data, log=log))
    ds, split = benchmark_split(full, TEST_SEQUENCES, train_stride=2)
    log(f"accuracy: {len(split.train)} training frames, {len(split.test)} held-out frames")
    t0 = time.time()
    study = run_study(ds, StudyConfig(explicit=singles, pairs=pairs, classifiers=("svm",)), split=split,
                      progress=lambda st, d, t: log(f"  {st} {d}/{t}") if d == t else None)  # fmt: skip
    log(f"accuracy done in {time.time() - t0:.0f} s")
    baseline = max(study["rows"], key=lambda r: r["cv_accuracy"] or 0)
    configs: list[dict[str, Any]] = [{"name": r["descriptor"], "descriptors": [r["descriptor"]], "combination": "dlc",
                                      "size": r["size"], "cv_accuracy": r["cv_accuracy"], "test_accuracy": r["test_accuracy"]}
                                     for r in study["rows"]]  # fmt: skip
    for c in study["combinations"]:
        configs.append({"name": f"{c['combination']}({' + '.join(c['descriptors'])})", "descriptors": c["descriptors"],
                        "combination": c["combination"], "size": c["size"], "cv_accuracy": c["cv_accuracy"],
                        "test_accuracy": c["test_accuracy"], "pair": c["pair"]})  # fmt: skip
    base_err = 1 - baseline["test_accuracy"]
    for c in configs:
        c["error_ratio_vs_best_single"] = (1 - c["test_accuracy"]) / base_err if base_err > 0 else None
    best_combo = max((c for c in configs if len(c["descriptors"]) > 1), key=lambda c: c["cv_accuracy"] or 0)

    # timing: models trained on a small subset (the time does not depend on the training size)
    log("timing: training models on 60 frames")
    small = ds.subset(np.random.default_rng(0).choice(split.train, 60, replace=False))
    tmp = Path(tempfile.mkdtemp(prefix="scene_bench_"))
    models: dict[str, str] = {}
    for c in configs:
        m = train_model(
            small, [DescriptorSpec.parse(n) for n in c["descriptors"]], combination=c["combination"]
        )
        models[c["name"]] = str(m.save(tmp / f"m{len(models)}.npz"))
    n_time = 8 if quick else 20
    test_frames = [
        load_frame(ds.samples[i], intrinsics=ds.intrinsics)
        for i in split.test[:: max(1, len(split.test) // n_time)][:n_time]
    ]
    frame_sets = {"320x240": str(save_frames(tmp / "f320.npz", test_frames)),
                  "640x480": str(save_frames(tmp / "f640.npz", render_frames_640(ds, n_time)))}  # fmt: skip
    real = real_frames()
    if real:
        frame_sets["real_open3d_640x480"] = str(save_frames(tmp / "freal.npz", real))
    timing: dict[str, Any] = {}
    for cores in (1, 2):
        job = tmp / f"job{cores}.json"
        job.write_text(
            json.dumps(
                {
                    "cores": cores,
                    "models": models,
                    "frames": frame_sets,
                    "result": str(tmp / f"t{cores}.json"),
                }
            )
        )
        env = dict(
            os.environ,
            OMP_NUM_THREADS=str(cores),
            OPENBLAS_NUM_THREADS=str(cores),
            MKL_NUM_THREADS=str(cores),
        )
        log(f"timing on {cores} core(s)")
        subprocess.run([sys.executable, __file__, "--timing-worker", str(job)], check=True, env=env)
        timing[f"{cores}_core"] = json.loads((tmp / f"t{cores}.json").read_text())
    for c in configs:
        c["ms"] = {
            f"{fs}_{cores}": timing[cores][c["name"]][fs]["median_ms"]
            for cores in timing
            for fs in ("320x240", "640x480")
        }
        c["cpu_ms"] = {
            f"{fs}_{cores}": timing[cores][c["name"]][fs]["cpu_ms"]
            for cores in timing
            for fs in ("320x240", "640x480")
        }
    base_ms = next(c for c in configs if c["name"] == baseline["descriptor"])["ms"]["320x240_1_core"]
    for c in configs:
        c["time_ratio_vs_best_single"] = c["ms"]["320x240_1_core"] / base_ms
    real_labels = {n: timing["1_core"][n]["real_open3d_640x480"] for n in models} if real else {}
    report = {
        "data": str(data), "held_out_sequences": list(TEST_SEQUENCES), "n_train": study["n_train"], "n_test": study["n_test"],
        "classes": study["classes"], "baseline": baseline["descriptor"], "configs": configs, "best_combined": best_combo["name"],
        "targets": {
            "best_combined_ms_320x240_1_core": best_combo["ms"]["320x240_1_core"],
            "under_30_ms": best_combo["ms"]["320x240_1_core"] < 30.0,
            "best_combined_cpu_ms_320x240_1_core": best_combo["cpu_ms"]["320x240_1_core"],
            "under_30_cpu_ms": best_combo["cpu_ms"]["320x240_1_core"] < 30.0,
            "error_reduction_vs_best_single": 1 - best_combo["error_ratio_vs_best_single"] if best_combo["error_ratio_vs_best_single"] is not None else None,
            "error_reduction_at_least_30pct": best_combo["error_ratio_vs_best_single"] is not None and best_combo["error_ratio_vs_best_single"] <= 0.7,
        },
        "real_frames": real_labels, "cpu_count_visible": len(os.sched_getaffinity(0)), "load_avg_at_end": os.getloadavg(),
    }  # fmt: skip
    report["targets_real_time_pick"] = real_time_pick(configs, baseline["descriptor"])
    out.mkdir(parents=True, exist_ok=True)
    (out / "report.json").write_text(json.dumps(report, indent=1))
    (out / "report.md").write_text(markdown(report))
    return report


def real_time_pick(
    configs: list[dict[str, Any]], baseline: str, budget_ms: float = 30.0
) -> dict[str, Any] | None:
    """The target judged on the combination the console ships: the best by CV among the
    combinations under ``budget_ms`` wall ms per 320x240 frame on one core (the issue's "best
    per size interval" rule, with time as the interval). None when no combination fits."""
    fast = [c for c in configs if len(c["descriptors"]) > 1 and c["ms"]["320x240_1_core"] < budget_ms]
    if not fast:
        return None
    pick = max(fast, key=lambda c: c["cv_accuracy"] or 0)
    base = next(c for c in configs if c["name"] == baseline)
    reduction = 1 - (1 - pick["test_accuracy"]) / (1 - base["test_accuracy"])
    return {
        "combination": pick["name"],
        "ms_320x240_1_core": pick["ms"]["320x240_1_core"],
        "cpu_ms_320x240_1_core": pick["cpu_ms"]["320x240_1_core"],
        "under_30_ms": pick["ms"]["320x240_1_core"] < 30.0,
        "test_accuracy": pick["test_accuracy"],
        "baseline_test_accuracy": base["test_accuracy"],
        "error_reduction_vs_best_single": reduction,
        "error_reduction_at_least_30pct": reduction >= 0.3,
    }


def markdown(r: dict[str, Any]) -> str:
    lines = [
        "# Scene classification benchmark\n",
        f"Simulated home, trained on {r['n_train']} frames (every 2nd) of the 21 sequences seq00-04, seq08-23, tested on {r['n_test']} frames of the unseen "
        f"sequences {', '.join(r['held_out_sequences'])} (other trajectories and lighting). Baseline: the best single "
        f"descriptor by CV, **{r['baseline']}**. Times: median wall-clock ms per frame (descriptor + classification), "
        "in brackets the median CPU ms of the process per frame: on a machine shared with other jobs the CPU time is "
        "the better estimate of the cost on an idle core. Depth images: log-encoded, dense SIFT with 32 px patches.\n",
        "| configuration | size | CV acc | test acc | error / baseline | 320x240 1 core | 320x240 2 cores | 640x480 1 core | 640x480 2 cores | time / baseline |",
        "|---|---|---|---|---|---|---|---|---|---|",
    ]
    for c in r["configs"]:
        ms, cpu = c["ms"], c["cpu_ms"]
        er = c["error_ratio_vs_best_single"]
        lines.append(
            f"| {c['name']} | {c['size']} | {c['cv_accuracy']:.3f} | {c['test_accuracy']:.3f} | {'-' if er is None else f'{er:.2f}'} "
            + "".join(
                f"| {ms[k]:.1f} ({cpu[k]:.1f}) "
                for k in ("320x240_1_core", "320x240_2_core", "640x480_1_core", "640x480_2_core")
            )
            + f"| {c['time_ratio_vs_best_single']:.2f} |"
        )
    t = r["targets"]
    lines.append(f"\nBest combined (by CV): **{r['best_combined']}**: {t['best_combined_ms_320x240_1_core']:.1f} ms/frame wall, "
                 f"{t['best_combined_cpu_ms_320x240_1_core']:.1f} CPU ms, at 320x240 on one core (target < 30: wall "
                 f"{'met' if t['under_30_ms'] else 'NOT met'}, CPU {'met' if t['under_30_cpu_ms'] else 'NOT met'}); error reduction vs the best "
                 f"single: {t['error_reduction_vs_best_single']:.0%} (target >= 30%: {'met' if t['error_reduction_at_least_30pct'] else 'NOT met'}).")  # fmt: skip
    pick = real_time_pick(r["configs"], r["baseline"])
    if pick is not None:
        f = next(c for c in r["configs"] if c["name"] == pick["combination"])
        singles = [c for c in r["configs"] if c["name"] in f["descriptors"]]
        own = max(singles, key=lambda c: c["cv_accuracy"] or 0)
        own_reduction = 1 - (1 - f["test_accuracy"]) / (1 - own["test_accuracy"])
        lines.append(
            f"\nBest combination under 30 ms (by CV): **{f['name']}**, {f['ms']['320x240_1_core']:.1f} ms "
            f"({f['cpu_ms']['320x240_1_core']:.1f} CPU ms), test accuracy {f['test_accuracy']:.3f}: error reduction "
            f"{own_reduction:.0%} vs its better part ({own['name']}), {pick['error_reduction_vs_best_single']:.0%} "
            f"vs the baseline ({r['baseline']})."
        )
    if r["real_frames"]:
        lines.append(
            "\nReal frames (Open3D test data, 640x480; no room labels of this home, so no accuracy): median ms / labels"
        )
        for n, v in r["real_frames"].items():
            lines.append(f"- {n}: {v['median_ms']:.1f} ms, {', '.join(v['labels'])}")
    lines.append(
        f"\nMachine: {r['cpu_count_visible']} visible cores shared with other jobs; load average at the end {r['load_avg_at_end'][0]:.1f}."
    )
    return "\n".join(lines) + "\n"


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--data", type=Path, default=DEFAULT_DATA)
    ap.add_argument("--out", type=Path, default=DEFAULT_OUT)
    ap.add_argument("--quick", action="store_true")
    ap.add_argument("--timing-worker", type=Path, default=None, help=argparse.SUPPRESS)
    args = ap.parse_args()
    if args.timing_worker is not None:
        timing_worker(args.timing_worker)
        return
    report = run(args.data, args.out, quick=args.quick)
    print(json.dumps(report["targets"], indent=1))


if __name__ == "__main__":
    main()
