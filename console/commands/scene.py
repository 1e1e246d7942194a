"""`hri scene ...`: scene (room) classification datasets, training, evaluation and the study."""

from __future__ import annotations

import json
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Annotated, Any

import typer

app = typer.Typer(
    help="Indoor scene classification: BoVW + spatial pyramids (2D), 3DSP, DLC/CLC combinations.",
    no_args_is_help=True,
)


def _fail(msg: str) -> typer.Exit:
    typer.echo(f"hri scene: {msg}", err=True)
    return typer.Exit(2)


@contextmanager
def _progress(enabled: bool = True) -> Iterator[Callable[[str, int, int], None]]:
    """A rich progress bar fed by (stage, done, total) calls; on stderr. Not on a terminal
    (a log file): a plain line per stage at most every 30 s, with the time per item and the
    time left."""
    if not enabled:
        yield lambda stage, done, total: None
        return
    import sys

    if not sys.stderr.isatty():
        yield _plain_progress(sys.stderr.write)
        return
    from rich.console import Console
    from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn

    tasks: dict[str, Any] = {}
    with Progress(
        TextColumn("{task.description}"), BarColumn(), MofNCompleteColumn(), TimeElapsedColumn(),
        console=Console(stderr=True), transient=False,
    ) as bar:  # fmt: skip

        def update(stage: str, done: int, total: int) -> None:
            if stage not in tasks:
                tasks[stage] = bar.add_task(stage, total=total)
            bar.update(tasks[stage], completed=done, total=total)

        yield update


def _plain_progress(write: Callable[[str], Any], every_s: float = 30.0) -> Callable[[str, int, int], None]:
    import math
    import time

    started: dict[str, tuple[float, int]] = {}
    last: dict[str, float] = {}

    def update(stage: str, done: int, total: int) -> None:
        now = time.monotonic()
        if stage not in started:
            started[stage] = (now, max(done - 1, 0))
            last[stage] = -math.inf  # the first call always reports (time.monotonic() may be small)
        if done < total and now - last[stage] < every_s:
            return
        last[stage] = now
        t0, d0 = started[stage]
        rate = (now - t0) / max(done - d0, 1)
        left = rate * (total - done)
        write(f"{time.strftime('%H:%M:%S')} {stage}: {done}/{total}, {now - t0:.0f} s, "
              f"{rate:.2f} s each, ~{left / 60:.1f} min left\n")  # fmt: skip

    return update


def _parse_size(text: str) -> tuple[int, int]:
    try:
        w, h = (int(v) for v in text.lower().split("x"))
    except ValueError as exc:
        raise typer.BadParameter(f"size must be WIDTHxHEIGHT, e.g. 320x240, got {text!r}") from exc
    return w, h


@app.command()
def dataset(
    out: Annotated[Path, typer.Option(help="Folder to write (must not hold a dataset yet).")],
    sim: Annotated[bool, typer.Option("--sim", help="Generate from the simulated home.")] = False,
    frames: Annotated[int, typer.Option(help="Number of frames in all.")] = 600,
    frames_per_sequence: Annotated[int, typer.Option(help="Frames per sequence (one lighting each).")] = 120,
    size: Annotated[str, typer.Option(help="Image size WIDTHxHEIGHT.")] = "320x240",
    frame_every_s: Annotated[float, typer.Option(help="Simulated seconds between frames.")] = 0.5,
    lighting: Annotated[bool, typer.Option(help="Vary the room light per sequence.")] = True,
    seed: Annotated[int, typer.Option(help="Seed of trajectories and lighting.")] = 0,
) -> None:
    """Write a labelled RGB-D dataset: colour PNG, 16-bit depth PNG (mm), intrinsics, labels.csv."""
    from perception.scene.dataset import SceneDataError
    from perception.scene.simdata import SimDatasetConfig, generate_sim_dataset

    if not sim:
        raise _fail("only --sim generation is available; other datasets are read as they are")
    try:
        cfg = SimDatasetConfig(
            frames=frames, frames_per_sequence=frames_per_sequence, image_size=_parse_size(size),
            frame_every_s=frame_every_s, lighting=lighting, seed=seed,
        )  # fmt: skip
        with _progress() as progress:
            generate_sim_dataset(out, cfg, progress=lambda d, t: progress("frames", d, t))
    except (SceneDataError, ValueError) as exc:
        raise _fail(str(exc)) from exc
    typer.echo(json.loads((out / "dataset.json").read_text())["counts"])


#: the benchmark's best combination within 30 ms per 320x240 frame on one core (chosen by
#: block CV on the training sequences; benchmarks/results/scene/report.md)
DEFAULT_DESCRIPTORS = ("rgb-cnn192", "depth-dsift-D200-L1-xy")


@app.command()
def train(
    data: Annotated[
        Path, typer.Option(help="Dataset: folder (labels.csv or a folder per class) or list file.")
    ],
    out: Annotated[Path, typer.Option(help="Model file to write (.npz).")],
    descriptor: Annotated[
        list[str] | None,
        typer.Option(
            help="Descriptor name, repeat to combine (default: rgb-cnn192 + depth-dsift-D200-L1-xy, "
            "or rgb-cnn192 alone without depth)."
        ),
    ] = None,
    combine: Annotated[str, typer.Option(help="dlc (concatenate) or clc (combine probabilities).")] = "dlc",
    classifier: Annotated[str, typer.Option(help="svm or knn.")] = "svm",
    seed: Annotated[int, typer.Option()] = 0,
) -> None:
    """Fit dictionaries and a calibrated classifier on a dataset."""
    from perception.scene.classifier import ClassifierParams
    from perception.scene.dataset import SceneDataError, load_dataset
    from perception.scene.descriptors import DescriptorError, DescriptorSpec
    from perception.scene.model import train_model

    if combine not in ("dlc", "clc"):
        raise _fail(f"--combine must be dlc or clc, got {combine!r}")
    try:
        ds = load_dataset(data)
        names = list(descriptor or (DEFAULT_DESCRIPTORS if ds.has_depth else DEFAULT_DESCRIPTORS[:1]))
        specs = [DescriptorSpec.parse(n) for n in names]
        if not ds.has_depth and any(s.needs_depth for s in specs):
            need = [s.name for s in specs if s.needs_depth]
            raise _fail(f"{data}: the dataset has no depth images, and {', '.join(need)} need depth")
        with _progress() as progress:
            model = train_model(
                ds, specs, combination=combine, classifier=ClassifierParams(kind=classifier, seed=seed),  # type: ignore[arg-type]
                seed=seed, progress=lambda d, t: progress("frames", d, t),
            )  # fmt: skip
        model.save(out)
    except (SceneDataError, DescriptorError, ValueError) as exc:
        raise _fail(str(exc)) from exc
    typer.echo(f"wrote {out}: {model.name}, classes {', '.join(model.classes)}")


@app.command("eval")
def evaluate(
    data: Annotated[Path, typer.Option(help="Dataset to score on.")],
    model: Annotated[Path | None, typer.Option(help="Model file (default: the shipped sim model).")] = None,
    as_json: Annotated[
        bool, typer.Option("--json", help="Print accuracy, per_class, confusion, n as JSON.")
    ] = False,
) -> None:
    """Accuracy, per-class recall and the confusion matrix of a model on a dataset."""
    from perception.scene.dataset import SceneDataError, load_dataset
    from perception.scene.model import ModelFileError, SceneModel, evaluate_model
    from perception.scene.shipped import default_model_path

    path = model or default_model_path()
    try:
        m = SceneModel.load(path)
        ds = load_dataset(data)
        if m.needs_depth and not ds.has_depth:
            raise _fail(f"{data}: the dataset has no depth images, and the model {path} needs depth")
        with _progress(not as_json) as progress:
            report = evaluate_model(m, ds, progress=lambda d, t: progress("frames", d, t))
    except (SceneDataError, ModelFileError, ValueError) as exc:
        raise _fail(str(exc)) from exc
    if as_json:
        typer.echo(json.dumps(report))
        return
    typer.echo(
        f"{m.name}: accuracy {report['accuracy']:.3f} on {report['n']} frames ({report['ms_per_frame']} ms/frame)"
    )
    for c, v in report["per_class"].items():
        typer.echo(f"  {c:>14}: {'-' if v is None else f'{v:.3f}'}")
    typer.echo("confusion (rows true, columns predicted): " + json.dumps(report["confusion"]))


@app.command()
def sweep(
    data: Annotated[
        Path, typer.Option(help="Dataset with several sequences (e.g. from `hri scene dataset --sim`).")
    ],
    out: Annotated[Path, typer.Option(help="Folder for results.json, report.md and the PNG plots.")] = Path(
        "benchmarks/results/scene/study"
    ),
    quick: Annotated[bool, typer.Option(help="A small grid (minutes), for a first look.")] = False,
    standard: Annotated[
        bool, typer.Option(help="The committed study's grid: the whole grid, the CNN and the shipped pair.")
    ] = False,
    test_sequences: Annotated[
        str | None, typer.Option(help="Comma-separated held-out sequences (default: the last third).")
    ] = None,
    train_stride: Annotated[
        int, typer.Option(help="Train on every N-th frame of the training sequences (the benchmark: 2).")
    ] = 1,
    cnn: Annotated[
        bool, typer.Option(help="Add the EfficientNet-Lite0 CNN descriptor (needs its ONNX model).")
    ] = False,
    descriptor: Annotated[
        list[str] | None, typer.Option(help="Study exactly these descriptors (repeat) instead of a grid.")
    ] = None,
    classifier: Annotated[
        list[str] | None, typer.Option(help="svm and/or knn (repeat; default both).")
    ] = None,
    cache: Annotated[
        Path | None,
        typer.Option(help="Keep features and results here; a rerun resumes a stopped study."),
    ] = None,
    max_size: Annotated[int | None, typer.Option(help="Only descriptors of at most this size.")] = None,
    time_limit_min: Annotated[
        float | None,
        typer.Option(help="Start no classifier fit after this many minutes (0: report what --cache holds)."),
    ] = None,
) -> None:
    """The parameter study: accuracy vs descriptor size, best per size interval, DLC/CLC pairs."""
    import dataclasses

    from perception.scene.dataset import SceneDataError, load_dataset
    from perception.scene.descriptors import DescriptorError
    from perception.scene.study import StudyConfig, benchmark_split, run_study, split_by_sequence, write_study

    try:
        ds = load_dataset(data)
        cfg = StudyConfig.quick() if quick else StudyConfig.standard() if standard else StudyConfig()
        if cnn:
            extra = tuple(g for g in ("rgb-cnn", "rgb-cnn192", "rgb-cnn160") if g not in cfg.globals_)
            cfg = dataclasses.replace(cfg, globals_=(*cfg.globals_, *extra))
        if descriptor:
            cfg = dataclasses.replace(cfg, explicit=tuple(descriptor))
        if classifier:
            cfg = dataclasses.replace(cfg, classifiers=tuple(classifier))
        if max_size is not None:
            cfg = dataclasses.replace(cfg, max_size=max_size)
        held = test_sequences.split(",") if test_sequences else None
        if train_stride != 1:
            if held is None:
                raise ValueError("--train-stride needs --test-sequences")
            ds, split = benchmark_split(ds, held, train_stride=train_stride)
        else:
            split = split_by_sequence(ds, held)
        written: list[Path] = []

        def write_phase(partial: dict[str, Any]) -> None:  # after each phase; the last is the result
            written[:] = write_study(partial, out)

        with _progress() as progress:
            result = run_study(
                ds, cfg, split=split, progress=progress, cache=cache, on_phase=write_phase,
                time_limit_s=None if time_limit_min is None else time_limit_min * 60,
            )  # fmt: skip
        files = written or write_study(result, out)
    except (SceneDataError, DescriptorError, ValueError, RuntimeError) as exc:
        raise _fail(str(exc)) from exc
    typer.echo("\n".join(str(f) for f in files))
    typer.echo(json.dumps({k: v for k, v in result["summary"].items() if k == "error_reduction"}))
    if any(result.get("not_done", {}).values()):
        typer.echo(f"not done (time limit): {json.dumps(result['not_done'])}")


labels_app = typer.Typer(
    help="Frames the operator labelled with the room they show (the page's Room labels): list "
    "the ranges, delete one, export them as a dataset for 'hri scene train --data'.",
    no_args_is_help=True,
    add_completion=False,
)
app.add_typer(labels_app, name="labels")

DataDirOpt = Annotated[
    Path | None,
    typer.Option(
        "--data-dir", help="The console's data dir (default: $HRI_DATA_DIR, else ~/.local/share/hri-console)."
    ),
]


@contextmanager
def _room_store(data_dir: Path | None) -> Iterator[Any]:
    from ..annotations import DB_NAME
    from ..auth import default_data_dir
    from ..room_labels import FRAMES_DIR, RoomLabelError, RoomLabelStore

    root = data_dir if data_dir is not None else default_data_dir()
    if not (root / DB_NAME).is_file():
        raise _fail(f"no labels at {root} (the console keeps them there once a room is labelled)")
    try:
        store = RoomLabelStore(root / DB_NAME, root / FRAMES_DIR)
    except RoomLabelError as exc:
        raise _fail(str(exc)) from None
    try:
        yield store
    finally:
        store.close()


@labels_app.command("list")
def list_labels(
    data_dir: DataDirOpt = None,
    json_output: Annotated[bool, typer.Option("--json", help="Print one JSON object.")] = False,
) -> None:
    """Each labelled range of frames: its room, how many frames, when."""
    import time

    with _room_store(data_dir) as store:
        ranges, by_room = store.sequences(), store.by_room()
    if json_output:
        typer.echo(json.dumps({"sequences": ranges, "by_room": by_room}))
        return
    for r in ranges:
        when = time.strftime("%Y-%m-%d %H:%M:%S", time.localtime(r["first_stamp_s"]))
        span = r["last_stamp_s"] - r["first_stamp_s"]
        typer.echo(f"{r['sequence']}  {r['room']:<16} {r['frames']:>5} frames  from {when}, {span:.0f} s")
    typer.echo(", ".join(f"{room}: {n}" for room, n in by_room.items()) or "no labelled frames")


@labels_app.command("delete")
def delete_labels(
    sequence: Annotated[str, typer.Argument(help="The range's sequence name (see 'list').")],
    data_dir: DataDirOpt = None,
) -> None:
    """Forget a labelled range and its images."""
    with _room_store(data_dir) as store:
        n = store.delete_sequence(sequence)
    if not n:
        raise _fail(f"no labelled range {sequence!r}")
    typer.echo(f"deleted {n} frames of {sequence}")


@labels_app.command("export")
def export_labels(
    out: Annotated[Path, typer.Option(help="Folder to write the dataset to (must not hold one yet).")],
    data_dir: DataDirOpt = None,
) -> None:
    """Write the labelled frames as a scene dataset (labels.csv, intrinsics.json, the images)."""
    from ..room_labels import RoomLabelError

    with _room_store(data_dir) as store:
        try:
            n = store.export(out)
        except RoomLabelError as exc:
            raise _fail(str(exc)) from None
    typer.echo(f"{n} frames written to {out}: hri scene train --data {out} --out MODEL.npz")
