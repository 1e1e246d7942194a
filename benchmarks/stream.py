"""Point-cloud delivery from the backend to a viser client: ours vs the naive baseline.

For 320x240 and 640x480 RGB-D frames from the simulated home (pre-rendered, so rendering
cost is not measured), a producer publishes frames at a target rate into a viser server
through one of two paths:

- ``baseline``: what one writes first: back-project to the world frame in float32 and call
  ``scene.add_point_cloud`` with float32 positions every frame;
- ``console``: the console's path (console/viewer/scene.py): a cached ray grid, float16
  positions in the camera frame, the node's pose set to ``world_from_camera``, and
  in-place updates of one point-cloud handle inside ``server.atomic()``;
- ``console-150k``: the same with ``hri run --max-points 150000`` (pixel-grid decimation).

A client in a separate process speaks viser's WebSocket protocol (the same bytes a browser
gets), decodes every message and records when each frame arrived. Each frame's sequence
number travels in a label updated in the same atomic block, so latency is measured per
delivered frame from its sensor stamp. Server CPU is the producer process's CPU time per
published frame. Writes ``report.json`` and ``report.md`` to --out.

With ``--contended`` every row is measured twice: with the server alone, and with the
producer (viser server included) sharing its core with what shares it in ``hri run``: the
simulator rendering 640x480 RGB-D frames flat out in another process pinned to the same core
(the client keeps the other core). On an idle machine both paths reach a 30 Hz source rate,
so the delivered-rate ratio can only show once the server's CPU is contended.

    python benchmarks/stream.py [--seconds 8] [--rates-hz 30,0] [--contended] [--out benchmarks/results/stream]
"""

from __future__ import annotations

import argparse
import itertools
import json
import math
import multiprocessing as mp
import os
import socket
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

SEQ_LABEL = "/bench/seq"
PATHS = ("baseline", "console", "console-150k")
CONTENDED = "with renderer"  # the server shares its core with the simulator's renderer


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def render_frames(width: int, height: int, count: int) -> list[Any]:
    """Frames from the simulated home while the robot turns on the spot."""
    from robot_io.messages import VelocityCommand
    from robot_io.sim import SimBackend

    sim = SimBackend(image_size=(width, height), realtime=False, seed=0)
    sim.send(VelocityCommand(linear_mps=0.0, angular_radps=0.6))
    frames = []
    for _ in range(count):
        sim.step(1.0 / 15.0)
        frames.append(sim.render_rgbd())
    return frames


# --- the client (separate process) -------------------------------------------------------


def contender_main(core: int | None, stop: Any) -> None:
    """Render simulator frames at 640x480 as fast as possible (the console's own renderer)."""
    if core is not None:
        os.sched_setaffinity(0, {core})
    from robot_io.messages import VelocityCommand
    from robot_io.sim import SimBackend

    sim = SimBackend(image_size=(640, 480), realtime=False, seed=1)
    sim.send(VelocityCommand(linear_mps=0.0, angular_radps=0.6))
    while not stop.is_set():
        sim.step(1.0 / 30.0)
        sim.render_rgbd()


def client_main(port: int, seconds: float, result_queue: Any, ready: Any, core: int | None = None) -> None:
    """Receive viser messages and log (seq, receive time) for every delivered frame."""
    import asyncio

    if core is not None:
        os.sched_setaffinity(0, {core})

    import msgspec
    import viser
    import websockets
    import zstandard

    arrivals: list[tuple[int, float]] = []
    received_bytes = 0

    async def run() -> None:
        nonlocal received_bytes
        decompressor = zstandard.ZstdDecompressor()
        uri = f"ws://127.0.0.1:{port}"
        async with websockets.connect(
            uri, subprotocols=[f"viser-v{viser.__version__}"], max_size=None, compression=None
        ) as ws:
            deadline = time.monotonic() + seconds
            while time.monotonic() < deadline:
                try:
                    raw = await asyncio.wait_for(ws.recv(), timeout=max(0.01, deadline - time.monotonic()))
                except TimeoutError:
                    break
                now = time.time()
                assert isinstance(raw, bytes)
                received_bytes += len(raw)
                size = int.from_bytes(raw[0:8], "little")
                compressed_size = int.from_bytes(raw[8:16], "little")
                inner = decompressor.decompress(raw[16 : 16 + compressed_size], max_output_size=size)
                payload = msgspec.msgpack.decode(inner)
                for message in payload["messages"]:
                    if message.get("type") == "ReplayDoneMessage":
                        ready.set()  # the backlog is in: measurement can start
                    seq = _seq_from_message(message)
                    if seq is not None:
                        arrivals.append((seq, now))

    asyncio.run(run())
    result_queue.put({"arrivals": arrivals, "bytes": received_bytes})


def _seq_from_message(message: dict[str, Any]) -> int | None:
    """The frame number carried by the sequence label, in either message form."""
    text = None
    if message.get("name") == SEQ_LABEL:
        props = message.get("props") or {}
        text = props.get("text") if isinstance(props, dict) else None
        updates = message.get("updates") or {}
        if text is None and isinstance(updates, dict):
            text = updates.get("text")
    if isinstance(text, str) and text.isdigit():
        return int(text)
    return None


# --- the producer (this process) ---------------------------------------------------------


class BaselinePath:
    name = "baseline"

    def __init__(self, server: Any) -> None:
        self.server = server

    def publish(self, frame: Any, seq: int) -> None:
        from perception.geometry import depth_to_points, transform_points

        points, valid = depth_to_points(frame.depth_m, frame.intrinsics)
        world = transform_points(frame.world_from_camera, points[valid].astype(np.float64))
        colors = frame.rgb.reshape(-1, 3)[valid]
        with self.server.atomic():
            self.server.scene.add_point_cloud(
                "/bench/points",
                points=world.astype(np.float32),
                colors=colors,
                precision="float32",
                point_size=0.01,
            )
            self.server.scene.add_label(SEQ_LABEL, str(seq))


class ConsolePath:
    name = "console"

    def __init__(self, server: Any, *, max_points: int = 350_000) -> None:
        from console.viewer.scene import SceneView

        self.server = server
        self.view = SceneView(server, None, max_points=max_points)
        self.label = server.scene.add_label(SEQ_LABEL, "0")

    def publish(self, frame: Any, seq: int) -> None:
        prepared = self.view.prepare_rgbd(frame)
        with self.server.atomic():
            self.view.show_cloud(prepared)
            self.label.text = str(seq)


def measure(
    path_name: str, frames: list[Any], *, rate_hz: float, seconds: float, contended: bool = False
) -> dict[str, Any]:

    ctx = mp.get_context("spawn")
    server_core = client_core = None
    contender, stop_contender = None, ctx.Event()
    if contended:
        server_core, client_core = 0, 1
        os.sched_setaffinity(0, {server_core})  # the producer and viser's threads
        contender = ctx.Process(target=contender_main, args=(server_core, stop_contender), daemon=True)
        contender.start()
    try:
        return _measure(path_name, frames, rate_hz=rate_hz, seconds=seconds, client_core=client_core)
    finally:
        if contender is not None:
            stop_contender.set()
            contender.join(timeout=10)
            os.sched_setaffinity(0, set(range(os.cpu_count() or 1)))


def _measure(
    path_name: str, frames: list[Any], *, rate_hz: float, seconds: float, client_core: int | None
) -> dict[str, Any]:
    import viser

    port = free_port()
    server = viser.ViserServer(host="127.0.0.1", port=port, verbose=False)
    if path_name == "baseline":
        path: BaselinePath | ConsolePath = BaselinePath(server)
    elif path_name == "console":
        path = ConsolePath(server)
    else:  # "console-150k": the same path with `hri run --max-points 150000`
        path = ConsolePath(server, max_points=150_000)
    ctx = mp.get_context("spawn")
    queue, ready = ctx.Queue(), ctx.Event()
    client = ctx.Process(target=client_main, args=(port, seconds + 3.0, queue, ready, client_core))
    client.start()
    if not ready.wait(timeout=60):
        raise RuntimeError("the benchmark client did not connect")
    stamps: dict[int, float] = {}
    cpu_start, wall_start = time.process_time(), time.monotonic()
    period = 1.0 / rate_hz if rate_hz > 0 else 0.0
    seq = 0
    while time.monotonic() - wall_start < seconds:
        delay = wall_start + seq * period - time.monotonic()
        if delay > 0:
            time.sleep(delay)
        seq += 1
        stamps[seq] = time.time()  # the frame's sensor stamp: it is "captured" now
        path.publish(frames[seq % len(frames)], seq)
    published_s = time.monotonic() - wall_start
    cpu_ms = (time.process_time() - cpu_start) * 1000.0
    result = queue.get(timeout=60)
    client.join(timeout=10)
    server.stop()

    seen: dict[int, float] = {}
    for s, t in result["arrivals"]:
        seen.setdefault(s, t)
    latencies = np.array([(t - stamps[s]) * 1000.0 for s, t in seen.items() if s in stamps])
    delivered = len(seen)
    points = int(np.count_nonzero(frames[0].depth_m > 0))
    if isinstance(path, ConsolePath):
        points = path.view.points_sent // max(path.view.frames_sent, 1)
    return {
        "path": path_name,
        "points_per_frame": points,
        "published": seq,
        "published_fps": seq / published_s,
        "delivered": delivered,
        "delivered_fps": delivered / published_s,
        "latency_p50_ms": float(np.percentile(latencies, 50)) if latencies.size else math.nan,
        "latency_p95_ms": float(np.percentile(latencies, 95)) if latencies.size else math.nan,
        "server_cpu_ms_per_frame": cpu_ms / max(seq, 1),
        "mbytes_per_s": result["bytes"] / 1e6 / published_s,
    }


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--seconds", type=float, default=8.0, help="measurement time per configuration")
    parser.add_argument(
        "--rates-hz",
        default="30,0",
        help="producer rates to measure; 0 = as fast as the path can publish (saturated throughput)",
    )
    parser.add_argument("--sizes", default="320x240,640x480", help="comma-separated WIDTHxHEIGHT list")
    parser.add_argument("--out", type=Path, default=ROOT / "benchmarks" / "results" / "stream")
    parser.add_argument(
        "--contended",
        action="store_true",
        help="also measure with the server sharing its core with the simulator's renderer",
    )
    args = parser.parse_args(argv)
    if args.contended and (os.cpu_count() or 1) < 2:
        parser.error("--contended needs at least 2 CPUs (server core and client core)")

    rates = [float(r) for r in args.rates_hz.split(",")]
    loads = ("alone", CONTENDED) if args.contended else ("alone",)
    rows = []
    for size in args.sizes.split(","):
        width, height = (int(v) for v in size.lower().split("x"))
        print(f"rendering {width}x{height} frames…", flush=True)
        frames = render_frames(width, height, 20)
        for load, rate, path_name in itertools.product(loads, rates, PATHS):
            row = measure(path_name, frames, rate_hz=rate, seconds=args.seconds, contended=load == CONTENDED)
            row["size"] = f"{width}x{height}"
            row["rate_hz"] = rate
            row["server_core"] = load
            rows.append(row)
            print(
                f"  {load:13s} {_rate_name(rate):>4s} {path_name:8s} delivered {row['delivered_fps']:5.1f} fps, "
                f"p50 {row['latency_p50_ms']:6.1f} ms, p95 {row['latency_p95_ms']:6.1f} ms, "
                f"cpu {row['server_cpu_ms_per_frame']:5.1f} ms/frame",
                flush=True,
            )

    ratios = {}
    for size, rate, load in sorted({(r["size"], r["rate_hz"], r["server_core"]) for r in rows}):
        same = [r for r in rows if (r["size"], r["rate_hz"], r["server_core"]) == (size, rate, load)]
        base = next(r for r in same if r["path"] == "baseline")
        for name in PATHS[1:]:
            ours = next(r for r in same if r["path"] == name)
            ratios[f"{size}@{_rate_name(rate)} {load} {name}"] = {
                "delivered_fps_ratio": ours["delivered_fps"] / max(base["delivered_fps"], 1e-9),
                "latency_p95_ratio": ours["latency_p95_ms"] / base["latency_p95_ms"],
                "cpu_ratio": ours["server_cpu_ms_per_frame"] / base["server_cpu_ms_per_frame"],
            }
    report = {
        "benchmark": "stream",
        "seconds_per_row": args.seconds,
        "client": "separate process speaking viser's WebSocket protocol (decodes every message)",
        "machine": {
            "cpus": mp.cpu_count(),
            "python": sys.version.split()[0],
            "load_average_at_end": [round(v, 2) for v in os.getloadavg()],
        },
        "rows": rows,
        "ratios_console_over_baseline": ratios,
        "targets": {"640x480@30Hz_fps": 30, "640x480@30Hz_p95_ms": 150, "fps_ratio_vs_baseline": 2.0},
    }
    args.out.mkdir(parents=True, exist_ok=True)
    (args.out / "report.json").write_text(json.dumps(report, indent=2))
    lines = [
        f"# Point-cloud delivery ({args.seconds:.0f} s per row, {mp.cpu_count()} CPUs, load average "
        f"{os.getloadavg()[0]:.1f}; rate 'max' = unthrottled producer)",
        "",
        "Server 'alone': nothing else of ours runs (other jobs on the machine may; see the load average). "
        "Server 'with renderer': the producer and viser share one core with the simulator rendering "
        "640x480 frames flat out (as in `hri run`); the client has the other core.",
        "",
        "| size | rate | server core | path | points | delivered fps | p50 ms | p95 ms | server CPU ms/frame | MB/s |",
        "|---|---|---|---|---|---|---|---|---|---|",
    ]
    for r in rows:
        lines.append(
            f"| {r['size']} | {_rate_name(r['rate_hz'])} | {r['server_core']} | {r['path']} | {r['points_per_frame']} | "
            f"{r['delivered_fps']:.1f} | {r['latency_p50_ms']:.1f} | {r['latency_p95_ms']:.1f} | "
            f"{r['server_cpu_ms_per_frame']:.1f} | {r['mbytes_per_s']:.1f} |"
        )
    lines += [
        "",
        "| size@rate | fps ratio (console / baseline) | p95 ratio | CPU ratio |",
        "|---|---|---|---|",
    ]
    for key, ratio in ratios.items():
        lines.append(
            f"| {key} | {ratio['delivered_fps_ratio']:.2f} | {ratio['latency_p95_ratio']:.2f} | {ratio['cpu_ratio']:.2f} |"
        )
    (args.out / "report.md").write_text("\n".join(lines) + "\n")
    print("\n".join(lines))
    return 0


def _rate_name(rate_hz: float) -> str:
    return "max" if rate_hz <= 0 else f"{rate_hz:g}Hz"


if __name__ == "__main__":
    raise SystemExit(main())
