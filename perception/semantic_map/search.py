"""Searching the map: passive (`where is X?`) and active (where to look, in which order)."""

from __future__ import annotations

import math
from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass

from .lifelong import SemanticMap
from .types import MapObject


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


@dataclass(frozen=True)
class SearchPolicy:
    """How a robot looks for a thing: from how many standing places at most, at which headings
    from each (offsets from the place's own yaw, about a camera's field of view apart), which
    exploration places it skips as looked at already (one this near a place it looked around
    from), and how near a spot already tried a candidate is taken for the thing that was not
    there.

    The default looks only ahead from each place (a standing place faces the furniture things
    stand on) and skips places within 1.5 m of one looked from: on the simulated home it finds
    a moved thing in half the time of looking around at three headings from every place 0.8 m
    apart, and finds every one (``benchmarks/search.py``: 35 cases, 18.6 s against 38.5 s)."""

    max_viewpoints: int = 12
    headings_rad: tuple[float, ...] = (0.0,)
    covered_m: float = 1.5
    tried_m: float = 0.3

    def __post_init__(self) -> None:
        if self.max_viewpoints < 1 or not self.headings_rad:
            raise ValueError("a search policy needs at least one viewpoint and one heading")


@dataclass(frozen=True)
class Look:
    """One pose to look from during a search (world frame), and the viewpoint it belongs to."""

    x_m: float
    y_m: float
    yaw_rad: float
    viewpoint: Viewpoint


def search_looks(
    semantic_map: SemanticMap,
    semantic_class: str,
    *,
    robot_xy: tuple[float, float],
    places: Sequence[tuple[str, float, float, float]],
    tried: Iterable[tuple[float, float]] = (),
    policy: SearchPolicy | None = None,
) -> list[Look]:
    """The poses to look for `semantic_class` from, in order: the map's candidates first (not
    those at a spot in `tried`, where the thing was not: their viewpoints count as looked
    around from), then exploration of the `places` (:func:`plan_active_search`), each viewpoint
    at every heading of the `policy`."""
    policy = policy or SearchPolicy()
    tried = list(tried)
    looks: list[Look] = []
    visited: list[tuple[float, float]] = []
    for vp in plan_active_search(semantic_map, semantic_class, robot_xy=robot_xy, places=places):
        if vp.target_m is not None and any(math.dist(vp.target_m, t) < policy.tried_m for t in tried):
            visited.append((vp.x_m, vp.y_m))  # the candidate that was not there: seen from here
            continue
        if vp.target_m is None and any(math.dist((vp.x_m, vp.y_m), v) < policy.covered_m for v in visited):
            continue  # looked around from next to it already
        if len(looks) == policy.max_viewpoints * len(policy.headings_rad):
            break
        visited.append((vp.x_m, vp.y_m))
        looks += [
            Look(vp.x_m, vp.y_m, math.remainder(vp.yaw_rad + turn, math.tau), vp)
            for turn in policy.headings_rad
        ]
    return looks


def standing_places(
    plan: object, *, skip: Sequence[str] = ("door",)
) -> list[tuple[str, float, float, float]]:
    """A floor plan's standing places to look from, each pose once ("table" stands where the
    dining table's place does), those named in `skip` left out: (name, x_m, y_m, yaw_rad)."""
    out, poses = [], set()
    for p in getattr(plan, "places", ()):
        key = (round(p.x_m, 2), round(p.y_m, 2))
        if p.name not in skip and key not in poses:
            poses.add(key)
            out.append((p.name, p.x_m, p.y_m, p.yaw_rad))
    return out


def sighting(
    semantic_map: SemanticMap,
    semantic_class: str,
    *,
    seen_before: dict[int, int],
    tried: Sequence[tuple[float, float]] = (),
    min_probability: float = 0.5,
    tried_m: float = 0.3,
) -> MapObject | None:
    """An object of `semantic_class` the map saw since a search began (new, or seen more often
    than `seen_before`: object id -> ``n_seen`` then) and holds at `min_probability` or more, not
    within `tried_m` of a spot already tried; None while there is none."""
    for obj in semantic_map.where_is(semantic_class):
        if (
            obj.probability >= min_probability
            and obj.n_seen > seen_before.get(obj.id, 0)
            and all(math.dist(obj.position_m[:2], t) >= tried_m for t in tried)
        ):
            return obj
    return None
