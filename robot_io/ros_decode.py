"""ROS messages (ours or anybody's) back into our typed observations.

Works on any object with ROS field names as attributes: rosbags messages (ROS 1 bags,
rosbag2, CDR from the network) and mcap-ros2 decoded messages alike. A :class:`TopicMap`
says which topic carries what; :func:`detect_topic_map` guesses one from the topic list of a
recording. :class:`RosDecoder` pairs colour and depth images by stamp, keeps the newest camera
info and a small transform tree, and emits :class:`RgbdFrame`, :class:`LaserScan`,
:class:`Odometry` and :class:`AudioChunk`.
"""

from __future__ import annotations

import logging
import math
from collections.abc import Iterable
from dataclasses import dataclass, fields
from typing import Any

import numpy as np
import numpy.typing as npt

from . import ros_msgs as rm
from .messages import AudioChunk, CameraIntrinsics, LaserScan, Observation, Odometry, Pose2D, RgbdFrame

log = logging.getLogger(__name__)

IMAGE_TYPES = (rm.IMAGE, rm.COMPRESSED_IMAGE)
#: ROS 1 bags name their types without "/msg/"; rosbags normalises them to the ROS 2 names.
KNOWN_TYPES = frozenset(
    {*IMAGE_TYPES, rm.CAMERA_INFO, rm.LASER_SCAN, rm.ODOMETRY, rm.TF_MESSAGE, rm.INT16_ARRAY}
)


def norm_topic(topic: str) -> str:
    return topic.strip("/")


@dataclass(frozen=True, kw_only=True)
class TopicMap:
    """Which topic carries which stream (names with or without the leading slash; None = not
    played) and the frame names. ``world_frame`` None = the root of the transform tree."""

    color: str | None = None
    depth: str | None = None
    camera_info: str | None = None
    scan: str | None = None
    odom: str | None = None
    tf: tuple[str, ...] = ()
    audio: str | None = None
    world_frame: str | None = None
    camera_frame: str | None = None
    pair_tolerance_s: float = 0.02

    def __post_init__(self) -> None:
        if not 0 <= self.pair_tolerance_s <= 1.0:
            raise ValueError(f"pair_tolerance_s must be in [0, 1] s, got {self.pair_tolerance_s}")
        object.__setattr__(self, "tf", tuple(self.tf))

    @classmethod
    def from_dict(cls, data: dict[str, Any], *, base: TopicMap | None = None) -> TopicMap:
        """Override ``base`` with the keys of ``data`` (unknown keys are an error)."""
        known = {f.name for f in fields(cls)}
        unknown = sorted(set(data) - known)
        if unknown:
            raise ValueError(f"unknown topic map key(s) {unknown}; known: {sorted(known)}")
        current = {f.name: getattr(base, f.name) for f in fields(cls)} if base else {}
        current.update(data)
        if isinstance(current.get("tf"), str):
            current["tf"] = (current["tf"],)
        return cls(**current)

    def used_topics(self) -> set[str]:
        names = [self.color, self.depth, self.camera_info, self.scan, self.odom, self.audio, *self.tf]
        return {norm_topic(t) for t in names if t}

    def describe(self) -> str:
        parts = [f"{f.name}={getattr(self, f.name)!r}" for f in fields(self) if getattr(self, f.name)]
        return ", ".join(parts)


def _pick(
    candidates: list[tuple[str, str, int]], *, want: Iterable[str], avoid: Iterable[str] = ()
) -> str | None:
    want, avoid = tuple(want), tuple(avoid)

    def score(item: tuple[str, str, int]) -> tuple[int, int, int]:
        name = item[0].lower()
        hits = sum(w in name for w in want)
        return (hits, int(item[1] == rm.IMAGE), item[2])

    usable = [c for c in candidates if not any(a in c[0].lower() for a in avoid)]
    return max(usable, key=score)[0] if usable else None


def detect_topic_map(topics: Iterable[tuple[str, str, int]]) -> TopicMap:
    """A topic map from (topic, msgtype, message count) triples."""
    items = list(topics)
    images = [t for t in items if t[1] in IMAGE_TYPES]
    depth = _pick([t for t in images if "depth" in t[0].lower()], want=("depth", "image_raw", "rect"))
    color = _pick(
        [t for t in images if t[0] != depth],
        want=("color", "rgb", "image_raw"),
        avoid=("depth", "ir", "infra", "mono"),
    )
    infos = [t for t in items if t[1] == rm.CAMERA_INFO]
    info = None
    if infos:
        ref = norm_topic(depth or color or "").rsplit("/", 1)[0]
        same = [t for t in infos if norm_topic(t[0]).rsplit("/", 1)[0] == ref]
        info = _pick(same or infos, want=("color", "rgb", "depth"))
    by_type = {
        kind: [t for t in items if t[1] == kind] for kind in (rm.LASER_SCAN, rm.ODOMETRY, rm.INT16_ARRAY)
    }
    scan = max(by_type[rm.LASER_SCAN], key=lambda t: t[2])[0] if by_type[rm.LASER_SCAN] else None
    odom = max(by_type[rm.ODOMETRY], key=lambda t: t[2])[0] if by_type[rm.ODOMETRY] else None
    audio = _pick(by_type[rm.INT16_ARRAY], want=("audio",))
    tf = tuple(t[0] for t in items if t[1] == rm.TF_MESSAGE)
    return TopicMap(color=color, depth=depth, camera_info=info, scan=scan, odom=odom, tf=tf, audio=audio)


# --- images -------------------------------------------------------------------------------


def _bytes(data: Any) -> npt.NDArray[np.uint8]:
    if isinstance(data, np.ndarray):
        return data.view(np.uint8).reshape(-1) if data.dtype != np.uint8 else data.reshape(-1)
    return np.frombuffer(bytes(data), dtype=np.uint8)


def _rows(msg: Any, itemsize: int, channels: int) -> npt.NDArray[np.uint8]:
    h, w, step = int(msg.height), int(msg.width), int(msg.step)
    raw = _bytes(msg.data)
    row = w * itemsize * channels
    step = step or row
    if step < row or raw.size < step * (h - 1) + row:
        raise rm.RosCodecError(f"image data too short: {raw.size} bytes for {w}x{h} step {step}")
    if raw.size < step * h:
        raw = np.concatenate([raw, np.zeros(step * h - raw.size, np.uint8)])
    return raw[: step * h].reshape(h, step)[:, :row]


def decode_color(msg: Any, msgtype: str) -> npt.NDArray[np.uint8]:
    """RGB uint8 (H, W, 3) from a sensor_msgs Image or CompressedImage."""
    if msgtype == rm.COMPRESSED_IMAGE:
        import cv2

        img = cv2.imdecode(_bytes(msg.data), cv2.IMREAD_COLOR)
        if img is None:
            raise rm.RosCodecError(f"cannot decode compressed colour image (format {msg.format!r})")
        return np.ascontiguousarray(img[:, :, ::-1])
    enc = str(msg.encoding).lower()
    h, w = int(msg.height), int(msg.width)
    channels = {"rgb8": 3, "bgr8": 3, "rgba8": 4, "bgra8": 4, "mono8": 1, "8uc1": 1, "8uc3": 3}.get(enc)
    if channels is None:
        raise rm.RosCodecError(f"unsupported colour encoding {msg.encoding!r}")
    img = _rows(msg, 1, channels).reshape(h, w, channels)
    if channels == 1:
        return np.ascontiguousarray(np.repeat(img, 3, axis=2))
    if enc.startswith("bgr") or enc == "8uc3":
        return np.ascontiguousarray(img[:, :, 2::-1])
    return np.ascontiguousarray(img[:, :, :3])


def decode_depth(msg: Any, msgtype: str) -> npt.NDArray[np.float32]:
    """Depth in metres float32 (H, W), 0 = no return, from Image (32FC1, 16UC1 mm) or
    CompressedImage (compressedDepth PNG: 16UC1 mm or 32FC1 inverse depth; plain PNG mm)."""
    import cv2

    if msgtype == rm.COMPRESSED_IMAGE:
        fmt = str(msg.format)
        raw = _bytes(msg.data)
        quant = None
        if "compressedDepth" in fmt:
            if raw.size < 12:
                raise rm.RosCodecError("compressedDepth payload shorter than its 12-byte header")
            head = np.frombuffer(raw[:12].tobytes(), dtype=rm._DEPTH_HEADER)[0]
            quant = (float(head["quant_a"]), float(head["quant_b"]))
            raw = raw[12:]
        img = cv2.imdecode(raw, cv2.IMREAD_UNCHANGED)
        if img is None:
            raise rm.RosCodecError(f"cannot decode compressed depth image (format {fmt!r})")
        if fmt.startswith("32FC1") and quant is not None:
            inv = img.astype(np.float32)
            with np.errstate(divide="ignore", invalid="ignore"):
                depth = np.where(inv > 0, quant[0] / (inv - quant[1]), 0.0).astype(np.float32)
            return depth
        return (img.astype(np.float32) / 1000.0).astype(np.float32)
    enc = str(msg.encoding).upper()
    h, w = int(msg.height), int(msg.width)
    order = ">" if int(msg.is_bigendian) else "<"
    if enc == "32FC1":
        depth = _rows(msg, 4, 1).copy().view(f"{order}f4").reshape(h, w).astype(np.float32)
        return np.where(np.isfinite(depth), depth, 0.0).astype(np.float32)
    if enc in ("16UC1", "MONO16"):
        mm = _rows(msg, 2, 1).copy().view(f"{order}u2").reshape(h, w)
        return (mm.astype(np.float32) / 1000.0).astype(np.float32)
    raise rm.RosCodecError(f"unsupported depth encoding {msg.encoding!r}")


def intrinsics_from_info(msg: Any) -> CameraIntrinsics:
    k = [float(v) for v in msg.k]
    return CameraIntrinsics(fx=k[0], fy=k[4], cx=k[2], cy=k[5], width=int(msg.width), height=int(msg.height))


# --- transforms ---------------------------------------------------------------------------


class TransformTree:
    """The newest parent_from_child of every edge; looks up world_from_<frame> by walking up."""

    def __init__(self) -> None:
        self._edges: dict[str, tuple[str, npt.NDArray[np.float64]]] = {}

    def add(self, msg: Any) -> None:
        for tf in msg.transforms:
            child, parent = norm_topic(str(tf.child_frame_id)), norm_topic(str(tf.header.frame_id))
            if child and parent and child != parent:
                self._edges[child] = (parent, rm.matrix_from_transform(tf.transform))

    def lookup(self, frame: str, world: str | None) -> npt.NDArray[np.float64] | None:
        """world_from_frame; None when ``frame`` is not connected to ``world`` (or to any root)."""
        frame = norm_topic(frame)
        out = np.eye(4)
        seen: set[str] = set()
        while frame != world and frame in self._edges and frame not in seen:
            seen.add(frame)
            parent, parent_from_child = self._edges[frame]
            out = parent_from_child @ out
            frame = parent
        if world is not None and frame != world:
            return None
        return out if seen or frame == world else None


# --- the decoder ------------------------------------------------------------------------------


class RosDecoder:
    """Turns a time-ordered stream of ROS messages into observations (see the module doc)."""

    def __init__(self, topic_map: TopicMap, *, default_intrinsics: CameraIntrinsics | None = None) -> None:
        self.map = topic_map
        self.tree = TransformTree()
        self._info: CameraIntrinsics | None = None
        self._default_intrinsics = default_intrinsics
        self._color: tuple[float, npt.NDArray[np.uint8], str] | None = None
        self._depth: tuple[float, npt.NDArray[np.float32], str] | None = None
        self._topics = {
            name: norm_topic(getattr(topic_map, name)) if getattr(topic_map, name) else None
            for name in ("color", "depth", "camera_info", "scan", "odom", "audio")
        }
        self._tf = {norm_topic(t) for t in topic_map.tf}
        self.warned_no_info = False
        self._frames_without_info = 0

    def reset(self) -> None:
        """Forget pending images (after a seek); keep camera info and transforms."""
        self._color = self._depth = None

    def decode(self, topic: str, msgtype: str, msg: Any, *, log_time_s: float) -> list[Observation]:
        """The observations completed by this message (often none). Raises RosCodecError."""
        topic = norm_topic(topic)
        t = self._topics
        if topic in self._tf:
            self.tree.add(msg)
            return []
        if topic == t["camera_info"]:
            self._info = intrinsics_from_info(msg)
            return []
        if topic == t["color"]:
            self._color = (self._stamp(msg, log_time_s), decode_color(msg, msgtype), str(msg.header.frame_id))
            return self._try_frame(depth_only=False)
        if topic == t["depth"]:
            self._depth = (self._stamp(msg, log_time_s), decode_depth(msg, msgtype), str(msg.header.frame_id))
            return self._try_frame(depth_only=t["color"] is None)
        if topic == t["scan"]:
            return [self._scan(msg, log_time_s)]
        if topic == t["odom"]:
            return [self._odom(msg, log_time_s)]
        if topic == t["audio"]:
            samples = np.asarray(msg.data, dtype=np.int16).reshape(-1)
            rate = 16000
            if msg.layout.dim and "@" in str(msg.layout.dim[0].label):
                rate = int(str(msg.layout.dim[0].label).split("@")[1].rstrip("Hz") or 16000)
            return [AudioChunk(stamp_s=log_time_s, samples=samples, sample_rate_hz=rate)]
        return []

    @staticmethod
    def _stamp(msg: Any, fallback_s: float) -> float:
        stamp = rm.stamp_to_s(msg.header.stamp)
        return stamp if stamp > 0 and math.isfinite(stamp) else fallback_s

    def _try_frame(self, *, depth_only: bool) -> list[Observation]:
        if self._depth is None:
            return []
        t_d, depth, depth_frame = self._depth
        if depth_only:
            rgb = np.full((*depth.shape, 3), 128, np.uint8)
        else:
            if self._color is None or abs(self._color[0] - t_d) > self.map.pair_tolerance_s:
                return []
            rgb = self._color[1]
        self._color = self._depth = None
        h, w = depth.shape
        if rgb.shape[:2] != (h, w):
            import cv2

            rgb = cv2.resize(rgb, (w, h), interpolation=cv2.INTER_AREA)
        info = self._info or self._default_intrinsics
        if info is None and self._frames_without_info < 3:
            self._frames_without_info += 1  # camera info may come a moment later (another stream)
            return []
        if info is None:
            if not self.warned_no_info:
                log.warning("no camera info: assuming a 58 deg horizontal field of view")
                self.warned_no_info = True
            info = CameraIntrinsics.from_fov(width=w, height=h, hfov_rad=math.radians(58.0))
        if (info.width, info.height) != (w, h):
            sx, sy = w / info.width, h / info.height
            info = CameraIntrinsics(
                fx=info.fx * sx, fy=info.fy * sy, cx=info.cx * sx, cy=info.cy * sy, width=w, height=h
            )
        camera_frame = self.map.camera_frame or depth_frame or "camera"
        world_from_camera = self.tree.lookup(camera_frame, self.map.world_frame)
        return [
            RgbdFrame(
                stamp_s=t_d,
                rgb=rgb,
                depth_m=depth,
                intrinsics=info,
                world_from_camera=np.eye(4) if world_from_camera is None else world_from_camera,
                frame_id=norm_topic(camera_frame) or "camera",
            )
        ]

    def _scan(self, msg: Any, log_time_s: float) -> LaserScan:
        frame = norm_topic(str(msg.header.frame_id)) or "laser"
        world_from_laser = self.tree.lookup(frame, self.map.world_frame)
        ranges = np.asarray(msg.ranges, dtype=np.float32).reshape(-1)
        rmin, rmax = float(msg.range_min), float(msg.range_max)
        if not 0 <= rmin < rmax:
            rmin, rmax = 0.0, max(float(np.nanmax(np.where(np.isfinite(ranges), ranges, 0))) + 1.0, 1.0)
        return LaserScan(
            stamp_s=self._stamp(msg, log_time_s),
            ranges_m=ranges,
            angle_min_rad=float(msg.angle_min),
            angle_increment_rad=float(msg.angle_increment),
            range_min_m=rmin,
            range_max_m=rmax,
            world_from_laser=np.eye(4) if world_from_laser is None else world_from_laser,
            frame_id=frame,
        )

    def _odom(self, msg: Any, log_time_s: float) -> Odometry:
        p, q = msg.pose.pose.position, msg.pose.pose.orientation
        yaw = math.atan2(
            2.0 * (float(q.w) * float(q.z) + float(q.x) * float(q.y)),
            1.0 - 2.0 * (float(q.y) ** 2 + float(q.z) ** 2),
        )
        return Odometry(
            stamp_s=self._stamp(msg, log_time_s),
            pose=Pose2D(x_m=float(p.x), y_m=float(p.y), yaw_rad=yaw),
            linear_mps=float(msg.twist.twist.linear.x),
            angular_radps=float(msg.twist.twist.angular.z),
        )
