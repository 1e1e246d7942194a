"""Searching for a moved thing on the simulated home: how long each search policy takes to find it.

For every thing of the home and every surface it could be carried to, the benchmark builds the
semantic map by a tour (``run_tour``; the detector method on the simulator's ground-truth boxes),
carries the thing there unseen, stands the robot at the standing place nearest to where the map
had it (where the console's executor finds it gone), and searches as the executor does:
``search_looks`` gives the poses, the robot drives to each (the simulator's own planner and
controller, in simulated time) and looks for ``--look-s`` at each, and the map is fed a frame
every ``1/--map-hz`` s on the way. A search ends at the first sighting (``sighting``: the
executor's rule) or when the poses run out.

Each policy is compared with the baseline, the executor's first policy (looking around at three
headings from every standing place 0.8 m apart), on the same cases; the executor's policy now
(``SearchPolicy()``) is marked: the share found, the median and mean simulated seconds to the sighting (over the cases
both found), and their ratio. Writes ``report.json`` and ``report.md`` to --out.

    python benchmarks/search.py [--things all] [--surfaces all] [--out benchmarks/results/search]
"""

from __future__ import annotations

import argparse
import json
import math
import platform
import statistics
import time
from dataclasses import asdict
from pathlib import Path
from typing import Any

#: the policies compared, by name; the first is the baseline (the executor's first policy:
#: looking around at three headings from every place 0.8 m apart); the executor's own now is
#: SearchPolicy() (marked in the report)
POLICIES: dict[str, dict[str, Any]] = {
    "look around (baseline)": {"headings_rad": (0.0, 1.0, -1.0), "covered_m": 0.8},
    "front only": {"headings_rad": (0.0,), "covered_m": 0.8},
    "full circle": {"headings_rad": (0.0, 1.0, -1.0, 2.0, -2.0, math.pi), "covered_m": 0.8},
    "look around, every place": {"headings_rad": (0.0, 1.0, -1.0), "covered_m": 0.0},
    "narrow turns": {"headings_rad": (0.0, 0.5, -0.5), "covered_m": 0.8},
    "front only + places 1.5 m apart": {"headings_rad": (0.0,), "covered_m": 1.5},
    "look around + places 1.5 m apart": {"headings_rad": (0.0, 1.0, -1.0), "covered_m": 1.5},
    "narrow turns + places 1.5 m apart": {"headings_rad": (0.0, 0.5, -0.5), "covered_m": 1.5},
}
BASELINE = next(iter(POLICIES))
SURFACES = ("dining table", "kitchen counter", "coffee table", "bookshelf", "couch")
DT_S = 0.1


def _home(size: tuple[int, int]) -> tuple[Any, Any]:
    from perception.objects.detectors import GroundTruthBoxes
    from perception.objects.labels import SemanticTable
    from perception.objects.segmentation import DetectorBoxes
    from perception.semantic_map import MapPipeline, SemanticMap
    from perception.semantic_map.sim_eval import run_tour
    from robot_io.sim import SimBackend

    sim = SimBackend(realtime=False, image_size=size, goto_linear_mps=0.4, goto_angular_radps=1.0)
    pipeline = MapPipeline(DetectorBoxes(GroundTruthBoxes(), SemanticTable.load()), SemanticMap())
    run_tour(sim, pipeline)
    return sim, pipeline


def _carry(sim: Any, thing: str, onto: str) -> bool:
    """Carry `thing` onto the furniture `onto` with the simulator's pick and place, the base
    put by it (from the standing places nearest first, or 0.6 m from it); False where no free
    spot is found there."""
    from perception.semantic_map import standing_places
    from robot_io.messages import Pose2D

    obj = next(o for o in sim.objects() if o.name == thing)
    places = standing_places(sim.floor_plan)
    start = sim.pose
    for _, x, y, yaw in sorted(places, key=lambda p: math.dist((p[1], p[2]), (obj.x_m, obj.y_m)))[:2]:
        sim.set_pose(Pose2D(x_m=x, y_m=y, yaw_rad=yaw))
        if sim.pick(thing):
            break
    else:
        _, x, y, _ = min(places, key=lambda p: math.dist((p[1], p[2]), (obj.x_m, obj.y_m)))
        d = math.dist((x, y), (obj.x_m, obj.y_m))
        f = 0.6 / d if d > 0.6 else 1.0
        sim.set_pose(Pose2D(x_m=obj.x_m + (x - obj.x_m) * f, y_m=obj.y_m + (y - obj.y_m) * f, yaw_rad=0.0))
        if not sim.pick(thing):
            sim.set_pose(start)
            return False
    box = next(b for b in sim.floor_plan.furniture if b.name == onto)
    for _, x, y, yaw in sorted(places, key=lambda p: math.dist((p[1], p[2]), box.center_m[:2])):
        sim.set_pose(Pose2D(x_m=x, y_m=y, yaw_rad=yaw))
        if sim.place(on=onto):
            return True
    sim.place(on=None) or sim.set_pose(start)
    return False


def _search(
    thing: str,
    onto: str,
    policy: Any,
    *,
    size: tuple[int, int],
    look_s: float,
    map_hz: float,
    timeout_s: float,
) -> dict[str, Any]:
    """One search (``skipped``, why, where the case cannot be set up)."""
    from perception.semantic_map import search_looks, sighting, standing_places
    from robot_io.messages import GoTo, Pose2D

    sim, pipeline = _home(size)
    obj = next((o for o in sim.objects() if o.name == thing), None)
    if obj is None:
        return {"thing": thing, "onto": onto, "skipped": "no such thing"}
    if onto not in {b.name for b in sim.floor_plan.furniture}:
        return {"thing": thing, "onto": onto, "skipped": "no such surface"}
    if obj.on == onto:
        return {"thing": thing, "onto": onto, "skipped": "it is there already"}
    cls = obj.semantic_class
    known = [o for o in pipeline.map.where_is(cls) if math.dist(o.position_m[:2], (obj.x_m, obj.y_m)) < 0.3]
    if not known:
        return {"thing": thing, "onto": onto, "skipped": "the tour did not map it"}
    old = known[0].position_m[:2]
    if not _carry(sim, thing, onto):
        return {"thing": thing, "onto": onto, "skipped": "the simulator found no free spot for it there"}
    truth = next(o for o in sim.objects() if o.name == thing)
    places = standing_places(sim.floor_plan)
    _, px, py, _ = min(places, key=lambda p: math.dist((p[1], p[2]), old))
    sim.set_pose(Pose2D(x_m=px, y_m=py, yaw_rad=math.atan2(old[1] - py, old[0] - px)))
    seen_before = {o.id: o.n_seen for o in pipeline.map.where_is(cls)}
    tried = [old]
    looks = search_looks(pipeline.map, cls, robot_xy=(px, py), places=places, tried=tried, policy=policy)
    t, next_frame, driven = 0.0, 0.0, 0.0
    last = (px, py)
    found = None

    def tick() -> None:
        nonlocal t, next_frame, driven, last, found
        sim.step(DT_S)
        t += DT_S
        pose = sim.pose
        driven += math.dist(last, (pose.x_m, pose.y_m))
        last = (pose.x_m, pose.y_m)
        if t >= next_frame:
            next_frame += 1.0 / map_hz
            pipeline.process(sim.render_rgbd())
            found = sighting(pipeline.map, cls, seen_before=seen_before, tried=tried)

    for _ in range(int(1.0 / DT_S)):  # at the spot, finding it gone: the map sees it is not there
        tick()
    found = None
    seen_before = {o.id: o.n_seen for o in pipeline.map.where_is(cls)}

    def drive(x: float, y: float, yaw: float) -> None:
        sim.send(GoTo(x_m=x, y_m=y, yaw_rad=yaw))
        while sim.goal_status == "active" and found is None and t < timeout_s:
            tick()

    wrong, right = 0, False
    for look in looks:
        drive(look.x_m, look.y_m, look.yaw_rad)
        waited = 0.0
        while waited < look_s and found is None and t < timeout_s:
            tick()
            waited += DT_S
        while found is not None and t < timeout_s:  # as the executor: to it, and on if it is not the thing
            if math.dist(found.position_m[:2], (truth.x_m, truth.y_m)) < 0.3:
                right = True
                break
            wrong += 1
            spot = (found.position_m[0], found.position_m[1])
            tried.append(spot)
            found = None
            _, sx, sy, syaw = min(places, key=lambda p: math.dist((p[1], p[2]), spot))
            drive(sx, sy, syaw)
        if right or t >= timeout_s:
            break
    return {
        "thing": thing,
        "onto": onto,
        "found": right,
        "wrong_sightings": wrong,
        "seconds": round(t, 1) if right else None,
        "driven_m": round(driven, 2),
        "looks": len(looks),
    }


def main() -> None:
    from perception.semantic_map import SearchPolicy
    from robot_io.sim import SimBackend

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--things", default="all", help="comma-separated names of the home's things, or all")
    ap.add_argument(
        "--surfaces",
        default="all",
        help=f"comma-separated furniture to carry them to ({', '.join(SURFACES)})",
    )
    ap.add_argument("--policies", default="all", help=f"comma-separated: {', '.join(POLICIES)}")
    ap.add_argument("--size", default="160x120", help="camera image size, WxH")
    ap.add_argument("--look-s", type=float, default=1.2, help="seconds looked at each heading")
    ap.add_argument("--map-hz", type=float, default=4.0, help="frames the map takes per simulated second")
    ap.add_argument("--timeout-s", type=float, default=300.0, help="longest search, simulated seconds")
    ap.add_argument("--out", type=Path, default=Path("benchmarks/results/search"))
    args = ap.parse_args()
    w, h = (int(v) for v in args.size.split("x"))
    things = (
        [o.name for o in SimBackend(realtime=False).objects()]
        if args.things == "all"
        else args.things.split(",")
    )
    surfaces = list(SURFACES) if args.surfaces == "all" else args.surfaces.split(",")
    names = list(POLICIES) if args.policies == "all" else [BASELINE, *args.policies.split(",")]
    names = list(dict.fromkeys(names))
    t0 = time.perf_counter()
    runs: dict[str, list[dict[str, Any]]] = {}
    skipped: list[dict[str, Any]] = []
    for name in names:
        policy = SearchPolicy(**POLICIES[name])
        runs[name] = []
        for thing in things:
            for onto in surfaces:
                r = _search(thing, onto, policy, size=(w, h), look_s=args.look_s, map_hz=args.map_hz,
                            timeout_s=args.timeout_s)  # fmt: skip
                if "skipped" in r:
                    if name == names[0]:
                        skipped.append(r)
                    continue
                runs[name].append(r)
                print(
                    f"{name:<20} {thing:>15} -> {onto:<16} {r['seconds'] if r['found'] else 'not found'}",
                    flush=True,
                )
    base = {(r["thing"], r["onto"]): r for r in runs[BASELINE]}
    rows = []
    for name in names:
        cases = runs[name]
        both = [
            (r, base[(r["thing"], r["onto"])])
            for r in cases
            if r["found"] and base[(r["thing"], r["onto"])]["found"]
        ]
        mean = statistics.mean(r["seconds"] for r, _ in both) if both else None
        base_mean = statistics.mean(b["seconds"] for _, b in both) if both else None
        rows.append({
            "policy": name,
            "settings": asdict(SearchPolicy(**POLICIES[name])),
            "executor": SearchPolicy(**POLICIES[name]) == SearchPolicy(),
            "cases": len(cases),
            "found": sum(r["found"] for r in cases),
            "wrong_sightings": sum(r["wrong_sightings"] for r in cases),
            "median_s": statistics.median(r["seconds"] for r in cases if r["found"]) if any(r["found"] for r in cases) else None,
            "mean_s_both_found": None if mean is None else round(mean, 1),
            "ratio_to_baseline": None if mean is None or not base_mean else round(mean / base_mean, 3),
            "mean_driven_m": round(statistics.mean(r["driven_m"] for r in cases), 1) if cases else None,
        })  # fmt: skip
    report = {
        "benchmark": "search",
        "machine": {"python": platform.python_version(), "cpu": platform.processor() or platform.machine()},
        "settings": {
            "size": args.size,
            "look_s": args.look_s,
            "map_hz": args.map_hz,
            "timeout_s": args.timeout_s,
            "robot": "0.4 m/s, 1 rad/s (the simulator's defaults)",
        },
        "wall_s": round(time.perf_counter() - t0, 1),
        "policies": rows,
        "skipped": skipped,
        "runs": runs,
    }
    args.out.mkdir(parents=True, exist_ok=True)
    (args.out / "report.json").write_text(json.dumps(report, indent=1) + "\n")
    lines = [
        "# Searching for a moved thing (simulated seconds from finding it gone to the sighting)",
        "",
        f"{len(base)} cases (thing, surface; {len(skipped)} more could not be set up: see report.json); camera {args.size}, map {args.map_hz:g} Hz, {args.look_s:g} s per heading, "
        "robot 0.4 m/s and 1 rad/s. Ratio: the policy's mean time over the cases it and the baseline both found, "
        "over the baseline's on those cases.",
        "",
        "| policy | found | wrong sightings | median s | mean s (both found) | ratio to baseline | mean driven m |",
        "|---|---|---|---|---|---|---|",
    ]
    mark = " (the executor's)"
    for r in rows:
        lines.append(
            f"| {r['policy']}{mark if r['executor'] else ''} | {r['found']}/{r['cases']} | {r['wrong_sightings']} | {r['median_s']} | "
            f"{r['mean_s_both_found']} | {r['ratio_to_baseline']} | {r['mean_driven_m']} |"
        )
    (args.out / "report.md").write_text("\n".join(lines) + "\n")
    print("\n".join(lines))


if __name__ == "__main__":
    main()
