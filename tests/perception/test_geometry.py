import math

import numpy as np
import pytest

from perception.geometry import depth_to_points, project_points, transform_points
from robot_io.messages import CameraIntrinsics

K = CameraIntrinsics(fx=500.0, fy=480.0, cx=31.5, cy=23.5, width=64, height=48)


def test_principal_point_back_projects_onto_the_optical_axis() -> None:
    depth = np.full((48, 64), 2.0, np.float32)
    pts, valid = depth_to_points(depth, K)
    assert pts.shape == (64 * 48, 3) and pts.dtype == np.float32 and valid.all()
    # pixel (u=31.5, v=23.5) lies between four pixels: their mean is on the axis
    corner = pts.reshape(48, 64, 3)[23:25, 31:33].reshape(-1, 3).mean(axis=0)
    np.testing.assert_allclose(corner, (0.0, 0.0, 2.0), atol=1e-6)


def test_pixel_geometry_matches_pinhole_model() -> None:
    depth = np.zeros((48, 64), np.float32)
    depth[10, 50] = 3.0
    pts, valid = depth_to_points(depth, K)
    assert valid.sum() == 1
    x, y, z = pts[valid][0]
    assert z == pytest.approx(3.0)
    assert x == pytest.approx((50 - 31.5) / 500.0 * 3.0)
    assert y == pytest.approx((10 - 23.5) / 480.0 * 3.0)


def test_invalid_depth_is_masked() -> None:
    depth = np.ones((48, 64), np.float32)
    depth[0, 0] = 0.0
    depth[0, 1] = np.nan
    depth[0, 2] = np.inf
    depth[0, 3] = -1.0
    pts, valid = depth_to_points(depth, K)
    assert not valid[:4].any() and valid[4:].all()
    assert np.all(pts[:4] == 0.0)


def test_project_round_trip() -> None:
    rng = np.random.default_rng(0)
    depth = rng.uniform(0.5, 4.5, (48, 64)).astype(np.float32)
    pts, _ = depth_to_points(depth, K)
    uv, inside = project_points(pts, K)
    assert inside.all()
    vv, uu = np.mgrid[0:48, 0:64]
    np.testing.assert_allclose(uv[:, 0], uu.ravel(), atol=1e-3)
    np.testing.assert_allclose(uv[:, 1], vv.ravel(), atol=1e-3)


def test_transform_points_rotation_and_translation() -> None:
    c, s = math.cos(math.pi / 2), math.sin(math.pi / 2)
    t = np.array([[c, -s, 0, 1.0], [s, c, 0, 2.0], [0, 0, 1, 3.0], [0, 0, 0, 1]])
    out = transform_points(t, np.array([[1.0, 0.0, 0.0], [0.0, 0.0, 1.0]]))
    np.testing.assert_allclose(out, [[1.0, 3.0, 3.0], [1.0, 2.0, 4.0]], atol=1e-12)
    assert transform_points(t, np.zeros((5, 3), np.float32)).dtype == np.float32
    assert transform_points(t, np.zeros((0, 3))).shape == (0, 3)


def test_bad_shapes_raise() -> None:
    with pytest.raises(ValueError, match="48x64"):
        depth_to_points(np.zeros((10, 10), np.float32), K)
    with pytest.raises(ValueError, match="4x4"):
        transform_points(np.eye(3), np.zeros((1, 3)))
    with pytest.raises(ValueError, match=r"\(N, 3\)"):
        transform_points(np.eye(4), np.zeros((3,)))
