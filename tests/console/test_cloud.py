import math

import numpy as np

from console.viewer.cloud import CloudEncoder
from perception.geometry import depth_to_points
from robot_io.messages import CameraIntrinsics, RgbdFrame


def make_frame(depth: np.ndarray) -> RgbdFrame:
    h, w = depth.shape
    intr = CameraIntrinsics.from_fov(width=w, height=h, hfov_rad=math.radians(58))
    rgb = np.arange(h * w * 3, dtype=np.uint32).reshape(h, w, 3).astype(np.uint8)
    return RgbdFrame(stamp_s=0.0, rgb=rgb, depth_m=depth, intrinsics=intr, world_from_camera=np.eye(4))


def test_encoder_matches_back_projection_and_drops_no_returns():
    rng = np.random.default_rng(0)
    depth = rng.uniform(0.5, 4.5, (24, 32)).astype(np.float32)
    depth[0, :5] = 0.0
    depth[3, 7] = np.nan
    frame = make_frame(depth)
    cloud = CloudEncoder().encode(frame)
    points, valid = depth_to_points(depth, frame.intrinsics)
    assert cloud.source_points == int(valid.sum()) == depth.size - 6
    assert cloud.points_in_camera.dtype == np.float16 and cloud.colors.dtype == np.uint8
    # float16 keeps ~3 significant digits: < 2.5 mm at 4.5 m
    np.testing.assert_allclose(cloud.points_in_camera.astype(np.float32), points[valid], atol=2.5e-3)
    np.testing.assert_array_equal(cloud.colors, frame.rgb.reshape(-1, 3)[valid])


def test_large_clouds_are_downsampled_under_the_cap():
    depth = np.full((120, 160), 2.0, np.float32)
    frame = make_frame(depth)
    cloud = CloudEncoder(max_points=5000).encode(frame)
    assert cloud.source_points == 120 * 160
    assert 2500 < len(cloud.points_in_camera) <= 5000  # stride 2: 60 x 80 = 4800
    assert len(cloud.colors) == len(cloud.points_in_camera)
    full, _ = depth_to_points(depth, frame.intrinsics)
    kept = full.reshape(120, 160, 3)[::2, ::2].reshape(-1, 3)
    np.testing.assert_allclose(cloud.points_in_camera.astype(np.float32), kept, atol=2.5e-3)


def test_all_invalid_depth_gives_an_empty_cloud():
    cloud = CloudEncoder().encode(make_frame(np.full((12, 16), np.nan, np.float32)))
    assert cloud.points_in_camera.shape == (0, 3) and cloud.source_points == 0
