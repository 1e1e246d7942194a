"""SBP patterns, LRF and detector (perception/keypoints/sbp.py, lrf.py)."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial import cKDTree
from scipy.spatial.transform import Rotation

from perception.keypoints import SbpConfig, compute_patterns, detect_keypoints
from perception.keypoints.lrf import symmetric_eig3
from perception.keypoints.sbp import LAYER_TYPE_LUT, invariant_type, non_max_suppression


def test_closed_form_eigen_matches_numpy() -> None:
    rng = np.random.default_rng(0)
    x = rng.normal(size=(500, 3, 3))
    a = x @ x.transpose(0, 2, 1)
    values, largest, smallest = symmetric_eig3(a)
    w, v = np.linalg.eigh(a)
    np.testing.assert_allclose(values, w, atol=1e-9)
    np.testing.assert_allclose(np.abs((largest * v[:, :, 2]).sum(1)), 1.0, atol=1e-9)
    np.testing.assert_allclose(np.abs((smallest * v[:, :, 0]).sum(1)), 1.0, atol=1e-9)


def test_uniform_layer_types() -> None:
    assert LAYER_TYPE_LUT[0] == 0  # empty ring, empty centre
    full = 511
    assert LAYER_TYPE_LUT[full] == 2 * 8 + 1
    alternating = sum(1 << b for b in (0, 2, 8, 6))  # ring corners only: 8 transitions
    assert LAYER_TYPE_LUT[alternating] // 2 == 9


def test_lrf_pattern_is_rotation_equivariant(bunny_res3: np.ndarray) -> None:
    cfg = SbpConfig(radius_m=0.012, support_spacing=None)
    rot = Rotation.random(random_state=4).as_matrix()
    moved = bunny_res3 @ rot.T + np.array([0.5, -0.2, 1.0])
    a = compute_patterns(bunny_res3, cfg)
    b = compute_patterns(moved, cfg)
    ok = a.valid & b.valid
    # Frames rotate with the cloud ...
    assert a.rotation is not None and b.rotation is not None
    same_frame = (
        np.abs(np.einsum("ij,njk->nik", rot, a.rotation[ok]) - b.rotation[ok]).max(axis=(1, 2)) < 1e-4
    )
    assert same_frame.mean() > 0.99
    # ... so the patterns are the same (up to the few points with an ambiguous sign).
    assert (a.codes[ok] == b.codes[ok]).mean() > 0.99
    assert (a.types[ok] == b.types[ok]).mean() > 0.97


def test_axis_aligned_type_is_invariant_to_cube_rotations(bunny_res3: np.ndarray) -> None:
    cfg = SbpConfig(radius_m=0.012, support_spacing=None, use_lrf=False)
    quarter = Rotation.from_euler("zx", [90, 90], degrees=True).as_matrix()
    a = compute_patterns(bunny_res3, cfg)
    b = compute_patterns(bunny_res3 @ quarter.T, cfg)
    assert a.rotation is None
    assert (a.types == b.types).mean() > 0.99
    np.testing.assert_array_equal(invariant_type(a.codes), a.types)


@pytest.mark.parametrize("use_lrf", [True, False])
def test_detector_keypoints_are_not_clustered(bunny_res3: np.ndarray, use_lrf: bool) -> None:
    cfg = SbpConfig(radius_m=0.01, use_lrf=use_lrf, nms_radius=1.0, refine_radius=0.0)
    kp = detect_keypoints(bunny_res3, cfg)
    assert 5 <= len(kp) < len(bunny_res3) // 10
    d, _ = cKDTree(kp.points_m).query(kp.points_m, k=2)
    assert d[:, 1].min() >= cfg.radius_m * cfg.nms_radius - 1e-12
    assert kp.indices.max() < len(bunny_res3)


def test_nms_keeps_local_maxima_only() -> None:
    rng = np.random.default_rng(1)
    pts = rng.uniform(0, 1, size=(400, 3))
    scores = rng.uniform(size=400)
    keep = non_max_suppression(pts, scores, 0.2)
    tree = cKDTree(pts)
    for i in keep:
        nbrs = tree.query_ball_point(pts[i], 0.2)
        assert scores[i] >= scores[nbrs].max()
