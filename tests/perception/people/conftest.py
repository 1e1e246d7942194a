from pathlib import Path

import numpy as np
import pytest

from robot_io.messages import LaserScan


@pytest.fixture
def leg_bags(shared_data: Path) -> Path:
    d = shared_data / "laser" / "leg_tracker"
    if not d.is_dir():
        pytest.fail(f"leg_tracker bags not found at {d}")
    return d


def make_scan(
    ranges: np.ndarray, *, angle_min: float = -np.pi / 2, inc: float = np.radians(0.35)
) -> LaserScan:
    return LaserScan(
        stamp_s=0.0,
        ranges_m=np.asarray(ranges, dtype=np.float32),
        angle_min_rad=angle_min,
        angle_increment_rad=inc,
        range_min_m=0.03,
        range_max_m=11.0,
        world_from_laser=np.eye(4),
    )
