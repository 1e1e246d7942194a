import math

import numpy as np
import pytest

from robot_io.messages import (
    CameraIntrinsics,
    GroundTruth,
    LaserScan,
    MessageError,
    Odometry,
    Pose2D,
    RgbdFrame,
    Say,
    SwitchDevice,
    VelocityCommand,
)


def _intr(w: int = 8, h: int = 6) -> CameraIntrinsics:
    return CameraIntrinsics.from_fov(width=w, height=h, hfov_rad=math.radians(58))


def _frame(**overrides) -> RgbdFrame:
    intr = overrides.pop("intrinsics", _intr())
    kwargs = {
        "stamp_s": 1.0,
        "rgb": np.zeros((intr.height, intr.width, 3), np.uint8),
        "depth_m": np.ones((intr.height, intr.width), np.float32),
        "intrinsics": intr,
        "world_from_camera": np.eye(4),
    }
    kwargs.update(overrides)
    return RgbdFrame(**kwargs)


def test_valid_frame_is_frozen():
    frame = _frame()
    with pytest.raises(AttributeError):
        frame.stamp_s = 2.0  # type: ignore[misc]


@pytest.mark.parametrize(
    ("field", "value", "message"),
    [
        ("rgb", np.zeros((6, 8, 3), np.float32), "dtype uint8"),
        ("rgb", np.zeros((6, 8), np.uint8), "3 dimensions"),
        ("depth_m", np.ones((6, 9), np.float32), "axis 1"),
        ("depth_m", np.ones((6, 8), np.float64), "dtype float32"),
        ("depth_m", [[1.0]], "numpy array"),
        ("world_from_camera", np.eye(3), "axis 0"),
        ("world_from_camera", np.full((4, 4), np.nan), "NaN"),
        ("stamp_s", float("nan"), "finite"),
    ],
)
def test_frame_rejects_bad_data_with_a_clear_error(field, value, message):
    with pytest.raises(MessageError, match=message):
        _frame(**{field: value})


def test_nan_depth_is_allowed_as_no_return():
    depth = np.ones((6, 8), np.float32)
    depth[0, 0] = np.nan
    assert np.isnan(_frame(depth_m=depth).depth_m[0, 0])


def test_ground_truth_must_match_image_size():
    gt = GroundTruth(instance_ids=np.zeros((2, 2), np.int32), instance_classes={}, room="kitchen")
    with pytest.raises(MessageError, match="instance_ids"):
        _frame(ground_truth=gt)


def test_intrinsics_from_fov_matches_xtion():
    intr = CameraIntrinsics.from_fov(width=640, height=480, hfov_rad=math.radians(58))
    assert intr.fx == pytest.approx(577.3, abs=0.5)
    with pytest.raises(MessageError):
        CameraIntrinsics(fx=-1, fy=1, cx=0, cy=0, width=10, height=10)


def test_laser_points_in_world():
    world_from_laser = np.eye(4)
    world_from_laser[:3, 3] = (1.0, 2.0, 0.3)
    scan = LaserScan(
        stamp_s=0.0,
        ranges_m=np.array([1.0, np.inf, 2.0], np.float32),
        angle_min_rad=-math.pi / 2,
        angle_increment_rad=math.pi / 2,
        range_min_m=0.05,
        range_max_m=8.0,
        world_from_laser=world_from_laser,
    )
    pts = scan.points_in_world()
    np.testing.assert_allclose(pts, [[1.0, 1.0, 0.3], [1.0, 4.0, 0.3]], atol=1e-9)


def test_laser_rejects_empty_and_bad_ranges():
    with pytest.raises(MessageError, match="empty"):
        LaserScan(
            stamp_s=0.0,
            ranges_m=np.array([], np.float32),
            angle_min_rad=0.0,
            angle_increment_rad=0.01,
            range_min_m=0.0,
            range_max_m=1.0,
            world_from_laser=np.eye(4),
        )


def test_commands_validate():
    with pytest.raises(MessageError):
        VelocityCommand(linear_mps=float("inf"), angular_radps=0.0)
    with pytest.raises(MessageError, match="device must not be empty"):
        SwitchDevice(device=" ", on=True)
    with pytest.raises(MessageError, match="true or false"):
        SwitchDevice(device="lamp", on="yes")  # type: ignore[arg-type]
    with pytest.raises(MessageError):
        Say(text="   ")
    with pytest.raises(MessageError):
        Odometry(stamp_s=0.0, pose=Pose2D(x_m=0, y_m=0, yaw_rad=0), linear_mps=float("nan"), angular_radps=0)
