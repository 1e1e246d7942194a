"""Geometry of the simulated sensors: ranges against known walls, projection round trips,
ground truth ids, depth validity and noise."""

import math

import numpy as np
import pytest

from perception.geometry import depth_to_points, transform_points
from robot_io.messages import Pose2D
from robot_io.sim import SimBackend
from robot_io.sim.home import ROOM_X_M


@pytest.fixture(scope="module")
def sim() -> SimBackend:
    return SimBackend(realtime=False)


def facing_east_wall(sim: SimBackend) -> None:
    # From (3, 2) looking +x: the left half of the image sees only floor and the east wall.
    sim.set_pose(Pose2D(x_m=3.0, y_m=2.0, yaw_rad=0.0))


def test_laser_hits_the_wall_at_the_right_range(sim: SimBackend) -> None:
    facing_east_wall(sim)
    scan = sim.render_scan()
    assert scan.ranges_m.shape == (361,)
    assert scan.angle_min_rad == pytest.approx(-math.pi / 2)
    assert scan.angle_increment_rad == pytest.approx(math.radians(0.5))
    laser_x = 3.0 + sim.config.laser_forward_m
    center = int(np.argmin(np.abs(scan.angles_rad)))
    assert scan.ranges_m[center] == pytest.approx(ROOM_X_M - laser_x, abs=0.01)
    i30 = int(np.argmin(np.abs(scan.angles_rad - math.radians(30))))
    assert scan.ranges_m[i30] == pytest.approx(
        (ROOM_X_M - laser_x) / math.cos(scan.angles_rad[i30]), abs=0.01
    )
    # every return in the world frame is on the floor plane of the laser
    pts = scan.points_in_world()
    assert np.allclose(pts[:, 2], sim.config.laser_height_m, atol=1e-6)


def test_depth_is_along_the_optical_axis(sim: SimBackend) -> None:
    facing_east_wall(sim)
    frame = sim.render_rgbd()
    h, w = frame.depth_m.shape
    assert (w, h) == sim.config.image_size
    cam_x = 3.0 + sim.config.camera_forward_m
    pitch = math.radians(sim.config.camera_pitch_deg)
    # the optical axis points down 15 deg and meets the wall above the floor
    expected = (ROOM_X_M - cam_x) / math.cos(pitch)
    center = frame.depth_m[h // 2 - 1 : h // 2 + 1, w // 2 - 1 : w // 2 + 1].mean()
    assert center == pytest.approx(expected, abs=0.01)


def test_back_projected_points_land_on_the_wall_and_floor(sim: SimBackend) -> None:
    facing_east_wall(sim)
    frame = sim.render_rgbd()
    pts, valid = depth_to_points(frame.depth_m, frame.intrinsics)
    world = transform_points(frame.world_from_camera, pts[valid])
    left = world[world[:, 1] > 2.05]  # left half of the image: nothing but floor and wall
    assert len(left) > 1000
    on_floor = np.abs(left[:, 2]) < 0.01
    on_wall = np.abs(left[:, 0] - ROOM_X_M) < 0.01
    assert on_floor.sum() > 100 and on_wall.sum() > 100
    assert np.all(on_floor | on_wall)


def test_depth_range_and_dtypes(sim: SimBackend) -> None:
    sim.set_pose(Pose2D(x_m=5.5, y_m=0.4, yaw_rad=math.radians(135)))  # looking across the room
    frame = sim.render_rgbd()
    d = frame.depth_m
    assert d.dtype == np.float32 and frame.rgb.dtype == np.uint8
    valid = d > 0
    assert valid.mean() > 0.2 and (~valid).any()  # the far wall is beyond 4.5 m
    assert d[valid].min() >= 0.5 and d[valid].max() <= 4.5
    assert np.all(np.isfinite(d))


def test_ground_truth_ids_match_the_object_seen(sim: SimBackend) -> None:
    place = sim.floor_plan.place("table")
    assert place is not None
    sim.set_pose(Pose2D(x_m=place.x_m, y_m=place.y_m, yaw_rad=place.yaw_rad))
    frame = sim.render_rgbd()
    gt = frame.ground_truth
    assert gt is not None and gt.room == "dining"
    mug = next(o for o in sim.objects() if o.name == "coffee mug")
    assert gt.instance_classes[mug.id] == "mug"
    mask = gt.instance_ids == mug.id
    assert mask.sum() > 50
    pts, valid = depth_to_points(frame.depth_m, frame.intrinsics)
    sel = mask.ravel() & valid
    world = transform_points(frame.world_from_camera, pts[sel])
    lo = np.array(mug.box.center_m) - np.array(mug.box.size_m) / 2 - 0.015
    hi = np.array(mug.box.center_m) + np.array(mug.box.size_m) / 2 + 0.015
    # the mug's box is axis-aligned in its own frame; use its horizontal radius instead
    r = np.hypot(world[:, 0] - mug.x_m, world[:, 1] - mug.y_m)
    assert r.max() < 0.075
    assert np.all((world[:, 2] >= lo[2]) & (world[:, 2] <= hi[2]))
    # the structure is 0 and every id in the image is known
    assert set(np.unique(gt.instance_ids)) - {0} <= set(gt.instance_classes)


def test_resolution_keeps_the_field_of_view() -> None:
    small = SimBackend(realtime=False)
    big = SimBackend(realtime=False, image_size=(640, 480))
    ks, kb = small.intrinsics, big.intrinsics
    assert (kb.width, kb.height) == (640, 480)
    assert kb.fx == pytest.approx(2 * ks.fx)
    hfov = 2 * math.degrees(math.atan(kb.width / 2 / kb.fx))
    vfov = 2 * math.degrees(math.atan(kb.height / 2 / kb.fy))
    assert hfov == pytest.approx(58.0) and vfov == pytest.approx(45.0, abs=0.5)
    frame = big.render_rgbd()
    assert frame.rgb.shape == (480, 640, 3) and frame.ground_truth is not None


def test_depth_noise_grows_with_depth_squared() -> None:
    clean = SimBackend(realtime=False).render_rgbd().depth_m
    noisy = SimBackend(realtime=False, depth_noise_m=0.01).render_rgbd().depth_m
    both = (clean > 0) & (noisy > 0)
    err = (noisy[both] - clean[both]) / clean[both] ** 2
    assert np.std(err) == pytest.approx(0.01, rel=0.1)
    assert abs(np.mean(err)) < 0.001
