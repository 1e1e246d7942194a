"""`hri run`: start the console."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer


def run(
    backend: Annotated[
        str,
        typer.Option(help="Robot backend: sim (the simulated home), replay (--source), zenoh (--connect)."),
    ] = "sim",
    host: Annotated[
        str, typer.Option(help="Interface to bind. Anything but loopback needs HRI_TOKEN set.")
    ] = "127.0.0.1",
    port: Annotated[int, typer.Option(help="HTTP port of the operator page and the API.")] = 8080,
    viser_port: Annotated[
        int | None, typer.Option(help="Port of the 3D view (viser); default: --port + 1.")
    ] = None,
    headless: Annotated[
        bool, typer.Option(help="Do not start the 3D view; the HTTP API still runs.")
    ] = False,
    duration_s: Annotated[
        float | None,
        typer.Option(help="Run this many seconds, then exit 0 printing a JSON summary line."),
    ] = None,
    width: Annotated[
        int | None,
        typer.Option(help="Simulated camera width in pixels (320 or 640; default 320, 640 with --people)."),
    ] = None,
    height: Annotated[
        int | None,
        typer.Option(help="Simulated camera height in pixels (240 or 480; default 240, 480 with --people)."),
    ] = None,
    camera_pitch_deg: Annotated[
        float | None,
        typer.Option(
            help="Simulated camera pitch in degrees down (default 15; -8, tilted up to see faces, with --people)."
        ),
    ] = None,
    camera_rate_hz: Annotated[float, typer.Option(help="Simulated camera frame rate.")] = 15.0,
    people: Annotated[int, typer.Option(help="Scripted people walking in the simulated home.")] = 0,
    seed: Annotated[int, typer.Option(help="Seed of the simulation.")] = 0,
    map_method: Annotated[
        str | None,
        typer.Option(
            "--map",
            help="Build the semantic map with this segmentation method: detector, rgs, cpc or sliding "
            "(off by default: it costs more than 30 ms per frame).",
        ),
    ] = None,
    knowledge: Annotated[
        str,
        typer.Option(
            help="What the robot knows of the objects: 'truth' (the simulator's object list), 'map' "
            "(only what its semantic map has seen, where it saw it; moved objects are searched for) "
            "or 'auto' (the map with --map, else the truth).",
        ),
    ] = "auto",
    max_points: Annotated[
        int,
        typer.Option(
            help="Most points per cloud sent to the 3D view; larger clouds are decimated on the pixel grid."
        ),
    ] = 350_000,
    data_dir: Annotated[
        Path | None,
        typer.Option(
            help="Where the token and databases live (default: $HRI_DATA_DIR or ~/.local/share/hri-console)."
        ),
    ] = None,
    record: Annotated[
        Path | None, typer.Option(help="Record every sensor stream and command to this MCAP file (ROS 2).")
    ] = None,
    rerun: Annotated[Path | None, typer.Option(help="Also log the session to this Rerun .rrd file.")] = None,
    source: Annotated[
        Path | None,
        typer.Option(help="--backend replay: an MCAP/rosbag2/ROS 1 bag, or a TUM/Redwood/PCD RGB-D folder."),
    ] = None,
    replay_config: Annotated[
        Path | None, typer.Option(help="--backend replay: TOML/JSON topic and frame mapping.")
    ] = None,
    loop: Annotated[bool, typer.Option(help="--backend replay: start again at the end.")] = False,
    rate: Annotated[float, typer.Option(help="--backend replay: playback rate, 0.25 to 4.")] = 1.0,
    connect: Annotated[
        str | None, typer.Option(help="--backend zenoh: the robot agent's endpoint, e.g. tcp/HOST:7447.")
    ] = None,
    namespace: Annotated[str, typer.Option(help="--backend zenoh: the robot's namespace.")] = "robot1",
    asr_engine: Annotated[
        str,
        typer.Option(
            help="Speech recogniser of push-to-talk: pocketsphinx (default, the home's domain LM), "
            "whisper (tiny.en) or vosk (--vosk-model)."
        ),
    ] = "pocketsphinx",
    vosk_model: Annotated[
        Path | None,
        typer.Option(help="--asr-engine vosk: an unpacked Vosk model directory (docs/speech.md)."),
    ] = None,
    nlu_model: Annotated[
        Path | None,
        typer.Option(
            help="Frame-parser model directory ('hri nlu train --out DIR'); default: the shipped one."
        ),
    ] = None,
    nlu_corpus: Annotated[
        list[Path] | None,
        typer.Option(
            help="HuRIC directory or JSONL file (repeatable) that the Dialogue log's Retrain trains the "
            "parser on, with the operators' labels; e.g. ../shared/data/huric/en."
        ),
    ] = None,
) -> None:
    """Start the console: the robot backend behind the safety gate, the 3D view and the API.

    Prints the operator URL (with the access token) and runs until Ctrl-C, or for
    --duration-s seconds.
    """
    from ..app import ConsoleOptions, run_console

    try:
        options = ConsoleOptions(
            backend=backend,
            host=host,
            port=port,
            viser_port=viser_port,
            headless=headless,
            duration_s=duration_s,
            image_size=None if width is None and height is None else (width or 320, height or 240),
            camera_pitch_deg=camera_pitch_deg,
            camera_rate_hz=camera_rate_hz,
            people=people,
            seed=seed,
            data_dir=data_dir,
            map_method=map_method,  # type: ignore[arg-type]  # checked by ConsoleOptions
            knowledge=knowledge,  # type: ignore[arg-type]  # checked by ConsoleOptions
            max_points=max_points,
            record=record,
            rerun=rerun,
            source=source,
            replay_config=replay_config,
            loop=loop,
            rate=rate,
            connect=connect,
            namespace=namespace,
            asr_engine=asr_engine,
            vosk_model=vosk_model,
            nlu_model=nlu_model,
            nlu_corpus=tuple(nlu_corpus or ()),
        )
    except ValueError as exc:
        typer.echo(f"hri run: {exc}", err=True)
        raise typer.Exit(2) from None
    raise typer.Exit(run_console(options))
