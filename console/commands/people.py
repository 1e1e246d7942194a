"""`hri people ...`: train and evaluate the laser leg detector on the real leg_tracker bags."""

from __future__ import annotations

import json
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
    Writes the model and a .meta.json with its SHA-256 beside it. About 30 s.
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
