"""Point-cloud helpers shared by the SBP detector, descriptor and registration.

All clouds are float64 arrays of shape (N, 3) in metres, in whatever frame the caller uses;
nothing here changes frames.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray
from scipy.spatial import cKDTree

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.int64]


class CloudError(ValueError):
    """A point cloud is malformed (wrong shape, empty, non-finite) or too sparse for the radius."""


def as_points(points: object, *, name: str = "points", min_points: int = 1) -> FloatArray:
    """Validate and return `points` as a C-contiguous float64 (N, 3) array.

    Raises CloudError for a wrong shape, too few points, or any NaN / inf coordinate (drop
    invalid returns with `finite_points` first if the cloud comes from a depth sensor).
    """
    try:
        arr = np.asarray(points, dtype=np.float64)
    except (TypeError, ValueError) as exc:
        raise CloudError(f"{name}: cannot convert to a float array ({exc})") from exc
    if arr.ndim != 2 or arr.shape[1] != 3:
        raise CloudError(f"{name}: expected shape (N, 3), got {arr.shape}")
    if arr.shape[0] < min_points:
        raise CloudError(f"{name}: needs at least {min_points} points, got {arr.shape[0]}")
    if not np.isfinite(arr).all():
        bad = int((~np.isfinite(arr).all(axis=1)).sum())
        raise CloudError(f"{name}: {bad} points have NaN or inf coordinates (use finite_points to drop them)")
    return np.ascontiguousarray(arr)


def finite_points(points: object) -> FloatArray:
    """Drop rows with any non-finite coordinate (organised sensor clouds mark no-return as NaN)."""
    arr = np.asarray(points, dtype=np.float64).reshape(-1, 3)
    return np.ascontiguousarray(arr[np.isfinite(arr).all(axis=1)])


def check_radius(radius_m: float) -> float:
    """Return `radius_m` as float, raising CloudError unless it is finite and positive."""
    r = float(radius_m)
    if not np.isfinite(r) or r <= 0.0:
        raise CloudError(f"radius must be a positive number of metres, got {radius_m!r}")
    return r


def cloud_resolution(points: FloatArray, *, sample: int = 2000, seed: int = 0) -> float:
    """Median distance (m) from a point to its nearest neighbour, on a random sample of points."""
    pts = as_points(points, min_points=2)
    rng = np.random.default_rng(seed)
    idx = rng.choice(len(pts), size=min(sample, len(pts)), replace=False)
    dist, _ = cKDTree(pts).query(pts[idx], k=2)
    return float(np.median(dist[:, 1]))


@dataclass(frozen=True)
class VoxelSample:
    """A voxel-grid subsample: one centroid per occupied voxel of side `spacing_m`.

    centroids_m: (M, 3) voxel centroids; counts: (M,) input points per voxel;
    voxel_of_point: (N,) voxel index of every input point; representative: (M,) index of the
    input point nearest to each centroid (so keypoints can be reported as real input points).
    """

    centroids_m: FloatArray
    counts: IntArray
    voxel_of_point: IntArray
    representative: IntArray


def voxel_keys(points: FloatArray, side_m: float) -> IntArray:
    """One integer per point naming its cubic voxel of side `side_m` (grid anchored at the
    cloud's minimum corner): equal keys, same voxel."""
    cell = np.floor((points - points.min(axis=0)) / side_m).astype(np.int64)
    dims = cell.max(axis=0) + 1
    return (cell[:, 0] * dims[1] + cell[:, 1]) * dims[2] + cell[:, 2]


def voxel_sample(points: FloatArray, spacing_m: float) -> VoxelSample:
    """Voxel-grid subsample of `points` with cubic voxels of side `spacing_m` (metres). O(N log N)."""
    _, inverse, counts = np.unique(
        voxel_keys(points, check_radius(spacing_m)), return_inverse=True, return_counts=True
    )
    inverse = inverse.ravel().astype(np.int64)
    m = len(counts)
    centroids = np.empty((m, 3))
    for k in range(3):
        centroids[:, k] = np.bincount(inverse, weights=points[:, k], minlength=m)
    centroids /= counts[:, None]
    # Nearest input point to each centroid: minimise squared distance within each voxel.
    d2 = ((points - centroids[inverse]) ** 2).sum(axis=1)
    order = np.lexsort((d2, inverse))
    first = np.ones(len(order), dtype=bool)
    first[1:] = inverse[order][1:] != inverse[order][:-1]
    representative = order[first]
    return VoxelSample(centroids, counts.astype(np.int64), inverse, representative.astype(np.int64))


@dataclass(frozen=True)
class Neighbours:
    """Radius-neighbour pairs between query points and a support cloud, as flat arrays.

    query: (P,) query index; support: (P,) support index; dist_m: (P,) Euclidean distance.
    Pairs are in no particular order; aggregate with np.bincount on `query`.
    """

    query: IntArray
    support: IntArray
    dist_m: FloatArray
    n_query: int


def radius_neighbours(
    queries_m: FloatArray,
    support_tree: cKDTree,
    radius_m: float,
    *,
    batch: int = 20000,
) -> Neighbours:
    """All (query, support) pairs closer than `radius_m`, computed in KD-tree batches.

    scipy's dual-tree `sparse_distance_matrix` does the pair enumeration in C, so there is no
    Python loop per point; batching bounds the memory of the intermediate pair lists.
    """
    r = check_radius(radius_m)
    qs: list[IntArray] = []
    ss: list[IntArray] = []
    ds: list[FloatArray] = []
    for start in range(0, len(queries_m), batch):
        chunk = queries_m[start : start + batch]
        pairs = cKDTree(chunk).sparse_distance_matrix(support_tree, r, output_type="ndarray")
        qs.append(pairs["i"].astype(np.int64) + start)
        ss.append(pairs["j"].astype(np.int64))
        ds.append(pairs["v"].astype(np.float64))
    if not qs:
        empty_i = np.zeros(0, dtype=np.int64)
        return Neighbours(empty_i, empty_i, np.zeros(0), len(queries_m))
    return Neighbours(np.concatenate(qs), np.concatenate(ss), np.concatenate(ds), len(queries_m))
