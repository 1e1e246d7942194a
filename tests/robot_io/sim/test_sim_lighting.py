"""Room lighting options of the simulated home: defaults unchanged, intensity, tint, direction."""

import numpy as np
import pytest

from robot_io.messages import Pose2D
from robot_io.sim import SimBackend, SimConfig, SimConfigError

POSE = Pose2D(x_m=3.0, y_m=2.0, yaw_rad=0.0)


def render(**light: object) -> np.ndarray:
    sim = SimBackend(realtime=False, image_size=(64, 48), **light)
    sim.set_pose(POSE)
    frame = sim.render_rgbd()
    return frame.rgb.astype(np.float64)


def test_default_lighting_is_the_original_shading() -> None:
    explicit = render(light_intensity=1.0, light_color_rgb=(1.0, 1.0, 1.0), light_direction=(0.3, 0.2, 1.0))
    assert np.array_equal(render(), explicit)


def test_intensity_and_tint_change_the_image_not_the_depth() -> None:
    base = render()
    dim = render(light_intensity=0.5)
    bright = render(light_intensity=1.6)
    assert dim.mean() < base.mean() < bright.mean()
    warm = render(light_color_rgb=(1.0, 0.8, 0.6))
    assert warm[..., 0].mean() == pytest.approx(base[..., 0].mean(), abs=1.0)
    assert warm[..., 2].mean() < base[..., 2].mean() - 5
    sims = [SimBackend(realtime=False, image_size=(64, 48), light_intensity=v) for v in (0.5, 1.5)]
    for s in sims:
        s.set_pose(POSE)
    d0, d1 = (s.render_rgbd().depth_m for s in sims)
    assert np.array_equal(d0, d1)


def test_light_direction_changes_the_shading() -> None:
    assert not np.array_equal(render(), render(light_direction=(-1.0, 0.5, 0.3)))


@pytest.mark.parametrize(
    "bad",
    [
        {"light_intensity": -0.1},
        {"light_intensity": float("nan")},
        {"light_color_rgb": (1.0, 1.0)},
        {"light_color_rgb": (3.0, 1.0, 1.0)},
        {"light_direction": (0.0, 0.0, 0.0)},
    ],
)
def test_bad_lighting_is_rejected(bad: dict[str, object]) -> None:
    with pytest.raises(SimConfigError):
        SimConfig(**bad)  # type: ignore[arg-type]
