"""`hri scenario granny|welcoming`: the use cases, headless, scored on the simulated home
(console.scenarios; docs/scenarios.md)."""

from __future__ import annotations

import json
import logging
from collections.abc import Callable
from pathlib import Path
from typing import TYPE_CHECKING, Annotated

import typer

if TYPE_CHECKING:
    from console.scenarios import ScenarioReport

app = typer.Typer(help="The use cases as scored scenarios on the simulated home.", no_args_is_help=True)


def _run_and_print(run: Callable[[], ScenarioReport], *, stop: Callable[[], object], json_out: bool) -> None:
    """Run a scenario, stop the console it ran on, print the report (table or JSON); exit 2 if it
    could not start, 1 if it did not run to its end."""
    from console.scenarios import ScenarioError

    try:
        report = run()
    except ScenarioError as exc:
        typer.echo(f"error: {exc}", err=True)
        raise typer.Exit(2) from None
    finally:
        stop()
    typer.echo(json.dumps(report.to_dict()) if json_out else report.table())
    if report.state != "done":
        typer.echo(f"error: the scenario {report.state}: {report.error or ''}".rstrip(": "), err=True)
        raise typer.Exit(1)


@app.command()
def granny(
    typed: Annotated[
        bool, typer.Option("--typed", help="Give the requests as text instead of speech (no ASR).")
    ] = False,
    tasks: Annotated[
        Path | None,
        typer.Option(
            help='JSON list of {"say", "kind": "bring"|"find"|"device", "target"} requests '
            "(default: the five of docs/scenarios.md)."
        ),
    ] = None,
    voice: Annotated[str, typer.Option(help="espeak-ng voice Granny Annie speaks with.")] = "en-us",
    speed: Annotated[int, typer.Option(help="Her speed, words per minute.")] = 150,
    asr_engine: Annotated[
        str, typer.Option(help="Recogniser: pocketsphinx, whisper or vosk.")
    ] = "pocketsphinx",
    vosk_model: Annotated[
        Path | None, typer.Option(help="Kaldi model directory (--asr-engine vosk).")
    ] = None,
    task_timeout_s: Annotated[float, typer.Option(help="Longest a request may take, seconds.")] = 180.0,
    seed: Annotated[int, typer.Option(help="Seed of the simulated home.")] = 0,
    knowledge: Annotated[
        str,
        typer.Option(
            help="What the robot knows the objects from: 'truth' (the simulator's object list) or 'map' "
            "(its semantic map, built by a tour of the home before she asks; moved things are searched for)."
        ),
    ] = "truth",
    move: Annotated[
        list[str] | None,
        typer.Option(
            metavar="THING=FURNITURE",
            help="With --knowledge map: carry a thing to a piece of furniture after the tour, unseen by the "
            'robot, e.g. --move "coffee mug=coffee table" (repeatable).',
        ),
    ] = None,
    detector: Annotated[
        str,
        typer.Option(
            help="With --knowledge map: the map's detector boxes, 'ground-truth' (the simulator's) or 'yolo'."
        ),
    ] = "ground-truth",
    json_out: Annotated[bool, typer.Option("--json", help="Print the report as one JSON object.")] = False,
) -> None:
    """Granny Annie asks the robot for things from the couch: each request is said (espeak-ng),
    heard by the recogniser, parsed, executed on the simulated home, and scored against its
    ground truth (achievements and penalties, as RoCKIn@Home scores its task benchmarks).
    Prints a line per request as it is scored, then the table (or --json). Exit 1 if the
    scenario could not run to its end."""
    from console.command_feature import CommandFeature
    from console.runtime import ConsoleRuntime
    from console.scenarios import (
        DEFAULT_TASKS,
        GrannyAnnie,
        ScenarioError,
        TaskResult,
        load_tasks,
        mapped_home,
    )

    logging.basicConfig(level=logging.WARNING)
    if speed < 80 or speed > 450:
        typer.echo(f"error: --speed must be 80..450 words per minute, got {speed}", err=True)
        raise typer.Exit(2)
    if task_timeout_s <= 0:
        typer.echo("error: --task-timeout-s must be > 0", err=True)
        raise typer.Exit(2)
    if knowledge not in ("truth", "map"):
        typer.echo(f"error: --knowledge must be truth or map, got {knowledge!r}", err=True)
        raise typer.Exit(2)
    moves = []
    for spec in move or []:
        thing, sep, onto = (part.strip() for part in spec.partition("="))
        if not sep or not thing or not onto:
            typer.echo(
                f'error: --move takes "THING=FURNITURE" (e.g. "coffee mug=coffee table"), got {spec!r}',
                err=True,
            )
            raise typer.Exit(2)
        moves.append((thing, onto))
    if moves and knowledge != "map":
        typer.echo("error: --move needs --knowledge map (the truth knows where everything is)", err=True)
        raise typer.Exit(2)
    try:
        script = DEFAULT_TASKS if tasks is None else load_tasks(tasks)
    except ScenarioError as exc:
        typer.echo(f"error: {exc}", err=True)
        raise typer.Exit(2) from None
    if knowledge == "map":  # the camera feeds the map: larger, more frequent frames (the learnt
        # detector maps the mug too at 320x240: 3 of the 9 things against 2 at 160x120)
        size = (160, 120) if detector == "ground-truth" else (320, 240)
        runtime = ConsoleRuntime.from_name("sim", image_size=size, camera_rate_hz=6.0, seed=seed)
        try:
            runtime.add_feature(mapped_home(runtime, moves=moves, detector=detector))
        except ScenarioError as exc:
            typer.echo(f"error: {exc}", err=True)
            raise typer.Exit(2) from None
    else:
        runtime = ConsoleRuntime.from_name("sim", image_size=(64, 48), camera_rate_hz=2.0, seed=seed)
    feature = CommandFeature(runtime, asr_engine=asr_engine, vosk_model=vosk_model, knowledge=knowledge)  # type: ignore[arg-type]
    runtime.add_feature(feature)
    runtime.start()

    def progress(result: TaskResult) -> None:
        typer.echo(f"{result.say!r} heard {result.heard!r}: {result.summary()}", err=json_out)

    def run() -> ScenarioReport:
        scenario = GrannyAnnie(
            runtime, feature, tasks=script, spoken=not typed, voice=voice, speed_wpm=speed,
            task_timeout_s=task_timeout_s,
        )  # fmt: skip
        if knowledge == "map":
            scenario.report.setup["moved"] = dict(moves)
        return scenario.run(progress=progress)

    def stop() -> None:
        runtime.stop()
        feature.close()

    _run_and_print(run, stop=stop, json_out=json_out)


@app.command()
def welcoming(
    visitors: Annotated[
        Path | None,
        typer.Option(
            help='JSON list of {"role": "doctor"|"postman"|"deli man"|"unknown", "face": 0|1|null, '
            '"shirt_rgb": [r, g, b]} visitors (default: the four of docs/scenarios.md).'
        ),
    ] = None,
    visit_timeout_s: Annotated[float, typer.Option(help="Longest a visit may take, seconds.")] = 240.0,
    seed: Annotated[int, typer.Option(help="Seed of the simulated home.")] = 0,
    json_out: Annotated[bool, typer.Option("--json", help="Print the report as one JSON object.")] = False,
) -> None:
    """The doorbell rings for each visitor in turn: the robot goes to the door, tells who is
    there from its camera (Dr. Kimble by face, the postman and the deli man by their uniforms)
    and acts by it; the simulated home plays the visitors and scores each visit against the
    ground truth. Prints a line per visitor as it is scored, then the table (or --json).
    Exit 1 if the scenario could not run to its end."""
    from console.app import VISITOR_CAMERA_PITCH_DEG, VISITOR_IMAGE_SIZE
    from console.runtime import ConsoleRuntime
    from console.scenarios import (
        DEFAULT_VISITORS,
        ScenarioError,
        VisitorResult,
        WelcomingVisitors,
        load_visitors,
    )

    logging.basicConfig(level=logging.WARNING)
    if visit_timeout_s <= 0:
        typer.echo("error: --visit-timeout-s must be > 0", err=True)
        raise typer.Exit(2)
    try:
        script = DEFAULT_VISITORS if visitors is None else load_visitors(visitors)
    except ScenarioError as exc:
        typer.echo(f"error: {exc}", err=True)
        raise typer.Exit(2) from None
    runtime = ConsoleRuntime.from_name(
        "sim",
        image_size=VISITOR_IMAGE_SIZE,
        camera_pitch_deg=VISITOR_CAMERA_PITCH_DEG,
        camera_rate_hz=5.0,
        seed=seed,
    )
    runtime.start()

    def progress(result: VisitorResult) -> None:
        typer.echo(
            f"the {result.role}, greeted as {result.greeted_as or '-'}: {result.summary()}", err=json_out
        )

    def run() -> ScenarioReport:
        return WelcomingVisitors(runtime, visitors=script, visit_timeout_s=visit_timeout_s).run(
            progress=progress
        )

    _run_and_print(run, stop=runtime.stop, json_out=json_out)
