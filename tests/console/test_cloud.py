import math

import numpy as np
import pytest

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


def test_the_3d_view_marks_the_devices_and_redraws_one_only_when_it_is_switched():
    import viser

    from console.viewer.scene import SceneView
    from robot_io.sim import SimBackend
    from tests.support import free_port

    sim = SimBackend(realtime=False, image_size=(32, 24))
    server = viser.ViserServer(port=free_port(), verbose=False)
    try:
        view = SceneView(server, sim.floor_plan)
        view.update_devices(sim.devices())
        assert {name: on for name, (on, _, _) in view.devices_shown.items()} == {
            "lamp": False, "kitchen light": False, "dining light": False,
        }  # fmt: skip
        lamp_sphere = view.devices_shown["lamp"][1]
        assert lamp_sphere.name == "/world/devices/lamp"
        assert tuple(lamp_sphere.position) == pytest.approx(sim.floor_plan.device("lamp").position_m)
        view.update_devices(sim.devices())  # nothing changed: nothing is sent again
        assert view.devices_shown["lamp"][1] is lamp_sphere
        sim.set_device("lamp", True)
        kitchen = view.devices_shown["kitchen light"][1]
        view.update_devices(sim.devices())
        assert view.devices_shown["lamp"][0] is True and view.devices_shown["lamp"][1] is not lamp_sphere
        assert view.devices_shown["kitchen light"][1] is kitchen
    finally:
        server.stop()
