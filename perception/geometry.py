"""Camera geometry: depth images to point clouds, rigid transforms of point sets.

Conventions (DESIGN.md): optical camera frame z forward, x right, y down; metres; depth is
measured along the optical axis; 0 or NaN means no return. Transforms are 4x4 and named
``target_from_source``.
"""

from __future__ import annotations

from functools import lru_cache

import numpy as np
import numpy.typing as npt

from robot_io.messages import CameraIntrinsics


@lru_cache(maxsize=8)
def _pixel_rays(intrinsics: CameraIntrinsics) -> tuple[npt.NDArray[np.float32], npt.NDArray[np.float32]]:
    """Per-pixel (x/z, y/z) in the optical frame, flattened row-major, float32 (H*W,)."""
    k = intrinsics
    u = (np.arange(k.width, dtype=np.float32) - np.float32(k.cx)) / np.float32(k.fx)
    v = (np.arange(k.height, dtype=np.float32) - np.float32(k.cy)) / np.float32(k.fy)
    xs = np.broadcast_to(u[None, :], (k.height, k.width)).ravel()
    ys = np.broadcast_to(v[:, None], (k.height, k.width)).ravel()
    xs.flags.writeable = False
    ys.flags.writeable = False
    return xs, ys


def depth_to_points(
    depth_m: npt.NDArray[np.floating], intrinsics: CameraIntrinsics
) -> tuple[npt.NDArray[np.float32], npt.NDArray[np.bool_]]:
    """Back-project a depth image (H, W) into camera-frame points.

    Returns ``points_in_camera`` float32 (H*W, 3), one per pixel in row-major order (so
    ``rgb.reshape(-1, 3)[valid]`` gives the matching colours), and ``valid`` bool (H*W,):
    finite and > 0. Invalid pixels have points (0, 0, 0).
    """
    h, w = intrinsics.height, intrinsics.width
    if depth_m.shape != (h, w):
        raise ValueError(f"depth_m must be {h}x{w} to match the intrinsics, got shape {depth_m.shape}")
    z = np.asarray(depth_m, np.float32).ravel()
    valid = np.isfinite(z) & (z > 0)
    z = np.where(valid, z, np.float32(0.0))
    xs, ys = _pixel_rays(intrinsics)
    points = np.empty((h * w, 3), np.float32)
    np.multiply(xs, z, out=points[:, 0])
    np.multiply(ys, z, out=points[:, 1])
    points[:, 2] = z
    return points, valid


def transform_points(
    target_from_source: npt.NDArray[np.floating], points: npt.ArrayLike
) -> npt.NDArray[np.floating]:
    """Apply a 4x4 rigid transform to (N, 3) points; keeps float32 input as float32."""
    t = np.asarray(target_from_source)
    if t.shape != (4, 4):
        raise ValueError(f"transform must be 4x4, got shape {t.shape}")
    p = np.asarray(points)
    if p.ndim != 2 or p.shape[1] != 3:
        raise ValueError(f"points must be (N, 3), got shape {p.shape}")
    dtype = np.float32 if p.dtype == np.float32 else np.float64
    src = p.astype(dtype, copy=False)
    rot, trans = t[:3, :3].astype(dtype), t[:3, 3].astype(dtype)
    # Column by column rather than ``src @ rot.T``: for (N, 3) x (3, 3) BLAS spins up threads
    # and is many times slower on a busy machine.
    out = np.empty((len(src), 3), dtype)
    for i in range(3):
        out[:, i] = src[:, 0] * rot[i, 0] + src[:, 1] * rot[i, 1] + src[:, 2] * rot[i, 2] + trans[i]
    return out


def project_points(
    points_in_camera: npt.ArrayLike, intrinsics: CameraIntrinsics
) -> tuple[npt.NDArray[np.float64], npt.NDArray[np.bool_]]:
    """Pixel coordinates (N, 2) as (u, v) of camera-frame points, and whether each is in
    front of the camera (z > 0) and inside the image."""
    p = np.asarray(points_in_camera, np.float64).reshape(-1, 3)
    z = p[:, 2]
    front = z > 1e-9
    safe = np.where(front, z, 1.0)
    u = intrinsics.fx * p[:, 0] / safe + intrinsics.cx
    v = intrinsics.fy * p[:, 1] / safe + intrinsics.cy
    inside = front & (u >= -0.5) & (u < intrinsics.width - 0.5) & (v >= -0.5) & (v < intrinsics.height - 0.5)
    return np.stack([u, v], axis=1), inside
