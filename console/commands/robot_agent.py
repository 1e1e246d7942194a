"""`hri robot-agent`: run next to the robot and serve it over Zenoh."""

from __future__ import annotations

import logging
import signal
import sys
import threading
from pathlib import Path
from typing import Annotated

import typer


def robot_agent(
    backend: Annotated[
        str, typer.Option(help="The robot: sim (the simulated home) or replay (--source).")
    ] = "sim",
    listen: Annotated[str, typer.Option(help="Zenoh endpoint to listen on.")] = "tcp/127.0.0.1:7447",
    namespace: Annotated[str, typer.Option(help="Robot namespace: keys are <namespace>/<topic>.")] = "robot1",
    source: Annotated[Path | None, typer.Option(help="--backend replay: what to play.")] = None,
    loop: Annotated[bool, typer.Option(help="--backend replay: start again at the end.")] = False,
    compress: Annotated[
        bool, typer.Option(help="JPEG colour and PNG depth on the wire (ROS compressed transports).")
    ] = True,
    jpeg_quality: Annotated[int, typer.Option(help="JPEG quality, 1-100.")] = 85,
    lease_s: Annotated[
        float, typer.Option(help="Control lease: expires this long after the holder's last command.")
    ] = 1.0,
    watchdog_ms: Annotated[
        int, typer.Option(help="Stop the base this long after the last velocity command.")
    ] = 200,
    width: Annotated[int, typer.Option(help="Simulated camera width in pixels.")] = 320,
    height: Annotated[int, typer.Option(help="Simulated camera height in pixels.")] = 240,
    camera_rate_hz: Annotated[float, typer.Option(help="Simulated camera frame rate.")] = 15.0,
    people: Annotated[int, typer.Option(help="Scripted people in the simulated home.")] = 0,
    seed: Annotated[int, typer.Option(help="Seed of the simulation.")] = 0,
    duration_s: Annotated[float | None, typer.Option(help="Run this many seconds, then exit.")] = None,
) -> None:
    """Own the robot's backend and safety gate; publish its sensors and take commands over Zenoh.

    Consoles connect with `hri run --backend zenoh --connect tcp/HOST:PORT --namespace NS`.
    """
    from robot_io.backend import BackendError, create_backend
    from robot_io.zenoh import AgentConfig, RobotAgent, WireConfig

    logging.basicConfig(level=logging.INFO, format="%(asctime)s %(levelname)s %(name)s: %(message)s")
    try:
        config = AgentConfig(
            listen=listen,
            namespace=namespace,
            lease_s=lease_s,
            watchdog_s=watchdog_ms / 1000.0,
            wire=WireConfig(compressed=compress, jpeg_quality=jpeg_quality),
        )
        if backend == "sim":
            options: dict[str, object] = {
                "image_size": (width, height),
                "camera_rate_hz": camera_rate_hz,
                "people": people,
                "seed": seed,
            }
        elif backend == "replay":
            options = {"source": source, "loop": loop}
        else:
            raise BackendError(f"robot-agent serves sim or replay, not {backend!r}")
        agent = RobotAgent(create_backend(backend, **options), config)
        agent.start()
    except (BackendError, ValueError, RuntimeError) as exc:
        print(f"hri robot-agent: {exc}", file=sys.stderr)
        raise typer.Exit(2) from None
    stop = threading.Event()
    for sig in (signal.SIGINT, signal.SIGTERM):
        signal.signal(sig, lambda *_: stop.set())
    print(f"robot agent {agent.agent_id} on {listen}, namespace {config.namespace}", flush=True)
    try:
        stop.wait(duration_s)
    finally:
        agent.stop()
