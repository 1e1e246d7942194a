"""Synthetic RGB-D frames: axis-aligned boxes on the floor, ray-cast into a depth image."""

import numpy as np

from robot_io.messages import CameraIntrinsics, RgbdFrame

K = CameraIntrinsics.from_fov(width=320, height=240, hfov_rad=np.radians(58))
CAMERA_Z_M = 1.1
# Optical frame (z forward, x right, y down) looking along world +x from (0, 0, 1.1).
WORLD_FROM_CAMERA = np.array(
    [[0.0, 0.0, 1.0, 0.0], [-1.0, 0.0, 0.0, 0.0], [0.0, -1.0, 0.0, CAMERA_Z_M], [0.0, 0.0, 0.0, 1.0]]
)

Box = tuple[tuple[float, float, float], tuple[float, float, float]]  # (min xyz, max xyz), world


def person_boxes(x: float, y: float, height: float = 1.75) -> list[Box]:
    """Body 0.45 m wide and 0.25 m deep up to the shoulders, a 0.2 m head on top."""
    head = 0.24
    return [
        ((x - 0.125, y - 0.225, 0.0), (x + 0.125, y + 0.225, height - head)),
        ((x - 0.1, y - 0.09, height - head), (x + 0.1, y + 0.09, height)),
    ]


def table_boxes(x: float, y: float) -> list[Box]:
    return [((x - 0.4, y - 0.6, 0.7), (x + 0.4, y + 0.6, 0.76))] + [
        ((x + dx - 0.03, y + dy - 0.03, 0.0), (x + dx + 0.03, y + dy + 0.03, 0.7))
        for dx in (-0.35, 0.35)
        for dy in (-0.55, 0.55)
    ]


def render(boxes: list[Box], *, stamp_s: float = 0.0) -> RgbdFrame:
    """Ray-cast axis-aligned boxes and the floor z = 0 into a depth image (slab method)."""
    v, u = np.mgrid[0 : K.height, 0 : K.width].astype(np.float64)
    rays_cam = np.stack([(u - K.cx) / K.fx, (v - K.cy) / K.fy, np.ones_like(u)], axis=-1).reshape(-1, 3)
    rot, origin = WORLD_FROM_CAMERA[:3, :3], WORLD_FROM_CAMERA[:3, 3]
    dirs = rays_cam @ rot.T  # world directions, with optical z = 1 so that t is the depth
    t_best = np.full(dirs.shape[0], np.inf)
    with np.errstate(divide="ignore", invalid="ignore"):
        t_floor = -origin[2] / dirs[:, 2]
        t_best = np.where((t_floor > 0) & np.isfinite(t_floor), t_floor, t_best)
        for lo, hi in boxes:
            t1 = (np.asarray(lo) - origin) / dirs
            t2 = (np.asarray(hi) - origin) / dirs
            t_near = np.nanmax(np.minimum(t1, t2), axis=1)
            t_far = np.nanmin(np.maximum(t1, t2), axis=1)
            hit = (t_near <= t_far) & (t_near > 0)
            t_best = np.where(hit & (t_near < t_best), t_near, t_best)
    depth = np.where(t_best < 8.0, t_best, 0.0).astype(np.float32).reshape(K.height, K.width)
    rgb = np.full((K.height, K.width, 3), 128, dtype=np.uint8)
    return RgbdFrame(
        stamp_s=stamp_s, rgb=rgb, depth_m=depth, intrinsics=K, world_from_camera=WORLD_FROM_CAMERA
    )
