"""SBP patterns, LRF and detector (perception/keypoints/sbp.py, lrf.py)."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial import cKDTree
from scipy.spatial.transform import Rotation

from perception.keypoints import SbpConfig, compute_patterns, detect_keypoints
from perception.keypoints.lrf import symmetric_eig3
from perception.keypoints.sbp import (
    LAYER_TYPE_LUT,
    invariant_type,
    non_max_suppression,
    refine_positions,
    support_voxels,
)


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


def test_lattice_is_capped_at_large_radius() -> None:
    """A dense sheet (1 mm spacing) at r = 20 mm: the 0.5 r voxel would hold ~100 points; the
    cap shrinks it to about max_voxel_points per voxel. Without the cap it stays 0.5 r."""
    g = np.arange(0.0, 0.2, 0.001)
    sheet = np.stack([*np.meshgrid(g, g, indexing="ij"), np.zeros((len(g), len(g)))], -1).reshape(-1, 3)
    sheet = sheet @ Rotation.from_euler("xyz", [0.3, 0.2, 0.1]).as_matrix().T
    capped = SbpConfig(radius_m=0.02)
    vs, side = support_voxels(sheet, capped)
    assert side < 0.5 * capped.radius_m
    assert 0.6 * capped.max_voxel_points < len(sheet) / len(vs.counts) < 1.6 * capped.max_voxel_points
    _, side_free = support_voxels(sheet, SbpConfig(radius_m=0.02, max_voxel_points=None))
    assert side_free == pytest.approx(0.01)
    with pytest.raises(ValueError, match="max_voxel_points"):
        SbpConfig(radius_m=0.02, max_voxel_points=0.5)


def test_mean_shift_climbs_to_the_saliency_mode_from_any_start() -> None:
    g = np.arange(-0.05, 0.05, 0.004)
    support = np.stack([*np.meshgrid(g, g, indexing="ij"), np.zeros((len(g), len(g)))], -1).reshape(-1, 3)
    mode = np.array([0.0031, -0.0017, 0.0])
    saliency = np.exp(-np.sum((support - mode) ** 2, axis=1) / (2 * 0.01**2))
    starts = mode + np.array([[0.008, 0.0, 0.0], [-0.006, 0.006, 0.0], [0.0, -0.009, 0.0]])
    one = refine_positions(support, saliency, starts, 0.012, iterations=1)
    many = refine_positions(support, saliency, starts, 0.012, iterations=20)
    err_one = np.linalg.norm(one - mode, axis=1)
    err_many = np.linalg.norm(many - mode, axis=1)
    assert (err_many < 0.0008).all() and (err_many < err_one).all()


def test_refined_keypoints_are_distinct(bunny_res3: np.ndarray) -> None:
    kp = detect_keypoints(bunny_res3, SbpConfig(radius_m=0.01))
    d, _ = cKDTree(kp.points_m).query(kp.points_m, k=2)
    assert len(kp) >= 5 and d[:, 1].min() > 0.0
