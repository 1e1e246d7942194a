"""Read the leg_tracker training bags (ROS 1) into robot_io LaserScans and leg labels.

Uses the ``rosbags`` package (pure Python, no ROS install). Scans are given an identity
``world_from_laser``: the bags carry no localisation, so their "world" is the laser frame.
"""

from __future__ import annotations

from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import numpy.typing as npt

from robot_io.messages import LaserScan

from .types import PeopleInputError

SCAN_TOPIC = "/training_scan"
LABEL_TOPIC = "/leg_cluster_positions"


class BagError(PeopleInputError):
    """A bag is missing, unreadable or lacks the expected topics."""


@dataclass(frozen=True, kw_only=True)
class LabelledScan:
    """A scan with the labelled leg centres ((K, 2), laser frame, metres) inside the labelled
    arc. ``labelled`` is False for scans of a bag that has no labels at all."""

    scan: LaserScan
    legs_xy_m: npt.NDArray[np.float64]
    labelled: bool


def _to_scan(msg: Any) -> LaserScan:
    stamp = float(msg.header.stamp.sec) + 1e-9 * float(msg.header.stamp.nanosec)
    return LaserScan(
        stamp_s=stamp,
        ranges_m=np.asarray(msg.ranges, dtype=np.float32),
        angle_min_rad=float(msg.angle_min),
        angle_increment_rad=float(msg.angle_increment),
        range_min_m=float(msg.range_min),
        range_max_m=float(msg.range_max),
        world_from_laser=np.eye(4),
        frame_id=str(msg.header.frame_id) or "laser",
    )


def _open(path: Path) -> Any:
    try:
        from rosbags.highlevel import AnyReader
    except ImportError as exc:  # pragma: no cover - depends on the environment
        raise BagError("reading bags needs the 'rosbags' package: pip install rosbags") from exc
    if not path.is_file():
        raise BagError(f"bag not found: {path}")
    return AnyReader([path])


def scan_topics(path: Path) -> list[str]:
    """The LaserScan topics of a bag."""
    with _open(path) as reader:
        return [c.topic for c in reader.connections if c.msgtype == "sensor_msgs/msg/LaserScan"]


def read_scans(path: Path, *, topics: list[str] | None = None) -> Iterator[tuple[str, LaserScan]]:
    """Yield (topic, scan) for every LaserScan in the bag, in recording order."""
    with _open(path) as reader:
        conns = [c for c in reader.connections if c.msgtype == "sensor_msgs/msg/LaserScan"]
        if topics is not None:
            conns = [c for c in conns if c.topic in topics]
        if not conns:
            have = sorted({c.topic for c in reader.connections})
            raise BagError(f"{path.name}: no LaserScan topic {topics or ''} (topics: {have})")
        for conn, _, raw in reader.messages(connections=conns):
            yield conn.topic, _to_scan(reader.deserialize(raw, conn.msgtype))


def read_labelled_scans(path: Path) -> list[LabelledScan]:
    """Pair each ``/training_scan`` with the ``/leg_cluster_positions`` written just before it
    (the extraction tool writes labels, then the scan)."""
    out: list[LabelledScan] = []
    with _open(path) as reader:
        topics = {c.topic: c for c in reader.connections}
        if SCAN_TOPIC not in topics or LABEL_TOPIC not in topics:
            raise BagError(
                f"{path.name}: expected topics {SCAN_TOPIC} and {LABEL_TOPIC}, found {sorted(topics)}"
            )
        conns = [topics[SCAN_TOPIC], topics[LABEL_TOPIC]]
        legs: npt.NDArray[np.float64] | None = None
        for conn, _, raw in reader.messages(connections=conns):
            msg = reader.deserialize(raw, conn.msgtype)
            if conn.topic == LABEL_TOPIC:
                legs = np.array([[p.position.x, p.position.y] for p in msg.poses], dtype=np.float64)
                legs = legs.reshape(-1, 2)
            elif legs is not None:
                out.append(LabelledScan(scan=_to_scan(msg), legs_xy_m=legs, labelled=True))
                legs = None
    return out
