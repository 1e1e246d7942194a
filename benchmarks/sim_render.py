"""The simulated home's RGB-D render time with its lamps and lights switched on, against all off.

A device that is on adds a point light, shaded per pixel (``Renderer.set_lamps``): this measures
what that costs per frame. For each image size the same poses are rendered with every device
off (the baseline: the renderer's original path) and with all three on. The figure is the median
over the poses of the best of ``--repeats`` renders, so other load on the machine counts less.
Writes ``report.json`` and ``report.md`` to --out.

    python benchmarks/sim_render.py [--sizes 320x240,640x480] [--poses 12] [--repeats 3] [--out benchmarks/results/sim_render]
"""

from __future__ import annotations

import argparse
import json
import math
import platform
import statistics
import time
from pathlib import Path

import numpy as np


def _poses(n: int) -> list[tuple[float, float, float]]:
    """Spots around the home facing inwards, the same for every configuration."""
    rng = np.random.default_rng(0)
    spots = [(1.5, 4.0), (3.0, 3.5), (3.5, 1.8), (1.4, 2.35), (2.75, 1.5), (5.0, 1.2), (4.3, 3.4)]
    return [(*spots[i % len(spots)], float(rng.uniform(-math.pi, math.pi))) for i in range(n)]


def _render_ms(size: tuple[int, int], devices_on: tuple[str, ...], poses: list, repeats: int) -> float:
    from robot_io.messages import Pose2D
    from robot_io.sim import SimBackend

    sim = SimBackend(realtime=False, image_size=size, camera_pitch_deg=5.0, devices_on=devices_on)
    sim.render_rgbd()  # warm the ray cache
    per_pose = []
    for x, y, yaw in poses:
        sim.set_pose(Pose2D(x_m=x, y_m=y, yaw_rad=yaw))
        best = math.inf
        for _ in range(repeats):
            t0 = time.perf_counter()
            sim.render_rgbd()
            best = min(best, time.perf_counter() - t0)
        per_pose.append(best * 1000.0)
    return statistics.median(per_pose)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--sizes", default="320x240,640x480")
    ap.add_argument("--poses", type=int, default=12)
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--out", type=Path, default=Path("benchmarks/results/sim_render"))
    args = ap.parse_args()
    all_on = ("lamp", "kitchen light", "dining light")
    poses = _poses(args.poses)
    rows = []
    for text in args.sizes.split(","):
        w, h = (int(v) for v in text.lower().split("x"))
        off = _render_ms((w, h), (), poses, args.repeats)
        on = _render_ms((w, h), all_on, poses, args.repeats)
        rows.append({"size": f"{w}x{h}", "all_off_ms": round(off, 2), "all_on_ms": round(on, 2),
                     "ratio_on_to_off": round(on / off, 3)})  # fmt: skip
        print(f"{w}x{h}: all off {off:.1f} ms, all on {on:.1f} ms, x{on / off:.2f}", flush=True)
    args.out.mkdir(parents=True, exist_ok=True)
    report = {"machine": platform.processor() or platform.machine(), "poses": args.poses,
              "repeats": args.repeats, "rows": rows}  # fmt: skip
    (args.out / "report.json").write_text(json.dumps(report, indent=2) + "\n")
    lines = ["| size | all off (baseline), ms | lamps and lights on, ms | on / off |", "|---|---|---|---|"]
    lines += [
        f"| {r['size']} | {r['all_off_ms']} | {r['all_on_ms']} | {r['ratio_on_to_off']} |" for r in rows
    ]
    (args.out / "report.md").write_text(
        "# Sim render time with devices on\n\nMedian over poses of the best of "
        f"{args.repeats} renders, {args.poses} poses.\n\n" + "\n".join(lines) + "\n"
    )


if __name__ == "__main__":
    main()
