"""Point clouds from depth, 3D keypoints and local 3D descriptors for the 3D spatial pyramid.

Clouds are in the optical camera frame (x right, y down, z forward; metres), voxel-downsampled
with normals (open3d). Keypoints: ``dense`` (in each occupied voxel of ``keypoint_voxel_m``,
the point closest to the voxel's centre) or ``iss`` (open3d's Intrinsic Shape Signatures).
Descriptors: ``fpfh`` (open3d, 33 bins) and ``spin`` (Johnson & Hebert spin images, 8x8
bins over (radial, axial) distance in the keypoint's normal frame; numpy here).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from robot_io.messages import CameraIntrinsics

FEATURES_3D: tuple[str, ...] = ("fpfh", "spin")
KEYPOINTS_3D: tuple[str, ...] = ("dense", "iss")


@dataclass(frozen=True, kw_only=True)
class CloudParams:
    voxel_m: float = 0.06  # down-sampling of the cloud
    keypoint_voxel_m: float = 0.25  # dense keypoints: one per occupied voxel of this size
    radius_m: float = 0.3  # support of FPFH / spin images
    max_points: int = 6000  # a random subset beyond this (seeded), for speed

    def __post_init__(self) -> None:
        if not (0 < self.voxel_m < self.keypoint_voxel_m and self.radius_m > self.voxel_m):
            raise ValueError("need 0 < voxel_m < keypoint_voxel_m and radius_m > voxel_m")


@dataclass(frozen=True)
class Cloud:
    """points float64 (N, 3) and unit normals (N, 3), camera frame, metres."""

    points: npt.NDArray[np.float64]
    normals: npt.NDArray[np.float64]


def cloud_from_depth(
    depth_m: npt.NDArray[np.floating], intrinsics: CameraIntrinsics, params: CloudParams
) -> Cloud:
    """Back-project, voxel-downsample and estimate normals (oriented towards the camera)."""
    import open3d as o3d

    from perception.geometry import depth_to_points

    pts, valid = depth_to_points(depth_m, intrinsics)
    p = pts[valid].astype(np.float64)
    if len(p) < 10:
        return Cloud(np.zeros((0, 3)), np.zeros((0, 3)))
    pcd = o3d.geometry.PointCloud(o3d.utility.Vector3dVector(p))
    pcd = pcd.voxel_down_sample(params.voxel_m)
    if len(pcd.points) > params.max_points:
        rng = np.random.default_rng(0)
        keep = np.sort(rng.choice(len(pcd.points), params.max_points, replace=False))
        pcd = pcd.select_by_index(keep.tolist())
    pcd.estimate_normals(o3d.geometry.KDTreeSearchParamHybrid(radius=3 * params.voxel_m, max_nn=16))
    pcd.orient_normals_towards_camera_location(np.zeros(3))
    return Cloud(np.asarray(pcd.points).copy(), np.asarray(pcd.normals).copy())


def dense_keypoints(points: npt.NDArray[np.float64], voxel_m: float) -> npt.NDArray[np.int64]:
    """Indices of the point closest to the centre of each occupied voxel (sorted by voxel)."""
    if len(points) == 0:
        return np.zeros(0, np.int64)
    idx = np.floor(points / voxel_m).astype(np.int64)
    dist = np.linalg.norm(points - (idx + 0.5) * voxel_m, axis=1)
    _, inverse = np.unique(idx, axis=0, return_inverse=True)
    inverse = inverse.ravel()
    order = np.lexsort((dist, inverse))
    first = np.ones(len(order), bool)
    first[1:] = inverse[order][1:] != inverse[order][:-1]
    return np.sort(order[first]).astype(np.int64)


def iss_keypoints(cloud: Cloud, params: CloudParams) -> npt.NDArray[np.int64]:
    """ISS keypoints (open3d) as indices into the cloud."""
    import open3d as o3d
    from scipy.spatial import cKDTree

    if len(cloud.points) < 20:
        return np.zeros(0, np.int64)
    pcd = o3d.geometry.PointCloud(o3d.utility.Vector3dVector(cloud.points))
    kp = o3d.geometry.keypoint.compute_iss_keypoints(
        pcd, salient_radius=2.5 * params.voxel_m, non_max_radius=2.0 * params.voxel_m, min_neighbors=5
    )
    k = np.asarray(kp.points)
    if len(k) == 0:
        return np.zeros(0, np.int64)
    _, nearest = cKDTree(cloud.points).query(k)
    return np.unique(np.asarray(nearest, np.int64))


def fpfh(cloud: Cloud, keypoints: npt.NDArray[np.int64], params: CloudParams) -> npt.NDArray[np.float32]:
    """FPFH (open3d; 33 bins) at the keypoints, from the whole cloud: (K, 33)."""
    import open3d as o3d

    if len(keypoints) == 0:
        return np.zeros((0, 33), np.float32)
    pcd = o3d.geometry.PointCloud(o3d.utility.Vector3dVector(cloud.points))
    pcd.normals = o3d.utility.Vector3dVector(cloud.normals)
    # open3d computes FPFH at the keypoints only (the SPFH of their neighbours included)
    feat = o3d.pipelines.registration.compute_fpfh_feature(
        pcd, o3d.geometry.KDTreeSearchParamHybrid(radius=params.radius_m, max_nn=60), keypoints.tolist()
    )
    out = np.asarray(feat.data).T.astype(np.float32)
    if out.shape[0] != len(keypoints):
        raise RuntimeError(f"open3d returned {out.shape[0]} FPFH descriptors for {len(keypoints)} keypoints")
    return out


def spin_images(
    cloud: Cloud, keypoints: npt.NDArray[np.int64], params: CloudParams, *, bins: int = 8
) -> npt.NDArray[np.float32]:
    """Spin images (K, bins*bins): neighbours within ``radius_m`` binned by radial distance
    alpha in [0, r) and signed axial distance beta in [-r, r) along the keypoint normal,
    L1-normalised."""
    from scipy.spatial import cKDTree

    out = np.zeros((len(keypoints), bins * bins), np.float32)
    if len(keypoints) == 0:
        return out
    r = params.radius_m
    tree = cKDTree(cloud.points)
    neigh = tree.query_ball_point(cloud.points[keypoints], r)
    counts = np.array([len(n) for n in neigh])
    owner = np.repeat(np.arange(len(keypoints)), counts)
    flat = np.concatenate([np.asarray(n, np.int64) for n in neigh]) if counts.sum() else np.zeros(0, np.int64)
    d = cloud.points[flat] - cloud.points[keypoints][owner]
    n = cloud.normals[keypoints][owner]
    beta = np.einsum("ij,ij->i", d, n)
    alpha = np.sqrt(np.maximum(np.einsum("ij,ij->i", d, d) - beta**2, 0.0))
    ia = np.clip((alpha / r * bins).astype(np.int64), 0, bins - 1)
    ib = np.clip(((beta + r) / (2 * r) * bins).astype(np.int64), 0, bins - 1)
    np.add.at(out, (owner, ia * bins + ib), 1.0)
    sums = out.sum(axis=1, keepdims=True)
    return np.divide(out, sums, out=np.zeros_like(out), where=sums > 0)


def keypoint_indices(cloud: Cloud, keypoints: str, params: CloudParams) -> npt.NDArray[np.int64]:
    """Keypoints of the cloud by ``dense`` voxel sampling or ``iss``, as indices."""
    if keypoints == "dense":
        return dense_keypoints(cloud.points, params.keypoint_voxel_m)
    if keypoints == "iss":
        return iss_keypoints(cloud, params)
    raise ValueError(f"unknown 3D keypoints {keypoints!r}; known: {', '.join(KEYPOINTS_3D)}")


def local_3d(
    cloud: Cloud,
    *,
    feature: str,
    keypoints: str,
    params: CloudParams,
    indices: npt.NDArray[np.int64] | None = None,
) -> tuple[npt.NDArray[np.float32], npt.NDArray[np.float32]]:
    """Descriptors (K, d) and keypoint positions normalised to the cloud's bounding box (K, 3);
    ``indices`` are precomputed keypoints (else found by ``keypoints``)."""
    kp = keypoint_indices(cloud, keypoints, params) if indices is None else indices
    if feature == "fpfh":
        desc = fpfh(cloud, kp, params)
    elif feature == "spin":
        desc = spin_images(cloud, kp, params)
    else:
        raise ValueError(f"unknown 3D feature {feature!r}; known: {', '.join(FEATURES_3D)}")
    if len(kp) == 0:
        return desc, np.zeros((0, 3), np.float32)
    lo, hi = cloud.points.min(axis=0), cloud.points.max(axis=0)
    pos = (cloud.points[kp] - lo) / np.maximum(hi - lo, 1e-6)
    return desc, np.clip(pos, 0.0, 0.999999).astype(np.float32)
