"""Scene classification benchmark (thesis Table 3.2 form): accuracy and time per frame.

Accuracy. Data: the simulated home (``hri scene dataset --sim``; generated into
artifacts/scene_sim if missing: 24 sequences x 120 frames, 320x240, each sequence under its own
room lighting). Protocol: train on the 21 sequences seq00-04 and seq08-23 (every 2nd frame),
test on all frames of the unseen sequences seq05-seq07 (other trajectories, other lighting).
Choices (the best single descriptor, the best combination) by block-fold CV accuracy on the
training set. The SVM is the study's (the exact solver, perception.scene.classifier.linear_svm),
and with ``--cache`` (the study's cache folder) the rows are the study's own.

Timing (``--timing-only`` reruns it alone, on the configurations of the report.json already in
``--out``): time per frame (descriptor + classification, median over frames) at 320x240 and at
640x480 (frames rendered by the sim at that size), on one and on two cores: each in a child
process pinned with sched_setaffinity, with OpenMP/BLAS (threadpoolctl) and OpenCV threads
limited to the same count. Models for timing are trained on 60 frames of the timing dataset
(the time does not depend on the training size), frames from its held-out sequences; also the
real RGB-D frames of ../shared/data/rgbd/open3d_testdata (640x480, Open3D test data): time per
frame and the predicted labels (they carry no room labels of this home, so no accuracy).
Timings are only comparable at a load average below ~2 (the report records it).

Writes report.json and report.md to benchmarks/results/scene/.

    python benchmarks/scene.py [--data DIR] [--out DIR] [--cache DIR] [--quick]
                               [--accuracy-only | --timing-only] [--timing-data DIR]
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
#: renders of the current sim (issue 5's textures and shading), what the console sees now
DEFAULT_TIMING_DATA = REPO / "artifacts" / "scene_sim_r2"
TEST_SEQUENCES = ("seq05", "seq06", "seq07")
#: single descriptors: one mid-size configuration per local feature and source (fixed before the full
#: study finished; see benchmarks/results/scene/study for the whole grid on this same protocol and
#: the best per size interval): dense SIFT on colour and depth, OpenCV SIFT, ORB and BRISK on
#: colour, the best 3DSP feature (FPFH, dense keypoints), the 3D global baselines and the CNN
SINGLES = (
    "rgb-dsift-D200-L1-xy",
    "depth-dsift-D200-L1-xy",
    "rgb-sift-D200-L1-xy",
    "rgb-orb-D200-L1-xy",
    "rgb-brisk-D200-L1-xy",
    "cloud-fpfh-dense-D50-L1-xyz",
    "cloud-vfh",
    "cloud-esf",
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


def accuracy(
    data: Path, *, quick: bool = False, cache: Path | None = None, log: Any = print
) -> dict[str, Any]:
    """The accuracy part: every configuration's CV and held-out accuracy, the baseline (best
    single by CV) and the error ratios; the report without timings."""
    from perception.scene.dataset import load_dataset
    from perception.scene.study import StudyConfig, benchmark_split, run_study

    singles, pairs = (QUICK_SINGLES, QUICK_PAIRS) if quick else (SINGLES, PAIRS)
    full = load_dataset(ensure_dataset(data, log=log))
    ds, split = benchmark_split(full, TEST_SEQUENCES, train_stride=2)
    log(f"accuracy: {len(split.train)} training frames, {len(split.test)} held-out frames")
    t0 = time.time()
    cfg = StudyConfig(explicit=singles, pairs=pairs, classifiers=("svm",))
    study = run_study(ds, cfg, split=split, cache=cache,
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
    return {
        "data": str(data), "held_out_sequences": list(TEST_SEQUENCES), "n_train": study["n_train"], "n_test": study["n_test"],
        "classes": study["classes"], "baseline": baseline["descriptor"], "configs": configs, "best_combined": best_combo["name"],
        "svm_solver": cfg.svm_solver, "accuracy_load_avg_at_end": os.getloadavg(),
        "cpu_count_visible": len(os.sched_getaffinity(0)),
    }  # fmt: skip


def timing(report: dict[str, Any], data: Path, *, quick: bool = False, log: Any = print) -> dict[str, Any]:
    """The timing part, on ``report``'s configurations: models trained on 60 frames of ``data``,
    timed on its held-out frames (320x240, and 640x480 rendered by the sim) and on the real
    frames, on one and two cores. Returns a copy of ``report`` with ``ms`` / ``cpu_ms`` and the
    time ratio per configuration, the targets and the real frames' labels."""
    from perception.scene.dataset import load_dataset, load_frame
    from perception.scene.descriptors import DescriptorSpec
    from perception.scene.model import train_model
    from perception.scene.study import benchmark_split

    report = json.loads(json.dumps(report))
    configs = report["configs"]
    load_start = os.getloadavg()
    t_start = time.time()
    ds, split = benchmark_split(load_dataset(ensure_dataset(data, log=log)), TEST_SEQUENCES, train_stride=2)
    log(f"timing: training models on 60 frames of {data}")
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
    times: dict[str, Any] = {}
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
        times[f"{cores}_core"] = json.loads((tmp / f"t{cores}.json").read_text())
    for c in configs:
        for key, field in (("ms", "median_ms"), ("cpu_ms", "cpu_ms")):
            c[key] = {
                f"{fs}_{cores}": times[cores][c["name"]][fs][field]
                for cores in times
                for fs in ("320x240", "640x480")
            }
    base_ms = next(c for c in configs if c["name"] == report["baseline"])["ms"]["320x240_1_core"]
    for c in configs:
        c["time_ratio_vs_best_single"] = c["ms"]["320x240_1_core"] / base_ms
    best = next(c for c in configs if c["name"] == report["best_combined"])
    ratio = best["error_ratio_vs_best_single"]
    report["timing"] = {"data": str(data), "frames_per_set": n_time, "load_avg_at_start": load_start,
                        "load_avg_at_end": os.getloadavg(), "wall_s": round(time.time() - t_start, 1)}  # fmt: skip
    report["load_avg_at_end"] = report["timing"]["load_avg_at_end"]
    report["targets"] = {
        "best_combined_ms_320x240_1_core": best["ms"]["320x240_1_core"],
        "under_30_ms": best["ms"]["320x240_1_core"] < 30.0,
        "best_combined_cpu_ms_320x240_1_core": best["cpu_ms"]["320x240_1_core"],
        "under_30_cpu_ms": best["cpu_ms"]["320x240_1_core"] < 30.0,
        "error_reduction_vs_best_single": 1 - ratio if ratio is not None else None,
        "error_reduction_at_least_30pct": ratio is not None and ratio <= 0.7,
    }
    report["real_frames"] = {n: times["1_core"][n]["real_open3d_640x480"] for n in models} if real else {}
    report["targets_real_time_pick"] = real_time_pick(configs, report["baseline"])
    return report


def write(report: dict[str, Any], out: Path) -> None:
    out.mkdir(parents=True, exist_ok=True)
    (out / "report.json").write_text(json.dumps(report, indent=1))
    (out / "report.md").write_text(markdown(report))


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
    timed = all("ms" in c for c in r["configs"])
    tm = r.get("timing", {})
    lines = [
        "# Scene classification benchmark\n",
        f"Simulated home ({Path(r['data']).name}), trained on {r['n_train']} frames (every 2nd) of the 21 sequences seq00-04, seq08-23, tested on {r['n_test']} frames of the unseen "
        f"sequences {', '.join(r['held_out_sequences'])} (other trajectories and lighting). Linear SVM: {r.get('svm_solver', 'liblinear')} solver, "
        "the same as the study's (benchmarks/results/scene/study). Baseline: the best single "
        f"descriptor by CV, **{r['baseline']}**. Depth images: log-encoded, dense SIFT with 32 px patches.\n",
    ]
    if timed:
        lines.append(f"Times: on {Path(tm.get('data', r['data'])).name} (models trained on 60 of its frames; {tm.get('frames_per_set', 20)} of its held-out frames, and as many "
                     "rendered at 640x480 at their poses), median wall-clock ms per frame (descriptor + classification), in brackets the median CPU ms of the "
                     "process per frame: on a machine shared with other jobs the CPU time is the better estimate of the cost "
                     "on an idle core.\n")  # fmt: skip
    else:
        lines.append("Times: not measured for these rows yet: `python benchmarks/scene.py --timing-only` adds them "
                     "(on an idle machine).\n")  # fmt: skip
    lines += [
        "| configuration | size | CV acc | test acc | error / baseline | 320x240 1 core | 320x240 2 cores | 640x480 1 core | 640x480 2 cores | time / baseline |",
        "|---|---|---|---|---|---|---|---|---|---|",
    ]
    for c in r["configs"]:
        er = c["error_ratio_vs_best_single"]
        line = f"| {c['name']} | {c['size']} | {c['cv_accuracy']:.3f} | {c['test_accuracy']:.3f} | {'-' if er is None else f'{er:.2f}'} "
        if "ms" in c:
            ms, cpu = c["ms"], c["cpu_ms"]
            keys = ("320x240_1_core", "320x240_2_core", "640x480_1_core", "640x480_2_core")
            line += (
                "".join(f"| {ms[k]:.1f} ({cpu[k]:.1f}) " for k in keys)
                + f"| {c['time_ratio_vs_best_single']:.2f} |"
            )
        else:
            line += "| - | - | - | - | - |"
        lines.append(line)
    if timed:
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
    else:
        best = next(c for c in r["configs"] if c["name"] == r["best_combined"])
        er = best["error_ratio_vs_best_single"]
        lines.append(f"\nBest combined (by CV): **{r['best_combined']}**, test accuracy {best['test_accuracy']:.3f}; error reduction "
                     f"vs the best single: {'-' if er is None else f'{1 - er:.0%}'} (target >= 30%).")  # fmt: skip
    if r.get("real_frames"):
        lines.append(
            "\nReal frames (Open3D test data, 640x480; no room labels of this home, so no accuracy): median ms / labels"
        )
        for n, v in r["real_frames"].items():
            lines.append(f"- {n}: {v['median_ms']:.1f} ms, {', '.join(v['labels'])}")
    machine = f"\nMachine: {r['cpu_count_visible']} visible cores shared with other jobs"
    if r.get("accuracy_load_avg_at_end") is not None:
        machine += f"; load average after the accuracy part {r['accuracy_load_avg_at_end'][0]:.1f}"
    if "load_avg_at_start" in tm:
        machine += (f"; during the timing part {tm['load_avg_at_start'][0]:.1f} at its start, "
                    f"{tm['load_avg_at_end'][0]:.1f} at its end")  # fmt: skip
    elif timed:
        machine += f"; load average at the end {r['load_avg_at_end'][0]:.1f}"
    lines.append(machine + ".")
    return "\n".join(lines) + "\n"


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--data", type=Path, default=DEFAULT_DATA, help="dataset of the accuracy part")
    ap.add_argument("--out", type=Path, default=DEFAULT_OUT)
    ap.add_argument("--quick", action="store_true")
    ap.add_argument("--cache", type=Path, default=None, help="the study's cache folder: its rows are reused")
    part = ap.add_mutually_exclusive_group()
    part.add_argument("--accuracy-only", action="store_true", help="no timing (that needs an idle machine)")
    part.add_argument("--timing-only", action="store_true", help="time the configurations of OUT/report.json")
    ap.add_argument("--timing-data", type=Path, default=None,
                    help=f"dataset of the timing part (default: {DEFAULT_TIMING_DATA.relative_to(REPO)} "
                         "with --timing-only, else --data)")  # fmt: skip
    ap.add_argument("--timing-worker", type=Path, default=None, help=argparse.SUPPRESS)
    args = ap.parse_args()
    if args.timing_worker is not None:
        timing_worker(args.timing_worker)
        return
    if args.timing_only:
        f = args.out / "report.json"
        if not f.is_file():
            raise SystemExit(f"{f}: no report to time; run the accuracy part first (--accuracy-only)")
        report = timing(json.loads(f.read_text()), args.timing_data or DEFAULT_TIMING_DATA, quick=args.quick)
    else:
        report = accuracy(args.data, quick=args.quick, cache=args.cache)
        if not args.accuracy_only:
            report = timing(report, args.timing_data or args.data, quick=args.quick)
    write(report, args.out)
    print(json.dumps(report.get("targets", {"timing": "not measured (--accuracy-only)"}), indent=1))


if __name__ == "__main__":
    main()
