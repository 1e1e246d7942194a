"""Typed messages that cross the robot boundary.

Observations (what the robot senses) and commands (what the console asks for) are frozen
dataclasses. Numpy fields are documented by shape and dtype and validated in
``__post_init__`` so that a malformed message fails where it is made, with a message that
says what was wrong, instead of deep inside perception.

Frames follow REP 103/105: ``world`` (z up), ``base_link`` (x forward, y left, z up) and the
optical ``camera`` frame (z forward, x right, y down). Angles in radians, lengths in metres.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Literal

import numpy as np
import numpy.typing as npt


class MessageError(ValueError):
    """A message was built with data of the wrong shape, dtype or range."""


def _check_array(
    name: str,
    value: object,
    *,
    dtype: npt.DTypeLike,
    ndim: int,
    shape: tuple[int | None, ...] | None = None,
) -> None:
    if not isinstance(value, np.ndarray):
        raise MessageError(f"{name} must be a numpy array, got {type(value).__name__}")
    if value.dtype != np.dtype(dtype):
        raise MessageError(f"{name} must have dtype {np.dtype(dtype)}, got {value.dtype}")
    if value.ndim != ndim:
        raise MessageError(f"{name} must have {ndim} dimensions, got shape {value.shape}")
    if shape is not None:
        for axis, (want, got) in enumerate(zip(shape, value.shape, strict=True)):
            if want is not None and want != got:
                raise MessageError(f"{name} must have size {want} on axis {axis}, got shape {value.shape}")


def _check_finite(name: str, value: float) -> None:
    if not math.isfinite(value):
        raise MessageError(f"{name} must be finite, got {value}")


def _check_transform(name: str, value: object) -> None:
    _check_array(name, value, dtype=np.float64, ndim=2, shape=(4, 4))
    assert isinstance(value, np.ndarray)
    if not np.all(np.isfinite(value)):
        raise MessageError(f"{name} contains NaN or inf")
    if not np.allclose(value[3], (0.0, 0.0, 0.0, 1.0)):
        raise MessageError(f"{name} last row must be [0, 0, 0, 1], got {value[3]}")


@dataclass(frozen=True, kw_only=True)
class CameraIntrinsics:
    """Pinhole model in pixels. The image is ``width`` x ``height``."""

    fx: float
    fy: float
    cx: float
    cy: float
    width: int
    height: int

    def __post_init__(self) -> None:
        for name in ("fx", "fy", "cx", "cy"):
            _check_finite(name, getattr(self, name))
        if self.fx <= 0 or self.fy <= 0:
            raise MessageError(f"focal lengths must be positive, got fx={self.fx} fy={self.fy}")
        if self.width <= 0 or self.height <= 0:
            raise MessageError(f"image size must be positive, got {self.width}x{self.height}")

    @classmethod
    def from_fov(cls, *, width: int, height: int, hfov_rad: float) -> CameraIntrinsics:
        """Square pixels, principal point at the image centre, horizontal field of view."""
        fx = (width / 2.0) / math.tan(hfov_rad / 2.0)
        return cls(fx=fx, fy=fx, cx=(width - 1) / 2.0, cy=(height - 1) / 2.0, width=width, height=height)

    @property
    def matrix(self) -> npt.NDArray[np.float64]:
        """The 3x3 camera matrix K."""
        return np.array([[self.fx, 0.0, self.cx], [0.0, self.fy, self.cy], [0.0, 0.0, 1.0]])


@dataclass(frozen=True, kw_only=True)
class Pose2D:
    """A planar pose in the world frame."""

    x_m: float
    y_m: float
    yaw_rad: float

    def __post_init__(self) -> None:
        for name in ("x_m", "y_m", "yaw_rad"):
            _check_finite(name, getattr(self, name))


@dataclass(frozen=True, kw_only=True)
class GroundTruth:
    """What a simulator knows about a frame and a real sensor never tells.

    ``instance_ids`` is int32 HxW: 0 for background/structure, otherwise an object or person
    instance id, looked up in ``instance_classes`` (id -> semantic class, e.g. "mug",
    "person"). ``room`` is the area the robot stands in.
    """

    instance_ids: npt.NDArray[np.int32]
    instance_classes: dict[int, str]
    room: str
    people_ids: tuple[int, ...] = ()

    def __post_init__(self) -> None:
        _check_array("instance_ids", self.instance_ids, dtype=np.int32, ndim=2)


@dataclass(frozen=True, kw_only=True)
class RgbdFrame:
    """A registered colour + depth image.

    rgb: uint8 (H, W, 3). depth_m: float32 (H, W), metres along the optical axis, 0 or NaN
    where the sensor had no return. ``world_from_camera``: float64 (4, 4), the optical camera
    frame in the world frame at ``stamp_s``.
    """

    stamp_s: float
    rgb: npt.NDArray[np.uint8]
    depth_m: npt.NDArray[np.float32]
    intrinsics: CameraIntrinsics
    world_from_camera: npt.NDArray[np.float64]
    frame_id: str = "camera"
    ground_truth: GroundTruth | None = None

    def __post_init__(self) -> None:
        _check_finite("stamp_s", self.stamp_s)
        h, w = self.intrinsics.height, self.intrinsics.width
        _check_array("rgb", self.rgb, dtype=np.uint8, ndim=3, shape=(h, w, 3))
        _check_array("depth_m", self.depth_m, dtype=np.float32, ndim=2, shape=(h, w))
        _check_transform("world_from_camera", self.world_from_camera)
        if self.ground_truth is not None and self.ground_truth.instance_ids.shape != (h, w):
            raise MessageError(
                f"ground_truth.instance_ids must be {h}x{w}, got {self.ground_truth.instance_ids.shape}"
            )


@dataclass(frozen=True, kw_only=True)
class LaserScan:
    """A planar scan, as sensor_msgs/LaserScan.

    ranges_m: float32 (N,), ray i at ``angle_min_rad + i * angle_increment_rad`` in the laser
    frame; inf or NaN = no return. ``world_from_laser`` is float64 (4, 4).
    """

    stamp_s: float
    ranges_m: npt.NDArray[np.float32]
    angle_min_rad: float
    angle_increment_rad: float
    range_min_m: float
    range_max_m: float
    world_from_laser: npt.NDArray[np.float64]
    frame_id: str = "laser"

    def __post_init__(self) -> None:
        _check_finite("stamp_s", self.stamp_s)
        _check_array("ranges_m", self.ranges_m, dtype=np.float32, ndim=1)
        if self.ranges_m.size == 0:
            raise MessageError("ranges_m must not be empty")
        for name in ("angle_min_rad", "angle_increment_rad", "range_min_m", "range_max_m"):
            _check_finite(name, getattr(self, name))
        if self.angle_increment_rad <= 0:
            raise MessageError(f"angle_increment_rad must be positive, got {self.angle_increment_rad}")
        if not 0 <= self.range_min_m < self.range_max_m:
            raise MessageError(
                f"need 0 <= range_min_m < range_max_m, got {self.range_min_m}, {self.range_max_m}"
            )
        _check_transform("world_from_laser", self.world_from_laser)

    @property
    def angles_rad(self) -> npt.NDArray[np.float64]:
        return self.angle_min_rad + self.angle_increment_rad * np.arange(self.ranges_m.size, dtype=np.float64)

    def points_in_world(self) -> npt.NDArray[np.float64]:
        """Valid returns as (M, 3) points in the world frame."""
        r = self.ranges_m.astype(np.float64)
        valid = np.isfinite(r) & (r >= self.range_min_m) & (r <= self.range_max_m)
        a = self.angles_rad[valid]
        pts = np.stack([r[valid] * np.cos(a), r[valid] * np.sin(a), np.zeros(a.size)], axis=1)
        world: npt.NDArray[np.float64] = pts @ self.world_from_laser[:3, :3].T + self.world_from_laser[:3, 3]
        return world


@dataclass(frozen=True, kw_only=True)
class Odometry:
    """The base's pose in the world frame and its body-frame velocity."""

    stamp_s: float
    pose: Pose2D
    linear_mps: float
    angular_radps: float

    def __post_init__(self) -> None:
        _check_finite("stamp_s", self.stamp_s)
        _check_finite("linear_mps", self.linear_mps)
        _check_finite("angular_radps", self.angular_radps)


@dataclass(frozen=True, kw_only=True)
class AudioChunk:
    """Mono PCM audio: samples int16 (N,) at ``sample_rate_hz``."""

    stamp_s: float
    samples: npt.NDArray[np.int16]
    sample_rate_hz: int = 16000

    def __post_init__(self) -> None:
        _check_finite("stamp_s", self.stamp_s)
        _check_array("samples", self.samples, dtype=np.int16, ndim=1)
        if self.sample_rate_hz <= 0:
            raise MessageError(f"sample_rate_hz must be positive, got {self.sample_rate_hz}")


Observation = RgbdFrame | LaserScan | Odometry | AudioChunk


# --- commands -------------------------------------------------------------------------------


@dataclass(frozen=True, kw_only=True)
class VelocityCommand:
    """Body-frame velocity for the differential-drive base (geometry_msgs/Twist subset)."""

    linear_mps: float
    angular_radps: float

    def __post_init__(self) -> None:
        _check_finite("linear_mps", self.linear_mps)
        _check_finite("angular_radps", self.angular_radps)

    @property
    def is_zero(self) -> bool:
        return self.linear_mps == 0.0 and self.angular_radps == 0.0


@dataclass(frozen=True, kw_only=True)
class GoTo:
    """Navigate the base to a pose in the world frame (``yaw_rad`` None = any heading)."""

    x_m: float
    y_m: float
    yaw_rad: float | None = None

    def __post_init__(self) -> None:
        _check_finite("x_m", self.x_m)
        _check_finite("y_m", self.y_m)
        if self.yaw_rad is not None:
            _check_finite("yaw_rad", self.yaw_rad)


@dataclass(frozen=True, kw_only=True)
class Stop:
    """Stop the base now and cancel any navigation goal."""

    reason: str = "stop requested"


@dataclass(frozen=True, kw_only=True)
class Say:
    """Speak ``text`` on the robot."""

    text: str

    def __post_init__(self) -> None:
        if not self.text.strip():
            raise MessageError("Say.text must not be empty")


@dataclass(frozen=True, kw_only=True)
class PickUp:
    """Grasp the object named ``target`` (a name, class or instance id as text) within reach."""

    target: str

    def __post_init__(self) -> None:
        if not self.target.strip():
            raise MessageError("PickUp.target must not be empty")


@dataclass(frozen=True, kw_only=True)
class PutDown:
    """Put the held object down on the surface ``on`` (None = the nearest reachable one)."""

    on: str | None = None


@dataclass(frozen=True, kw_only=True)
class SwitchDevice:
    """Switch the device named ``device`` (a lamp, a light) on or off; the robot must stand
    at its switch."""

    device: str
    on: bool

    def __post_init__(self) -> None:
        if not self.device.strip():
            raise MessageError("SwitchDevice.device must not be empty")
        if not isinstance(self.on, bool):
            raise MessageError(f"SwitchDevice.on must be true or false, got {self.on!r}")


Command = VelocityCommand | GoTo | Stop | Say | PickUp | PutDown | SwitchDevice


@dataclass(frozen=True, kw_only=True)
class AppliedCommand:
    """What the safety gate let through for one requested command.

    ``applied`` is what the backend received (None when the gate refused it); ``clipped`` is
    True when it differs from ``requested``, and ``reason`` says why.
    """

    requested: Command
    applied: Command | None
    clipped: bool = False
    reason: str | None = None
    source: Literal["operator", "watchdog", "estop", "executor"] = "operator"
