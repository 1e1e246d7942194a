"""Dense 2D features, depth rendering, 3D keypoints and descriptors, ESF and VFH."""

import math

import numpy as np
import pytest

from perception.scene.global3d import ESF_SIZE, VFH_SIZE, esf, vfh
from perception.scene.local2d import FEATURES_2D, dense_features, dense_sift, depth_to_image
from perception.scene.local3d import (
    Cloud,
    CloudParams,
    cloud_from_depth,
    dense_keypoints,
    local_3d,
    spin_images,
)
from robot_io.messages import CameraIntrinsics


def textured(h: int = 96, w: int = 128, seed: int = 0) -> np.ndarray:
    rng = np.random.default_rng(seed)
    img = np.kron(rng.integers(0, 255, (h // 8, w // 8)), np.ones((8, 8))).astype(np.uint8)
    return img


@pytest.mark.parametrize("kind", FEATURES_2D)
def test_dense_features_cover_the_grid(kind: str) -> None:
    lf = dense_features(textured(), kind, step_px=8, size_px=16)
    dim = {"sift": 128, "dsift": 128, "orb": 256, "brisk": 512}[kind]
    assert lf.descriptors.shape[1] == dim and lf.descriptors.dtype == np.float32
    assert len(lf.descriptors) == len(lf.xy_norm) > 20
    assert lf.xy_norm.min() >= 0 and lf.xy_norm.max() < 1
    if kind in ("orb", "brisk"):
        assert set(np.unique(lf.descriptors)) <= {0.0, 1.0}


def test_opencv_sift_support_follows_the_patch_size() -> None:
    img = textured(seed=2)
    narrow = dense_features(img, "sift", step_px=8, size_px=16)  # cells span the 16 px patch
    wide = dense_features(img, "sift", step_px=8, size_px=16, sift_scale=1.0)  # 6x: what old models used
    assert narrow.descriptors.shape == wide.descriptors.shape
    assert not np.allclose(narrow.descriptors, wide.descriptors)
    # a change of the image outside a keypoint's 16 px patch leaves its narrow descriptor alone
    far = img.copy()
    far[:, 80:] = 255 - far[:, 80:]
    i = int(np.argmin(np.abs(narrow.xy_norm[:, 0] * 128 - 24) + np.abs(narrow.xy_norm[:, 1] * 96 - 48)))
    np.testing.assert_allclose(
        dense_features(far, "sift", step_px=8, size_px=16).descriptors[i], narrow.descriptors[i]
    )
    assert not np.allclose(
        dense_features(far, "sift", step_px=8, size_px=16, sift_scale=1.0).descriptors[i], wide.descriptors[i]
    )


def test_dense_sift_sees_gradient_orientation() -> None:
    x = np.tile(np.arange(64, dtype=np.float64) * 3, (64, 1)).astype(np.uint8)  # brightness grows with x
    d = dense_sift(x, step_px=8, size_px=16).descriptors.reshape(-1, 16, 8)
    # all gradient energy in orientation bin 0 (angle 0 = +x)
    energy = d.sum(axis=(0, 1))
    assert energy[0] > 0.9 * energy.sum()
    d_t = dense_sift(np.ascontiguousarray(x.T), step_px=8, size_px=16).descriptors.reshape(-1, 16, 8)
    assert d_t.sum(axis=(0, 1))[2] > 0.9 * d_t.sum()  # +y is bin 2 (90 deg)
    norms = np.linalg.norm(dense_sift(textured(), step_px=8).descriptors, axis=1)
    assert np.allclose(norms, 512.0, rtol=1e-3)


def test_depth_to_image_scale_and_no_return() -> None:
    d = np.array([[0.0, np.nan, 2.5, 10.0]], np.float32)
    assert depth_to_image(d).tolist() == [[0, 0, 127, 255]]
    assert depth_to_image(d, encoding="linear").tolist() == [[0, 0, 127, 255]]


def test_log_depth_encoding_keeps_far_walls_apart() -> None:
    d = np.array([[0.0, np.nan, np.inf, 0.1, 0.3, 1.0, 5.0, 6.0, 8.0, 10.0, 30.0]], np.float32)
    img = depth_to_image(d, encoding="log")[0].tolist()
    assert img[:3] == [0, 0, 0]  # no return
    assert img[3] == img[4] == 1 and img[-2] == img[-1] == 255  # clipped at 0.3 m and 10 m
    assert img[4] < img[5] < img[6] < img[7] < img[8] < img[9]  # 5, 6 and 8 m all distinct
    # equal depth ratios give equal steps: 1 m -> 5 m spans log(5) of the 254 levels
    assert img[6] - img[5] == pytest.approx(254 * math.log(5) / math.log(10 / 0.3), abs=1)
    with pytest.raises(ValueError, match="depth encoding"):
        depth_to_image(d, encoding="sqrt")  # type: ignore[arg-type]


def test_too_small_image_is_a_clear_error() -> None:
    with pytest.raises(ValueError, match=r"too small"):
        dense_features(np.zeros((10, 10), np.uint8), "orb")


def test_dense_keypoints_take_the_point_nearest_each_voxel_centre() -> None:
    pts = np.array([[0.1, 0.1, 0.1], [0.45, 0.5, 0.5], [0.9, 0.9, 0.9], [1.5, 0.2, 0.2], [1.1, 0.9, 0.1]])
    kp = dense_keypoints(pts, 1.0)
    assert kp.tolist() == [1, 3]  # voxel (0,0,0): point 1 is nearest (0.5,0.5,0.5); voxel (1,0,0): point 3


def plane_cloud(n: int = 30) -> Cloud:
    g = np.linspace(-0.6, 0.6, n)
    x, y = np.meshgrid(g, g)
    pts = np.stack([x.ravel(), y.ravel(), np.full(x.size, 2.0)], 1)
    return Cloud(pts, np.tile([0.0, 0.0, -1.0], (len(pts), 1)))


def test_spin_images_of_a_plane_lie_on_the_zero_axial_bins() -> None:
    cloud = plane_cloud()
    params = CloudParams(voxel_m=0.04, keypoint_voxel_m=0.3, radius_m=0.2)
    si = spin_images(cloud, np.array([100, 450]), params).reshape(-1, 8, 8)
    assert np.allclose(si.sum(axis=(1, 2)), 1.0)
    assert np.allclose(si[:, :, 3:5].sum(axis=(1, 2)), 1.0)  # beta ~ 0: the two middle columns


def test_cloud_from_depth_and_3d_descriptors() -> None:
    k = CameraIntrinsics.from_fov(width=80, height=60, hfov_rad=math.radians(58))
    depth = np.full((60, 80), 2.0, np.float32)
    depth[20:40, 30:50] = 1.4  # a box in front of a wall
    params = CloudParams(voxel_m=0.05, keypoint_voxel_m=0.2, radius_m=0.15)
    cloud = cloud_from_depth(depth, k, params)
    assert len(cloud.points) > 100
    assert np.allclose(np.linalg.norm(cloud.normals, axis=1), 1.0, atol=1e-6)
    assert (cloud.normals[:, 2] <= 1e-6).all()  # oriented towards the camera
    for feature, dim in (("fpfh", 33), ("spin", 64)):
        for kp in ("dense", "iss"):
            desc, pos = local_3d(cloud, feature=feature, keypoints=kp, params=params)
            assert desc.shape[1] == dim and len(desc) == len(pos)
            if len(pos):
                assert pos.min() >= 0 and pos.max() < 1
    assert len(local_3d(cloud, feature="fpfh", keypoints="dense", params=params)[0]) > 5


def test_esf_and_vfh_are_normalised_and_translation_invariant() -> None:
    rng = np.random.default_rng(0)
    p = rng.normal(size=(800, 3)) * [0.5, 0.3, 0.1] + [0, 0, 2]
    n = np.tile([0.0, 0.0, -1.0], (800, 1))
    e = esf(Cloud(p, n))
    assert e.shape == (ESF_SIZE,)
    sums = e.reshape(10, 64).sum(axis=1)
    assert sums[9] == pytest.approx(1.0)  # the D2 ratio histogram holds every triple
    assert sums[0:3].sum() == pytest.approx(sum(1.0 for s in sums[0:3] if s > 0))  # each split L1-normalised
    assert np.allclose(esf(Cloud(p + np.array([1.0, -2.0, 0.5]), n)), e)
    v = vfh(Cloud(p, n))
    assert v.shape == (VFH_SIZE,)
    assert v[-128:].sum() == pytest.approx(1.0)
    # a flat cloud facing the camera: normals all at the viewing direction -> one viewpoint bin
    assert v[-128:].max() > 0.9
    assert esf(Cloud(np.zeros((2, 3)), np.zeros((2, 3)))).sum() == 0
