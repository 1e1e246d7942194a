"""Searching the map: passive (`where is X?`) and active (where to look, in which order)."""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass

from .lifelong import SemanticMap


@dataclass(frozen=True)
class Location:
    """A ranked answer: where, how probable, and (if known) in which area."""

    object_id: int
    semantic_class: str
    position_m: tuple[float, float, float]
    probability: float
    last_seen_s: float
    area: str | None = None


@dataclass(frozen=True)
class Viewpoint:
    """A base pose to look from (world frame) and why: a map candidate or exploration."""

    name: str
    x_m: float
    y_m: float
    yaw_rad: float
    reason: str  # "candidate <id> p=..." or "explore"
    target_m: tuple[float, float] | None = None


def where_is(
    semantic_map: SemanticMap,
    semantic_class: str,
    *,
    area_of: Callable[[float, float], str | None] | None = None,
) -> list[Location]:
    """Passive search: ranked candidate locations of ``semantic_class`` (empty = unknown)."""
    return [
        Location(
            o.id,
            o.semantic_class,
            o.position_m,
            o.probability,
            o.last_seen_s,
            area_of(o.position_m[0], o.position_m[1]) if area_of else None,
        )
        for o in semantic_map.where_is(semantic_class)
    ]


def plan_active_search(
    semantic_map: SemanticMap,
    semantic_class: str,
    *,
    robot_xy: tuple[float, float],
    places: Sequence[tuple[str, float, float, float]],
    standoff_m: float = 1.0,
    travel_cost_per_m: float = 0.05,
) -> list[Viewpoint]:
    """Active search plan: first the class's candidates by probability minus a small travel
    cost (each seen from the named place nearest to the spot, facing it), then every other
    place (name, x, y, yaw) as exploration, nearest-neighbour ordered."""
    plan: list[Viewpoint] = []
    pos = robot_xy
    used: set[str] = set()
    cands = list(semantic_map.where_is(semantic_class))
    while cands:
        best = max(cands, key=lambda o: o.probability - travel_cost_per_m * math.dist(pos, o.position_m[:2]))
        cands.remove(best)
        tx, ty = best.position_m[0], best.position_m[1]
        if places:
            name, px, py, _ = min(places, key=lambda p: abs(math.dist((p[1], p[2]), (tx, ty)) - standoff_m))
        else:
            name, px, py = f"near {best.id}", tx - standoff_m, ty
        yaw = math.atan2(ty - py, tx - px)
        plan.append(Viewpoint(name, px, py, yaw, f"candidate {best.id} p={best.probability:.2f}", (tx, ty)))
        used.add(name)
        pos = (px, py)
    rest = [p for p in places if p[0] not in used]
    while rest:
        nxt = min(rest, key=lambda p: math.dist(pos, (p[1], p[2])))
        rest.remove(nxt)
        plan.append(Viewpoint(nxt[0], nxt[1], nxt[2], nxt[3], "explore"))
        pos = (nxt[1], nxt[2])
    return plan
