"""Segment a 2D laser scan into clusters and describe each cluster by geometric features.

Segmentation is by jump distance: consecutive valid returns closer than ``jump_m`` belong to
one cluster (Leigh et al., ICRA 2015, use 0.13 m). Features follow Arras et al. ("Using
boosted features for the detection of people in 2D range data", ICRA 2007) as extended in
Leigh et al.'s leg_tracker: point count, spread, width, linearity, circularity, boundary
length and regularity, mean curvature, mean angular difference, inscribed angle variance,
range, and occlusion of the cluster's ends. All lengths in metres, in the laser frame.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from robot_io.messages import LaserScan

from .types import PeopleInputError

FloatArray = npt.NDArray[np.float64]

FEATURE_NAMES: tuple[str, ...] = (
    "n_points",
    "std_m",
    "mean_median_deviation_m",
    "width_m",
    "linearity_m2",
    "circularity_m2",
    "boundary_length_m",
    "boundary_regularity_m",
    "mean_curvature_per_m",
    "mean_angular_difference_rad",
    "inscribed_angle_mean_rad",
    "inscribed_angle_std_rad",
    "range_m",
    "range_per_point_m",
    "occluded_right",
    "occluded_left",
)


@dataclass(frozen=True, kw_only=True)
class ScanCluster:
    """A run of consecutive valid returns: ``indices`` into the scan (int64, (K,)) and
    ``points`` (K, 2) in the laser frame, metres."""

    indices: npt.NDArray[np.int64]
    points: FloatArray

    @property
    def centroid(self) -> FloatArray:
        return np.asarray(self.points.mean(axis=0), dtype=np.float64)


def scan_points(scan: LaserScan) -> tuple[FloatArray, npt.NDArray[np.bool_]]:
    """All rays as (N, 2) points in the laser frame and the mask of valid returns.

    Invalid rays (NaN, inf, outside [range_min, range_max]) get NaN coordinates.
    """
    r = scan.ranges_m.astype(np.float64)
    valid = np.isfinite(r) & (r > scan.range_min_m) & (r < scan.range_max_m)
    a = scan.angles_rad
    with np.errstate(invalid="ignore"):
        pts = np.stack([r * np.cos(a), r * np.sin(a)], axis=1)
    pts[~valid] = np.nan
    return pts, valid


def segment_scan(scan: LaserScan, *, jump_m: float = 0.13, min_points: int = 3) -> list[ScanCluster]:
    """Split the scan's valid returns into clusters where the gap between consecutive valid
    returns exceeds ``jump_m``; drop clusters of fewer than ``min_points`` returns."""
    if not jump_m > 0:
        raise PeopleInputError(f"jump_m must be positive, got {jump_m}")
    pts, valid = scan_points(scan)
    idx = np.flatnonzero(valid)
    if idx.size == 0:
        return []
    p = pts[idx]
    gaps = np.hypot(*(np.diff(p, axis=0).T)) if idx.size > 1 else np.zeros(0)
    breaks = np.flatnonzero(gaps > jump_m) + 1
    clusters: list[ScanCluster] = []
    for seg in np.split(np.arange(idx.size), breaks):
        if seg.size >= min_points:
            clusters.append(ScanCluster(indices=idx[seg].astype(np.int64), points=p[seg]))
    return clusters


def _inscribed_angles(first: FloatArray, mids: FloatArray, last: FloatArray) -> FloatArray:
    """Angle at each of ``mids`` between the rays to ``first`` and ``last``, in [0, 2 pi)."""
    a = first - mids
    b = last - mids
    th = np.arctan2(a[:, 0] * b[:, 1] - a[:, 1] * b[:, 0], (a * b).sum(axis=1))
    return np.asarray(np.where(th < 0, th + 2 * np.pi, th), dtype=np.float64)


def _seg_sum(values: FloatArray, seg: npt.NDArray[np.int64], n_seg: int) -> FloatArray:
    return np.bincount(seg, weights=values, minlength=n_seg).astype(np.float64)


def _seg_std(values: FloatArray, seg: npt.NDArray[np.int64], n_seg: int) -> FloatArray:
    """Sample standard deviation per segment (0 where a segment has fewer than 2 values)."""
    cnt = np.bincount(seg, minlength=n_seg).astype(np.float64)
    s1 = _seg_sum(values, seg, n_seg)
    s2 = _seg_sum(values * values, seg, n_seg)
    with np.errstate(invalid="ignore", divide="ignore"):
        var = (s2 - s1 * s1 / cnt) / (cnt - 1.0)
    return np.asarray(np.where(cnt > 1, np.sqrt(np.clip(var, 0.0, None)), 0.0), dtype=np.float64)


def features_of_clusters(clusters: list[ScanCluster], scan_ranges_m: FloatArray) -> FloatArray:
    """The (C, len(FEATURE_NAMES)) feature matrix of ``clusters``, computed for all at once.

    ``scan_ranges_m`` are the scan's ranges (float64, NaN where invalid), used for the
    occlusion features: a cluster end counts as occluded when the neighbouring ray outside the
    cluster hit something nearer.
    """
    c = len(clusters)
    if c == 0:
        return np.zeros((0, len(FEATURE_NAMES)))
    counts = np.array([k.points.shape[0] for k in clusters], dtype=np.int64)
    if counts.min() < 3:
        raise PeopleInputError(f"a cluster needs at least 3 points for features, got {counts.min()}")
    p = np.concatenate([k.points for k in clusters])
    seg = np.repeat(np.arange(c), counts)
    starts = np.concatenate([[0], np.cumsum(counts)[:-1]])
    ends = starts + counts - 1
    n = counts.astype(np.float64)
    x, y = p[:, 0], p[:, 1]

    mean = np.stack([_seg_sum(x, seg, c), _seg_sum(y, seg, c)], axis=1) / n[:, None]
    # Medians per cluster: sort within segments, average the middle pair.
    med = np.empty((c, 2))
    for d in (0, 1):
        srt = p[np.lexsort((p[:, d], seg)), d]
        med[:, d] = 0.5 * (srt[starts + (counts - 1) // 2] + srt[starts + counts // 2])
    distance = np.hypot(med[:, 0], med[:, 1])
    dx, dy = x - mean[seg, 0], y - mean[seg, 1]
    std = np.sqrt(_seg_sum(dx * dx + dy * dy, seg, c) / (n - 1.0))
    avg_median_dev = _seg_sum(np.hypot(x - med[seg, 0], y - med[seg, 1]), seg, c) / n
    width = np.hypot(*(p[ends] - p[starts]).T)

    # Linearity: the smaller eigenvalue of the scatter matrix = squared residual of the best line.
    sxx, syy, sxy = (_seg_sum(v, seg, c) for v in (dx * dx, dy * dy, dx * dy))
    linearity = np.clip(0.5 * (sxx + syy) - np.sqrt(0.25 * (sxx - syy) ** 2 + sxy**2), 0.0, None)

    # Circularity: algebraic least-squares circle on centred points, then the sum of squared
    # radial residuals. pinv copes with collinear clusters (no unique circle).
    ones = np.ones_like(dx)
    cols = (-2.0 * dx, -2.0 * dy, ones)
    rhs_v = -(dx * dx + dy * dy)
    ata = np.empty((c, 3, 3))
    atb = np.empty((c, 3))
    for i in range(3):
        atb[:, i] = _seg_sum(cols[i] * rhs_v, seg, c)
        for j in range(i, 3):
            ata[:, i, j] = ata[:, j, i] = _seg_sum(cols[i] * cols[j], seg, c)
    sol = np.einsum("cij,cj->ci", np.linalg.pinv(ata), atb)
    rc = np.sqrt(np.clip(sol[:, 0] ** 2 + sol[:, 1] ** 2 - sol[:, 2], 0.0, None))
    resid = rc[seg] - np.hypot(dx - sol[seg, 0], dy - sol[seg, 1])
    circularity = _seg_sum(resid * resid, seg, c)

    # Boundary length and regularity over consecutive points of the same cluster.
    same = seg[1:] == seg[:-1]
    step = np.hypot(*np.diff(p, axis=0).T)[same]
    step_seg = seg[1:][same]
    boundary_length = _seg_sum(step, step_seg, c)
    boundary_regularity = _seg_std(step, step_seg, c)

    # Curvature and angular difference over consecutive triples (right, mid, left).
    interior = np.flatnonzero((seg[1:-1] == seg[:-2]) & (seg[1:-1] == seg[2:])) + 1
    iseg = seg[interior]
    right, mid, left = p[interior - 1], p[interior], p[interior + 1]
    l_ml = np.hypot(*(left - mid).T)
    l_mr = np.hypot(*(right - mid).T)
    l_lr = np.hypot(*(left - right).T)
    th = _inscribed_angles(left, mid, right)
    s = 0.5 * (l_ml + l_mr + l_lr)
    area = np.sqrt(np.clip(s * (s - l_ml) * (s - l_mr) * (s - l_lr), 0.0, None))
    menger = 4.0 * area / np.maximum(l_ml * l_mr * l_lr, 1e-12)
    # Signed: the sign says on which side of the chord the middle point lies.
    mean_curvature = _seg_sum(np.where(th > np.pi, -menger, menger), iseg, c) / n
    ang_diff = _seg_sum(th, iseg, c) / n

    # Inscribed angle variance (Xavier et al.): angles at interior points to the two ends.
    iav = _inscribed_angles(p[starts[iseg]], mid, p[ends[iseg]])
    iav_mean = _seg_sum(iav, iseg, c) / n
    iav_std = _seg_std(iav, iseg, c)

    first_i = np.array([k.indices[0] for k in clusters], dtype=np.int64)
    last_i = np.array([k.indices[-1] for k in clusters], dtype=np.int64)
    r_first = np.hypot(*p[starts].T)
    r_last = np.hypot(*p[ends].T)
    padded = np.concatenate([[np.nan], scan_ranges_m, [np.nan]])
    prev_r = padded[first_i]  # ray first_i - 1
    next_r = padded[last_i + 2]  # ray last_i + 1
    # Occluded unless the neighbour is farther away or had no return (Leigh et al.).
    occluded_left = np.where(first_i == 0, 1.0, np.where(~np.isfinite(prev_r) | (r_first < prev_r), 0.0, 1.0))
    occluded_right = np.where(
        last_i == scan_ranges_m.size - 1, 1.0, np.where(~np.isfinite(next_r) | (r_last < next_r), 0.0, 1.0)
    )

    return np.stack(
        [
            n,
            std,
            avg_median_dev,
            width,
            linearity,
            circularity,
            boundary_length,
            boundary_regularity,
            mean_curvature,
            ang_diff,
            iav_mean,
            iav_std,
            distance,
            distance / n,
            occluded_right,
            occluded_left,
        ],
        axis=1,
    )


def cluster_features(cluster: ScanCluster, scan_ranges_m: FloatArray) -> FloatArray:
    """The feature vector (len(FEATURE_NAMES),) of one cluster; see :func:`features_of_clusters`."""
    return features_of_clusters([cluster], scan_ranges_m)[0]


def scan_cluster_features(
    scan: LaserScan, *, jump_m: float = 0.13, min_points: int = 3
) -> tuple[list[ScanCluster], FloatArray]:
    """Segment ``scan`` and return its clusters with their (C, F) feature matrix."""
    clusters = segment_scan(scan, jump_m=jump_m, min_points=min_points)
    _, valid = scan_points(scan)
    ranges = np.where(valid, scan.ranges_m.astype(np.float64), np.nan)
    return clusters, features_of_clusters(clusters, ranges)
