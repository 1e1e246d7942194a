"""Our typed messages as ROS 2 messages (CDR), for recordings and the network link.

One mapping serves the MCAP recorder, the replay backend and the Zenoh link, so a recording
plays back exactly as it was made and a real ROS 2 robot looks like ours:

==========================  ===================================  ==========================
our message                 topic (relative, no leading slash)   ROS 2 type
==========================  ===================================  ==========================
RgbdFrame.rgb               camera/color/image_raw               sensor_msgs/msg/Image rgb8
RgbdFrame.depth_m           camera/depth/image_raw               sensor_msgs/msg/Image 32FC1
RgbdFrame.intrinsics        camera/color/camera_info             sensor_msgs/msg/CameraInfo
RgbdFrame.world_from_camera tf                                   tf2_msgs/msg/TFMessage
LaserScan                   scan (+ tf world -> laser)           sensor_msgs/msg/LaserScan
Odometry                    odom (+ tf world -> base_link)       nav_msgs/msg/Odometry
AudioChunk                  audio                                std_msgs/msg/Int16MultiArray
VelocityCommand             cmd_vel                              geometry_msgs/msg/Twist
GoTo                        goal_pose                            geometry_msgs/msg/PoseStamped
Say                         say                                  std_msgs/msg/String
Stop                        stop                                 std_msgs/msg/String (reason)
other commands (PickUp...)  hri/command                          std_msgs/msg/String (JSON)
==========================  ===================================  ==========================

Serialization uses the ``rosbags`` type store (ROS 2 Humble definitions); ``msgdef`` gives the
``ros2msg`` schema text that MCAP files embed. Stamps are seconds since the epoch (float) in
our messages and ``builtin_interfaces/Time`` on the wire.
"""

from __future__ import annotations

import concurrent.futures
import dataclasses
import functools
import json
import math
import struct
from dataclasses import dataclass
from typing import Any

import numpy as np
import numpy.typing as npt

from .messages import (
    AudioChunk,
    Command,
    GoTo,
    LaserScan,
    Observation,
    Odometry,
    RgbdFrame,
    Say,
    Stop,
    VelocityCommand,
)

WORLD_FRAME = "world"
BASE_FRAME = "base_link"

TOPIC_COLOR = "camera/color/image_raw"
TOPIC_DEPTH = "camera/depth/image_raw"
TOPIC_CAMERA_INFO = "camera/color/camera_info"
TOPIC_COLOR_COMPRESSED = "camera/color/image_raw/compressed"
TOPIC_DEPTH_COMPRESSED = "camera/depth/image_raw/compressedDepth"
TOPIC_TF = "tf"
TOPIC_SCAN = "scan"
TOPIC_ODOM = "odom"
TOPIC_AUDIO = "audio"
TOPIC_CMD_VEL = "cmd_vel"
TOPIC_GOAL = "goal_pose"
TOPIC_SAY = "say"
TOPIC_STOP = "stop"
TOPIC_COMMAND = "hri/command"

IMAGE = "sensor_msgs/msg/Image"
COMPRESSED_IMAGE = "sensor_msgs/msg/CompressedImage"
CAMERA_INFO = "sensor_msgs/msg/CameraInfo"
LASER_SCAN = "sensor_msgs/msg/LaserScan"
ODOMETRY = "nav_msgs/msg/Odometry"
TF_MESSAGE = "tf2_msgs/msg/TFMessage"
TWIST = "geometry_msgs/msg/Twist"
POSE_STAMPED = "geometry_msgs/msg/PoseStamped"
STRING = "std_msgs/msg/String"
INT16_ARRAY = "std_msgs/msg/Int16MultiArray"


class RosCodecError(ValueError):
    """A ROS message could not be encoded or decoded."""


@dataclass(frozen=True, kw_only=True)
class RosMessage:
    """One ROS message ready to write: ``topic`` relative (no leading slash), ``stamp_s`` in
    seconds since the epoch, ``msg`` a rosbags message object of type ``msgtype``."""

    topic: str
    msgtype: str
    stamp_s: float
    msg: Any


@functools.cache
def typestore() -> Any:
    """The rosbags type store with the ROS 2 Humble message definitions."""
    from rosbags.typesys import Stores, get_typestore

    return get_typestore(Stores.ROS2_HUMBLE)


@functools.cache
def msgdef(msgtype: str) -> str:
    """The ``ros2msg`` schema text of ``msgtype`` with its dependencies (as rosbag2 embeds it)."""
    text, _ = typestore().generate_msgdef(msgtype, ros_version=2)
    return str(text)


class _CdrOut:
    """Little-endian CDR for the two big message types (rosbags copies arrays field by field)."""

    def __init__(self) -> None:
        self.parts: list[bytes] = [b"\x00\x01\x00\x00"]
        self.pos = 0  # offset after the encapsulation header, for alignment

    def _align(self, n: int) -> None:
        pad = (-self.pos) % n
        if pad:
            self.parts.append(b"\x00" * pad)
            self.pos += pad

    def u32(self, value: int, fmt: str = "<I") -> None:
        self._align(4)
        self.parts.append(struct.pack(fmt, value))
        self.pos += 4

    def u8(self, value: int) -> None:
        self.parts.append(bytes((value & 0xFF,)))
        self.pos += 1

    def string(self, text: str) -> None:
        data = text.encode() + b"\x00"
        self.u32(len(data))
        self.parts.append(data)
        self.pos += len(data)

    def blob(self, data: Any) -> None:
        raw = np.ascontiguousarray(data).view(np.uint8).reshape(-1).tobytes()
        self.u32(len(raw))
        self.parts.append(raw)
        self.pos += len(raw)

    def header(self, h: Any) -> None:
        self.u32(int(h.stamp.sec), "<i")
        self.u32(int(h.stamp.nanosec))
        self.string(str(h.frame_id))


def _fast_cdr(msg: Any, msgtype: str) -> bytes | None:
    if msgtype == IMAGE:
        out = _CdrOut()
        out.header(msg.header)
        out.u32(int(msg.height))
        out.u32(int(msg.width))
        out.string(str(msg.encoding))
        out.u8(int(msg.is_bigendian))
        out.u32(int(msg.step))
        out.blob(msg.data)
        return b"".join(out.parts)
    if msgtype == COMPRESSED_IMAGE:
        out = _CdrOut()
        out.header(msg.header)
        out.string(str(msg.format))
        out.blob(msg.data)
        return b"".join(out.parts)
    return None


def serialize(msg: Any, msgtype: str) -> bytes:
    """CDR bytes (little endian, with the 4-byte encapsulation header) of ``msg``."""
    try:
        fast = _fast_cdr(msg, msgtype)
        if fast is not None:
            return fast
        return bytes(typestore().serialize_cdr(msg, msgtype))
    except Exception as exc:
        raise RosCodecError(f"cannot serialize {msgtype}: {exc}") from exc


def deserialize(raw: bytes | memoryview, msgtype: str) -> Any:
    """A rosbags message object from CDR bytes."""
    try:
        return typestore().deserialize_cdr(raw, msgtype)
    except Exception as exc:
        raise RosCodecError(f"cannot deserialize {msgtype} ({len(raw)} bytes): {exc}") from exc


def _t(name: str) -> Any:
    return typestore().types[name]


def ros_time(stamp_s: float) -> Any:
    sec = math.floor(stamp_s)
    nanosec = round((stamp_s - sec) * 1e9)
    if nanosec >= 1_000_000_000:
        sec, nanosec = sec + 1, nanosec - 1_000_000_000
    return _t("builtin_interfaces/msg/Time")(sec=int(sec), nanosec=int(nanosec))


def stamp_to_s(stamp: Any) -> float:
    """Seconds from a ``builtin_interfaces/Time``-like object (``sec``/``nanosec``)."""
    return float(stamp.sec) + 1e-9 * float(stamp.nanosec)


def header(stamp_s: float, frame_id: str) -> Any:
    return _t("std_msgs/msg/Header")(stamp=ros_time(stamp_s), frame_id=frame_id)


# --- geometry -----------------------------------------------------------------------------


def quat_xyzw_from_matrix(rot: npt.NDArray[np.float64]) -> tuple[float, float, float, float]:
    """Unit quaternion (x, y, z, w) of a 3x3 rotation matrix."""
    m = rot
    trace = m[0, 0] + m[1, 1] + m[2, 2]
    if trace > 0:
        s = 2.0 * math.sqrt(trace + 1.0)
        w, x, y, z = 0.25 * s, (m[2, 1] - m[1, 2]) / s, (m[0, 2] - m[2, 0]) / s, (m[1, 0] - m[0, 1]) / s
    elif m[0, 0] > m[1, 1] and m[0, 0] > m[2, 2]:
        s = 2.0 * math.sqrt(1.0 + m[0, 0] - m[1, 1] - m[2, 2])
        w, x, y, z = (m[2, 1] - m[1, 2]) / s, 0.25 * s, (m[0, 1] + m[1, 0]) / s, (m[0, 2] + m[2, 0]) / s
    elif m[1, 1] > m[2, 2]:
        s = 2.0 * math.sqrt(1.0 + m[1, 1] - m[0, 0] - m[2, 2])
        w, x, y, z = (m[0, 2] - m[2, 0]) / s, (m[0, 1] + m[1, 0]) / s, 0.25 * s, (m[1, 2] + m[2, 1]) / s
    else:
        s = 2.0 * math.sqrt(1.0 + m[2, 2] - m[0, 0] - m[1, 1])
        w, x, y, z = (m[1, 0] - m[0, 1]) / s, (m[0, 2] + m[2, 0]) / s, (m[1, 2] + m[2, 1]) / s, 0.25 * s
    n = math.sqrt(x * x + y * y + z * z + w * w)
    return x / n, y / n, z / n, w / n


def matrix_from_quat_xyzw(x: float, y: float, z: float, w: float) -> npt.NDArray[np.float64]:
    """3x3 rotation matrix of a quaternion (x, y, z, w); normalised first."""
    n = math.sqrt(x * x + y * y + z * z + w * w)
    if n == 0 or not math.isfinite(n):
        raise RosCodecError(f"invalid quaternion ({x}, {y}, {z}, {w})")
    x, y, z, w = x / n, y / n, z / n, w / n
    return np.array(
        [
            [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
            [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
            [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)],
        ]
    )


def transform_stamped(
    stamp_s: float, parent: str, child: str, parent_from_child: npt.NDArray[np.float64]
) -> Any:
    qx, qy, qz, qw = quat_xyzw_from_matrix(parent_from_child[:3, :3])
    tx, ty, tz = (float(v) for v in parent_from_child[:3, 3])
    return _t("geometry_msgs/msg/TransformStamped")(
        header=header(stamp_s, parent),
        child_frame_id=child,
        transform=_t("geometry_msgs/msg/Transform")(
            translation=_t("geometry_msgs/msg/Vector3")(x=tx, y=ty, z=tz),
            rotation=_t("geometry_msgs/msg/Quaternion")(x=qx, y=qy, z=qz, w=qw),
        ),
    )


def matrix_from_transform(transform: Any) -> npt.NDArray[np.float64]:
    """4x4 parent_from_child of a ``geometry_msgs/Transform``-like object."""
    q, t = transform.rotation, transform.translation
    out = np.eye(4)
    out[:3, :3] = matrix_from_quat_xyzw(float(q.x), float(q.y), float(q.z), float(q.w))
    out[:3, 3] = (float(t.x), float(t.y), float(t.z))
    return out


def tf_message(transforms: list[Any]) -> Any:
    return _t(TF_MESSAGE)(transforms=transforms)


# --- observations -> ROS ----------------------------------------------------------------------


def image_rgb8(frame: RgbdFrame) -> Any:
    h, w = frame.rgb.shape[:2]
    return _t(IMAGE)(
        header=header(frame.stamp_s, frame.frame_id),
        height=h,
        width=w,
        encoding="rgb8",
        is_bigendian=0,
        step=w * 3,
        data=np.ascontiguousarray(frame.rgb).reshape(-1),
    )


def image_depth32(frame: RgbdFrame) -> Any:
    h, w = frame.depth_m.shape
    return _t(IMAGE)(
        header=header(frame.stamp_s, frame.frame_id),
        height=h,
        width=w,
        encoding="32FC1",
        is_bigendian=0,
        step=w * 4,
        data=np.ascontiguousarray(frame.depth_m).view(np.uint8).reshape(-1),
    )


def camera_info(frame: RgbdFrame) -> Any:
    k = frame.intrinsics
    return _t(CAMERA_INFO)(
        header=header(frame.stamp_s, frame.frame_id),
        height=k.height,
        width=k.width,
        distortion_model="plumb_bob",
        d=np.zeros(5),
        k=np.array([k.fx, 0.0, k.cx, 0.0, k.fy, k.cy, 0.0, 0.0, 1.0]),
        r=np.eye(3).reshape(-1),
        p=np.array([k.fx, 0.0, k.cx, 0.0, 0.0, k.fy, k.cy, 0.0, 0.0, 0.0, 1.0, 0.0]),
        binning_x=0,
        binning_y=0,
        roi=_t("sensor_msgs/msg/RegionOfInterest")(
            x_offset=0, y_offset=0, height=0, width=0, do_rectify=False
        ),
    )


def compressed_color(frame: RgbdFrame, *, quality: int = 85) -> Any:
    """JPEG colour, as image_transport's ``compressed`` (format "rgb8; jpeg compressed bgr8")."""
    import cv2

    ok, buf = cv2.imencode(".jpg", frame.rgb[:, :, ::-1], [cv2.IMWRITE_JPEG_QUALITY, int(quality)])
    if not ok:
        raise RosCodecError("JPEG encoding failed")
    return _t(COMPRESSED_IMAGE)(
        header=header(frame.stamp_s, frame.frame_id),
        format="rgb8; jpeg compressed bgr8",
        data=np.frombuffer(buf.tobytes(), dtype=np.uint8),
    )


# compressed_depth_image_transport's ConfigHeader: int32 format (0 = INV_DEPTH) + float32[2].
_DEPTH_HEADER = np.dtype([("format", "<i4"), ("quant_a", "<f4"), ("quant_b", "<f4")])


def compressed_depth(frame: RgbdFrame, *, png_level: int = 1) -> Any:
    """PNG depth as compressed_depth_image_transport's 16UC1 mode: millimetres (0 = no return),
    so the round trip is exact to 0.5 mm; format "16UC1; compressedDepth png".

    The PNG uses one row filter (Sub) and run-length deflate instead of libpng's adaptive
    filters: any PNG decoder reads it, it is about 2x faster to encode and decode at 640x480,
    and on noisy depth it is no larger (benchmarks/link.py)."""
    import cv2

    depth = np.nan_to_num(frame.depth_m, nan=0.0, posinf=0.0, neginf=0.0)
    mm = np.clip(np.rint(depth * 1000.0), 0, 65535).astype(np.uint16)
    params = [
        cv2.IMWRITE_PNG_COMPRESSION, int(png_level),
        cv2.IMWRITE_PNG_FILTER, cv2.IMWRITE_PNG_FILTER_SUB,
        cv2.IMWRITE_PNG_STRATEGY, cv2.IMWRITE_PNG_STRATEGY_RLE,
    ]  # fmt: skip
    ok, buf = cv2.imencode(".png", mm, params)
    if not ok:
        raise RosCodecError("PNG encoding failed")
    head = np.zeros(1, dtype=_DEPTH_HEADER).tobytes()
    return _t(COMPRESSED_IMAGE)(
        header=header(frame.stamp_s, frame.frame_id),
        format="16UC1; compressedDepth png",
        data=np.frombuffer(head + buf.tobytes(), dtype=np.uint8),
    )


@functools.cache
def _codec_pool() -> concurrent.futures.ThreadPoolExecutor:
    return concurrent.futures.ThreadPoolExecutor(max_workers=1, thread_name_prefix="jpeg")


def rgbd_messages(frame: RgbdFrame, *, compressed: bool = False, jpeg_quality: int = 85) -> list[RosMessage]:
    """Colour, depth, camera info and the world -> camera transform of one frame."""
    t = frame.stamp_s
    if compressed:
        # OpenCV releases the GIL while it encodes: the JPEG runs beside the PNG.
        jpeg = _codec_pool().submit(compressed_color, frame, quality=jpeg_quality)
        depth = RosMessage(
            topic=TOPIC_DEPTH_COMPRESSED, msgtype=COMPRESSED_IMAGE, stamp_s=t, msg=compressed_depth(frame)
        )
        color = RosMessage(
            topic=TOPIC_COLOR_COMPRESSED, msgtype=COMPRESSED_IMAGE, stamp_s=t, msg=jpeg.result()
        )
    else:
        color = RosMessage(topic=TOPIC_COLOR, msgtype=IMAGE, stamp_s=t, msg=image_rgb8(frame))
        depth = RosMessage(topic=TOPIC_DEPTH, msgtype=IMAGE, stamp_s=t, msg=image_depth32(frame))
    tf = transform_stamped(t, WORLD_FRAME, frame.frame_id, frame.world_from_camera)
    return [
        RosMessage(topic=TOPIC_TF, msgtype=TF_MESSAGE, stamp_s=t, msg=tf_message([tf])),
        RosMessage(topic=TOPIC_CAMERA_INFO, msgtype=CAMERA_INFO, stamp_s=t, msg=camera_info(frame)),
        depth,
        color,
    ]


def scan_messages(scan: LaserScan) -> list[RosMessage]:
    n = scan.ranges_m.size
    msg = _t(LASER_SCAN)(
        header=header(scan.stamp_s, scan.frame_id),
        angle_min=scan.angle_min_rad,
        angle_max=scan.angle_min_rad + (n - 1) * scan.angle_increment_rad,
        angle_increment=scan.angle_increment_rad,
        time_increment=0.0,
        scan_time=0.0,
        range_min=scan.range_min_m,
        range_max=scan.range_max_m,
        ranges=np.ascontiguousarray(scan.ranges_m, dtype=np.float32),
        intensities=np.zeros(0, dtype=np.float32),
    )
    tf = transform_stamped(scan.stamp_s, WORLD_FRAME, scan.frame_id, scan.world_from_laser)
    return [
        RosMessage(topic=TOPIC_TF, msgtype=TF_MESSAGE, stamp_s=scan.stamp_s, msg=tf_message([tf])),
        RosMessage(topic=TOPIC_SCAN, msgtype=LASER_SCAN, stamp_s=scan.stamp_s, msg=msg),
    ]


def _pose(x: float, y: float, yaw: float) -> Any:
    return _t("geometry_msgs/msg/Pose")(
        position=_t("geometry_msgs/msg/Point")(x=x, y=y, z=0.0),
        orientation=_t("geometry_msgs/msg/Quaternion")(
            x=0.0, y=0.0, z=math.sin(yaw / 2), w=math.cos(yaw / 2)
        ),
    )


def _twist(linear: float, angular: float) -> Any:
    v3 = _t("geometry_msgs/msg/Vector3")
    return _t(TWIST)(linear=v3(x=linear, y=0.0, z=0.0), angular=v3(x=0.0, y=0.0, z=angular))


def odometry_messages(odom: Odometry) -> list[RosMessage]:
    pose, t = odom.pose, odom.stamp_s
    msg = _t(ODOMETRY)(
        header=header(t, WORLD_FRAME),
        child_frame_id=BASE_FRAME,
        pose=_t("geometry_msgs/msg/PoseWithCovariance")(
            pose=_pose(pose.x_m, pose.y_m, pose.yaw_rad), covariance=np.zeros(36)
        ),
        twist=_t("geometry_msgs/msg/TwistWithCovariance")(
            twist=_twist(odom.linear_mps, odom.angular_radps), covariance=np.zeros(36)
        ),
    )
    c, s = math.cos(pose.yaw_rad), math.sin(pose.yaw_rad)
    world_from_base = np.array([[c, -s, 0, pose.x_m], [s, c, 0, pose.y_m], [0, 0, 1, 0], [0, 0, 0, 1.0]])
    tf = transform_stamped(t, WORLD_FRAME, BASE_FRAME, world_from_base)
    return [
        RosMessage(topic=TOPIC_TF, msgtype=TF_MESSAGE, stamp_s=t, msg=tf_message([tf])),
        RosMessage(topic=TOPIC_ODOM, msgtype=ODOMETRY, stamp_s=t, msg=msg),
    ]


def audio_messages(chunk: AudioChunk) -> list[RosMessage]:
    layout = _t("std_msgs/msg/MultiArrayLayout")(
        dim=[
            _t("std_msgs/msg/MultiArrayDimension")(
                label=f"samples@{chunk.sample_rate_hz}Hz", size=chunk.samples.size, stride=chunk.samples.size
            )
        ],
        data_offset=0,
    )
    msg = _t(INT16_ARRAY)(layout=layout, data=np.ascontiguousarray(chunk.samples, dtype=np.int16))
    return [RosMessage(topic=TOPIC_AUDIO, msgtype=INT16_ARRAY, stamp_s=chunk.stamp_s, msg=msg)]


def observation_messages(
    observation: Observation, *, compressed: bool = False, jpeg_quality: int = 85
) -> list[RosMessage]:
    """The ROS messages that carry ``observation`` (see the module table)."""
    if isinstance(observation, RgbdFrame):
        return rgbd_messages(observation, compressed=compressed, jpeg_quality=jpeg_quality)
    if isinstance(observation, LaserScan):
        return scan_messages(observation)
    if isinstance(observation, Odometry):
        return odometry_messages(observation)
    if isinstance(observation, AudioChunk):
        return audio_messages(observation)
    raise RosCodecError(f"no ROS mapping for {type(observation).__name__}")


def command_messages(command: Command, stamp_s: float) -> list[RosMessage]:
    """The ROS messages for a command sent to the robot at ``stamp_s``."""
    if isinstance(command, VelocityCommand):
        msg = _twist(command.linear_mps, command.angular_radps)
        return [RosMessage(topic=TOPIC_CMD_VEL, msgtype=TWIST, stamp_s=stamp_s, msg=msg)]
    if isinstance(command, GoTo):
        yaw = command.yaw_rad
        pose = _pose(command.x_m, command.y_m, 0.0 if yaw is None else yaw)
        if yaw is None:  # "any heading": an all-zero quaternion, which no real heading has
            pose.orientation.w = 0.0
        msg = _t(POSE_STAMPED)(header=header(stamp_s, WORLD_FRAME), pose=pose)
        return [RosMessage(topic=TOPIC_GOAL, msgtype=POSE_STAMPED, stamp_s=stamp_s, msg=msg)]
    if isinstance(command, Say):
        return [
            RosMessage(topic=TOPIC_SAY, msgtype=STRING, stamp_s=stamp_s, msg=_t(STRING)(data=command.text))
        ]
    if isinstance(command, Stop):
        msg = _t(STRING)(data=command.reason)
        return [
            RosMessage(topic=TOPIC_STOP, msgtype=STRING, stamp_s=stamp_s, msg=msg),
            RosMessage(topic=TOPIC_CMD_VEL, msgtype=TWIST, stamp_s=stamp_s, msg=_twist(0.0, 0.0)),
        ]
    # Commands with no ROS counterpart (pick up, put down, ...) travel as JSON in a String.
    return [
        RosMessage(
            topic=TOPIC_COMMAND,
            msgtype=STRING,
            stamp_s=stamp_s,
            msg=_t(STRING)(data=command_to_json(command)),
        )
    ]


def command_to_json(command: Command) -> str:
    """``{"type": "<class name>", <fields>}`` of any command dataclass."""
    return json.dumps({"type": type(command).__name__, **dataclasses.asdict(command)})


def command_from_json(text: str) -> Command:
    """The command a :func:`command_to_json` string describes; RosCodecError if it is not one."""
    from . import messages

    try:
        data = json.loads(text)
        cls = getattr(messages, str(data.pop("type")))
        command = cls(**data)
    except Exception as exc:
        raise RosCodecError(f"not a command: {text[:200]!r} ({exc})") from exc
    if not dataclasses.is_dataclass(command) or type(command).__name__ in (
        "RgbdFrame",
        "LaserScan",
        "Odometry",
        "AudioChunk",
    ):
        raise RosCodecError(f"not a command type: {type(command).__name__}")
    return command  # type: ignore[return-value]


def command_from_ros(topic: str, msg: Any) -> Command | None:
    """The command a ROS message on a (relative) command topic asks for; None if not one."""
    if topic == TOPIC_CMD_VEL:
        return VelocityCommand(linear_mps=float(msg.linear.x), angular_radps=float(msg.angular.z))
    if topic == TOPIC_GOAL:
        q = msg.pose.orientation
        any_heading = float(q.x) == float(q.y) == float(q.z) == float(q.w) == 0.0
        yaw = None if any_heading else 2.0 * math.atan2(float(q.z), float(q.w))
        return GoTo(x_m=float(msg.pose.position.x), y_m=float(msg.pose.position.y), yaw_rad=yaw)
    if topic == TOPIC_SAY:
        return Say(text=str(msg.data))
    if topic == TOPIC_STOP:
        return Stop(reason=str(msg.data) or "stop requested")
    if topic == TOPIC_COMMAND:
        return command_from_json(str(msg.data))
    return None
