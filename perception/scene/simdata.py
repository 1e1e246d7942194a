"""A labelled scene dataset from the simulated home (``hri scene dataset --sim``).

The robot walks through the home with its own planner (``GoTo`` to random free goals in
every area, in turn), stepping the simulation deterministically (``realtime=False``) and
taking a frame every ``frame_every_s`` seconds of simulated time. Each sequence gets its own
room lighting (intensity, tint and key-light direction drawn from the seed), so held-out
sequences test unseen trajectories *and* unseen lighting. The label of a frame is the area
the robot stands in (``ground_truth.room``).
"""

from __future__ import annotations

import csv
import json
import math
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from .dataset import SceneDataError, write_intrinsics, write_rgbd

AREAS = ("kitchen", "dining", "living room")


@dataclass(frozen=True, kw_only=True)
class SimDatasetConfig:
    frames: int = 600
    frames_per_sequence: int = 120
    image_size: tuple[int, int] = (320, 240)  # width, height in pixels
    frame_every_s: float = 0.5  # simulated seconds between frames
    seed: int = 0
    lighting: bool = True  # vary the room light per sequence (sequence 0 keeps the default)
    depth_noise_m: float = 0.005

    def __post_init__(self) -> None:
        if not (isinstance(self.frames, int) and self.frames >= 1):
            raise ValueError(f"frames must be a positive integer, got {self.frames!r}")
        if not (isinstance(self.frames_per_sequence, int) and self.frames_per_sequence >= 1):
            raise ValueError(
                f"frames_per_sequence must be a positive integer, got {self.frames_per_sequence!r}"
            )
        if not (math.isfinite(self.frame_every_s) and self.frame_every_s > 0):
            raise ValueError(f"frame_every_s must be positive, got {self.frame_every_s}")


def lighting_for(sequence: int, seed: int) -> dict[str, Any]:
    """Room light of a sequence: the default for sequence 0, a seeded variation otherwise."""
    if sequence == 0:
        return {
            "light_intensity": 1.0,
            "light_color_rgb": (1.0, 1.0, 1.0),
            "light_direction": (0.3, 0.2, 1.0),
        }
    rng = np.random.default_rng([seed, sequence, 7])
    tint = 1.0 + rng.uniform(-0.15, 0.15, 3)
    az = rng.uniform(0, 2 * math.pi)
    el = rng.uniform(math.radians(35), math.radians(85))
    return {
        "light_intensity": float(rng.uniform(0.6, 1.4)),
        "light_color_rgb": tuple(float(v) for v in tint / tint.max()),
        "light_direction": (math.cos(el) * math.cos(az), math.cos(el) * math.sin(az), math.sin(el)),
    }


def _random_goal(plan: object, area: str, rng: np.random.Generator) -> tuple[float, float, float]:
    poly = np.asarray(next(a for a in plan.areas if a.name == area).polygon_m)  # type: ignore[attr-defined]
    lo, hi = poly.min(axis=0) + 0.4, poly.max(axis=0) - 0.4
    x, y = rng.uniform(lo, hi)
    return float(x), float(y), float(rng.uniform(-math.pi, math.pi))


def generate_sim_dataset(
    out: Path, config: SimDatasetConfig | None = None, *, progress: Callable[[int, int], None] | None = None
) -> Path:
    """Write the dataset to ``out`` (``labels.csv``, ``intrinsics.json``, ``dataset.json``,
    ``seqNN/NNNNNN.png`` colour and ``seqNN/NNNNNN_depth.png`` 16-bit depth in mm)."""
    from robot_io.messages import GoTo, Pose2D
    from robot_io.sim import SimBackend

    cfg = config or SimDatasetConfig()
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    if (out / "labels.csv").exists():
        raise SceneDataError(f"{out / 'labels.csv'}: a dataset is already there; choose an empty folder")
    rows: list[dict[str, object]] = []
    n_seq = math.ceil(cfg.frames / cfg.frames_per_sequence)
    intrinsics = None
    for seq in range(n_seq):
        light = lighting_for(seq, cfg.seed) if cfg.lighting else lighting_for(0, cfg.seed)
        rng = np.random.default_rng([cfg.seed, seq])
        start_area = AREAS[seq % len(AREAS)]
        sim = SimBackend(
            realtime=False,
            image_size=cfg.image_size,
            seed=cfg.seed + seq,
            depth_noise_m=cfg.depth_noise_m,
            **light,
        )
        intrinsics = sim.intrinsics
        spot = sim.floor_plan.place(start_area)  # a free standing spot of the area
        assert spot is not None
        sim.set_pose(Pose2D(x_m=spot.x_m, y_m=spot.y_m, yaw_rad=float(rng.uniform(-math.pi, math.pi))))
        folder = out / f"seq{seq:02d}"
        folder.mkdir(exist_ok=True)
        n_frames = min(cfg.frames_per_sequence, cfg.frames - seq * cfg.frames_per_sequence)
        area_i = seq % len(AREAS)
        taken, since_goal = 0, 0.0
        goal_active = False
        while taken < n_frames:
            if not goal_active or sim.goal_status != "active" or since_goal > 25.0:
                # visit the areas in turn; every third goal stays in the area to look around
                if rng.random() > 0.33:
                    area_i = (area_i + 1) % len(AREAS)
                for _ in range(30):  # goals inside furniture have no path: draw again
                    gx, gy, gyaw = _random_goal(sim.floor_plan, AREAS[area_i], rng)
                    if isinstance(sim.send(GoTo(x_m=gx, y_m=gy, yaw_rad=gyaw)), GoTo):
                        break
                goal_active, since_goal = True, 0.0
            sim.step(cfg.frame_every_s)
            since_goal += cfg.frame_every_s
            frame = sim.render_rgbd()
            room = frame.ground_truth.room if frame.ground_truth is not None else "outside"
            if room not in AREAS:
                continue
            name = f"{seq:02d}/{taken:06d}"
            rgb_rel, depth_rel = f"seq{name}.png", f"seq{name}_depth.png"
            write_rgbd(out / rgb_rel, out / depth_rel, frame.rgb, frame.depth_m)
            pose = sim.pose
            rows.append(
                {"frame": rgb_rel, "label": room, "sequence": f"seq{seq:02d}", "depth": depth_rel,
                 "x_m": round(pose.x_m, 3), "y_m": round(pose.y_m, 3), "yaw_rad": round(pose.yaw_rad, 3),
                 "light_intensity": round(float(light["light_intensity"]), 3)}
            )  # fmt: skip
            taken += 1
            if progress is not None:
                progress(len(rows), cfg.frames)
    with (out / "labels.csv").open("w", newline="") as f:
        writer = csv.DictWriter(f, fieldnames=list(rows[0]))
        writer.writeheader()
        writer.writerows(rows)
    assert intrinsics is not None
    write_intrinsics(out / "intrinsics.json", intrinsics)
    counts = {a: sum(1 for r in rows if r["label"] == a) for a in AREAS}
    (out / "dataset.json").write_text(
        json.dumps(
            {"source": "robot_io.sim", "frames": len(rows), "sequences": n_seq, "classes": list(AREAS),
             "counts": counts, "image_size": list(cfg.image_size), "seed": cfg.seed,
             "lighting": {f"seq{s:02d}": lighting_for(s, cfg.seed) if cfg.lighting else lighting_for(0, 0)
                          for s in range(n_seq)}},
            indent=1,
        )
    )  # fmt: skip
    return out
