"""The console's answer to dialogue's WorldModel: entities from the map the robot knows.

Entities come from the backend's floor plan (places, areas, furniture, the devices it can
switch), from what the robot knows of the objects, from features that know things (people),
and the user ("me").

What the robot knows of the objects (``knowledge``) is either

- ``"truth"``: the backend's object list (the simulated home's ground truth: every object,
  where it is now, by its own name, "the coffee mug"), or
- ``"map"``: the semantic map the robot builds from its camera (issue 5): the objects it has
  seen, where it saw them last, by their class ("the mug"), each as probable as the map holds
  it. An object moved since is still where the map has it, until the robot looks again; the
  task executor then searches for it (:mod:`perception.semantic_map.search`).

``"auto"`` (the default) is the map where the console builds one (``hri run --map``), else the
truth.
"""

from __future__ import annotations

import colorsys
import math
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from functools import lru_cache
from types import MappingProxyType
from typing import TYPE_CHECKING, Literal

from dialogue.grounding import Entity
from dialogue.manager import BASIC_COLOURS
from robot_io.backend import RobotBackend
from robot_io.world import Box, FloorPlan, Place

if TYPE_CHECKING:
    from perception.objects.labels import SemanticTable
    from perception.semantic_map import MapObject, SemanticMap

USER = Entity(id="person:user", type="person", lexical_references=("me", "myself", "i", "us"))

EntitySource = Callable[[], Sequence[Entity]]
Knowledge = Literal["auto", "truth", "map"]
KNOWLEDGE = ("auto", "truth", "map")
#: Map objects less probable than this are not known (the map's own floor for an answer)
MAP_MIN_PROBABILITY = 0.3
#: The id prefix of an object the semantic map holds, as an entity: "object:map-12"
MAP_OBJECT = "object:map-"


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

    def __init__(
        self,
        backend: RobotBackend,
        *,
        sources: Sequence[EntitySource] = (),
        semantic_map: Callable[[], SemanticMap | None] | None = None,
        knowledge: Knowledge = "auto",
    ) -> None:
        """`sources`: features' entities; `semantic_map`: the console's semantic map, if it
        builds one (asked each time: the feature may start later); `knowledge`: see the module
        docstring."""
        if knowledge not in KNOWLEDGE:
            raise ValueError(f"knowledge must be one of {', '.join(KNOWLEDGE)}, got {knowledge!r}")
        self._backend = backend
        self._sources = list(sources)
        self._semantic_map = semantic_map or (lambda: None)
        self.knowledge: Knowledge = knowledge
        self.user_place: Place | None = None  # where "me" is; set when a command arrives

    @property
    def semantic_map(self) -> SemanticMap | None:
        return self._semantic_map()

    @property
    def objects_from(self) -> Literal["truth", "map"]:
        """Where the objects known come from now: "map" or "truth" (see the module docstring)."""
        if self.knowledge == "auto":
            return "map" if self.semantic_map is not None else "truth"
        return self.knowledge

    def map_object(self, entity: Entity) -> MapObject | None:
        """The semantic map's object an entity stands for (None for any other entity)."""
        semantic_map = self.semantic_map
        if semantic_map is None or not entity.id.startswith(MAP_OBJECT):
            return None
        return semantic_map.get(int(entity.id.removeprefix(MAP_OBJECT)))

    def map_classes(self) -> tuple[str, ...]:
        """The classes the semantic map names objects by (the shipped semantic table's)."""
        return _map_classes()

    def seen_ago_s(self, entity: Entity) -> float | None:
        """How long before the map's newest frame it last saw the map object `entity` (None for
        any other entity, or a map that has taken no frame since it was opened)."""
        obj = self.map_object(entity)
        semantic_map = self.semantic_map
        if obj is None or semantic_map is None or semantic_map.last_frame_s is None:
            return None
        return max(0.0, semantic_map.last_frame_s - obj.last_seen_s)

    def pick_target(self, entity: Entity) -> str:
        """What a PickUp names to grasp the object `entity`: the backend's own id for an object
        of its list, the class for one of the map (the robot grasps the one within reach)."""
        if entity.id.startswith(MAP_OBJECT):
            return entity.type
        return entity.id.removeprefix("object:")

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
        from_map = self.objects_from == "map"
        objects = getattr(self._backend, "objects", None)
        if from_map:
            out.extend(self._map_entities())
        elif callable(objects):
            for obj in objects():
                if getattr(obj, "held", False):
                    continue
                refs: tuple[str, ...] = (obj.name, obj.semantic_class)
                colour = _object_colour(obj)
                if colour is not None:  # "the yellow bottle": the mustard bottle, not the water bottle
                    refs += (f"{colour} {obj.semantic_class}",)
                out.append(Entity(f"object:{obj.id}", obj.semantic_class, refs, (obj.x_m, obj.y_m, obj.z_m)))
        for source in self._sources:
            # the map's objects are known as objects already (from_map), or not at all
            out.extend(e for e in source() if not e.id.startswith("map:") or not from_map)
        return out

    def _map_entities(self) -> list[Entity]:
        semantic_map = self.semantic_map
        if semantic_map is None:
            return []
        # by its class, and the recogniser's labels that name kinds of it ("coffee mug")
        return [
            Entity(f"{MAP_OBJECT}{o.id}", o.semantic_class, _map_names(o.semantic_class), o.position_m)
            for o in semantic_map.objects(min_probability=MAP_MIN_PROBABILITY)
        ]

    def colour_of(self, entity: Entity) -> str | None:
        """The basic colour term of an object the backend knows the colour of ("red" for the
        simulated coffee mug), else None."""
        objects = getattr(self._backend, "objects", None)
        if not callable(objects) or not entity.id.startswith("object:"):
            return None
        # a map object ("object:map-3") is none of the backend's: the map keeps no colours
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


@lru_cache(maxsize=1)
def _semantic_table() -> SemanticTable:
    from perception.objects.labels import SemanticTable

    return SemanticTable.load()


def _map_classes() -> tuple[str, ...]:
    return _semantic_table().classes


@lru_cache(maxsize=64)
def _map_names(semantic_class: str) -> tuple[str, ...]:
    table = _semantic_table()
    kinds = table.kinds(semantic_class) if semantic_class in table.classes else ()
    return (semantic_class, *kinds)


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
