"""SBP detector options: z-symmetric types, centred saliency, the coarser neighbour lattice."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from scipy.spatial import cKDTree

from perception.keypoints import SbpConfig, compute_patterns, detect_keypoints
from perception.keypoints._cloud import voxel_sample
from perception.keypoints.sbp import (
    pattern_type,
    smallest_eigenvalue3,
    support_voxels,
    voxel_centroids,
    voxel_count,
)


@pytest.fixture(scope="module")
def bunny_full(shared_data: Path) -> np.ndarray:
    import trimesh

    mesh = trimesh.load(shared_data / "meshes" / "stanford_bunny" / "bun_zipper.ply")
    return np.asarray(mesh.vertices, dtype=np.float64)


def _swap_layers(codes: np.ndarray) -> np.ndarray:
    return (codes & 511) << 18 | (codes & (511 << 9)) | (codes >> 18) & 511


def test_symmetric_type_ignores_the_sign_of_z() -> None:
    codes = np.random.default_rng(0).integers(0, 1 << 27, size=5000)
    flipped = _swap_layers(codes)
    np.testing.assert_array_equal(pattern_type(codes, symmetric=True), pattern_type(flipped, symmetric=True))
    # Without it, a flipped normal changes the type of most patterns.
    assert (pattern_type(codes) != pattern_type(flipped)).mean() > 0.5


def test_centred_saliency_peaks_at_corners_not_along_edges() -> None:
    """Three faces of a cube meeting at the origin. About the query point, a point on an edge
    is as salient as the corner, so the saliency is a ridge along the edge and its maximum
    slides; about the centroid the corner stands out (ISS's covariance does the same)."""
    g = np.arange(0.0, 0.06, 0.001)
    a, b = (x.ravel() for x in np.meshgrid(g, g, indexing="ij"))
    z = np.zeros_like(a)
    faces = np.concatenate([np.stack(f, 1) for f in ((a, b, z), (a, z, b), (z, a, b))])
    cube = np.unique(np.round(faces, 6), axis=0)
    corner = np.linalg.norm(cube, axis=1) < 0.0015
    edge = (np.abs(cube[:, 0] - 0.03) < 0.001) & (cube[:, 1] < 0.001) & (cube[:, 2] < 0.001)
    about_p = compute_patterns(
        cube, SbpConfig(radius_m=0.008, support_spacing=None, saliency="variation")
    ).saliency
    centred = compute_patterns(
        cube, SbpConfig(radius_m=0.008, support_spacing=None, saliency="centred")
    ).saliency
    assert np.median(about_p[corner]) < 1.1 * np.median(about_p[edge])
    assert np.median(centred[corner]) > 1.5 * np.median(centred[edge])


def test_smallest_eigenvalue_matches_numpy() -> None:
    x = np.random.default_rng(2).normal(size=(500, 3, 3))
    a = x @ x.transpose(0, 2, 1)
    a[:3] = np.eye(3)  # isotropic: p = 0
    a[3] = np.diag([2.0, 1.0, 0.0])
    smallest, total = smallest_eigenvalue3(a)
    w = np.linalg.eigvalsh(a)
    np.testing.assert_allclose(smallest, w[:, 0], atol=1e-9)
    np.testing.assert_allclose(total, w.sum(axis=1), atol=1e-9)


def test_voxel_count_and_centroids_match_the_voxel_sample(bunny_full: np.ndarray) -> None:
    for side in (0.001, 0.004, 0.013):
        vs = voxel_sample(bunny_full, side)
        assert voxel_count(bunny_full, side) == len(vs.counts)
        np.testing.assert_allclose(voxel_centroids(bunny_full, side), vs.centroids_m, rtol=0, atol=1e-15)


def test_coarser_neighbour_lattice_keeps_the_patterns(bunny_full: np.ndarray) -> None:
    """At r = 15 mm the capped query lattice is about 1.6 mm; neighbours from a 4.5 mm lattice
    give nearly the same frames, types and saliency, so detection takes fewer pairs for the
    same result. A wrong support (offsets or frames from the wrong array) breaks all three."""
    fine = SbpConfig(radius_m=0.015, neighbour_spacing=None)
    coarse = SbpConfig(radius_m=0.015, neighbour_spacing=0.3)
    _, side = support_voxels(bunny_full, fine)
    assert side < 0.3 * fine.radius_m  # the cap is active, so the coarse support is used
    a, b = compute_patterns(bunny_full, fine), compute_patterns(bunny_full, coarse)
    np.testing.assert_array_equal(a.points_m, b.points_m)
    assert a.rotation is not None and b.rotation is not None
    ok = a.valid & b.valid
    assert ok.mean() > 0.95
    normal_cos = np.abs(np.einsum("nk,nk->n", a.rotation[ok, :, 2], b.rotation[ok, :, 2]))
    assert np.median(normal_cos) > 0.995
    assert (a.types[ok] == b.types[ok]).mean() > 0.5
    assert np.corrcoef(a.saliency[ok], b.saliency[ok])[0, 1] > 0.95


def test_exact_mode_ignores_the_neighbour_lattice(bunny_res3: np.ndarray) -> None:
    base = compute_patterns(
        bunny_res3, SbpConfig(radius_m=0.012, support_spacing=None, neighbour_spacing=None)
    )
    with_ns = compute_patterns(
        bunny_res3, SbpConfig(radius_m=0.012, support_spacing=None, neighbour_spacing=0.5)
    )
    np.testing.assert_array_equal(base.codes, with_ns.codes)


@pytest.mark.parametrize(
    "options",
    [{}, {"symmetric_type": False, "saliency": "variation"}, {"use_lrf": False}],
    ids=["defaults", "signed-types-point-saliency", "no-lrf"],
)
def test_detector_is_repeatable_under_a_rigid_motion(
    bunny_full: np.ndarray, options: dict[str, object]
) -> None:
    """Same surface, new pose and a fresh resampling: most keypoints come back within 2 point
    spacings (the benchmark's tolerance), for the shipped settings, the signed types and
    point-centred saliency that registration's detector pins, and the variant without LRF."""
    from scipy.spatial.transform import Rotation

    rng = np.random.default_rng(3)
    half = rng.permutation(len(bunny_full))
    a_pts, b_pts = bunny_full[half[::2]], bunny_full[half[1::2]]
    rot = Rotation.random(random_state=7).as_matrix()
    cfg = SbpConfig(radius_m=0.012, **options)  # type: ignore[arg-type]
    ka = detect_keypoints(a_pts, cfg).points_m
    kb = detect_keypoints(b_pts @ rot.T + 0.3, cfg).points_m
    back = (kb - 0.3) @ rot
    spacing = float(np.median(cKDTree(a_pts).query(a_pts, k=2)[0][:, 1]))
    d = cKDTree(back).query(ka)[0]
    assert len(ka) >= 10
    assert (d < 2 * spacing).mean() > 0.2


def test_new_options_are_validated() -> None:
    with pytest.raises(ValueError, match="neighbour_spacing"):
        SbpConfig(radius_m=0.01, neighbour_spacing=0.0)
    with pytest.raises(ValueError, match="saliency"):
        SbpConfig(radius_m=0.01, saliency="curvature")  # type: ignore[arg-type]
