"""Choose the relabelling settings of the detector method (``--relabel-boxes``) on a
selection tour that shares no viewpoint with ``hri map eval``'s tour.

Why not on other seeds: the evaluation has no people and no depth noise, so every seed of
``hri map eval --sim`` renders the same frames; tuning on seeds 3/4 would be tuning on the
reported tour. The selection tour instead looks at the support surfaces from 0.7 and 1.1 m
(the eval: 0.55 and 0.9 m), one view per 0.6 m along each side (eval: 0.9 m), at headings
-0.2 / +0.2 rad (eval: -0.35 / 0 / +0.35), plus 30 jittered poses near the places (seed 7;
the sim head was trained on seed 1's poses, the eval tour uses the places themselves).

One pass computes every proposal at the lowest objectness with its namer (sim head) output
and 3D cluster; each setting then only filters them and rebuilds the map from scratch.

    python benchmarks/semantic_map_relabel_select.py [--out benchmarks/results/semantic_map]
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import os
import sys
import time
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

OUT = ROOT / "benchmarks" / "results" / "semantic_map"
OBJECTNESS = (0.005, 0.01, 0.02, 0.05, 0.1, 0.2)
NAME_P = (0.5, 0.7, 0.9)
UNSURE = ("drop", "detector")


def selection_views(backend: Any) -> list[tuple[float, float, float]]:
    """(x, y, yaw) of the selection tour (see the module docstring)."""
    import numpy as np

    from perception.semantic_map.sim_eval import inspection_views, random_training_poses

    views = []
    for d in (0.7, 1.1):
        for _, x, y, yaw in inspection_views(backend.floor_plan, distance_m=d, spacing_m=0.6):
            views += [(x, y, yaw + off) for off in (-0.2, 0.2)]
    views += [(p.x_m, p.y_m, p.yaw_rad) for p in random_training_poses(backend, 30, seed=7)]
    assert np.isfinite(np.asarray(views)).all()
    return views


def collect(
    frames_per_view: int = 3, head: Path | None = None, sim: Any | None = None
) -> tuple[list[Any], list[list[tuple[Any, Any, Any]]], Any]:
    """Frames (``frames_per_view`` per view, as the eval tour takes) and per frame every
    proposal at the lowest objectness: (proposal, namer label, hypothesis with placeholder class).
    ``sim``: tour this simulator (e.g. after moving objects) instead of a fresh one."""
    from perception.objects.factory import RecognitionOptions, build_segmenter
    from perception.objects.segmentation import DetectorBoxesConfig
    from perception.semantic_map.sim_eval import CAMERA_DT_S
    from robot_io.messages import Pose2D
    from robot_io.sim import SimBackend

    sim = SimBackend(realtime=False, seed=0) if sim is None else sim
    seg = build_segmenter("detector", RecognitionOptions(relabel_boxes=True, head_path=head))
    seg.config = DetectorBoxesConfig(proposal_objectness=min(OBJECTNESS), max_proposals=32)  # type: ignore[attr-defined]
    frames, rows = [], []
    from perception.objects.cloud import FrameCloud, crop

    for x, y, yaw in selection_views(sim):
        sim.set_pose(Pose2D(x_m=x, y_m=y, yaw_rad=yaw))
        first = None
        for _ in range(frames_per_view):
            sim.step(CAMERA_DT_S)
            f = sim.render_rgbd()
            frames.append(f)
            if first is None:  # no noise, no people: the frames of one view are the same image
                cloud = FrameCloud.of(f)
                boxes = seg.proposals(f)  # type: ignore[attr-defined]
                labels = seg.namer.classify([crop(f.rgb, b) for b in boxes]) if boxes else []  # type: ignore[attr-defined]
                first = [
                    (b, lab, seg._hypothesis(cloud, b, "?", 1.0, ""))
                    for b, lab in zip(boxes, labels, strict=True)
                ]  # type: ignore[attr-defined]
            rows.append(first)
    return frames, rows, sim


def replay(smap: Any, frames: list[Any], rows: list[list[tuple[Any, Any, Any]]], *, objectness: float,
           name_p: float, unsure: str, max_proposals: int = 16, min_score: float = 0.3) -> int:  # fmt: skip
    """Feed the cached frames to ``smap`` with the hypotheses one setting makes of their
    proposals (segmentation.name_proposal, the rule DetectorBoxes applies); returns the
    proposals kept."""
    from perception.objects.labels import SemanticTable
    from perception.objects.segmentation import DetectorBoxes, DetectorBoxesConfig, name_proposal

    cls_of = DetectorBoxes(None, SemanticTable.load())._class_of  # type: ignore[arg-type]
    cfg = DetectorBoxesConfig(name_probability=name_p, unsure=unsure, min_score=min_score)  # type: ignore[arg-type]
    n_props = 0
    for f, props in zip(frames, rows, strict=True):
        hyps = []
        kept = [r for r in props if (r[0].objectness or 0.0) >= objectness][:max_proposals]
        n_props += len(kept)
        for det, lab, hyp in kept:
            naming = name_proposal(det, lab, cfg, cls_of)
            if hyp is not None and naming.semantic_class is not None:
                hyps.append(
                    dataclasses.replace(
                        hyp,
                        semantic_class=naming.semantic_class,
                        probability=naming.probability,
                        stamp_s=f.stamp_s,
                    )
                )
        smap.update(f, hyps)
    return n_props


def score(frames: list[Any], rows: list[list[tuple[Any, Any, Any]]], sim: Any, *, objectness: float,
          name_p: float, unsure: str, max_proposals: int = 16, min_score: float = 0.3) -> dict[str, Any]:  # fmt: skip
    """Rebuild the map from the cached proposals under one setting and score it."""
    from perception.semantic_map import SemanticMap
    from perception.semantic_map.pipeline import RELABEL_MAP_CONFIG
    from perception.semantic_map.sim_eval import score_map

    # the map relabelling runs with (map_config_for); miss_selection.md chose it at this
    # script's setting, and this script's choice is rerun under it
    smap = SemanticMap(RELABEL_MAP_CONFIG)
    n_props = replay(smap, frames, rows, objectness=objectness, name_p=name_p, unsure=unsure,
                     max_proposals=max_proposals, min_score=min_score)  # fmt: skip
    r = score_map(smap, sim.objects())
    return {"proposal_objectness": objectness, "name_probability": name_p, "unsure": unsure,
            "precision": r["precision"], "recall": r["recall"], "centroid_error_m": r["centroid_error_m"],
            "proposals_per_frame": n_props / len(frames),
            "recall_per_class": {c: v["recall"] for c, v in r["per_class"].items() if v["ground_truth"]}}  # fmt: skip


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--out", type=Path, default=OUT)
    ap.add_argument("--head", type=Path, default=None, help="sim head file (default: the shipped one)")
    args = ap.parse_args()
    t0 = time.perf_counter()
    load0 = os.getloadavg()[0]
    frames, rows, sim = collect(head=args.head)
    t_collect = time.perf_counter() - t0
    results = [score(frames, rows, sim, objectness=o, name_p=p, unsure=u)
               for o in OBJECTNESS for p in NAME_P for u in UNSURE]  # fmt: skip
    # the choice: highest recall, then precision, then fewest proposals (time)
    best = max(
        results, key=lambda r: (round(r["recall"], 3), round(r["precision"], 3), -r["proposals_per_frame"])
    )
    doc = {"head": str(args.head or "shipped sim_head.json.gz"), "frames": len(frames), "collect_s": t_collect, "load_1min": [load0, os.getloadavg()[0]],
           "results": results, "chosen": best}  # fmt: skip
    args.out.mkdir(parents=True, exist_ok=True)
    (args.out / "relabel_selection.json").write_text(json.dumps(doc, indent=1))
    lines = ["# Relabelling settings, chosen on the selection tour (not the eval tour)", "",
             f"{len(frames)} frames, head {doc['head']}; 1-min load {load0:.1f} -> {os.getloadavg()[0]:.1f}. "
             "Choice: highest recall, then precision, then fewest proposals.", "",
             "| objectness >= | name p >= | unsure | precision | recall | median error (m) | proposals/frame |",
             "|---:|---:|---|---:|---:|---:|---:|"]  # fmt: skip
    for r in results:
        e = r["centroid_error_m"]
        mark = " **(chosen)**" if r is best else ""
        lines.append(f"| {r['proposal_objectness']} | {r['name_probability']} | {r['unsure']}{mark} | "
                     f"{r['precision']:.3f} | {r['recall']:.3f} | {'-' if e is None else f'{e:.3f}'} | "
                     f"{r['proposals_per_frame']:.1f} |")  # fmt: skip
    lines += ["", "Chosen setting, recall per class: " + ", ".join(
        f"{c} {v:.2f}" for c, v in best["recall_per_class"].items())]  # fmt: skip
    (args.out / "relabel_selection.md").write_text("\n".join(lines) + "\n")
    print("\n".join(lines))


if __name__ == "__main__":
    main()
