"""Key expressions and payloads of the Zenoh link (documented in docs/zenoh.md).

A ROS 2 topic ``/<topic>`` of robot ``<namespace>`` is the key ``<namespace>/<topic>``, the
mapping zenoh-bridge-ros2dds uses with ``--namespace /<namespace>`` (and rmw_zenoh's topic
part), and the payload is the CDR serialization with its 4-byte encapsulation header, as
DDS carries it. Our own control plane lives under ``<namespace>/hri/`` as JSON.
"""

from __future__ import annotations

import json
import re
from dataclasses import dataclass
from typing import Any

from .. import ros_msgs as rm

#: sensor topics the agent publishes -> ROS 2 type
SENSOR_TOPICS: dict[str, str] = {
    rm.TOPIC_ODOM: rm.ODOMETRY,
    rm.TOPIC_SCAN: rm.LASER_SCAN,
    rm.TOPIC_TF: rm.TF_MESSAGE,
    rm.TOPIC_CAMERA_INFO: rm.CAMERA_INFO,
    rm.TOPIC_COLOR: rm.IMAGE,
    rm.TOPIC_DEPTH: rm.IMAGE,
    rm.TOPIC_COLOR_COMPRESSED: rm.COMPRESSED_IMAGE,
    rm.TOPIC_DEPTH_COMPRESSED: rm.COMPRESSED_IMAGE,
    rm.TOPIC_AUDIO: rm.INT16_ARRAY,
}
#: command topics the agent subscribes to -> ROS 2 type
COMMAND_TOPICS: dict[str, str] = {
    rm.TOPIC_CMD_VEL: rm.TWIST,
    rm.TOPIC_GOAL: rm.POSE_STAMPED,
    rm.TOPIC_SAY: rm.STRING,
    rm.TOPIC_STOP: rm.STRING,
    rm.TOPIC_COMMAND: rm.STRING,
}
STATUS = "hri/agent/status"  # agent -> consoles, JSON, 5 Hz
HEARTBEAT = "hri/heartbeat"  # console -> agent, JSON, 10 Hz: <ns>/hri/heartbeat/<console id>
LEASE = "hri/lease"  # queryable on the agent: acquire / release control

_NAMESPACE = re.compile(r"^[A-Za-z0-9_]+(/[A-Za-z0-9_]+)*$")


def check_namespace(namespace: str) -> str:
    """``robot1`` or ``fleet/robot1``: no leading/trailing slash, no wildcards."""
    namespace = namespace.strip("/")
    if not _NAMESPACE.match(namespace):
        raise ValueError(f"namespace must be letters, digits, '_' and '/', got {namespace!r}")
    return namespace


def key(namespace: str, topic: str) -> str:
    return f"{namespace}/{topic.strip('/')}"


def zenoh_config(*, listen: str | None = None, connect: str | None = None, mode: str = "peer") -> Any:
    """A zenoh Config: no multicast scouting (explicit endpoints only), optional listen and
    connect endpoints such as ``tcp/127.0.0.1:7447``."""
    import zenoh

    conf = zenoh.Config()
    conf.insert_json5("mode", json.dumps(mode))
    conf.insert_json5("scouting/multicast/enabled", "false")
    if listen:
        conf.insert_json5("listen/endpoints", json.dumps([listen]))
    if connect:
        conf.insert_json5("connect/endpoints", json.dumps([connect]))
    return conf


@dataclass(frozen=True, kw_only=True)
class WireConfig:
    """How large streams travel: JPEG colour / PNG depth (``compressed``) or raw Images."""

    compressed: bool = True
    jpeg_quality: int = 85

    def __post_init__(self) -> None:
        if not 1 <= self.jpeg_quality <= 100:
            raise ValueError(f"jpeg_quality must be in [1, 100], got {self.jpeg_quality}")
