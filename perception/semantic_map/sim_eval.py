"""Scoring the semantic map in the simulated home (or anything shaped like it).

The backend is duck-typed so that perception does not import the simulator: it needs
``floor_plan.places``, ``send(GoTo)``, ``goal_status``, ``step(dt_s)``, ``set_pose(Pose2D)``,
``pose``, ``render_rgbd()``, ``objects()`` (with ``semantic_class``, ``box.center_m``,
``held``, ``name``, ``on``), ``pick(name)`` and ``place(on=...)`` — i.e. ``SimBackend`` with
``realtime=False``.
"""

from __future__ import annotations

import logging
import math
import statistics
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any, TypeVar

import numpy as np
import numpy.typing as npt

from perception.objects.cloud import FrameCloud, crop
from perception.objects.types import Detection2D
from robot_io.messages import GoTo, Pose2D, RgbdFrame

from .lifelong import SemanticMap
from .pipeline import MapPipeline

log = logging.getLogger(__name__)

CAMERA_DT_S = 1.0 / 15.0


def tour_places(backend: Any, *, skip: Sequence[str] = ("door",)) -> list[tuple[str, float, float, float]]:
    """The floor plan's named places (duplicates by position removed: :func:`.search.standing_places`)
    in nearest-first order from the robot's pose: (name, x_m, y_m, yaw_rad)."""
    from .search import standing_places

    pose = backend.pose
    return nearest_first(standing_places(backend.floor_plan, skip=skip), (pose.x_m, pose.y_m))


SURFACE_CLASSES = ("table", "counter", "bookshelf", "couch")
"""Furniture classes whose surfaces an inspection tour looks at."""


def inspection_views(floor_plan: Any, *, distance_m: float = 0.9, spacing_m: float = 0.9, clearance_m: float = 0.3,
                     classes: Sequence[str] = SURFACE_CLASSES) -> list[tuple[str, float, float, float]]:  # fmt: skip
    """Viewpoints (name, x_m, y_m, yaw_rad) that look at every side of every support
    surface in ``floor_plan`` from ``distance_m`` off its edge, facing it, one per
    ``spacing_m`` along the side, as a robot's inspection round would: derived from the
    furniture of the floor plan only (not from where any object is). A viewpoint whose
    base (``clearance_m`` radius) would leave the walls' bounds or touch furniture is dropped."""
    x_lo, y_lo, x_hi, y_hi = floor_plan.bounds_m()
    boxes = list(floor_plan.furniture)

    def free(x: float, y: float) -> bool:
        if not (
            x_lo + clearance_m <= x <= x_hi - clearance_m and y_lo + clearance_m <= y <= y_hi - clearance_m
        ):
            return False
        for b in boxes:
            c, s = math.cos(b.yaw_rad), math.sin(b.yaw_rad)
            dx, dy = x - b.center_m[0], y - b.center_m[1]
            u, v = c * dx + s * dy, -s * dx + c * dy  # in the box frame
            ex = max(abs(u) - b.size_m[0] / 2, 0.0)
            ey = max(abs(v) - b.size_m[1] / 2, 0.0)
            if math.hypot(ex, ey) < clearance_m:
                return False
        return True

    out: list[tuple[str, float, float, float]] = []
    for b in boxes:
        if b.semantic_class not in classes:
            continue
        c, s = math.cos(b.yaw_rad), math.sin(b.yaw_rad)
        hx, hy = b.size_m[0] / 2, b.size_m[1] / 2
        # the four sides: (outward normal, half-length along the side) in the box frame
        for (nu, nv), half in (((1, 0), hy), ((-1, 0), hy), ((0, 1), hx), ((0, -1), hx)):
            n_views = max(1, math.ceil(2 * half / spacing_m))
            for k in range(n_views):
                t = (k + 0.5) / n_views * 2 * half - half  # along the side
                off = (hx if nu else hy) + distance_m
                u, v = nu * off + (0 if nu else t), nv * off + (t if nu else 0)
                x = b.center_m[0] + c * u - s * v
                y = b.center_m[1] + s * u + c * v
                if free(x, y):
                    yaw = math.atan2(-(s * nu + c * nv), -(c * nu - s * nv))  # facing the side
                    out.append((f"{b.name} side {len(out)}", x, y, yaw))
    return out


ViewT = TypeVar("ViewT", bound=tuple[Any, ...])


def nearest_first(views: Sequence[ViewT], start_xy: tuple[float, float]) -> list[ViewT]:
    """``views`` ((name, x_m, y_m, ...) tuples) in greedy nearest-next order from ``start_xy``."""
    left, pos, out = list(views), start_xy, []
    while left:
        nxt = min(left, key=lambda q: math.dist(pos, (q[1], q[2])))
        left.remove(nxt)
        out.append(nxt)
        pos = (nxt[1], nxt[2])
    return out


def drive_to(
    backend: Any, x_m: float, y_m: float, yaw_rad: float, *, timeout_s: float = 60.0, dt_s: float = 0.1
) -> bool:
    """GoTo through the simulator's planner, stepping simulated time; when no path is found
    (or it times out) the robot is placed there and False is returned."""
    backend.send(GoTo(x_m=x_m, y_m=y_m, yaw_rad=yaw_rad))
    t = 0.0
    while backend.goal_status == "active" and t < timeout_s:
        backend.step(dt_s)
        t += dt_s
    if backend.goal_status != "reached":
        log.info("drive_to (%.2f, %.2f): %s; placing the robot there", x_m, y_m, backend.goal_status)
        backend.set_pose(Pose2D(x_m=x_m, y_m=y_m, yaw_rad=yaw_rad))
        return False
    return True


def look_around(backend: Any, yaw_offsets_rad: Sequence[float], frames_per_view: int) -> list[RgbdFrame]:
    """Frames at each heading offset from the current pose (turning in place), one per
    camera period; the pose is restored afterwards."""
    p0 = backend.pose
    frames = []
    for off in yaw_offsets_rad:
        backend.set_pose(Pose2D(x_m=p0.x_m, y_m=p0.y_m, yaw_rad=p0.yaw_rad + off))
        for _ in range(frames_per_view):
            backend.step(CAMERA_DT_S)
            frames.append(backend.render_rgbd())
    backend.set_pose(p0)
    return frames


@dataclass(frozen=True, kw_only=True)
class TourConfig:
    yaw_offsets_rad: tuple[float, ...] = (-0.45, 0.0, 0.45)
    frames_per_view: int = 3
    drive: bool = True
    inspect: bool = False
    """Also visit :func:`inspection_views` (every support surface from ``inspect_distance_m``)."""
    inspect_distances_m: tuple[float, ...] = (0.55, 0.9)
    """From the surface's edge: close for small objects, farther for tall ones (the camera
    looks 15 degrees down from 1 m, so a 24 cm bottle on the counter needs ~0.9 m)."""
    inspect_yaw_offsets_rad: tuple[float, ...] = (-0.35, 0.0, 0.35)

    def __post_init__(self) -> None:
        if self.frames_per_view < 1 or not self.yaw_offsets_rad:
            raise ValueError("need at least one heading and one frame per view")


def run_tour(backend: Any, pipeline: MapPipeline, config: TourConfig | None = None,
             on_frame: Callable[[RgbdFrame], None] | None = None) -> dict[str, Any]:  # fmt: skip
    """Visit every place, look around, feed each frame to ``pipeline``. Returns timings."""
    cfg = config or TourConfig()
    seg_ms, total_ms, driven, placed = [], [], 0, 0
    views = [(*v, cfg.yaw_offsets_rad) for v in tour_places(backend)]
    if cfg.inspect:
        for d in cfg.inspect_distances_m:
            views += [
                (*v, cfg.inspect_yaw_offsets_rad) for v in inspection_views(backend.floor_plan, distance_m=d)
            ]
    pose = backend.pose
    for _name, x, y, yaw, yaw_offsets in nearest_first(views, (pose.x_m, pose.y_m)):
        if cfg.drive and drive_to(backend, x, y, yaw):
            driven += 1
        else:
            backend.set_pose(Pose2D(x_m=x, y_m=y, yaw_rad=yaw))
            placed += 1
        for frame in look_around(backend, yaw_offsets, cfg.frames_per_view):
            r = pipeline.process(frame)
            if on_frame is not None:
                on_frame(frame)
            if r.update.skipped is None:
                seg_ms.append(r.segment_ms)
                total_ms.append(r.total_ms)
    return {
        "frames": len(seg_ms),
        "places_driven": driven,
        "places_placed": placed,
        "ms_per_frame": statistics.mean(total_ms) if total_ms else float("nan"),
        "ms_per_frame_median": statistics.median(total_ms) if total_ms else float("nan"),
        "segment_ms_per_frame": statistics.mean(seg_ms) if seg_ms else float("nan"),
    }


def score_map(semantic_map: SemanticMap, ground_truth: Sequence[Any], *, min_probability: float = 0.5,
              match_m: float = 0.3) -> dict[str, Any]:  # fmt: skip
    """Precision / recall / centroid error of the map's objects with probability >=
    ``min_probability`` against the ground-truth objects (same class, greedy nearest within
    ``match_m`` of the object's box centre)."""
    objs = semantic_map.objects(min_probability=min_probability)
    gts = [g for g in ground_truth if not getattr(g, "held", False)]
    pairs = []
    for o in objs:
        for gi, g in enumerate(gts):
            if g.semantic_class == o.semantic_class:
                d = math.dist(o.position_m, g.box.center_m)
                if d <= match_m:
                    pairs.append((d, o.id, gi))
    used_o, used_g, errors = set(), set(), {}
    for d, oid, gi in sorted(pairs):
        if oid in used_o or gi in used_g:
            continue
        used_o.add(oid)
        used_g.add(gi)
        errors[gi] = d
    classes = sorted({g.semantic_class for g in gts} | {o.semantic_class for o in objs})
    per_class = {}
    for c in classes:
        n_o = sum(o.semantic_class == c for o in objs)
        n_g = sum(g.semantic_class == c for g in gts)
        tp = sum(1 for gi in used_g if gts[gi].semantic_class == c)
        errs = [errors[gi] for gi in used_g if gts[gi].semantic_class == c]
        per_class[c] = {
            "precision": tp / n_o if n_o else None,
            "recall": tp / n_g if n_g else None,
            "centroid_error_m": statistics.median(errs) if errs else None,
            "tp": tp, "map_objects": n_o, "ground_truth": n_g,
        }  # fmt: skip
    tp = len(used_g)
    return {
        "precision": tp / len(objs) if objs else 0.0,
        "recall": tp / len(gts) if gts else 0.0,
        "centroid_error_m": statistics.median(errors.values()) if errors else None,
        "tp": tp,
        "fp": len(objs) - tp,
        "fn": len(gts) - tp,
        "per_class": per_class,
    }


def move_objects(backend: Any, moves: Sequence[tuple[str, str]]) -> list[str]:
    """Carry each named object to the named furniture with the simulator's pick/place
    (teleporting the base next to each); returns the names that moved."""
    moved = []
    places = {p.name: p for p in backend.floor_plan.places}
    for name, target in moves:
        obj = next((o for o in backend.objects() if o.name == name), None)
        if obj is None or obj.on is None:
            continue
        src = places.get(obj.on) or min(
            places.values(), key=lambda p: math.dist((p.x_m, p.y_m), obj.box.center_m[:2])
        )
        backend.set_pose(Pose2D(x_m=src.x_m, y_m=src.y_m, yaw_rad=src.yaw_rad))
        if not backend.pick(name):
            log.info("move_objects: could not pick %s", name)
            continue
        dst = places.get(target)
        if dst is not None:
            backend.set_pose(Pose2D(x_m=dst.x_m, y_m=dst.y_m, yaw_rad=dst.yaw_rad))
        if backend.place(on=target):
            moved.append(name)
        else:
            backend.set_pose(Pose2D(x_m=src.x_m, y_m=src.y_m, yaw_rad=src.yaw_rad))
            backend.place(on=obj.on)
    return moved


def moved_scores(semantic_map: SemanticMap, ground_truth: Sequence[Any], moved: Sequence[str],
                 old_positions: dict[str, tuple[float, float, float]], *, match_m: float = 0.3) -> dict[str, Any]:  # fmt: skip
    """For each moved object: is the class's best candidate at the new spot, and has the
    candidate at the old spot dropped below 0.5?"""
    out: dict[str, dict[str, Any]] = {}
    for name in moved:
        g = next(o for o in ground_truth if o.name == name)
        cands = semantic_map.where_is(g.semantic_class)
        best = cands[0] if cands else None
        at_new = best is not None and math.dist(best.position_m, g.box.center_m) <= match_m
        old = [c for c in cands if math.dist(c.position_m, old_positions[name]) <= match_m]
        out[name] = {
            "best_at_new_spot": bool(at_new),
            "best_probability": None if best is None else round(best.probability, 3),
            "old_spot_probability": round(max((c.probability for c in old), default=0.0), 3),
        }
    adapted = sum(1 for v in out.values() if v["best_at_new_spot"] and v["old_spot_probability"] < 0.5)
    return {
        "moved": list(moved),
        "adapted": adapted,
        "adapted_fraction": adapted / len(moved) if moved else None,
        "objects": out,
    }


# --- training data for the simulator-adapted classifier head ---------------------------------


def training_crops(frame: RgbdFrame, proposals: Sequence[Detection2D], rng: np.random.Generator, *,
                   min_pixels: int = 30) -> list[tuple[npt.NDArray[np.uint8], str]]:  # fmt: skip
    """Labelled crops from a frame with ground truth: each visible object's box (and two
    jittered copies), plus ``proposals`` (segment boxes or windows) labelled by the object
    covering most of them, or "background" when objects cover under 5 % of the box."""
    gt = frame.ground_truth
    if gt is None:
        return []
    ids = gt.instance_ids
    out: list[tuple[npt.NDArray[np.uint8], str]] = []
    counts = {int(i): int(n) for i, n in zip(*np.unique(ids, return_counts=True), strict=True)}
    for i, n in counts.items():
        cls = gt.instance_classes.get(i)
        if i == 0 or cls is None or cls == "person" or n < min_pixels:
            continue
        ys, xs = np.nonzero(ids == i)
        box = Detection2D(
            float(xs.min()), float(ys.min()), float(xs.max() + 1), float(ys.max() + 1), cls, 1.0
        )
        out.append((crop(frame.rgb, box), cls))
        for _ in range(2):
            bw, bh = box.x1 - box.x0, box.y1 - box.y0
            j = rng.uniform(-0.15, 0.15, 4) * (bw, bh, bw, bh)
            try:
                jb = Detection2D(box.x0 + j[0], box.y0 + j[1], box.x1 + j[2], box.y1 + j[3], cls, 1.0)
            except ValueError:
                continue
            out.append((crop(frame.rgb, jb, pad=float(rng.uniform(0.0, 0.3))), cls))
    for b in proposals:
        x0, y0, x1, y1 = int(b.x0), int(b.y0), int(max(b.x1, b.x0 + 1)), int(max(b.y1, b.y0 + 1))
        sub = ids[y0:y1, x0:x1]
        vals, cnt = np.unique(sub, return_counts=True)
        obj = [
            (int(c), int(v))
            for v, c in zip(vals, cnt, strict=True)
            if v != 0 and gt.instance_classes.get(int(v)) != "person"
        ]
        covered = sum(c for c, _ in obj) / max(sub.size, 1)
        if covered < 0.05:
            out.append((crop(frame.rgb, b), "background"))
        elif obj:
            c, v = max(obj)
            if c >= 0.5 * counts.get(v, 1) and c >= 0.15 * sub.size:
                out.append((crop(frame.rgb, b), gt.instance_classes[v]))
    return out


def proposals_for(frame: RgbdFrame, segmenters: Sequence[Any]) -> list[Detection2D]:
    """Unclassified proposals of the methods: RGS regions, CPC segments, sliding windows, and
    a detector method's class-agnostic boxes (``DetectorBoxes.proposals``, for relabelling)."""
    out: list[Detection2D] = []
    for s in segmenters:
        if hasattr(s, "windows"):
            out.extend(s.windows(frame))
        elif hasattr(s, "proposals"):
            out.extend(s.proposals(frame))
        elif hasattr(s, "regions") or hasattr(s, "segments"):
            cloud = FrameCloud.of(frame, step=s.config.step_px)
            segs = s.regions(cloud) if hasattr(s, "regions") else s.segments(cloud)
            for seg in segs:
                if float(np.ptp(cloud.points_in_world[seg], axis=0).max()) <= s.config.max_extent_m:
                    out.append(cloud.box_of(seg))
    return out


def random_training_poses(backend: Any, n: int, seed: int) -> list[Pose2D]:
    """Poses near the places, jittered in position (+-0.4 m) and heading (+-0.7 rad)."""
    rng = np.random.default_rng(seed)
    places = tour_places(backend)
    out = []
    for k in range(n):
        _, x, y, yaw = places[k % len(places)]
        out.append(Pose2D(x_m=x + float(rng.uniform(-0.4, 0.4)), y_m=y + float(rng.uniform(-0.4, 0.4)),
                          yaw_rad=yaw + float(rng.uniform(-0.7, 0.7))))  # fmt: skip
    return out


def collect_training_set(backend: Any, segmenters: Sequence[Any], *, n_poses: int, seed: int,
                         max_background_ratio: float = 1.5) -> list[tuple[npt.NDArray[np.uint8], str]]:  # fmt: skip
    """Labelled crops from ``n_poses`` jittered poses; background subsampled to at most
    ``max_background_ratio`` times the object crops."""
    rng = np.random.default_rng(seed)
    data: list[tuple[npt.NDArray[np.uint8], str]] = []
    t0 = time.perf_counter()
    for pose in random_training_poses(backend, n_poses, seed):
        backend.set_pose(pose)
        frame = backend.render_rgbd()
        try:
            props = proposals_for(frame, segmenters)
        except ValueError:
            props = []
        data.extend(training_crops(frame, props, rng))
    obj = [d for d in data if d[1] != "background"]
    bg = [d for d in data if d[1] == "background"]
    keep = int(max_background_ratio * len(obj))
    if len(bg) > keep:
        idx = rng.choice(len(bg), keep, replace=False)
        bg = [bg[i] for i in sorted(idx)]
    log.info(
        "training set: %d object and %d background crops in %.1f s",
        len(obj),
        len(bg),
        time.perf_counter() - t0,
    )
    return obj + bg


def execute_active_search(backend: Any, pipeline: MapPipeline, semantic_class: str, *, min_probability: float = 0.5,
                          config: TourConfig | None = None, max_viewpoints: int = 20) -> dict[str, Any]:  # fmt: skip
    """Active search in the simulator with the console's policy (:func:`.search.search_looks`:
    map candidates first, then exploration, at :class:`.search.SearchPolicy`'s headings): drive
    to each look with GoTo and take ``frames_per_view`` frames there, until a candidate of the
    class is seen (validated or raised) with probability >= ``min_probability``."""
    from .search import SearchPolicy, search_looks

    cfg = config or TourConfig()
    pose = backend.pose
    looks = search_looks(
        pipeline.map, semantic_class, robot_xy=(pose.x_m, pose.y_m), places=tour_places(backend),
        policy=SearchPolicy(max_viewpoints=max_viewpoints),
    )  # fmt: skip
    visited = []
    t_start = backend.time_s if hasattr(backend, "time_s") else 0.0
    for look in looks:
        drive_to(backend, look.x_m, look.y_m, look.yaw_rad)
        found = None
        for frame in look_around(backend, (0.0,), cfg.frames_per_view):
            r = pipeline.process(frame)
            hits = set(r.update.created) | set(r.update.seen)
            for oid in hits:
                o = pipeline.map.get(oid)
                if o is not None and o.semantic_class == semantic_class and o.probability >= min_probability:
                    found = o
        visited.append(
            {"name": look.viewpoint.name, "reason": look.viewpoint.reason, "found": found is not None}
        )
        if found is not None:
            return {"class": semantic_class, "found": True, "position_m": list(found.position_m),
                    "probability": found.probability, "viewpoints": visited, "plan_length": len(looks),
                    "sim_time_s": (backend.time_s - t_start) if hasattr(backend, "time_s") else None}  # fmt: skip
    return {"class": semantic_class, "found": False, "viewpoints": visited, "plan_length": len(looks)}
