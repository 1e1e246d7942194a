"""Virtual turntable views and model acquisition from partial views (acquisition.py)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from perception.keypoints import CloudError, pose_error
from perception.keypoints.acquisition import (
    AcquisitionConfig,
    TurntableConfig,
    acquire_model,
    turntable_views,
)

MUSTARD = (
    Path(__file__).resolve().parents[3]
    / "robot_io"
    / "sim"
    / "assets"
    / "ycb"
    / "YcbMustardBottle"
    / "model.obj"
)


@pytest.fixture(scope="module")
def views():
    import trimesh

    mesh = trimesh.load(MUSTARD, force="mesh")
    cfg = TurntableConfig(n_views=6, step_deg=30.0, width_px=160, noise_m=0.0003, seed=1)
    return turntable_views(mesh.vertices, mesh.faces, cfg)


def test_turntable_views_see_the_object_from_turning_sides(views) -> None:
    assert len(views) == 6
    for v in views:
        assert len(v.points_in_camera) > 300
        assert (v.points_in_camera[:, 2] > 0.3).all()  # in front of the camera (optical z)
    # The same object point moves between views as the table turns by 30 degrees.
    rel = views[0].camera_from_object @ np.linalg.inv(views[1].camera_from_object)
    assert abs(pose_error(rel, np.eye(4))[1] - 30.0) < 1e-6


def test_acquired_model_chains_views_to_the_true_turns(views) -> None:
    model = acquire_model([v.points_in_camera for v in views])
    assert model.used.sum() >= 3  # views that fit worse than min_fitness are skipped
    first = views[0].camera_from_object
    for i in np.flatnonzero(model.used):
        truth = first @ np.linalg.inv(views[i].camera_from_object)
        dt, dr = pose_error(model.first_from_view[i], truth)
        assert dt < 0.04 and dr < 6.0, (i, dt, dr)  # chained: drift of a few cm on a 19 cm object
    # The merged model spans the whole bottle (0.19 m tall), more than any single view.
    assert np.ptp(model.points_m, axis=0).max() > 0.17
    assert len(model.points_m) > max(len(v.points_in_camera) for v in views) / 4


def test_acquisition_bad_input() -> None:
    with pytest.raises(CloudError, match="at least 2 views"):
        acquire_model([np.zeros((50, 3))])
    with pytest.raises(CloudError, match="NaN"):
        acquire_model([np.full((50, 3), np.nan), np.zeros((50, 3))])
    with pytest.raises(ValueError, match="voxel_m"):
        AcquisitionConfig(voxel_m=-1.0)
    with pytest.raises(ValueError):
        TurntableConfig(n_views=0)
