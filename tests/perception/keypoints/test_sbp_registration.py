"""Registration of known models into scenes, and errors on bad input (registration.py)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from perception.keypoints import (
    CloudError,
    RegistrationConfig,
    SbpConfig,
    detect_keypoints,
    finite_points,
    pose_error,
    register_model,
)


def _pose(seed: int, t: tuple[float, float, float]) -> np.ndarray:
    pose = np.eye(4)
    pose[:3, :3] = Rotation.random(random_state=seed).as_matrix()
    pose[:3, 3] = t
    return pose


@pytest.mark.parametrize("res", ["res2", "res3"])
def test_bunny_pose_in_synthetic_scene(shared_data: Path, res: str) -> None:
    import trimesh

    mesh = trimesh.load(shared_data / "meshes" / "stanford_bunny" / f"bun_zipper_{res}.ply")
    model = np.asarray(mesh.vertices, dtype=np.float64)
    truth = _pose(5, (0.4, -0.2, 1.0))
    rng = np.random.default_rng(1)
    view = np.asarray(trimesh.sample.sample_surface_even(mesh, 6000, seed=3)[0])
    obj = view @ truth[:3, :3].T + truth[:3, 3] + rng.normal(0, 0.0005, view.shape)
    table = np.c_[rng.uniform(-0.25, 0.25, (5000, 2)), np.zeros(5000)] + [0.4, -0.2, 0.9]
    box = np.asarray(
        trimesh.sample.sample_surface_even(trimesh.creation.box((0.1, 0.1, 0.1)), 2500, seed=2)[0]
    )
    scene = np.vstack([obj, table, box + np.array([0.58, -0.2, 0.98])])
    result = register_model(model, scene)
    dt, dr = pose_error(result.scene_from_model, truth)
    assert result.found and result.fitness > 0.8
    assert dt < 0.01 and dr < 2.0, (dt, dr)
    assert set(result.timing_ms) >= {"features", "ransac", "icp", "total"}


def test_milk_model_in_real_kinect_scene(shared_data: Path) -> None:
    """PCL's milk.pcd was cut out of this very scene, so the true pose of the raw model is the
    identity; we move the model by a known random pose and must undo it."""
    import open3d as o3d

    pcl = shared_data / "clouds" / "pcl"
    milk = finite_points(np.asarray(o3d.io.read_point_cloud(str(pcl / "milk.pcd")).points))
    scene = finite_points(
        np.asarray(o3d.io.read_point_cloud(str(pcl / "milk_cartoon_all_small_clorox.pcd")).points)
    )
    moved_from_camera = _pose(7, (0.1, 0.0, -0.5))
    model = milk @ moved_from_camera[:3, :3].T + moved_from_camera[:3, 3]
    result = register_model(model, scene)
    truth = np.linalg.inv(moved_from_camera)
    dt, dr = pose_error(result.scene_from_model, truth)
    assert result.found and result.fitness > 0.7
    assert dt < 0.01 and dr < 2.0, (dt, dr)


def test_bad_inputs_raise_clear_errors(bunny_res3: np.ndarray) -> None:
    with pytest.raises(CloudError, match="NaN"):
        register_model(np.vstack([bunny_res3, [[np.nan, 0, 0]]]), bunny_res3)
    with pytest.raises(CloudError, match="at least"):
        register_model(np.zeros((0, 3)), bunny_res3)
    with pytest.raises(CloudError, match="shape"):
        register_model(bunny_res3[:, :2], bunny_res3)
    with pytest.raises(CloudError, match="larger than the scene"):
        register_model(bunny_res3 * 10, bunny_res3)
    with pytest.raises(CloudError, match="too small"):
        detect_keypoints(bunny_res3, SbpConfig(radius_m=1e-6, support_spacing=None))
    with pytest.raises(CloudError, match="positive"):
        SbpConfig(radius_m=-1.0)
    assert RegistrationConfig().min_fitness > 0
