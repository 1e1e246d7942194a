"""`hri people ...`: train and evaluate the laser leg detector on the real leg_tracker bags."""

from __future__ import annotations

import json
import math
import time
from pathlib import Path
from typing import Annotated, Any

import typer

app = typer.Typer(
    help="People perception: laser leg detector training and evaluation (detection P/R/F1, CLEAR MOT).",
    no_args_is_help=True,
)

DataOpt = Annotated[
    Path | None,
    typer.Option(
        "--data",
        help="Folder with the leg_tracker bags (default: $HRI_SHARED_DATA/laser/leg_tracker or "
        "../shared/data/laser/leg_tracker).",
    ),
]


def _fmt(m: dict[str, Any]) -> str:
    return f"P={m['precision']:.3f} R={m['recall']:.3f} F1={m['f1']:.3f} (tp={m['tp']} fp={m['fp']} fn={m['fn']})"


def _resolve_bag(data: Path, bag: str) -> Path:
    p = Path(bag)
    if p.is_file():
        return p
    for cand in (data / f"{bag}_extracted.bag", data / bag, data / f"{bag}.bag"):
        if cand.is_file():
            return cand
    raise typer.BadParameter(f"bag not found: {bag} (looked in {data})")


@app.command("train-laser")
def train_laser(
    data: DataOpt = None,
    out: Annotated[
        Path | None,
        typer.Option(
            help="Model file to write (default: the shipped perception/people/models/leg_forest.json.gz)."
        ),
    ] = None,
    seed: Annotated[int, typer.Option(help="Random seed; the same seed gives a byte-identical model.")] = 0,
    as_json: Annotated[bool, typer.Option("--json", help="Print the model metadata as JSON.")] = False,
) -> None:
    """Rebuild the leg classifier (random forest) from the real labelled bags.

    Trains on positive_1..3 (+ negative_2 left/right lasers) and reports precision, recall and
    F1 of leg-cluster classification on the held-out positive_4 (+ negative_2 rear laser).
    The decision threshold is chosen by leave-one-bag-out validation over positive_1..3 (never
    the held-out bag); training scans are also resampled to 0.5 deg rays. Writes the model and a
    .meta.json with its SHA-256 beside it. About 90 s.
    """
    from perception.people.bags import BagError
    from perception.people.laser_training import default_data_dir, train_laser_model

    try:
        meta = train_laser_model(data or default_data_dir(), out, seed)
    except BagError as exc:
        typer.echo(f"error: {exc}", err=True)
        raise typer.Exit(2) from exc
    if as_json:
        typer.echo(json.dumps(meta, indent=1))
        return
    h = meta["held_out"]
    typer.echo(f"trained on {', '.join(meta['train_bags'])}; {meta['n_train']}")
    typer.echo(f"held out {', '.join(meta['test_bags'])}:")
    typer.echo(f"  all negatives          {_fmt(h['all'])}")
    if "vs_background" in h:
        typer.echo(f"  vs room background     {_fmt(h['vs_background'])}")
    if "vs_empty" in h:
        typer.echo(f"  vs empty-room laser    {_fmt(h['vs_empty'])}")


@app.command("eval-laser")
def eval_laser(
    bag: Annotated[
        list[str] | None,
        typer.Option(
            help="Labelled bag(s): a path or a name like positive_4. Default: the held-out positive_4."
        ),
    ] = None,
    data: DataOpt = None,
    model: Annotated[Path | None, typer.Option(help="Model file (default: the shipped one).")] = None,
    tracking: Annotated[
        bool, typer.Option(help="Also run the tracker over the raw positive_N.bag and report CLEAR MOT.")
    ] = True,
    cross_validate: Annotated[
        bool,
        typer.Option(help="Leave-one-bag-out over positive_1..4 instead of the shipped model (~2 min)."),
    ] = False,
    empty_room: Annotated[
        bool,
        typer.Option(help="Also count the people reported per scan in negative_2's rear laser (all false)."),
    ] = True,
    as_json: Annotated[
        bool, typer.Option("--json", help="Print JSON (keys precision, recall, n, ...).")
    ] = False,
) -> None:
    """Evaluate people detection on labelled bags: a person is found within 0.3 m.

    Ground truth: the labelled leg centres paired into people, inside the bag's labelled arc.
    Also prints leg-cluster P/R/F1 and, with --tracking, MOTA/MOTP/id switches of the tracker
    on the raw scans. Bags the model was trained on are flagged.
    """
    from perception.people.bags import BagError
    from perception.people.forest import load_forest
    from perception.people.laser_eval import empty_room_people_per_scan, evaluate_detection, evaluate_tracking
    from perception.people.laser_legs import DEFAULT_MODEL_PATH, LegDetector
    from perception.people.laser_training import (
        LABEL_ARCS_DEG,
        ClusterSet,
        bag_path,
        cluster_metrics,
        default_data_dir,
        positive_bag_clusters,
    )
    from perception.people.laser_training import cross_validate as run_cv

    data = data or default_data_dir()
    try:
        if cross_validate:
            folds = [(f["held_out"], LegDetector(f["forest"]), f["clusters"]) for f in run_cv(data)]
            trained_on: list[str] = []
        else:
            forest, meta = load_forest(model or DEFAULT_MODEL_PATH)
            det = LegDetector(forest)
            trained_on = list(meta.get("train_bags", []))
            names = bag or ["positive_4"]
            folds = []
            for name in names:
                path = _resolve_bag(data, name)
                stem = path.name.split("_extracted")[0].removesuffix(".bag")
                clusters = cluster_metrics(
                    forest,
                    ClusterSet.concat([positive_bag_clusters(path, LABEL_ARCS_DEG.get(stem, (-15.0, 15.0)))]),
                )
                folds.append((str(path), det, clusters))
        report: dict[str, Any] = {"bags": {}, "trained_on": trained_on}
        tp = fp = n = 0
        for name, det, clusters in folds:
            path = bag_path(data, name) if cross_validate else Path(name)
            d = evaluate_detection(det, [path])
            stem = path.name.split("_extracted")[0].removesuffix(".bag")
            entry: dict[str, Any] = {
                "precision": d["precision"],
                "recall": d["recall"],
                "n": d["n"],
                "held_out": stem not in trained_on,
                "clusters": clusters,
            }
            raw = path.with_name(f"{stem}.bag")
            if tracking and raw.is_file() and raw != path:
                entry["tracking"] = evaluate_tracking(det, raw, path).as_dict()
            if empty_room:
                entry["empty_room"] = empty_room_people_per_scan(det, data / "negative_2.bag", ["/rear_scan"])
            report["bags"][path.name] = entry
            tp, fp, n = tp + d["tp"], fp + d["fp"], n + d["n"]
        report["precision"] = tp / (tp + fp) if tp + fp else 0.0
        report["recall"] = tp / n if n else 0.0
        report["n"] = n
    except BagError as exc:
        typer.echo(f"error: {exc}", err=True)
        raise typer.Exit(2) from exc
    if as_json:
        typer.echo(json.dumps(report, indent=1))
        return
    for name, e in report["bags"].items():
        flag = "held out" if e["held_out"] else "TRAINED ON"
        typer.echo(f"{name} ({flag}): people P={e['precision']:.3f} R={e['recall']:.3f} n={e['n']}")
        typer.echo(
            f"  leg clusters vs background: {_fmt(e['clusters'].get('vs_background', e['clusters']['all']))}"
        )
        if "tracking" in e:
            t = e["tracking"]
            typer.echo(
                f"  tracking: MOTA={t['mota']:.3f} MOTP={t['motp_m']:.3f} m id_switches={t['id_switches']} "
                f"FP={t['false_positives']} FN={t['misses']} (GT={t['n_ground_truth']})"
            )
        if "empty_room" in e:
            typer.echo(
                f"  empty room (negative_2 rear laser): {e['empty_room']['people_per_scan']:.2f} false people/scan"
            )
    typer.echo(f"overall: precision={report['precision']:.3f} recall={report['recall']:.3f} n={report['n']}")


# --- the simulator's scripted walkers -------------------------------------------------------

SIM_EVAL_POSE = (5.3, 0.35, 3 * math.pi / 4)
"""Where the robot stands for eval-sim: the corner by the bookshelf, looking across the room."""


def sim_ground_truth(
    sim: Any, scan: Any, *, min_points: int = 3, radius_m: float = 0.25
) -> tuple[list[int], list[tuple[float, float]], list[tuple[float, float]]]:
    """The walkers the laser can see in ``scan`` (ids, (x, y)) and the others' positions (for
    don't-care): in the room, and at least ``min_points`` returns within ``radius_m``."""
    import numpy as np

    pts = scan.points_in_world()[:, :2] if scan.ranges_m.size else np.zeros((0, 2))
    seen_ids, seen_xy, hidden_xy = [], [], []
    for p in sim.people_states():
        near = int((np.hypot(pts[:, 0] - p.x_m, pts[:, 1] - p.y_m) < radius_m).sum()) if len(pts) else 0
        if p.in_room and near >= min_points:
            seen_ids.append(p.id)
            seen_xy.append((p.x_m, p.y_m))
        else:
            hidden_xy.append((p.x_m, p.y_m))
    return seen_ids, seen_xy, hidden_xy


def evaluate_sim(
    *,
    seed: int = 0,
    people: int = 4,
    duration_s: float = 120.0,
    frames: bool = False,
    detector: Any = None,
) -> dict[str, Any]:
    """CLEAR MOT of the people pipeline on the simulator's scripted walkers.

    The robot stands still at :data:`SIM_EVAL_POSE`; the simulation advances 0.1 s per laser
    scan. Ground truth per scan: the walkers the laser sees (see :func:`sim_ground_truth`);
    unmatched tracks within 0.6 m of a walker it does not see are don't-care. A crossing is
    two seen walkers coming within 0.6 m of each other (counted once per pair and approach).
    ``id_switches_by_kind`` splits the switches (all of which MOTA counts): ``near_another_person``
    (the walker was within 1 m of another in the last 2 s: a crossing), ``after_2s_unmatched``
    (the walker was not matched for over 2 s before: left the room or the laser's view and came
    back, which a laser-only tracker cannot re-identify), ``other``.
    ``frames``: also run the depth detector on a 160x120 camera frame every 0.5 s.
    ``detector``: a scan detector instead of the shipped leg model (e.g. the baseline).
    """
    import numpy as np

    from perception.people import DepthPeopleDetector, LegDetector, MotAccumulator, PeoplePipeline
    from robot_io.messages import Pose2D
    from robot_io.sim import SimBackend

    sim = SimBackend(realtime=False, people=people, seed=seed, image_size=(160, 120))
    sim.set_pose(Pose2D(x_m=SIM_EVAL_POSE[0], y_m=SIM_EVAL_POSE[1], yaw_rad=SIM_EVAL_POSE[2]))
    pipeline = PeoplePipeline(
        scan_detectors=[detector or LegDetector.load()],
        frame_detectors=[DepthPeopleDetector()] if frames else [],
    )
    acc = MotAccumulator(threshold_m=0.5)
    close_pairs: set[tuple[int, int]] = set()
    crossings = 0
    last_hyp: dict[int, int] = {}
    last_matched: dict[int, int] = {}
    last_close: dict[int, int] = {}
    switch_kinds = {"near_another_person": 0, "after_2s_unmatched": 0, "other": 0}
    scan_ms: list[float] = []
    n_scans = round(duration_s / 0.1)
    for k in range(n_scans):
        sim.step(0.1)
        scan = sim.render_scan()
        frame = sim.render_rgbd() if frames and k % 5 == 0 else None
        start = time.perf_counter()
        tracks = pipeline.step(scan.stamp_s, scan=scan, frame=frame)
        scan_ms.append((time.perf_counter() - start) * 1000.0)
        ids, xy, hidden = sim_ground_truth(sim, scan)
        hxy = np.array([[t.x_m, t.y_m] for t in tracks]).reshape(-1, 2)
        hid = np.array(hidden).reshape(-1, 2)
        ignorable = [bool(len(hid)) and bool(np.hypot(*(hid - h).T).min() < 0.6) for h in hxy]
        matches = acc.update(
            ids, np.array(xy).reshape(-1, 2), [t.track_id for t in tracks], hxy, hyp_ignorable=ignorable
        )
        for i in range(len(ids)):
            for j in range(i + 1, len(ids)):
                pair = (min(ids[i], ids[j]), max(ids[i], ids[j]))
                d = math.hypot(xy[i][0] - xy[j][0], xy[i][1] - xy[j][1])
                if d < 1.0:
                    last_close[ids[i]] = last_close[ids[j]] = k
                if d < 0.6 and pair not in close_pairs:
                    close_pairs.add(pair)
                    crossings += 1
                elif d > 1.0:
                    close_pairs.discard(pair)
        # Where each identity switch comes from (diagnostic only; MOTA counts them all).
        for gid, hyp_id in matches.items():
            if gid in last_hyp and last_hyp[gid] != hyp_id:
                if k - last_matched[gid] > 20:
                    switch_kinds["after_2s_unmatched"] += 1
                elif k - last_close.get(gid, -(10**9)) <= 20:
                    switch_kinds["near_another_person"] += 1
                else:
                    switch_kinds["other"] += 1
            last_hyp[gid], last_matched[gid] = hyp_id, k
    summary = acc.summary().as_dict()
    return {
        **summary,
        "crossings": crossings,
        "switches_per_crossing": summary["id_switches"] / crossings if crossings else None,
        "id_switches_by_kind": switch_kinds,
        "seed": seed,
        "people": people,
        "duration_s": duration_s,
        "frames": frames,
        "pipeline_ms_per_scan": {
            "mean": float(np.mean(scan_ms)) if scan_ms else None,
            "p95": float(np.percentile(scan_ms, 95)) if scan_ms else None,
        },
    }


@app.command("eval-sim")
def eval_sim(
    seed: Annotated[int, typer.Option(help="Simulator seed (the walkers' routes).")] = 0,
    people: Annotated[int, typer.Option(help="Number of scripted walkers (1-20).")] = 4,
    duration_s: Annotated[float, typer.Option("--duration-s", help="Simulated seconds.")] = 120.0,
    frames: Annotated[
        bool, typer.Option(help="Also run the depth detector on camera frames (2 Hz).")
    ] = False,
    as_json: Annotated[
        bool, typer.Option("--json", help="Print JSON (keys mota, motp_m, id_switches, ...).")
    ] = False,
) -> None:
    """Score people tracking (CLEAR MOT) on the simulator's scripted walkers.

    The robot stands in a corner looking across the room; ground truth is every walker the
    laser sees. Prints MOTA, MOTP (m), identity switches and person crossings.
    """
    if not 1 <= people <= 20 or not 1.0 <= duration_s <= 3600.0:
        typer.echo("error: --people must be in 1..20 and --duration-s in 1..3600", err=True)
        raise typer.Exit(2)
    report = evaluate_sim(seed=seed, people=people, duration_s=duration_s, frames=frames)
    if as_json:
        typer.echo(json.dumps(report, indent=1))
        return
    typer.echo(
        f"sim seed={seed} people={people} {duration_s:.0f} s: MOTA={report['mota']:.3f} "
        f"MOTP={report['motp_m']:.3f} m id_switches={report['id_switches']} crossings={report['crossings']} "
        f"FP={report['false_positives']} FN={report['misses']} (GT={report['n_ground_truth']}); "
        f"switches by kind {report['id_switches_by_kind']}; "
        f"{report['pipeline_ms_per_scan']['mean']:.1f} ms/scan"
    )
