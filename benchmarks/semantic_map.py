"""Semantic map benchmark: time per frame and accuracy per segmentation method (thesis
Table 4.2) on one tour of the simulated home at 320x240, and the detector pipeline
(YOLOv3-tiny) on the real Kinect scenes of ../shared/data/clouds/pcl.

Baseline (same run): the detector method with the simulator's oracle boxes — the cost of
the 3D clustering and map stages alone; every method's time is also given as a ratio to it.

    python benchmarks/semantic_map.py [--methods sliding,detector,rgs,cpc] [--out DIR]

Writes report.json and report.md to benchmarks/results/semantic_map/.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

OUT = ROOT / "benchmarks" / "results" / "semantic_map"
PCL = Path(os.environ.get("HRI_SHARED_DATA", ROOT.parent / "shared" / "data")) / "clouds" / "pcl"


def run_method(
    method: str,
    *,
    detector: str = "yolo",
    classifier: str = "sim-head",
    seed: int = 0,
    verify_boxes: bool = False,
    relabel_boxes: bool = False,
) -> dict[str, Any]:
    sys.path.insert(0, str(ROOT))
    from console.commands.map import evaluate_sim
    from perception.objects.factory import RecognitionOptions

    opts = RecognitionOptions(detector=detector, classifier=classifier, verify_boxes=verify_boxes,  # type: ignore[arg-type]
                              relabel_boxes=relabel_boxes)  # fmt: skip
    t = time.perf_counter()
    r = evaluate_sim(method=method, seed=seed, opts=opts, moved=False)
    r["wall_s"] = time.perf_counter() - t
    return r


def kinect_frames() -> list[tuple[str, Any]]:
    """Organised PCL clouds (640x480 x y z rgba) as RgbdFrames in the camera frame, with
    intrinsics fitted from the points (x = (u - cx) z / fx)."""
    import open3d as o3d

    from robot_io.messages import CameraIntrinsics, RgbdFrame

    out = []
    paths = sorted(PCL.glob("*.pcd")) + sorted((PCL / "grabber_sequences" / "pcd").glob("*.pcd"))
    for p in paths:
        pc = o3d.io.read_point_cloud(str(p), remove_nan_points=False, remove_infinite_points=False)
        pts = np.asarray(pc.points)
        if len(pts) != 640 * 480 or not pc.has_colors():
            continue
        xyz = pts.reshape(480, 640, 3)
        rgb = (np.asarray(pc.colors).reshape(480, 640, 3) * 255).astype(np.uint8)
        z = xyz[..., 2]
        ok = np.isfinite(z) & (z > 0)
        v, u = np.nonzero(ok)
        # x = (u - cx) z / fx  ->  u = fx x / z + cx: fit u against x / z
        sol = np.linalg.lstsq(np.stack([xyz[..., 0][ok] / z[ok], np.ones(ok.sum())], axis=1), u, rcond=None)[
            0
        ]
        sol_v = np.linalg.lstsq(
            np.stack([xyz[..., 1][ok] / z[ok], np.ones(ok.sum())], axis=1), v, rcond=None
        )[0]
        k = CameraIntrinsics(
            fx=float(sol[0]), fy=float(sol_v[0]), cx=float(sol[1]), cy=float(sol_v[1]), width=640, height=480
        )
        depth = np.where(ok, z, 0.0).astype(np.float32)
        out.append(
            (
                str(p.relative_to(PCL)),
                RgbdFrame(stamp_s=0.0, rgb=rgb, depth_m=depth, intrinsics=k, world_from_camera=np.eye(4)),
            )
        )
    return out


def run_kinect() -> list[dict[str, Any]]:
    from perception.objects.detectors import YoloV3Tiny
    from perception.objects.factory import RecognitionOptions
    from perception.objects.labels import SemanticTable
    from perception.objects.segmentation import DetectorBoxes

    yolo = YoloV3Tiny(input_size=RecognitionOptions().yolo_input_px, score_threshold=0.25, keep_aspect=True)
    seg = DetectorBoxes(yolo, SemanticTable.load())
    rows = []
    for name, frame in kinect_frames():
        t = time.perf_counter()
        dets = yolo.detect(frame)
        hyps = seg.segment(frame)
        ms = (time.perf_counter() - t) * 1000
        rows.append({
            "scene": name, "fx": round(frame.intrinsics.fx, 1), "ms": round(ms, 1),
            "detections": [{"label": d.label, "score": round(d.score, 3), "box": [round(v) for v in (d.x0, d.y0, d.x1, d.y1)]} for d in dets],
            "objects_3d": [{"class": h.semantic_class, "label": h.label, "score": round(h.probability, 3),
                            "centroid_camera_m": [round(v, 3) for v in h.centroid_m],
                            "extent_m": [round(v, 3) for v in h.extent_m], "points": h.pixel_count} for h in hyps],
        })  # fmt: skip
    return rows


def _yolo_input_wh() -> tuple[int, int]:
    """The map's YOLOv3-tiny network input for a 320x240 frame."""
    from perception.objects.detectors import network_input_wh
    from perception.objects.factory import RecognitionOptions

    opts = RecognitionOptions()
    return network_input_wh(opts.yolo_input_px, 320, 240, keep_aspect=opts.yolo_keep_aspect)


def _f(x: Any, nd: int = 3) -> str:
    return "–" if x is None else f"{x:.{nd}f}"


def markdown(report: dict[str, Any]) -> str:
    base = report["baseline_ms_per_frame"]
    lines = [
        "# Semantic map benchmark",
        "",
        f"{report['machine']}; sim 320x240, one tour (GoTo to every place, 3 headings x 3 frames), seed 0; "
        "the detector rows' tour adds the inspection views (every support surface from 0.55 and 0.9 m, "
        f"3 headings x 3 frames). YOLOv3-tiny input {report['yolo_input']}.",
        f"1-min load average {report['load_start'][0]:.1f} at the start, {report['load_end'][0]:.1f} at the end.",
        f"Baseline: detector method with oracle boxes = {base:.1f} ms/frame (3D clustering + map only).",
        "Recall (COCO) = over the objects whose class a COCO label maps to "
        f"({', '.join(report['coco_classes'])}); recall = over all {report['n_objects']} objects.",
        "",
        "| method | boxes / CNN head | frames | ms/frame | x baseline | precision | recall | recall (COCO) | median centroid error (m) |",
        "|---|---|---:|---:|---:|---:|---:|---:|---:|",
    ]
    for r in report["methods"]:
        model = r.get("detector") or r.get("classifier")
        lines.append(f"| {r['method']} | {model} | {r['tour']['frames']} | {r['ms_per_frame']:.1f} | {r['ms_per_frame'] / base:.1f} | "
                     f"{_f(r['precision'])} | {_f(r['recall'])} | {_f(r['coco_classes']['recall'])} | "
                     f"{_f(r['centroid_error_m'])} |")  # fmt: skip
    lines += ["", "Per class recall:", "", "| method | " + " | ".join(report["classes"]) + " |",
              "|---|" + "---:|" * len(report["classes"])]  # fmt: skip
    for r in report["methods"]:
        cells = [_f(r["per_class"].get(c, {}).get("recall"), 2) for c in report["classes"]]
        lines.append(
            f"| {r['method']} ({r.get('detector') or r.get('classifier')}) | " + " | ".join(cells) + " |"
        )
    lines += ["", "Per class precision / recall / centroid error (m):", "",
              "| method | " + " | ".join(report["classes"]) + " |", "|---|" + "---|" * len(report["classes"])]  # fmt: skip
    for r in report["methods"]:
        cells = []
        for c in report["classes"]:
            v = r["per_class"].get(c, {})
            cells.append(
                f"{_f(v.get('precision'), 2)} / {_f(v.get('recall'), 2)} / {_f(v.get('centroid_error_m'), 3)}"
            )
        lines.append(
            f"| {r['method']} ({r.get('detector') or r.get('classifier')}) | " + " | ".join(cells) + " |"
        )
    lines += ["", f"## Detector pipeline (YOLOv3-tiny {report['yolo_input']} for 640x480, aspect kept) on the real Kinect scenes", "",
              "| scene | ms | 2D detections (score) | 3D objects (class, centroid in camera m) |", "|---|---:|---|---|"]  # fmt: skip
    for k in report["kinect"]:
        d2 = ", ".join(f"{d['label']} {d['score']:.2f}" for d in k["detections"]) or "none"
        d3 = ", ".join(f"{o['class']} {o['centroid_camera_m']}" for o in k["objects_3d"]) or "none"
        lines.append(f"| {k['scene']} | {k['ms']:.0f} | {d2} | {d3} |")
    return "\n".join(lines) + "\n"


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--methods", default="detector,rgs,cpc,sliding")
    ap.add_argument("--out", type=Path, default=OUT)
    args = ap.parse_args()
    import logging

    logging.basicConfig(level=logging.WARNING)
    load_start = os.getloadavg()
    baseline = run_method("detector", detector="ground-truth")
    results = [baseline]
    for m in args.methods.split(","):
        if m == "detector":
            results.append(run_method("detector", detector="yolo"))
            # YOLO's boxes, each checked by the sim head (a COCO "cup" that is a soup can is dropped)
            results.append(run_method("detector", detector="yolo", verify_boxes=True))
            # YOLO only proposes where (objectness >= 0.05, class-agnostic); the sim head says what
            results.append(run_method("detector", detector="yolo", relabel_boxes=True))
        else:
            results.append(run_method(m, classifier="sim-head"))
        print(
            m,
            f"{results[-1]['ms_per_frame']:.1f} ms/frame",
            f"recall {results[-1]['recall']:.2f}",
            flush=True,
        )
    results.append(run_method("rgs", classifier="imagenet"))
    classes = sorted({c for r in results for c in r["per_class"]})
    kinect = run_kinect() if PCL.is_dir() else []
    report = {
        "machine": f"{platform.machine()} {os.cpu_count()} CPUs (shared), Python {platform.python_version()}",
        "load_start": load_start,
        "load_end": os.getloadavg(),
        "coco_classes": baseline["coco_classes"]["classes"],
        "n_objects": baseline["tp"] + baseline["fn"],
        "yolo_input": "x".join(str(v) for v in _yolo_input_wh()),
        "baseline_ms_per_frame": baseline["ms_per_frame"],
        "methods": results,
        "classes": classes,
        "kinect": kinect,
    }
    args.out.mkdir(parents=True, exist_ok=True)
    (args.out / "report.json").write_text(json.dumps(report, indent=1, default=float))
    (args.out / "report.md").write_text(markdown(report))
    print(markdown(report))


if __name__ == "__main__":
    main()
