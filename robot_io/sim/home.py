"""The thesis testbed: one 5.95 x 5.65 m room with a dining area, a kitchen and a living room.

World frame: origin at the south-west corner, x east along the 5.95 m wall, y north along the
5.65 m wall, z up, metres. The inner faces of the walls are the planes x = 0, x = 5.95,
y = 0 and y = 5.65. The door is an opening in the south wall (y = 0) for x in [2.7, 3.6];
outside it a short hallway (rendered only) keeps the view through the door plausible.

Layout (north up)::

    +------------------+---------------------------+  y = 5.65
    | counter: sink, coffee machine |   chairs     |
    |  kitchen         |   dining table            |
    +------------------+---------------------------+  y = 3.0
    | couch  coffee table                bookshelf |
    |  living room                                 |
    +---------------[ door ]-----------------------+  y = 0
   x = 0                                         x = 5.95
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from ..world import Area, Box, Device, FloorPlan, Place
from .meshes import TriMesh, box

ROOM_X_M = 5.95
ROOM_Y_M = 5.65
WALL_HEIGHT_M = 2.5
WALL_THICKNESS_M = 0.1
DOOR_X_M = (2.7, 3.6)
DOOR_HEIGHT_M = 2.1
HALLWAY_DEPTH_M = 2.0

WALLS: tuple[tuple[tuple[float, float], tuple[float, float]], ...] = (
    ((0.0, 0.0), (DOOR_X_M[0], 0.0)),
    ((DOOR_X_M[1], 0.0), (ROOM_X_M, 0.0)),
    ((ROOM_X_M, 0.0), (ROOM_X_M, ROOM_Y_M)),
    ((ROOM_X_M, ROOM_Y_M), (0.0, ROOM_Y_M)),
    ((0.0, ROOM_Y_M), (0.0, 0.0)),
)

AREAS = (
    Area(name="kitchen", polygon_m=((0.0, 3.0), (2.6, 3.0), (2.6, ROOM_Y_M), (0.0, ROOM_Y_M))),
    Area(name="dining", polygon_m=((2.6, 3.0), (ROOM_X_M, 3.0), (ROOM_X_M, ROOM_Y_M), (2.6, ROOM_Y_M))),
    Area(name="living room", polygon_m=((0.0, 0.0), (ROOM_X_M, 0.0), (ROOM_X_M, 3.0), (0.0, 3.0))),
)

_WOOD = (150, 105, 65)
_HALF_PI = math.pi / 2

# Furniture footprints are what the robot collides with; ``kind`` selects how it is drawn.
FURNITURE: tuple[tuple[Box, str], ...] = (
    (Box(name="dining table", semantic_class="table", center_m=(4.3, 4.4, 0.375), size_m=(1.6, 0.9, 0.75), color_rgb=_WOOD), "table"),
    (Box(name="chair 1", semantic_class="chair", center_m=(3.9, 5.15, 0.45), size_m=(0.45, 0.45, 0.9), yaw_rad=-_HALF_PI, color_rgb=(120, 80, 50)), "chair"),
    (Box(name="chair 2", semantic_class="chair", center_m=(4.7, 5.15, 0.45), size_m=(0.45, 0.45, 0.9), yaw_rad=-_HALF_PI, color_rgb=(120, 80, 50)), "chair"),
    (Box(name="chair 3", semantic_class="chair", center_m=(3.2, 4.4, 0.45), size_m=(0.45, 0.45, 0.9), yaw_rad=0.0, color_rgb=(120, 80, 50)), "chair"),
    (Box(name="chair 4", semantic_class="chair", center_m=(5.4, 4.4, 0.45), size_m=(0.45, 0.45, 0.9), yaw_rad=math.pi, color_rgb=(120, 80, 50)), "chair"),
    (Box(name="kitchen counter", semantic_class="counter", center_m=(1.3, 5.35, 0.45), size_m=(2.4, 0.6, 0.9), color_rgb=(225, 222, 215)), "solid"),
    (Box(name="sink", semantic_class="sink", center_m=(0.8, 5.35, 0.905), size_m=(0.6, 0.45, 0.03), color_rgb=(150, 155, 160)), "sink"),
    (Box(name="coffee machine", semantic_class="coffee machine", center_m=(2.15, 5.45, 1.09), size_m=(0.25, 0.3, 0.38), color_rgb=(35, 35, 38)), "solid"),
    (Box(name="couch", semantic_class="couch", center_m=(0.45, 1.5, 0.4), size_m=(0.9, 2.0, 0.8), color_rgb=(70, 110, 90)), "couch"),
    (Box(name="coffee table", semantic_class="table", center_m=(1.9, 1.5, 0.225), size_m=(0.6, 1.0, 0.45), color_rgb=(110, 75, 45)), "table"),
    (Box(name="bookshelf", semantic_class="bookshelf", center_m=(5.77, 1.2, 0.9), size_m=(0.36, 1.0, 1.8), yaw_rad=math.pi, color_rgb=(170, 130, 90)), "shelf"),
)  # fmt: skip

# Where the robot stands to reach something, facing it (and a spot in each area).
PLACES = (
    Place(name="kitchen", x_m=1.5, y_m=4.0, yaw_rad=_HALF_PI),
    Place(name="dining", x_m=3.0, y_m=3.5, yaw_rad=0.0),
    Place(name="living room", x_m=3.5, y_m=1.8, yaw_rad=math.pi),
    Place(name="door", x_m=3.15, y_m=0.6, yaw_rad=-_HALF_PI),
    Place(name="table", x_m=4.3, y_m=3.4, yaw_rad=_HALF_PI),
    Place(name="dining table", x_m=4.3, y_m=3.4, yaw_rad=_HALF_PI),
    Place(name="kitchen counter", x_m=1.3, y_m=4.5, yaw_rad=_HALF_PI),
    Place(name="sink", x_m=0.8, y_m=4.5, yaw_rad=_HALF_PI),
    Place(name="coffee machine", x_m=2.1, y_m=4.5, yaw_rad=_HALF_PI),
    Place(name="couch", x_m=1.4, y_m=2.35, yaw_rad=math.pi),
    Place(name="coffee table", x_m=2.75, y_m=1.5, yaw_rad=math.pi),
    Place(name="bookshelf", x_m=5.0, y_m=1.2, yaw_rad=0.0),
)


# What the robot can switch: a floor lamp at the couch's north end (its switch on its pole)
# and a ceiling light over the kitchen and over the dining table (their switches on the walls
# beside the robot's places there). All start off.
DEVICES = (
    Device(name="lamp", kind="lamp", position_m=(0.25, 2.75, 1.45),
           switch_place=Place(name="lamp", x_m=1.05, y_m=2.9, yaw_rad=math.atan2(-0.15, -0.8)),
           names=("floor lamp", "reading lamp", "standing lamp")),
    Device(name="kitchen light", kind="light", position_m=(1.3, 4.3, 2.47),
           switch_place=Place(name="kitchen", x_m=1.5, y_m=4.0, yaw_rad=_HALF_PI),
           names=("kitchen lamp", "kitchen ceiling light")),
    Device(name="dining light", kind="light", position_m=(4.3, 4.4, 2.47),
           switch_place=Place(name="dining table", x_m=4.3, y_m=3.4, yaw_rad=_HALF_PI),
           names=("dining room light", "dining lamp")),
)  # fmt: skip
#: The lamp's footprint, which the robot and people go round.
LAMP_BASE_M = 0.3
_LAMP_SHADE_RGB = {False: (214, 206, 186), True: (255, 238, 170)}
_CEILING_LIGHT_RGB = {False: (205, 205, 200), True: (255, 246, 205)}

# Where the scripted people like to stand (kept off the robot's places).
PEOPLE_SPOTS: tuple[tuple[float, float], ...] = (
    (1.0, 3.6), (2.75, 4.2), (3.9, 2.5), (5.2, 2.3), (1.3, 0.45), (5.4, 3.3), (2.2, 2.9), (0.4, 3.4),
)  # fmt: skip


def floor_plan() -> FloorPlan:
    """The room as a :class:`robot_io.world.FloorPlan` (world frame, metres)."""
    return FloorPlan(
        walls=WALLS,
        wall_height_m=WALL_HEIGHT_M,
        areas=AREAS,
        furniture=tuple(b for b, _ in FURNITURE),
        places=PLACES,
        devices=DEVICES,
    )


def device_footprints() -> tuple[Box, ...]:
    """The devices that stand on the floor, as boxes to collide with (the lamp's base)."""
    return tuple(
        Box(name=d.name, semantic_class=d.kind, center_m=(d.position_m[0], d.position_m[1], 0.75),
            size_m=(LAMP_BASE_M, LAMP_BASE_M, 1.5))
        for d in DEVICES
        if d.kind == "lamp"
    )  # fmt: skip


def device_mesh(device: Device, on: bool) -> TriMesh:
    """A device as drawn: a floor lamp (base, pole, shade) or a ceiling light's panel, its
    shade or panel bright when it is on."""
    x, y, z = device.position_m
    if device.kind == "lamp":
        return TriMesh.concat([
            box((x, y, 0.015), (LAMP_BASE_M, LAMP_BASE_M, 0.03), (40, 40, 42)),
            box((x, y, (z - 0.12) / 2), (0.03, 0.03, z - 0.12), (60, 60, 62)),
            box((x, y, z), (0.36, 0.36, 0.26), _LAMP_SHADE_RGB[on]),
        ])  # fmt: skip
    return box((x, y, z), (0.45, 0.45, 0.04), _CEILING_LIGHT_RGB[on])


@dataclass(frozen=True)
class Surface:
    """A horizontal surface objects can stand on: a furniture's rectangle at height ``z_m``."""

    furniture: str
    z_m: float
    center_xy_m: tuple[float, float]
    size_xy_m: tuple[float, float]
    yaw_rad: float


def surfaces() -> tuple[Surface, ...]:
    """Every support surface: table tops, the counter, the couch seat, the shelf boards."""
    out: list[Surface] = []
    for b, kind in FURNITURE:
        cx, cy, _ = b.center_m
        sx, sy, sz = b.size_m
        top = b.center_m[2] + sz / 2
        if kind in ("table", "solid") and b.semantic_class != "coffee machine":
            out.append(Surface(b.name, top, (cx, cy), (sx - 0.06, sy - 0.06), b.yaw_rad))
        elif kind == "couch":
            out.append(Surface(b.name, 0.45, (cx + 0.1, cy), (sx - 0.4, sy - 0.4), b.yaw_rad))
        elif kind == "shelf":
            for z in _shelf_boards(b)[1:-1]:
                out.append(Surface(b.name, z + 0.01, (cx, cy), (sx - 0.08, sy - 0.08), b.yaw_rad))
    return tuple(out)


def _shelf_boards(b: Box) -> list[float]:
    """Heights of the board centres of a bookshelf, bottom to top."""
    return [0.02 + i * (b.size_m[2] - 0.04) / 4 for i in range(5)]


def _local(b: Box, dx: float, dy: float, z: float) -> tuple[float, float, float]:
    c, s = math.cos(b.yaw_rad), math.sin(b.yaw_rad)
    return (b.center_m[0] + c * dx - s * dy, b.center_m[1] + s * dx + c * dy, z)


def _furniture_mesh(b: Box, kind: str) -> list[TriMesh]:
    sx, sy, sz = b.size_m
    top = b.center_m[2] + sz / 2
    col, yaw = b.color_rgb, b.yaw_rad
    parts: list[TriMesh] = []
    if kind == "table":
        parts.append(box((b.center_m[0], b.center_m[1], top - 0.02), (sx, sy, 0.04), col, yaw_rad=yaw))
        for ix in (-1, 1):
            for iy in (-1, 1):
                c = _local(b, ix * (sx / 2 - 0.06), iy * (sy / 2 - 0.06), (top - 0.04) / 2)
                parts.append(box(c, (0.05, 0.05, top - 0.04), col, yaw_rad=yaw))
    elif kind == "chair":
        seat = 0.45
        parts.append(box(_local(b, 0, 0, seat - 0.02), (sx, sy, 0.04), col, yaw_rad=yaw))
        for ix in (-1, 1):
            for iy in (-1, 1):
                parts.append(box(_local(b, ix * (sx / 2 - 0.03), iy * (sy / 2 - 0.03), (seat - 0.04) / 2),
                                 (0.04, 0.04, seat - 0.04), col, yaw_rad=yaw))  # fmt: skip
        parts.append(
            box(_local(b, -sx / 2 + 0.02, 0, (seat + sz) / 2), (0.04, sy, sz - seat), col, yaw_rad=yaw)
        )
    elif kind == "couch":
        parts.append(box(_local(b, 0.1, 0, 0.225), (sx - 0.2, sy - 0.3, 0.45), col, yaw_rad=yaw))
        parts.append(box(_local(b, -sx / 2 + 0.1, 0, sz / 2), (0.2, sy, sz), col, yaw_rad=yaw))
        for iy in (-1, 1):
            parts.append(
                box(_local(b, 0.1, iy * (sy / 2 - 0.075), 0.3), (sx - 0.2, 0.15, 0.6), col, yaw_rad=yaw)
            )
    elif kind == "shelf":
        for z in _shelf_boards(b):
            parts.append(box(_local(b, 0, 0, z), (sx, sy, 0.02), col, yaw_rad=yaw))
        for iy in (-1, 1):
            parts.append(box(_local(b, 0, iy * (sy / 2 - 0.01), sz / 2), (sx, 0.02, sz), col, yaw_rad=yaw))
        parts.append(box(_local(b, -sx / 2 + 0.01, 0, sz / 2), (0.02, sy, sz), col, yaw_rad=yaw))
    elif kind == "sink":
        parts.append(box(b.center_m, b.size_m, col, yaw_rad=yaw))
        parts.append(
            box(_local(b, 0, sy / 2 - 0.03, top + 0.15), (0.03, 0.03, 0.3), (190, 190, 195), yaw_rad=yaw)
        )
        parts.append(
            box(_local(b, 0, sy / 2 - 0.1, top + 0.29), (0.03, 0.15, 0.025), (190, 190, 195), yaw_rad=yaw)
        )
    else:
        parts.append(box(b.center_m, b.size_m, col, yaw_rad=yaw))
    return parts


def structure_mesh() -> TriMesh:
    """Floor, walls (with the door opening), hallway and furniture; instance id 0."""
    t, h = WALL_THICKNESS_M, WALL_HEIGHT_M
    wall_rgb, floor_rgb = (232, 228, 218), (185, 160, 125)
    d0, d1 = DOOR_X_M
    parts = [
        box((ROOM_X_M / 2, ROOM_Y_M / 2, -0.01), (ROOM_X_M + 2 * t, ROOM_Y_M + 2 * t, 0.02), floor_rgb),
        box((-t / 2, ROOM_Y_M / 2, h / 2), (t, ROOM_Y_M + 2 * t, h), wall_rgb),
        box((ROOM_X_M + t / 2, ROOM_Y_M / 2, h / 2), (t, ROOM_Y_M + 2 * t, h), wall_rgb),
        box((ROOM_X_M / 2, ROOM_Y_M + t / 2, h / 2), (ROOM_X_M, t, h), (225, 225, 210)),
        box((d0 / 2, -t / 2, h / 2), (d0, t, h), wall_rgb),
        box(((d1 + ROOM_X_M) / 2, -t / 2, h / 2), (ROOM_X_M - d1, t, h), wall_rgb),
        box(((d0 + d1) / 2, -t / 2, (DOOR_HEIGHT_M + h) / 2), (d1 - d0, t, h - DOOR_HEIGHT_M), wall_rgb),
        # the hallway outside the door
        box(
            ((d0 + d1) / 2, -HALLWAY_DEPTH_M / 2, -0.01),
            (d1 - d0 + 2.0, HALLWAY_DEPTH_M, 0.02),
            (120, 120, 125),
        ),
        box(((d0 + d1) / 2, -HALLWAY_DEPTH_M - t / 2, h / 2), (d1 - d0 + 2.0, t, h), (200, 195, 230)),
        box((d0 - 1.0 - t / 2, -HALLWAY_DEPTH_M / 2, h / 2), (t, HALLWAY_DEPTH_M, h), (200, 195, 230)),
        box((d1 + 1.0 + t / 2, -HALLWAY_DEPTH_M / 2, h / 2), (t, HALLWAY_DEPTH_M, h), (200, 195, 230)),
    ]
    for b, kind in FURNITURE:
        parts.extend(_furniture_mesh(b, kind))
    return TriMesh.concat(parts)


@dataclass(frozen=True)
class ObjectSpec:
    """A household object's initial placement: on ``furniture`` at (x, y), yaw about z."""

    name: str
    semantic_class: str
    model: str  # "mug", "water_bottle", "laptop", "book" or a YCB folder name
    furniture: str
    x_m: float
    y_m: float
    yaw_rad: float = 0.0
    level: int = 0  # which surface of the furniture, bottom first (bookshelf boards)


OBJECTS = (
    ObjectSpec("coffee mug", "mug", "mug", "dining table", 4.0, 4.2, 0.3),
    ObjectSpec("water bottle", "bottle", "water_bottle", "kitchen counter", 1.45, 5.3),
    ObjectSpec("laptop", "laptop", "laptop", "coffee table", 1.9, 1.5),  # screen towards the room
    ObjectSpec("book", "book", "book", "bookshelf", 5.75, 1.0, level=1),
    ObjectSpec("banana", "banana", "YcbBanana", "kitchen counter", 1.75, 5.35, 0.4),
    ObjectSpec("cracker box", "cracker box", "YcbCrackerBox", "kitchen counter", 0.3, 5.45, -_HALF_PI),
    ObjectSpec("mustard bottle", "mustard bottle", "YcbMustardBottle", "dining table", 4.7, 4.55, 1.0),
    ObjectSpec("tomato soup can", "soup can", "YcbTomatoSoupCan", "kitchen counter", 1.95, 5.25),
    ObjectSpec("coffee can", "coffee can", "YcbMasterChefCan", "kitchen counter", 2.4, 5.45),
)


def surface_of(furniture: str) -> list[Surface]:
    return [s for s in surfaces() if s.furniture == furniture]
