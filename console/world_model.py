"""The console's answer to dialogue's WorldModel: entities from the map the robot knows.

Entities come from the backend's floor plan (places, areas, furniture, the devices it can
switch), from the backend's object list where it has one (the simulated home's ground truth stands in for a semantic
map), from features that know objects (the semantic map, people), and the user ("me").
"""

from __future__ import annotations

import colorsys
import math
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from functools import lru_cache
from types import MappingProxyType

from dialogue.grounding import Entity
from dialogue.manager import BASIC_COLOURS
from robot_io.backend import RobotBackend
from robot_io.world import Box, FloorPlan, Place

USER = Entity(id="person:user", type="person", lexical_references=("me", "myself", "i", "us"))

EntitySource = Callable[[], Sequence[Entity]]


@dataclass(frozen=True)
class Location:
    """Where an entity is, in words and as a standing place for the robot."""

    area: str | None
    near: str | None
    place: Place | None
    relation: str = "on"
    """How the entity is to what it is near: "on" the table, "next to" the couch."""


class ConsoleWorldModel:
    """Implements :class:`dialogue.grounding.WorldModel` for the running console."""

    def __init__(self, backend: RobotBackend, *, sources: Sequence[EntitySource] = ()) -> None:
        self._backend = backend
        self._sources = list(sources)
        self.user_place: Place | None = None  # where "me" is; set when a command arrives

    @property
    def floor_plan(self) -> FloorPlan | None:
        return self._backend.floor_plan

    def entities(self) -> Sequence[Entity]:
        out: list[Entity] = [USER]
        plan = self.floor_plan
        if plan is not None:
            aliases = _place_aliases(plan)
            for place in plan.places:
                if place.name in aliases:
                    continue  # "table" where the dining table's place is: a name of the dining table
                names = (place.name, *(a for a, of in aliases.items() if of == place.name))
                out.append(Entity(f"place:{place.name}", "place", names, (place.x_m, place.y_m, 0.0)))
            for area in plan.areas:
                cx = sum(p[0] for p in area.polygon_m) / len(area.polygon_m)
                cy = sum(p[1] for p in area.polygon_m) / len(area.polygon_m)
                # named as the replies name it too: "the kitchen area" (area_phrase)
                names = (area.name,) if area.name.endswith("room") else (area.name, f"{area.name} area")
                out.append(Entity(f"area:{area.name}", "room", names, (cx, cy, 0.0)))
            for box in plan.furniture:
                names = (box.name, *(a for a, of in aliases.items() if of == box.name))
                out.append(Entity(f"furniture:{box.name}", box.semantic_class, names, box.center_m))
            for device in plan.devices:
                out.append(
                    Entity(f"device:{device.name}", device.kind, device.references(), device.position_m)
                )
        objects = getattr(self._backend, "objects", None)
        if callable(objects):
            for obj in objects():
                if getattr(obj, "held", False):
                    continue
                refs: tuple[str, ...] = (obj.name, obj.semantic_class)
                colour = _object_colour(obj)
                if colour is not None:  # "the yellow bottle": the mustard bottle, not the water bottle
                    refs += (f"{colour} {obj.semantic_class}",)
                out.append(Entity(f"object:{obj.id}", obj.semantic_class, refs, (obj.x_m, obj.y_m, obj.z_m)))
        for source in self._sources:
            out.extend(source())
        return out

    def colour_of(self, entity: Entity) -> str | None:
        """The basic colour term of an object the backend knows the colour of ("red" for the
        simulated coffee mug), else None."""
        objects = getattr(self._backend, "objects", None)
        if not callable(objects) or not entity.id.startswith("object:"):
            return None
        return next((_object_colour(obj) for obj in objects() if f"object:{obj.id}" == entity.id), None)

    def device_on(self, entity: Entity) -> bool | None:
        """Whether the device `entity` is on now; None where the backend cannot tell."""
        devices = getattr(self._backend, "devices", None)
        if not callable(devices) or not entity.id.startswith("device:"):
            return None
        name = entity.id.removeprefix("device:")
        return next((d.on for d in devices() if d.name == name), None)

    def where_is(self, name: str) -> Entity | None:
        from dialogue.grounding import ground_element

        grounding = ground_element("Theme", name, self.entities())
        return grounding.entity

    def who_is(self, track_id: int) -> str | None:
        return None

    def locate(self, entity: Entity) -> Location:
        """The area and nearest furniture of an entity, and the place to stand to reach it."""
        plan = self.floor_plan
        if entity.id == USER.id:
            return Location(area=None, near=None, place=self.user_place)
        if plan is None or entity.position_m is None:
            return Location(area=None, near=None, place=None)
        x, y = entity.position_m[0], entity.position_m[1]
        if entity.id.startswith("place:"):
            place = plan.place(entity.id.removeprefix("place:"))
            return Location(area=plan.area_at(x, y), near=None, place=place)
        if entity.id.startswith("area:"):
            area = entity.id.removeprefix("area:")
            return Location(area=area, near=None, place=plan.place(area) or _nearest_place(plan, x, y))
        device = plan.device(entity.id.removeprefix("device:")) if entity.id.startswith("device:") else None
        if device is not None:  # a lamp stands next to furniture; a light is on the ceiling
            if device.kind == "light":
                return Location(area=plan.area_at(x, y), near="ceiling", place=device.switch_place)
            near = _nearest_furniture(plan.furniture, x, y)
            return Location(area=plan.area_at(x, y), near=near, place=device.switch_place, relation="next to")
        near = None
        if not entity.id.startswith("furniture:"):
            near = _resting_on(plan.furniture, entity.position_m) or _nearest_furniture(plan.furniture, x, y)
        return Location(area=plan.area_at(x, y), near=near, place=_nearest_place(plan, x, y))

    def describe_location(self, entity: Entity) -> str:
        """ "on the dining table, in the dining area" """
        loc = self.locate(entity)
        parts = []
        if loc.near:
            parts.append(f"{loc.relation} the {loc.near}")
        if loc.area:
            parts.append(f"in {area_phrase(loc.area)}")
        return ", ".join(parts) if parts else "somewhere I cannot describe"


#: The basic colour terms :func:`colour_name` gives ("gray" is read as "grey").
COLOUR_TERMS = BASIC_COLOURS


def colour_name(rgb: Sequence[int]) -> str:
    """The basic colour term people would use for an 8-bit RGB colour: by lightness where it is
    greyish, else by hue ("red" for (190, 35, 35), "grey" for (190, 190, 195))."""
    h, s, v = colorsys.rgb_to_hsv(*(min(max(c, 0), 255) / 255 for c in rgb[:3]))
    if v < 0.25:
        return "black"
    if s < 0.2:
        return "white" if v > 0.8 else ("grey" if v > 0.35 else "black")
    hue = h * 360
    if hue < 15 or hue >= 330:
        return "pink" if s < 0.5 and v > 0.7 else "red"
    if hue < 40:
        return "brown" if v < 0.6 else "orange"
    if hue < 70:
        return "yellow"
    if hue < 165:
        return "green"
    if hue < 255:
        return "blue"
    if hue < 315:
        return "purple"
    return "pink"


def _object_colour(obj: object) -> str | None:
    """The colour term of a backend object with a coloured bounding box, else None."""
    box = getattr(obj, "box", None)
    return None if box is None else colour_name(box.color_rgb)


def area_phrase(area: str) -> str:
    """How a reply names an area: "the kitchen area", "the living room"."""
    return f"the {area}" + ("" if area.endswith("room") else " area")


def _nearest_furniture(furniture: Sequence[Box], x: float, y: float, *, within_m: float = 1.5) -> str | None:
    """The piece of furniture whose centre is nearest to (x, y), if within `within_m`."""
    box = min(furniture, key=lambda b: math.hypot(b.center_m[0] - x, b.center_m[1] - y), default=None)
    if box is None or math.hypot(box.center_m[0] - x, box.center_m[1] - y) >= within_m:
        return None
    return box.name


def _resting_on(furniture: Sequence[Box], position_m: Sequence[float]) -> str | None:
    """The furniture a thing at `position_m` rests on: the highest top under it (the thing within
    5 cm of the footprint, its height from 5 cm below that top to 30 cm above it: a base or a
    centre), or None. "on the kitchen counter", not on the coffee machine standing next to it."""
    if len(position_m) < 3:
        return None
    x, y, z = position_m[0], position_m[1], position_m[2]
    best: tuple[float, str] | None = None
    for box in furniture:
        top = box.top_m
        if (
            box.footprint_contains(x, y, 0.05)
            and top - 0.05 <= z <= top + 0.3
            and (best is None or top > best[0])
        ):
            best = (top, box.name)
    return None if best is None else best[1]


@lru_cache(maxsize=8)
def _place_aliases(plan: FloorPlan) -> Mapping[str, str]:
    """Standing places that are another name of a piece of furniture: a place at the very pose
    of the place named after the furniture ("table" where "dining table" stands, in the
    simulated home: there "the table" is the dining table) -> that furniture's name. Computed
    once per floor plan (it is asked for each entity located)."""
    furniture = {b.name for b in plan.furniture}
    own = {p.name: p for p in plan.places if p.name in furniture}
    aliases: dict[str, str] = {}
    for place in plan.places:
        if place.name in own:
            continue
        for name, of in own.items():
            if (
                math.hypot(place.x_m - of.x_m, place.y_m - of.y_m) < 0.01
                and abs(math.remainder(place.yaw_rad - of.yaw_rad, math.tau)) < 0.01
            ):
                aliases[place.name] = name
                break
    return MappingProxyType(aliases)


def _nearest_place(plan: FloorPlan, x: float, y: float) -> Place | None:
    """The standing place nearest to (x, y), ignoring the areas' centre places."""
    areas = {a.name for a in plan.areas}
    aliases = _place_aliases(plan)
    candidates = [
        p for p in plan.places if p.name not in areas and p.name != "door" and p.name not in aliases
    ]
    candidates = candidates or list(plan.places)
    return min(candidates, key=lambda p: math.hypot(p.x_m - x, p.y_m - y), default=None)
