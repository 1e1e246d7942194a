"""`hri map ...`: evaluate the semantic map in the simulated home, train the sim classifier
head, search for objects (passive: ranked locations; active: drive and look)."""

from __future__ import annotations

import json
import logging
import math
import sys
from pathlib import Path
from typing import Annotated, Any

import typer

app = typer.Typer(
    help="Semantic map: object recognition, lifelong localisation, search.", no_args_is_help=True
)

MethodOpt = Annotated[str, typer.Option(help="Segmentation method: sliding, detector, rgs or cpc.")]
DetectorOpt = Annotated[
    str, typer.Option(help="detector method's boxes: yolo (YOLOv3-tiny COCO) or ground-truth (sim oracle).")
]
ClassifierOpt = Annotated[
    str,
    typer.Option(help="CNN head for sliding/rgs/cpc: sim-head (adapted to the sim's renders) or imagenet."),
]


def _fail(msg: str, code: int = 2) -> None:
    typer.echo(f"error: {msg}", err=True)
    raise typer.Exit(code)


def _recognition(method: str, detector: str, classifier: str, detector_onnx: Path | None,
                 detector_labels: Path | None, verify_boxes: bool = False,
                 relabel_boxes: bool = False) -> Any:  # fmt: skip
    from perception.objects.factory import RecognitionOptions
    from perception.objects.segmentation import METHODS

    if method not in METHODS:
        _fail(f"unknown method {method!r}; choose one of {', '.join(METHODS)}")
    if detector not in ("yolo", "ground-truth"):
        _fail(f"unknown detector {detector!r}; choose yolo or ground-truth")
    if classifier not in ("sim-head", "imagenet"):
        _fail(f"unknown classifier {classifier!r}; choose sim-head or imagenet")
    if (verify_boxes or relabel_boxes) and method != "detector":
        _fail(f"--verify-boxes / --relabel-boxes apply to --method detector, not {method}")
    try:
        return RecognitionOptions(detector=detector, classifier=classifier, detector_onnx=detector_onnx,  # type: ignore[arg-type]
                                  detector_labels=detector_labels, verify_boxes=verify_boxes,
                                  relabel_boxes=relabel_boxes)  # fmt: skip
    except ValueError as exc:
        _fail(str(exc))


def _pipeline(method: str, opts: Any, db: Path | None = None) -> Any:
    from perception.objects.efficientnet import ModelError
    from perception.objects.factory import build_segmenter
    from perception.semantic_map import MapPipeline, MapStore, SemanticMap, map_config_for

    try:
        seg = build_segmenter(method, opts)  # type: ignore[arg-type]
    except ModelError as exc:
        _fail(str(exc))
    store = MapStore(db) if db is not None else None
    return MapPipeline(seg, SemanticMap(map_config_for(seg), store=store))


def _coco_subset(scores: dict[str, Any]) -> dict[str, Any]:
    """Recall and median centroid error over the ground-truth objects whose class a COCO
    detector can name (a COCO label maps to it in the semantic table): the others (e.g. the
    cracker box, the cans) no COCO detector can find."""
    import statistics

    from perception.objects.labels import SemanticTable

    coco = set(SemanticTable.load().coco.values())
    rows = {c: v for c, v in scores["per_class"].items() if c in coco and v["ground_truth"]}
    gt = sum(v["ground_truth"] for v in rows.values())
    errs = [v["centroid_error_m"] for v in rows.values() if v["centroid_error_m"] is not None]
    return {"classes": sorted(rows), "ground_truth": gt, "tp": sum(v["tp"] for v in rows.values()),
            "recall": sum(v["tp"] for v in rows.values()) / gt if gt else None,
            "centroid_error_m": statistics.median(errs) if errs else None}  # fmt: skip


TRAIN_PROPOSAL_OBJECTNESS = 0.01
"""train-head --detector-proposals: YOLO proposals from this objectness on are training crops,
below the 0.05 that relabelling names: more hard negatives. On the selection tour
(benchmarks/semantic_map_relabel_select.py, setting 0.05 / 0.9, with the map settings before
the probability cap and RELABEL_MAP_CONFIG) relabelling precision was 0.69 with the shipped head; trained with proposals >= 0.05: 0.75, >= 0.01: 0.82 and 0.75 in
two runs of the same command, >= 0.005: 0.82; recall 1.00 throughout. The gain (about one
false positive in 12) is within the retrain-to-retrain spread, so the shipped head is
trained without them; the option stays for a stronger test."""
RELABEL_KEYS = (
    "proposal_objectness",
    "max_proposals",
    "max_box_fraction",
    "name_probability",
    "unsure",
    "min_score",
)


def evaluate_sim(*, method: str, seed: int, opts: Any, moved: bool) -> dict[str, Any]:
    """One tour of the sim home scored against ground truth (+ the moved-objects scenario)."""
    from perception.semantic_map.sim_eval import TourConfig, move_objects, moved_scores, run_tour, score_map
    from robot_io.sim import SimBackend

    sim = SimBackend(realtime=False, seed=seed)
    pipe = _pipeline(method, opts)
    # The detector method's tour adds the inspection views (every support surface from
    # 0.55 and 0.9 m): a 2D detector needs objects larger in the image than the places give.
    # The CNN methods keep the tour of the places: their sim head was trained on views near
    # them, and the close views cost rgs precision (0.90 -> 0.56, seed 0) at equal recall.
    tour_cfg = TourConfig(inspect=method == "detector")
    tour = run_tour(sim, pipe, tour_cfg)
    result: dict[str, Any] = score_map(pipe.map, sim.objects())
    tour["inspection_views"] = tour_cfg.inspect
    result.update({"method": method, "seed": seed, "ms_per_frame": tour["ms_per_frame"], "tour": tour,
                   "skipped_frames": pipe.skipped, "coco_classes": _coco_subset(result)})  # fmt: skip
    if opts.detector and method == "detector":
        extra = f" + {opts.classifier} check" if opts.verify_boxes else ""
        extra += f" proposals named by {opts.classifier}" if opts.relabel_boxes else ""
        result["detector"] = opts.detector + extra
        result["verified_boxes"] = bool(opts.verify_boxes)
        result["relabelled_boxes"] = bool(opts.relabel_boxes)
        if opts.relabel_boxes:
            import dataclasses

            seg = pipe.segmenter
            result["relabel"] = {"config": {k: getattr(seg.config, k) for k in RELABEL_KEYS},
                                 "counts": dataclasses.asdict(seg.relabel_counts)}  # fmt: skip
    if method != "detector":
        result["classifier"] = opts.classifier
    if moved:
        before = {o.name: o.box.center_m for o in sim.objects()}
        names = move_objects(sim, [("coffee mug", "coffee table"), ("water bottle", "dining table"),
                                   ("book", "kitchen counter")])  # fmt: skip
        tour2 = run_tour(sim, pipe, tour_cfg)
        result["moved_scenario"] = {
            **score_map(pipe.map, sim.objects()),
            **moved_scores(pipe.map, sim.objects(), names, before),
            "ms_per_frame": tour2["ms_per_frame"],
        }
    return result


def _print_scores(r: dict[str, Any]) -> None:
    err = r["centroid_error_m"]
    typer.echo(f"{r['method']}: precision {r['precision']:.3f}  recall {r['recall']:.3f}  median centroid error "
               f"{'n/a' if err is None else f'{err:.3f} m'}  {r['ms_per_frame']:.1f} ms/frame")  # fmt: skip
    cc = r.get("coco_classes")
    if cc and cc["recall"] is not None:
        typer.echo(f"objects of COCO classes ({', '.join(cc['classes'])}): recall {cc['recall']:.3f} "
                   f"({cc['tp']}/{cc['ground_truth']})")  # fmt: skip
    typer.echo(f"{'class':16} {'precision':>9} {'recall':>7} {'error_m':>8}")
    for c, v in r["per_class"].items():
        f = lambda x: "-" if x is None else f"{x:.3f}"  # noqa: E731
        typer.echo(f"{c:16} {f(v['precision']):>9} {f(v['recall']):>7} {f(v['centroid_error_m']):>8}")
    if "moved_scenario" in r:
        m = r["moved_scenario"]
        typer.echo(f"after moving {', '.join(m['moved'])}: adapted {m['adapted']}/{len(m['moved'])}, "
                   f"precision {m['precision']:.3f} recall {m['recall']:.3f}")  # fmt: skip


@app.command("eval")
def eval_cmd(
    sim: Annotated[
        bool, typer.Option("--sim", help="Evaluate in the simulated home (the only source so far).")
    ] = False,
    seed: Annotated[int, typer.Option(help="Seed of the simulation.")] = 0,
    method: MethodOpt = "detector",
    detector: DetectorOpt = "yolo",
    classifier: ClassifierOpt = "sim-head",
    detector_onnx: Annotated[
        Path | None, typer.Option(help="Plug-in ONNX detector (YOLOv8 export layout).")
    ] = None,
    detector_labels: Annotated[Path | None, typer.Option(help="Its labels, one per line.")] = None,
    moved: Annotated[bool, typer.Option(help="Then move three objects and tour again.")] = False,
    verify_boxes: Annotated[
        bool,
        typer.Option(
            "--verify-boxes",
            help="Detector method: classify each box's crop with --classifier and drop boxes it "
            "confidently gives another class (a COCO 'cup' that is a soup can).",
        ),
    ] = False,
    relabel_boxes: Annotated[
        bool,
        typer.Option(
            "--relabel-boxes",
            help="Detector method: the detector only proposes where (class-agnostic boxes, YOLO "
            "objectness >= 0.05, at most 16 a frame) and --classifier says what each crop is "
            "(p >= 0.9; boxes it is less sure of are dropped). Finds objects COCO has no class "
            "for (the cans, the cracker box, the mustard bottle). Excludes --verify-boxes.",
        ),
    ] = False,
    as_json: Annotated[bool, typer.Option("--json", help="Print the result as JSON.")] = False,
) -> None:
    """Drive the robot through every place of the simulated home (GoTo, look around), build the
    map with one method and score it: per-class precision, recall, centroid error, ms/frame."""
    if not sim:
        _fail("only --sim is supported: pass --sim")
    logging.basicConfig(level=logging.WARNING, stream=sys.stderr)
    opts = _recognition(
        method, detector, classifier, detector_onnx, detector_labels, verify_boxes, relabel_boxes
    )
    r = evaluate_sim(method=method, seed=seed, opts=opts, moved=moved)
    if as_json:
        typer.echo(json.dumps(r, indent=1, default=float))
    else:
        _print_scores(r)


@app.command("train-head")
def train_head(
    sim: Annotated[bool, typer.Option("--sim", help="Collect labelled crops in the simulated home.")] = False,
    poses: Annotated[int, typer.Option(help="Jittered robot poses to render.")] = 60,
    seed: Annotated[int, typer.Option(help="Seed of the poses and the training.")] = 1,
    out: Annotated[
        Path | None, typer.Option(help="Head file (default: the shipped sim_head.json.gz).")
    ] = None,
    detector_proposals: Annotated[
        bool,
        typer.Option(
            "--detector-proposals",
            help="Also train on YOLO's class-agnostic proposals (objectness >= 0.01), the boxes "
            "--relabel-boxes names (hard negatives; not how the shipped head was trained).",
        ),
    ] = False,
) -> None:
    """Train the linear head on EfficientNet-Lite0 features of sim crops: each object's box,
    and the RGS / CPC / sliding-window proposals labelled by ground truth (or background)."""
    if not sim:
        _fail("only --sim is supported: pass --sim")
    import numpy as np

    from perception.objects.classify import fit_linear_head
    from perception.objects.efficientnet import ModelError, load_efficientnet_lite0
    from perception.objects.factory import SIM_HEAD
    from perception.objects.segmentation import RegionGrowing, SlidingWindow, SupervoxelConvexity
    from perception.semantic_map.sim_eval import collect_training_set
    from robot_io.sim import SimBackend

    try:
        net = load_efficientnet_lite0(input_size=128)
    except ModelError as exc:
        _fail(str(exc))
    backend = SimBackend(realtime=False, seed=seed)
    segmenters: list[Any] = [RegionGrowing(None), SupervoxelConvexity(None), SlidingWindow(None)]  # type: ignore[arg-type]
    if detector_proposals:
        from perception.objects.detectors import YoloV3Tiny
        from perception.objects.factory import RecognitionOptions
        from perception.objects.labels import SemanticTable
        from perception.objects.segmentation import DetectorBoxes, DetectorBoxesConfig

        o = RecognitionOptions()
        yolo = YoloV3Tiny(input_size=o.yolo_input_px, keep_aspect=o.yolo_keep_aspect)
        # proposals down to a lower objectness than relabelling names: more hard negatives
        cfg = DetectorBoxesConfig(proposal_objectness=TRAIN_PROPOSAL_OBJECTNESS)
        segmenters.append(DetectorBoxes(yolo, SemanticTable.load(), cfg))
    data = collect_training_set(backend, segmenters, n_poses=poses, seed=seed)
    feats = np.concatenate([net.features([c for c, _ in data[i : i + 32]]) for i in range(0, len(data), 32)])
    head = fit_linear_head(feats, [lab for _, lab in data], seed=seed)
    head.meta.update(
        {
            "source": f"hri map train-head --sim --poses {poses} --seed {seed}"
            + (" --detector-proposals" if detector_proposals else ""),
            "cnn_input_px": 128,
        }
    )
    path = head.save(out or SIM_HEAD)
    typer.echo(json.dumps({"path": str(path), **head.meta}, indent=1))


@app.command("where")
def where(
    semantic_class: Annotated[str, typer.Argument(help="Map class, e.g. mug.")],
    db: Annotated[Path, typer.Option(help="The map database (semantic_map.sqlite in the data dir).")],
    as_json: Annotated[bool, typer.Option("--json")] = False,
) -> None:
    """Passive search: the class's candidate locations in a stored map, most probable first."""
    from perception.semantic_map import MapStore, MapStoreError, SemanticMap, where_is

    if not db.is_file():
        _fail(f"map database not found: {db}")
    try:
        locs = where_is(SemanticMap(store=MapStore(db)), semantic_class)
    except MapStoreError as exc:
        _fail(str(exc))
    if as_json:
        typer.echo(json.dumps([loc.__dict__ for loc in locs], indent=1))
        return
    if not locs:
        typer.echo(f"no {semantic_class} in the map")
    for loc in locs:
        x, y, z = loc.position_m
        typer.echo(f"{loc.probability:.2f}  ({x:.2f}, {y:.2f}, {z:.2f})  id {loc.object_id}")


@app.command("search")
def search(
    semantic_class: Annotated[str, typer.Argument(help="Map class to find, e.g. mug.")],
    sim: Annotated[bool, typer.Option("--sim", help="Run in the simulated home.")] = False,
    seed: Annotated[int, typer.Option(help="Seed of the simulation.")] = 0,
    method: MethodOpt = "detector",
    detector: DetectorOpt = "ground-truth",
    classifier: ClassifierOpt = "sim-head",
    move_to: Annotated[
        str | None, typer.Option(help="First tour, then move the object here (furniture name).")
    ] = None,
    as_json: Annotated[bool, typer.Option("--json")] = False,
) -> None:
    """Active search in the sim: (optionally tour, then move the object), plan viewpoints from
    the map (candidates first, then exploration) and drive to each with GoTo until found."""
    if not sim:
        _fail("only --sim is supported: pass --sim")
    from perception.semantic_map.sim_eval import execute_active_search, move_objects, run_tour
    from robot_io.sim import SimBackend

    opts = _recognition(method, detector, classifier, None, None)
    backend = SimBackend(realtime=False, seed=seed)
    pipe = _pipeline(method, opts)
    names = [o.name for o in backend.objects() if o.semantic_class == semantic_class]
    if not names:
        _fail(f"the sim has no object of class {semantic_class!r}")
    if move_to:
        run_tour(backend, pipe)
        if not move_objects(backend, [(names[0], move_to)]):
            _fail(f"could not move {names[0]} to {move_to}")
    r = execute_active_search(backend, pipe, semantic_class)
    truth = next(o for o in backend.objects() if o.name == names[0]).box.center_m
    if r["found"]:
        r["error_m"] = math.dist(r["position_m"], truth)
    if as_json:
        typer.echo(json.dumps(r, indent=1))
        return
    for v in r["viewpoints"]:
        typer.echo(f"  {v['name']:16} {v['reason']:24} {'FOUND' if v['found'] else ''}")
    typer.echo(
        f"{semantic_class}: {'found at ' + str([round(c, 2) for c in r['position_m']]) if r['found'] else 'not found'}"
    )
