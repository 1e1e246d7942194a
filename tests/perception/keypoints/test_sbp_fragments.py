"""Registration of two real scanned fragments (open3d test data, Feature/cloud_bin_0/1.pcd)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from perception.keypoints import pose_error, register_model


def _read(path: Path) -> np.ndarray:
    import open3d as o3d

    return np.asarray(o3d.io.read_point_cloud(str(path)).points, dtype=np.float64)


def _careful_icp(source: np.ndarray, target: np.ndarray, init: np.ndarray) -> tuple[np.ndarray, float]:
    """Coarse-to-fine point-to-plane ICP (10 cm -> 3 cm); returns (target_from_source, fitness)."""
    import open3d as o3d

    reg = o3d.pipelines.registration
    src = o3d.geometry.PointCloud(o3d.utility.Vector3dVector(source))
    dst = o3d.geometry.PointCloud(o3d.utility.Vector3dVector(target))
    dst.estimate_normals(o3d.geometry.KDTreeSearchParamHybrid(radius=0.1, max_nn=30))
    pose, fitness = init, 0.0
    for distance in (0.1, 0.05, 0.03):
        result = reg.registration_icp(
            src, dst, distance, pose, reg.TransformationEstimationPointToPlane(),
            reg.ICPConvergenceCriteria(max_iteration=200),
        )  # fmt: skip
        pose, fitness = np.asarray(result.transformation), float(result.fitness)
    return pose, fitness


@pytest.fixture(scope="module")
def fragments(shared_data: Path) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(cloud_bin_0, cloud_bin_1, bin1_from_bin0). The fragments are stored in one common frame
    (checked by hand: at the identity 75% of bin 0 lies within 5 cm of bin 1, with 3 cm point
    spacing), so the reference pose is a careful ICP from the identity."""
    folder = shared_data / "rgbd" / "open3d_testdata" / "Feature"
    a, b = _read(folder / "cloud_bin_0.pcd"), _read(folder / "cloud_bin_1.pcd")
    truth, fitness = _careful_icp(a, b, np.eye(4))
    assert fitness > 0.55
    dt, dr = pose_error(truth, np.eye(4))
    assert dt < 0.05 and dr < 2.0  # ICP only polishes the stored alignment
    return a, b, truth


def test_fragment_pose_from_a_random_start(fragments: tuple[np.ndarray, np.ndarray, np.ndarray]) -> None:
    a, b, bin1_from_bin0 = fragments
    moved_from_bin0 = np.eye(4)
    moved_from_bin0[:3, :3] = Rotation.from_euler("zyx", [70, -25, 40], degrees=True).as_matrix()
    moved_from_bin0[:3, 3] = (0.8, -1.5, 0.4)
    model = a @ moved_from_bin0[:3, :3].T + moved_from_bin0[:3, 3]
    result = register_model(model, b)
    truth = bin1_from_bin0 @ np.linalg.inv(moved_from_bin0)
    dt, dr = pose_error(result.scene_from_model, truth)
    assert result.found and result.fitness > 0.6, result
    # The reference itself is good to about a point spacing (3 cm).
    assert dt < 0.06 and dr < 3.0, (dt, dr)
