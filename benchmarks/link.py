"""The robot link: Zenoh (CDR ROS 2 messages, as the robot agent sends them) vs a plain WebSocket.

For 320x240 and 640x480 RGB-D frames from the simulated home (pre-rendered), raw
(``sensor_msgs/Image`` rgb8 + 32FC1) and compressed (JPEG colour + PNG depth, as the agent
sends by default), a sender publishes frames at 30 Hz and then as fast as it can. A receiver
in a separate process decodes every message back into an ``RgbdFrame`` (the console's
``RosDecoder``) and acknowledges each frame. Per frame:

- latency: capture stamp -> decoded at the receiver (one machine, one clock), including
  encoding and decoding;
- round trip: send start -> acknowledgement back at the sender.

The WebSocket baseline carries the very same bytes (one binary message per ROS message) over
loopback with the ``websockets`` package. Writes ``report.json`` and ``report.md`` to --out.

    python benchmarks/link.py [--seconds 4] [--out benchmarks/results/link]
"""

from __future__ import annotations

import argparse
import json
import multiprocessing as mp
import os
import platform
import socket
import sys
import threading
import time
from pathlib import Path
from typing import Any

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

NS = "bench"
TOPICS = {
    "tf": "tf2_msgs/msg/TFMessage",
    "camera/color/camera_info": "sensor_msgs/msg/CameraInfo",
    "camera/color/image_raw": "sensor_msgs/msg/Image",
    "camera/depth/image_raw": "sensor_msgs/msg/Image",
    "camera/color/image_raw/compressed": "sensor_msgs/msg/CompressedImage",
    "camera/depth/image_raw/compressedDepth": "sensor_msgs/msg/CompressedImage",
}
AS_TOPIC = {
    "camera/color/image_raw/compressed": "camera/color/image_raw",
    "camera/depth/image_raw/compressedDepth": "camera/depth/image_raw",
}


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def _decoder() -> Any:
    from robot_io.ros_decode import RosDecoder, TopicMap

    return RosDecoder(
        TopicMap(
            color="camera/color/image_raw",
            depth="camera/depth/image_raw",
            camera_info="camera/color/camera_info",
            tf=("tf",),
            world_frame="world",
        )
    )


def _handle(decoder: Any, topic: str, payload: bytes) -> list[Any]:
    from robot_io import ros_msgs as rm

    msgtype = TOPICS[topic]
    return decoder.decode(
        AS_TOPIC.get(topic, topic), msgtype, rm.deserialize(payload, msgtype), log_time_s=time.time()
    )


def receiver(transport: str, port: int, ready: Any) -> None:
    """Child process: decode frames, acknowledge each with its stamp and the decode time."""
    decoder = _decoder()
    lock = threading.Lock()
    if transport == "zenoh":
        import zenoh

        from robot_io.zenoh.keys import zenoh_config

        session = zenoh.open(zenoh_config(listen=f"tcp/127.0.0.1:{port}"))
        done = threading.Event()

        def on_sample(sample: Any) -> None:
            topic = str(sample.key_expr)[len(NS) + 1 :]
            if topic == "done":
                done.set()
                return
            if topic not in TOPICS:  # our own acks
                return
            with lock:
                frames = _handle(decoder, topic, sample.payload.to_bytes())
            for frame in frames:
                session.put(f"{NS}/ack", json.dumps({"stamp_s": frame.stamp_s, "decoded_s": time.time()}))

        sub = session.declare_subscriber(f"{NS}/**", on_sample)
        ready.set()
        done.wait(600)
        sub.undeclare()
        session.close()
        return
    from websockets.sync.server import serve

    def handler(ws: Any) -> None:
        for message in ws:
            if isinstance(message, str):
                return
            topic, _, payload = bytes(message).partition(b"\0")
            frames = _handle(decoder, topic.decode(), payload)
            for frame in frames:
                ws.send(json.dumps({"stamp_s": frame.stamp_s, "decoded_s": time.time()}))

    with serve(handler, "127.0.0.1", port, max_size=None, compression=None) as server:
        ready.set()
        server.serve_forever()


def _frames(size: tuple[int, int], n: int = 4) -> list[Any]:
    from robot_io.sim import SimBackend

    sim = SimBackend(image_size=size, realtime=False, depth_noise_m=0.01)
    out = []
    for _ in range(n):
        sim.step(0.2)
        out.append(sim.render_rgbd())
    return out


def _encode(frame: Any, compressed: bool) -> tuple[float, list[tuple[str, bytes]]]:
    """(the stamp as the receiver will read it, the CDR messages of the frame stamped now)."""
    import dataclasses

    from robot_io import ros_msgs as rm

    frame = dataclasses.replace(frame, stamp_s=time.time())
    stamp = round(rm.stamp_to_s(rm.ros_time(frame.stamp_s)), 6)
    return stamp, [
        (m.topic, rm.serialize(m.msg, m.msgtype)) for m in rm.rgbd_messages(frame, compressed=compressed)
    ]


def run_case(transport: str, size: tuple[int, int], compressed: bool, seconds: float) -> dict[str, Any]:
    ctx = mp.get_context("spawn")
    port = _free_port()
    ready = ctx.Event()
    child = ctx.Process(target=receiver, args=(transport, port, ready), daemon=True)
    child.start()
    if not ready.wait(60):
        raise RuntimeError("receiver did not start")
    frames = _frames(size)
    acks: dict[float, tuple[float, float]] = {}  # stamp -> (decoded_s, ack received monotonic)
    sent: dict[float, float] = {}  # stamp -> send start monotonic
    wire_bytes = 0
    lock = threading.Lock()

    def on_ack(text: bytes | str) -> None:
        body = json.loads(text)
        with lock:
            acks[round(body["stamp_s"], 6)] = (body["decoded_s"], time.monotonic())

    if transport == "zenoh":
        import zenoh

        from robot_io.zenoh.keys import zenoh_config

        session = zenoh.open(zenoh_config(connect=f"tcp/127.0.0.1:{port}"))
        sub = session.declare_subscriber(f"{NS}/ack", lambda s: on_ack(s.payload.to_bytes()))
        time.sleep(1.0)  # let the subscription reach the receiver

        def send(messages: list[tuple[str, bytes]]) -> None:
            for topic, payload in messages:
                session.put(f"{NS}/{topic}", payload)

        def close() -> None:
            session.put(f"{NS}/done", b"")
            time.sleep(0.2)
            sub.undeclare()
            session.close()
    else:
        from websockets.sync.client import connect

        ws = connect(f"ws://127.0.0.1:{port}", max_size=None, compression=None)
        stop = threading.Event()

        def reader() -> None:
            try:
                while not stop.is_set():
                    on_ack(ws.recv())
            except Exception:
                return

        thread = threading.Thread(target=reader, daemon=True)
        thread.start()

        def send(messages: list[tuple[str, bytes]]) -> None:
            for topic, payload in messages:
                ws.send(topic.encode() + b"\0" + payload)

        def close() -> None:
            stop.set()
            ws.send("done")
            ws.close()

    def phase(rate_hz: float, duration_s: float) -> dict[str, Any]:
        nonlocal wire_bytes
        with lock:
            acks.clear()
            sent.clear()
        period = 1.0 / rate_hz if rate_hz > 0 else 0.0
        start = time.monotonic()
        i = 0
        phase_bytes = 0
        while time.monotonic() - start < duration_s:
            t0 = time.monotonic()
            stamp, messages = _encode(frames[i % len(frames)], compressed)
            with lock:
                sent[stamp] = t0
            send(messages)
            phase_bytes += sum(len(p) for _, p in messages)
            i += 1
            if period:
                delay = start + i * period - time.monotonic()
                if delay > 0:
                    time.sleep(delay)
            elif i - len(acks) > 3:  # unthrottled: keep at most a few frames in flight
                while i - len(acks) > 3 and time.monotonic() - t0 < 1.0:
                    time.sleep(0.0005)
        time.sleep(0.5)
        elapsed = time.monotonic() - start
        wire_bytes += phase_bytes
        with lock:
            pairs = [(stamp, sent[stamp], acks[stamp]) for stamp in sent if stamp in acks]
        latency = np.array([(dec - stamp) * 1000.0 for stamp, _, (dec, _) in pairs])
        rtt = np.array([(back - t0) * 1000.0 for _, t0, (_, back) in pairs])
        received = len(pairs)
        return {
            "sent": i,
            "received": received,
            "received_hz": round(received / (elapsed - 0.5), 2),
            "mb_per_frame": round(phase_bytes / max(i, 1) / 1e6, 4),
            "wire_mbit_s": round(phase_bytes * 8 / 1e6 / (elapsed - 0.5), 1),
            "latency_p50_ms": _pct(latency, 50),
            "latency_p95_ms": _pct(latency, 95),
            "rtt_p50_ms": _pct(rtt, 50),
            "rtt_p95_ms": _pct(rtt, 95),
        }

    try:
        phase(30.0, 1.0)  # warm-up, not reported: first-message imports, connection set-up
        at_30 = phase(30.0, seconds)
        flat_out = phase(0.0, seconds / 2)
    finally:
        close()
        child.join(5)
        if child.is_alive():
            child.terminate()
    return {
        "transport": transport,
        "size": f"{size[0]}x{size[1]}",
        "compressed": compressed,
        "at_30hz": at_30,
        "max": flat_out,
    }


def _pct(values: np.ndarray, q: float) -> float | None:
    return None if values.size == 0 else round(float(np.percentile(values, q)), 2)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0] if __doc__ else None)
    parser.add_argument("--seconds", type=float, default=4.0)
    parser.add_argument("--sizes", default="320x240,640x480")
    parser.add_argument("--out", type=Path, default=ROOT / "benchmarks" / "results" / "link")
    args = parser.parse_args(argv)
    sizes = [tuple(int(v) for v in s.split("x")) for s in args.sizes.split(",")]
    cases = []
    for size in sizes:
        for compressed in (False, True):
            for transport in ("zenoh", "websocket"):
                print(f"{transport} {size} compressed={compressed} ...", flush=True)
                cases.append(run_case(transport, size, compressed, args.seconds))  # type: ignore[arg-type]
    import zenoh

    report = {
        "benchmark": "link",
        "machine": {
            "python": platform.python_version(),
            "cpus": mp.cpu_count(),
            "platform": platform.platform(),
            "load_average_at_end": [round(v, 2) for v in os.getloadavg()],
        },
        "zenoh_version": getattr(zenoh, "__version__", None),
        "seconds": args.seconds,
        "target": "640x480 RGB-D at 30 Hz over loopback, p95 latency < 50 ms",
        "cases": cases,
    }
    args.out.mkdir(parents=True, exist_ok=True)
    (args.out / "report.json").write_text(json.dumps(report, indent=2))
    lines = [
        "# Robot link: Zenoh vs plain WebSocket (loopback)",
        "",
        f"After 1 s of warm-up, {args.seconds:.0f} s at 30 Hz then {args.seconds / 2:.0f} s flat out per case; latency = capture stamp to decoded "
        "RgbdFrame at the receiver (encode + wire + decode); RTT = send start to ack back. Ratio = Zenoh / WebSocket. "
        f"{mp.cpu_count()} CPUs, load average at the end {os.getloadavg()[0]:.1f}.",
        "",
        "| size | images | transport | MB/frame | recv Hz @30 | p50 ms | p95 ms | RTT p95 ms | max Hz | p95 ratio |",
        "|---|---|---|---|---|---|---|---|---|---|",
    ]
    by_key = {(c["size"], c["compressed"], c["transport"]): c for c in cases}
    for c in cases:
        base = by_key.get((c["size"], c["compressed"], "websocket"))
        ratio = "1.00"
        if (
            c["transport"] == "zenoh"
            and base
            and base["at_30hz"]["latency_p95_ms"]
            and c["at_30hz"]["latency_p95_ms"]
        ):
            ratio = f"{c['at_30hz']['latency_p95_ms'] / base['at_30hz']['latency_p95_ms']:.2f}"
        a, m = c["at_30hz"], c["max"]
        lines.append(
            f"| {c['size']} | {'JPEG+PNG' if c['compressed'] else 'raw'} | {c['transport']} | {a['mb_per_frame']} | "
            f"{a['received_hz']} | {a['latency_p50_ms']} | {a['latency_p95_ms']} | {a['rtt_p95_ms']} | {m['received_hz']} | {ratio} |"
        )
    (args.out / "report.md").write_text("\n".join(lines) + "\n")
    print("\n".join(lines))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
