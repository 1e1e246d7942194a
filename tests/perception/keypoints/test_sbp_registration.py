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


def test_oriented_lrf_z_follows_the_given_direction() -> None:
    """z_toward (lrf.local_frames) overrides the neighbour-majority sign of z."""
    from scipy.spatial import cKDTree

    from perception.keypoints._cloud import radius_neighbours
    from perception.keypoints.lrf import local_frames

    rng = np.random.default_rng(0)
    plane = np.column_stack([rng.uniform(-0.1, 0.1, (2000, 2)), rng.normal(0, 1e-4, 2000)])
    queries = plane[:20]
    nb = radius_neighbours(queries, cKDTree(plane), 0.03)
    for sign in (1.0, -1.0):
        toward = np.tile([0.0, 0.0, sign], (len(queries), 1))
        z = local_frames(queries, plane, nb, 0.03, z_toward=toward).rotation[:, :, 2]
        assert np.all(z[:, 2] * sign > 0.99)
    with pytest.raises(ValueError, match="z_toward"):
        local_frames(queries, plane, nb, 0.03, z_toward=np.zeros((3, 3)))


def test_candidate_segments_keep_object_sized_parts() -> None:
    """Floor and a wall are removed as planes; of what is left, a box of the model's size is a
    candidate and a far larger heap is not."""
    from perception.keypoints import candidate_segments

    rng = np.random.default_rng(1)
    floor = np.column_stack([rng.uniform(0, 2, (20000, 2)), np.zeros(20000)])
    wall = np.column_stack([rng.uniform(0, 2, 8000), np.full(8000, 2.0), rng.uniform(0, 1, 8000)])
    box = rng.uniform([0.5, 0.5, 0.05], [0.6, 0.6, 0.15], (1500, 3))
    heap = rng.uniform([1.0, 1.0, 0.05], [1.8, 1.8, 0.6], (3000, 3))
    segments = candidate_segments(np.vstack([floor, wall, box, heap]), model_diag_m=0.17)
    assert len(segments) == 1
    assert len(segments[0]) >= 1400 and np.all(segments[0][:, :2] < 0.61)


def test_candidate_segments_split_an_object_from_a_small_wall_it_touches() -> None:
    """A can standing against a wall patch that is too small a part of the scene to be removed
    as one of its planes: the merged component loses its own plane, and the can is a candidate."""
    from perception.keypoints import candidate_segments

    rng = np.random.default_rng(2)
    floor = np.column_stack([rng.uniform(0, 3, (30000, 2)), np.zeros(30000)])
    patch = np.column_stack([rng.uniform(1.0, 1.35, 900), np.full(900, 1.0), rng.uniform(0.0, 0.3, 900)])
    angle, height = rng.uniform(0, 2 * np.pi, 1200), rng.uniform(0.0, 0.14, 1200)
    can = np.column_stack([1.15 + 0.05 * np.cos(angle), 0.95 + 0.05 * np.sin(angle), height])
    segments = candidate_segments(np.vstack([floor, patch, can]), model_diag_m=0.17)
    assert len(segments) == 1
    seg = segments[0]
    # (the points within the plane distance of the floor and the wall go with them)
    assert len(seg) >= 0.6 * len(can) and np.ptp(seg[:, 0]) < 0.12 and seg[:, 1].max() < 1.0 - 0.005


def test_up_aligned_lrf_x_is_the_projected_up_direction() -> None:
    """With `up`, x is up projected on the tangent plane; on a horizontal patch it stays SHOT's."""
    from scipy.spatial import cKDTree

    from perception.keypoints._cloud import radius_neighbours
    from perception.keypoints.lrf import local_frames

    rng = np.random.default_rng(2)
    uv = rng.uniform(-0.1, 0.1, (3000, 2))
    wall = np.column_stack([uv[:, 0], np.zeros(3000), uv[:, 1]])  # the x-z plane: normal along y
    floor = np.column_stack([uv, np.zeros(3000)])
    up = np.array([0.0, 0.0, 1.0])
    for cloud, expect_up in ((wall, True), (floor, False)):
        queries = cloud[:10]
        nb = radius_neighbours(queries, cKDTree(cloud), 0.03)
        plain = local_frames(queries, cloud, nb, 0.03).rotation
        frames = local_frames(queries, cloud, nb, 0.03, up=up).rotation
        if expect_up:
            np.testing.assert_allclose(frames[:, :, 0], np.tile(up, (10, 1)), atol=0.02)
        else:
            np.testing.assert_allclose(frames[:, :, 0], plain[:, :, 0])
        # Still a right-handed orthonormal frame.
        np.testing.assert_allclose(np.linalg.det(frames), 1.0, atol=1e-6)
