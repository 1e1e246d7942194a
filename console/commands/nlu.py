"""`hri nlu`: parse commands into HuRIC frames, train the frame parser, evaluate it."""

from __future__ import annotations

import json
from pathlib import Path
from typing import TYPE_CHECKING, Annotated, Any

import typer

if TYPE_CHECKING:
    from dialogue.nlu import FrameParser
    from dialogue.nlu.training import TrainingConfig

    from ..annotations import AnnotationStore

app = typer.Typer(
    help="Natural-language understanding: sentences -> HuRIC command frames (CRF over spaCy).",
    no_args_is_help=True,
    add_completion=False,
)


def _load_parser(model: Path | None) -> FrameParser:
    from dialogue.nlu import FrameParser

    try:
        return FrameParser.load(model)
    except (FileNotFoundError, OSError) as err:
        raise typer.BadParameter(str(err), param_hint="--model") from None


@app.command()
def parse(
    text: Annotated[str, typer.Argument(help='The command, e.g. "bring me the coffee mug".')],
    json_output: Annotated[
        bool, typer.Option("--json", help='Print {"frames": [...], "cfr": ..., "reason"?: ...} as JSON.')
    ] = False,
    model: Annotated[
        Path | None, typer.Option(help="Model directory (default: the model shipped with the package).")
    ] = None,
) -> None:
    """Parse one command and print its frames as a CFR line (or JSON with --json).

    Prints the reason on stderr and exits 1 when nothing was understood (0 with --json).
    """
    result = _load_parser(model).parse(text)
    if json_output:
        typer.echo(json.dumps(result.to_dict()))
        return
    if result.frames:
        typer.echo(result.cfr)
    if result.reason:
        typer.echo(result.reason, err=True)
    if not result.frames:
        raise typer.Exit(1)


@app.command()
def train(
    corpus: Annotated[
        list[Path], typer.Option(help="HuRIC directory (searched recursively) or JSONL file; repeatable.")
    ],
    out: Annotated[
        Path | None,
        typer.Option(help="Model directory to write (default: the package's shipped model directory)."),
    ] = None,
    seed: Annotated[int, typer.Option(help="Seed recorded in the model (training is deterministic).")] = 0,
    supplement: Annotated[
        bool, typer.Option(help="Add the packaged supplementary commands (rare frames, questions).")
    ] = True,
    tune: Annotated[
        bool,
        typer.Option(
            help="Choose the CRF regularisation first, by leave-one-subcorpus-out on the corpus (slow)."
        ),
    ] = False,
    tune_decoding: Annotated[
        bool,
        typer.Option(
            help="Choose the parse-time options (span cutting, frame/element decoding weights, "
            "missed-verb recovery) by leave-one-subcorpus-out on the corpus and store them in the "
            "model (with --tune: together with the regularisation)."
        ),
    ] = False,
    like: Annotated[
        Path | None,
        typer.Option(
            help="Take the CRF settings and parse-time options of this model directory (e.g. the "
            "shipped one, which --tune-decoding chose) instead of the defaults; not with --tune*."
        ),
    ] = None,
) -> None:
    """Train the frame parser on a corpus, reproducibly, and write the model directory."""
    from dialogue.nlu import train_parser
    from dialogue.nlu.parser import DEFAULT_MODEL_DIR

    config = None
    decoding = None
    if like is not None:
        if tune or tune_decoding:
            raise typer.BadParameter("either take the settings of a model or tune them", param_hint="--like")
        config, decoding = _settings_of(like)
    if tune or tune_decoding:
        from dialogue.nlu import evaluate as ev
        from dialogue.nlu.data import supplement_commands
        from dialogue.nlu.training import TrainingConfig

        extra = supplement_commands() if supplement else []
        config, chosen, table = ev.select_config_and_decoding(
            ev.load_annotated(corpus),
            ev.CONFIG_GRID if tune else (TrainingConfig(),),
            decodings=ev.DECODING_GRID if tune_decoding else (),
            extra=extra,
        )
        for row in table:
            typer.echo(
                f"inner CV: c1={row['c1']} c2={row['c2']} {row.get('decoding', '')}: "
                f"AcC {row['acc']:.3f} AgC F1 {row['agc_f1']:.3f}"
            )
        typer.echo(f"chosen: c1={config.c1} c2={config.c2} {chosen}")
        decoding = chosen.to_dict() if tune_decoding else None
    target = out if out is not None else DEFAULT_MODEL_DIR
    path = train_parser(
        corpus, target, seed, config=config, supplement=supplement, progress=typer.echo, decoding=decoding
    )
    size = sum(f.stat().st_size for f in path.iterdir() if f.is_file())
    typer.echo(f"model written to {path} ({size / 1024:.0f} KiB)")


def _settings_of(model: Path) -> tuple[TrainingConfig, dict[str, Any] | None]:
    """The training configuration and the stored parse-time options of a model directory."""
    import dataclasses

    from dialogue.nlu.training import META_FILE, TrainingConfig

    try:
        meta = json.loads((model / META_FILE).read_text(encoding="utf-8"))
    except (OSError, ValueError) as err:
        raise typer.BadParameter(
            f"not a frame-parser model directory: {model} ({err})", param_hint="--like"
        ) from None
    known = {f.name for f in dataclasses.fields(TrainingConfig)}
    config = TrainingConfig(**{k: v for k, v in (meta.get("config") or {}).items() if k in known})
    return config, meta.get("decoding")


@app.command("eval")
def evaluate(
    corpus: Annotated[
        list[Path],
        typer.Option(help="HuRIC directory (recursively) or JSONL file of {text, frames}; repeatable."),
    ],
    model: Annotated[
        Path | None, typer.Option(help="Model directory to evaluate (default: the shipped model).")
    ] = None,
    folds: Annotated[
        int | None,
        typer.Option(help="K-fold cross-validation: train K models on the corpus and pool the scores."),
    ] = None,
    by_subcorpus: Annotated[
        bool,
        typer.Option(help="Leave one subcorpus (folder, e.g. Rockin1) out: train on the others, test on it."),
    ] = False,
    baseline: Annotated[
        bool, typer.Option(help="Score the keyword baseline parser instead of the CRF.")
    ] = False,
    supplement: Annotated[
        bool,
        typer.Option(
            help="With --folds/--by-subcorpus: add the packaged supplementary commands to each training part."
        ),
    ] = True,
    seed: Annotated[int, typer.Option(help="Seed of the fold split.")] = 0,
    tune: Annotated[
        bool,
        typer.Option(
            help="With --folds/--by-subcorpus: choose the CRF regularisation per fold by an inner "
            "leave-one-subcorpus-out on that fold's training part only (slow)."
        ),
    ] = False,
    tune_decoding: Annotated[
        bool,
        typer.Option(
            help="With --folds/--by-subcorpus: choose the parse-time options per fold by an inner "
            "leave-one-subcorpus-out on that fold's training part only (with --tune: together "
            "with the regularisation)."
        ),
    ] = False,
    use_map: Annotated[
        bool,
        typer.Option(
            "--map/--no-map",
            help="Give the parser each command's semantic map (HuRIC has one per command).",
        ),
    ] = True,
    json_output: Annotated[
        bool, typer.Option("--json", help="Print one JSON object (acc, agc_f1, agc_head_f1, exact, n, ...).")
    ] = False,
) -> None:
    """Score the parser: AcC (frame set exact), AgC F1 (frame+element+span), AgC on heads, exact match.

    Without --folds/--by-subcorpus the given (or shipped) model is scored on the corpus; note the
    shipped model was trained on all of HuRIC, so use --folds or --by-subcorpus for held-out numbers.
    """
    from dialogue.nlu import evaluate as ev

    commands = ev.load_annotated(corpus)
    if not commands:
        raise typer.BadParameter("no annotated commands found", param_hint="--corpus")
    progress = None if json_output else (lambda msg: typer.echo(msg, err=True))
    from dialogue.nlu.training import TrainingConfig

    grid = ev.CONFIG_GRID if tune else ((TrainingConfig(),) if tune_decoding else ())
    decodings = ev.DECODING_GRID if tune_decoding else ()
    if by_subcorpus:
        report = ev.leave_one_group_out(
            commands,
            baseline=baseline,
            supplement=supplement,
            progress=progress,
            use_map=use_map,
            grid=grid,
            decodings=decodings,
        )
    elif folds:
        report = ev.cross_validate(
            commands,
            folds=folds,
            seed=seed,
            baseline=baseline,
            supplement=supplement,
            progress=progress,
            use_map=use_map,
            grid=grid,
            decodings=decodings,
        )
    else:
        parser = ev.make_parser(baseline=True) if baseline else _load_parser(model)
        report = ev.evaluate_parser(parser, commands, use_map=use_map)
    if json_output:
        typer.echo(json.dumps(report.to_dict()))
    else:
        typer.echo(report.format_table())


annotations_app = typer.Typer(
    help="Commands the operator labelled with the frames they should have had (the console's "
    "dialogue log): list, add, delete, and export them for 'hri nlu train --corpus'.",
    no_args_is_help=True,
    add_completion=False,
)
app.add_typer(annotations_app, name="annotations")

DbOpt = Annotated[
    Path | None,
    typer.Option(help="The labels' database (default: annotations.sqlite in the console's data dir)."),
]


def _store(db: Path | None, *, create: bool = False) -> AnnotationStore:
    from ..annotations import DB_NAME, AnnotationError, AnnotationStore
    from ..auth import default_data_dir

    path = db if db is not None else default_data_dir() / DB_NAME
    if not create and not path.is_file():
        typer.echo(
            f"no annotations database at {path} (the console creates it when a command is first labelled)",
            err=True,
        )
        raise typer.Exit(1)
    try:
        return AnnotationStore(path)
    except AnnotationError as exc:
        typer.echo(str(exc), err=True)
        raise typer.Exit(1) from None


@annotations_app.command("list")
def list_annotations(
    db: DbOpt = None,
    limit: Annotated[int, typer.Option(min=1, help="Show the N newest.")] = 50,
    json_output: Annotated[bool, typer.Option("--json", help="Print one JSON array of the labels.")] = False,
) -> None:
    """The newest labels: sentence, the frames it should have, and what the parser had said."""
    with _store(db) as store:
        labels = store.labels(limit=limit)
        total = store.count()
    if json_output:
        typer.echo(json.dumps([lab.to_dict() for lab in labels]))
        return
    for lab in labels:
        typer.echo(f"#{lab.id} [{lab.source}] {lab.command.text}")
        if lab.heard:
            typer.echo(f"    heard:  {lab.heard}")
        typer.echo(f"    label:  {lab.cfr or '(no frame)'}")
        if lab.cfr != lab.parsed_cfr:
            typer.echo(f"    parser: {lab.parsed_cfr or '(no frame)'}")
    typer.echo(f"{len(labels)} of {total} labels shown")


@annotations_app.command("add")
def add_annotation(
    text: Annotated[str, typer.Argument(help='The command, e.g. "veer to the left".')],
    cfr: Annotated[
        str,
        typer.Argument(
            help='Its frames as a CFR line, e.g. CHANGE_DIRECTION(direction:"to the left"); "" for none.'
        ),
    ],
    db: DbOpt = None,
) -> None:
    """Label one command from the command line (the console's dialogue log does the same)."""
    from dialogue.frames import CfrSyntaxError, parse_cfr

    from ..annotations import AnnotationError

    try:
        frames = parse_cfr(cfr)
    except CfrSyntaxError as exc:
        raise typer.BadParameter(str(exc), param_hint="CFR") from None
    parsed = _load_parser(None).parse(text).frames
    with _store(db, create=True) as store:
        try:
            label = store.add(text, frames, parsed=parsed, source="cli")
        except AnnotationError as exc:
            typer.echo(f"not stored: {exc}", err=True)
            raise typer.Exit(1) from None
    typer.echo(
        f"#{label.id} {label.cfr or '(no frame)'}"
        + ("" if label.cfr == label.parsed_cfr else f"  (parser: {label.parsed_cfr or 'no frame'})")
    )


@annotations_app.command("delete")
def delete_annotation(
    label_id: Annotated[int, typer.Argument(help="The label's id (see list).")], db: DbOpt = None
) -> None:
    """Remove one label."""
    with _store(db) as store:
        if not store.delete(label_id):
            typer.echo(f"no label {label_id}", err=True)
            raise typer.Exit(1)
    typer.echo(f"deleted #{label_id}")


@annotations_app.command("export")
def export_annotations(
    out: Annotated[Path, typer.Option(help="A .jsonl file, or a directory for HuRIC .hrc files.")],
    fmt: Annotated[
        str | None,
        typer.Option("--format", help="jsonl or huric (default: jsonl for a .jsonl path, else huric)."),
    ] = None,
    db: DbOpt = None,
) -> None:
    """Write every label for training: 'hri nlu train --corpus OUT' reads either format."""
    fmt = fmt or ("jsonl" if out.suffix == ".jsonl" else "huric")
    if fmt not in ("jsonl", "huric"):
        raise typer.BadParameter("choose jsonl or huric", param_hint="--format")
    with _store(db) as store:
        n = store.export(out, fmt=fmt)
    typer.echo(f"{n} labels written to {out} ({fmt})")
