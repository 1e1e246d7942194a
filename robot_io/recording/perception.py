"""What the console's perception knows at one instant, as recordable, well-defined messages.

A :class:`PerceptionSnapshot` holds the scene label with its probabilities, the semantic
map's objects and the tracked people, in the world frame. Recordings carry it three ways:

- JSON channels with a JSON Schema each (``/hri/scene``, ``/hri/map/objects``,
  ``/hri/people``): every field typed and described, for scripts and Foxglove's raw view;
- ``visualization_msgs/msg/MarkerArray`` on ``/hri/markers``: a box and a label per map
  object, a cylinder and a label per person, which Foxglove's and RViz's 3D panels draw
  beside the point cloud with no plug-in;
- Rerun entities (:mod:`robot_io.recording.rerun_log`): ``world/map/objects`` as 3D boxes,
  ``world/people`` as labelled points, ``scene/probabilities`` as a bar chart.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from .. import ros_msgs as rm

SCENE_TOPIC = "/hri/scene"
MAP_OBJECTS_TOPIC = "/hri/map/objects"
PEOPLE_TOPIC = "/hri/people"
MARKERS_TOPIC = "hri/markers"  # a ROS topic: written as /hri/markers
MARKER_ARRAY = "visualization_msgs/msg/MarkerArray"

_VEC3 = {"type": "array", "items": {"type": "number"}, "minItems": 3, "maxItems": 3}

SCENE_SCHEMA: dict[str, Any] = {
    "title": "hri.SceneEstimate",
    "description": "The room the robot is in, as the scene classifier (smoothed) estimates it.",
    "type": "object",
    "properties": {
        "stamp_s": {"type": "number", "description": "seconds since the epoch"},
        "label": {
            "type": ["string", "null"],
            "description": "the most probable room, null before the first frame",
        },
        "probabilities": {
            "type": "object",
            "description": "room -> probability (sums to 1)",
            "additionalProperties": {"type": "number", "minimum": 0, "maximum": 1},
        },
        "model": {"type": "string", "description": "the classifier's name"},
    },
    "required": ["stamp_s", "label", "probabilities"],
}

MAP_OBJECTS_SCHEMA: dict[str, Any] = {
    "title": "hri.MapObjects",
    "description": "Every object of the semantic map (world frame, metres).",
    "type": "object",
    "properties": {
        "stamp_s": {"type": "number", "description": "seconds since the epoch"},
        "frame_id": {"type": "string"},
        "objects": {
            "type": "array",
            "items": {
                "type": "object",
                "properties": {
                    "id": {"type": "integer"},
                    "class": {"type": "string"},
                    "probability": {"type": "number", "minimum": 0, "maximum": 1},
                    "position": {**_VEC3, "description": "centre x, y, z in metres"},
                    "extent": {**_VEC3, "description": "box size x, y, z in metres"},
                },
                "required": ["id", "class", "probability", "position", "extent"],
            },
        },
    },
    "required": ["stamp_s", "frame_id", "objects"],
}

PEOPLE_SCHEMA: dict[str, Any] = {
    "title": "hri.PeopleTracks",
    "description": "Tracked people (world frame, metres, m/s) and who they are.",
    "type": "object",
    "properties": {
        "stamp_s": {"type": "number", "description": "seconds since the epoch"},
        "frame_id": {"type": "string"},
        "people": {
            "type": "array",
            "items": {
                "type": "object",
                "properties": {
                    "id": {"type": "integer"},
                    "name": {"type": "string", "description": "enrolled name, or 'unknown'"},
                    "position": {
                        "type": "array", "items": {"type": "number"}, "minItems": 2, "maxItems": 2,
                    },
                    "velocity": {
                        "type": "array", "items": {"type": "number"}, "minItems": 2, "maxItems": 2,
                    },
                    "confidence": {"type": "number", "minimum": 0, "maximum": 1},
                },
                "required": ["id", "name", "position", "velocity", "confidence"],
            },
        },
    },
    "required": ["stamp_s", "frame_id", "people"],
}  # fmt: skip


@dataclass(frozen=True)
class MapObjectRecord:
    id: int
    semantic_class: str
    probability: float
    position_m: tuple[float, float, float]
    extent_m: tuple[float, float, float]


@dataclass(frozen=True)
class PersonRecord:
    id: int
    name: str
    position_m: tuple[float, float]
    velocity_mps: tuple[float, float]
    confidence: float


@dataclass(frozen=True)
class PerceptionSnapshot:
    """The console's perception at ``stamp_s``; a part it does not run is None."""

    stamp_s: float
    scene_label: str | None = None
    scene_probabilities: dict[str, float] | None = None
    scene_model: str = ""
    objects: tuple[MapObjectRecord, ...] | None = None
    people: tuple[PersonRecord, ...] | None = None
    frame_id: str = field(default=rm.WORLD_FRAME)

    def scene_json(self) -> dict[str, Any]:
        return {
            "stamp_s": self.stamp_s,
            "label": self.scene_label,
            "probabilities": dict(self.scene_probabilities or {}),
            "model": self.scene_model,
        }

    def objects_json(self) -> dict[str, Any]:
        return {
            "stamp_s": self.stamp_s,
            "frame_id": self.frame_id,
            "objects": [
                {"id": o.id, "class": o.semantic_class, "probability": o.probability,
                 "position": list(o.position_m), "extent": list(o.extent_m)}
                for o in self.objects or ()
            ],
        }  # fmt: skip

    def people_json(self) -> dict[str, Any]:
        return {
            "stamp_s": self.stamp_s,
            "frame_id": self.frame_id,
            "people": [
                {"id": p.id, "name": p.name, "position": list(p.position_m),
                 "velocity": list(p.velocity_mps), "confidence": p.confidence}
                for p in self.people or ()
            ],
        }  # fmt: skip


# Marker colours (r, g, b): objects by their probability from grey to green, people orange.
_PERSON_RGB = (1.0, 0.55, 0.1)
_PERSON_HEIGHT_M = 1.7
_PERSON_DIAMETER_M = 0.4
_EMPTY = np.zeros(0, dtype=np.uint8)


def marker_array(snapshot: PerceptionSnapshot) -> rm.RosMessage:
    """The map objects and people of ``snapshot`` as one MarkerArray: a DELETEALL first, so
    a viewer never keeps markers of objects that left the map."""
    t = rm._t
    Marker = t("visualization_msgs/msg/Marker")
    head = rm.header(snapshot.stamp_s, snapshot.frame_id)

    def marker(ns: str, ident: int, kind: int, position: tuple[float, float, float],
               scale: tuple[float, float, float], rgba: tuple[float, float, float, float],
               text: str = "", action: int = 0) -> Any:  # fmt: skip
        return Marker(
            header=head,
            ns=ns,
            id=ident,
            type=kind,
            action=action,
            pose=t("geometry_msgs/msg/Pose")(
                position=t("geometry_msgs/msg/Point")(x=position[0], y=position[1], z=position[2]),
                orientation=t("geometry_msgs/msg/Quaternion")(x=0.0, y=0.0, z=0.0, w=1.0),
            ),
            scale=t("geometry_msgs/msg/Vector3")(x=scale[0], y=scale[1], z=scale[2]),
            color=t("std_msgs/msg/ColorRGBA")(r=rgba[0], g=rgba[1], b=rgba[2], a=rgba[3]),
            lifetime=t("builtin_interfaces/msg/Duration")(sec=0, nanosec=0),
            frame_locked=False,
            points=[],
            colors=[],
            texture_resource="",
            texture=t(rm.COMPRESSED_IMAGE)(header=head, format="", data=_EMPTY),
            uv_coordinates=[],
            text=text,
            mesh_resource="",
            mesh_file=t("visualization_msgs/msg/MeshFile")(filename="", data=_EMPTY),
            mesh_use_embedded_materials=False,
        )

    markers = [
        marker("", 0, Marker.CUBE, (0.0, 0.0, 0.0), (1.0, 1.0, 1.0), (0, 0, 0, 0), action=Marker.DELETEALL)
    ]
    for o in snapshot.objects or ():
        p = min(max(o.probability, 0.0), 1.0)
        rgba = (0.6 - 0.5 * p, 0.6 + 0.3 * p, 0.6 - 0.5 * p, 0.35 + 0.4 * p)
        size = tuple(max(v, 0.02) for v in o.extent_m)
        markers.append(marker("map/objects", o.id, Marker.CUBE, o.position_m, size, rgba))  # type: ignore[arg-type]
        above = (o.position_m[0], o.position_m[1], o.position_m[2] + size[2] / 2 + 0.08)
        markers.append(
            marker("map/labels", o.id, Marker.TEXT_VIEW_FACING, above, (0.0, 0.0, 0.08), (1, 1, 1, 1),
                   text=f"{o.semantic_class} {p:.2f}")
        )  # fmt: skip
    for person in snapshot.people or ():
        x, y = person.position_m
        if not (math.isfinite(x) and math.isfinite(y)):
            continue
        body = (x, y, _PERSON_HEIGHT_M / 2)
        scale = (_PERSON_DIAMETER_M, _PERSON_DIAMETER_M, _PERSON_HEIGHT_M)
        markers.append(marker("people", person.id, Marker.CYLINDER, body, scale, (*_PERSON_RGB, 0.6)))
        markers.append(
            marker("people/labels", person.id, Marker.TEXT_VIEW_FACING, (x, y, _PERSON_HEIGHT_M + 0.15),
                   (0.0, 0.0, 0.12), (1, 1, 1, 1), text=f"#{person.id} {person.name}")
        )  # fmt: skip
    msg = t(MARKER_ARRAY)(markers=markers)
    return rm.RosMessage(topic=MARKERS_TOPIC, msgtype=MARKER_ARRAY, stamp_s=snapshot.stamp_s, msg=msg)
