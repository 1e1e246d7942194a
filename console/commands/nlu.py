"""`hri nlu`: parse commands into HuRIC frames, train the frame parser, evaluate it."""

from __future__ import annotations

import json
from pathlib import Path
from typing import TYPE_CHECKING, Annotated

import typer

if TYPE_CHECKING:
    from dialogue.nlu import FrameParser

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
) -> None:
    """Train the frame parser on a corpus, reproducibly, and write the model directory."""
    from dialogue.nlu import train_parser
    from dialogue.nlu.parser import DEFAULT_MODEL_DIR

    config = None
    decoding = None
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
