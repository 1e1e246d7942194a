"""Configuration of the simulated home backend."""

from __future__ import annotations

import math
from dataclasses import dataclass, field, fields

from ..messages import Pose2D


class SimConfigError(ValueError):
    """A :class:`SimConfig` field is out of range or of the wrong type."""


@dataclass(frozen=True, kw_only=True)
class SimConfig:
    """Everything the simulated home can be asked to change. Units in the names."""

    # camera: ASUS Xtion model, square pixels, the horizontal FOV is kept at every resolution
    camera_rate_hz: float = 15.0
    image_size: tuple[int, int] = (320, 240)  # width, height in pixels
    camera_hfov_deg: float = 58.0
    camera_height_m: float = 1.0
    camera_forward_m: float = 0.1
    camera_pitch_deg: float = 15.0  # downwards
    depth_min_m: float = 0.5
    depth_max_m: float = 4.5
    depth_noise_m: float = 0.0  # std of the depth noise at 1 m; it grows with depth squared
    # room light: scales the ambient + key-light shading (the robot's headlight is unchanged),
    # tints it per channel, and sets the key light's direction (world frame, towards the light)
    light_intensity: float = 1.0
    light_color_rgb: tuple[float, float, float] = (1.0, 1.0, 1.0)
    light_direction: tuple[float, float, float] = (0.3, 0.2, 1.0)
    # laser: planar, centred on the base's x axis
    laser_rate_hz: float = 10.0
    laser_fov_deg: float = 180.0
    laser_resolution_deg: float = 0.5
    laser_range_min_m: float = 0.05
    laser_range_max_m: float = 8.0
    laser_height_m: float = 0.3
    laser_forward_m: float = 0.15
    # base
    odom_rate_hz: float = 50.0
    robot_radius_m: float = 0.25
    start_pose: Pose2D = field(default_factory=lambda: Pose2D(x_m=3.0, y_m=2.0, yaw_rad=math.pi / 2))
    goto_linear_mps: float = 0.4
    goto_angular_radps: float = 1.0
    pick_reach_m: float = 0.8  # from the robot's edge to the object
    # world
    devices_on: tuple[str, ...] = ()  # the devices (by name) switched on at the start
    people: int = 0
    seed: int = 0
    realtime: bool = True  # False: no thread; the caller steps the simulation

    def __post_init__(self) -> None:
        if isinstance(self.start_pose, tuple | list):
            x, y, yaw = self.start_pose
            object.__setattr__(self, "start_pose", Pose2D(x_m=float(x), y_m=float(y), yaw_rad=float(yaw)))
        if not isinstance(self.start_pose, Pose2D):
            raise SimConfigError(
                f"start_pose must be a Pose2D or (x_m, y_m, yaw_rad), got {self.start_pose!r}"
            )
        size = tuple(self.image_size)
        if len(size) != 2 or not all(isinstance(v, int) and not isinstance(v, bool) for v in size):
            raise SimConfigError(f"image_size must be (width, height) integers, got {self.image_size!r}")
        object.__setattr__(self, "image_size", size)
        w, h = size
        if not (16 <= w <= 1920 and 12 <= h <= 1440):
            raise SimConfigError(f"image_size must be within 16x12 .. 1920x1440 pixels, got {w}x{h}")
        for name in ("camera_rate_hz", "laser_rate_hz", "odom_rate_hz"):
            value = getattr(self, name)
            if not (isinstance(value, int | float) and math.isfinite(value) and 0 < value <= 1000):
                raise SimConfigError(f"{name} must be in (0, 1000] Hz, got {value!r}")
        if not 10.0 <= self.camera_hfov_deg <= 170.0:
            raise SimConfigError(f"camera_hfov_deg must be in [10, 170], got {self.camera_hfov_deg}")
        if not 0.0 <= self.depth_min_m < self.depth_max_m:
            raise SimConfigError(
                f"need 0 <= depth_min_m < depth_max_m, got {self.depth_min_m}, {self.depth_max_m}"
            )
        if not 0.0 <= self.laser_range_min_m < self.laser_range_max_m:
            raise SimConfigError(
                f"need 0 <= laser_range_min_m < laser_range_max_m, got {self.laser_range_min_m}, {self.laser_range_max_m}"
            )
        if not (0 < self.laser_fov_deg <= 360 and 0 < self.laser_resolution_deg <= self.laser_fov_deg):
            raise SimConfigError("laser_fov_deg must be in (0, 360] and laser_resolution_deg in (0, fov]")
        if not (math.isfinite(self.depth_noise_m) and self.depth_noise_m >= 0):
            raise SimConfigError(f"depth_noise_m must be >= 0, got {self.depth_noise_m}")
        if not (math.isfinite(self.light_intensity) and 0.0 <= self.light_intensity <= 4.0):
            raise SimConfigError(f"light_intensity must be in [0, 4], got {self.light_intensity}")
        for name in ("light_color_rgb", "light_direction"):
            value = tuple(float(v) for v in getattr(self, name))
            if len(value) != 3 or not all(math.isfinite(v) for v in value):
                raise SimConfigError(f"{name} must be 3 finite numbers, got {getattr(self, name)!r}")
            object.__setattr__(self, name, value)
        if not all(0.0 <= v <= 2.0 for v in self.light_color_rgb):
            raise SimConfigError(f"light_color_rgb must be in [0, 2] per channel, got {self.light_color_rgb}")
        if math.hypot(*self.light_direction) < 1e-6:
            raise SimConfigError("light_direction must not be the zero vector")
        if isinstance(self.devices_on, str) or not all(isinstance(d, str) for d in self.devices_on):
            raise SimConfigError(f"devices_on must be a list of device names, got {self.devices_on!r}")
        object.__setattr__(self, "devices_on", tuple(self.devices_on))
        if not (isinstance(self.people, int) and 0 <= self.people <= 20):
            raise SimConfigError(f"people must be an integer in [0, 20], got {self.people!r}")
        if not isinstance(self.seed, int):
            raise SimConfigError(f"seed must be an integer, got {self.seed!r}")
        if not 0.1 <= self.robot_radius_m <= 0.5:
            raise SimConfigError(f"robot_radius_m must be in [0.1, 0.5], got {self.robot_radius_m}")
        for name in ("goto_linear_mps", "goto_angular_radps", "pick_reach_m", "camera_height_m"):
            if not getattr(self, name) > 0:
                raise SimConfigError(f"{name} must be positive, got {getattr(self, name)}")

    @classmethod
    def field_names(cls) -> tuple[str, ...]:
        return tuple(f.name for f in fields(cls))
