"""Shape Binary Patterns (SBP): 3x3x3 occupancy patterns and the SBP keypoint detector.

For a point p and its neighbourhood of radius r, a 3x3x3 grid of cubic bins of side 2r/3 is
laid over [-r, r]^3 in p's local reference frame (lrf.py; or in the cloud's own axes for the
variant without LRF). Bit c of the 27-bit pattern is 1 when bin c holds a neighbour
(c = ix + 3 iy + 9 iz; the centre bin 13 always holds p).

Detection classifies patterns into *uniform types*, as uniform LBPs do: each of the three
layers along the frame's z axis (the normal) has a ring of 8 bins around its centre bin;
a ring is uniform when it has at most two 0/1 transitions going round, and its code is then
its number of ones (0..8), otherwise 9 (LBP's riu2). A layer type is (ring code, centre
bit) and a point's type the triple of layer types. The ring codes do not change when the
grid turns about z, so the type depends on the normal only, the most repeatable part of an
LRF. Flat surface is the commonest type; keypoints are the points whose type is rare in the
cloud, thinned by non-maximum suppression so that no two lie closer than the NMS radius.

Without an LRF the grid is axis-aligned and the type is made invariant to the 24 rotations of
the cube (and mirror images) by taking the smallest type code over the 6 choices of "up" axis,
as rotation-invariant LBPs take the smallest code over circular shifts.

Speed: patterns are evaluated on a voxel-grid subsample of side `support_spacing * r`
(centroids), against that same subsample as support, so the cost per input point falls as
the radius grows instead of rising like a full radius search (ISS) does. At large radii the
voxel is capped at about 4 point spacings (`max_voxel_points`), because a keypoint can be
located no better than its lattice allows and repeatability counts a keypoint only within 2
spacings of its twin; keypoints then climb to the mode of the saliency by mean shift over the
lattice (refine_positions), which takes out the lattice's dependence on the cloud's pose.
Under the cap, the queries take their neighbours from a coarser lattice of side
`neighbour_spacing * r` (0.3 r, still finer than the 2r/3 bins), which cuts the neighbour
pairs, the bulk of the cost, by about 3x at 15 mesh resolutions (mr) and leaves frames and
saliency nearly unchanged; that pays for a finer cap (6 points per voxel instead of 6.5).

Two options make the LRF variant more repeatable (benchmarks/sbp_detector_study.py, tuned on
seeds 2 and 3 of the keypoint benchmark): `symmetric_type`, a type invariant to the sign of
the normal (the majority rule flips z at some points between a view and its model), and
`saliency="centred"`, surface variation of the covariance about the neighbourhood's centroid
instead of about the point, which peaks at corners where the point-centred one is a ridge
along every edge (centred_variation). They are on by default; registration.py's `_detector`
turns them off: registration is tuned on the point-centred saliency (its milk and fragment
tests fail with them).

Measured by benchmarks/sbp_detector_study.py (the keypoint benchmark's detection half, its
scenes and noise draws; results/keypoints/detector_study.md): mean relative repeatability
over noise 0.1-0.3 mr, all scales, both sets, against ISS in the same run. Settings were
chosen on seeds 2 and 3; seeds 0 and 1 confirm. The cost column is SBP's time per point over
the previous defaults' (same run; ISS / SBP was 6.5x for those on seed 0 at load 2-3).

| settings | seed 2 | seed 3 | seed 0 | seed 1 | cost |
|---|---|---|---|---|---|
| ISS | 0.247 | 0.234 | 0.232 | 0.269 | |
| previous defaults (cap 6.5, no neighbour lattice) | 0.251 | 0.257 | 0.263 | 0.261 | 1 |
| cap 6, neighbour lattice 0.3 r | 0.261 | 0.268 | 0.275 | 0.278 | 1.05-1.07 |
| + symmetric_type, saliency="centred" (the defaults) | 0.291 | 0.304 | 0.305 | 0.330 | 1.10-1.12 |
| without LRF, previous defaults | 0.253 | 0.247 | 0.276 | 0.277 | |
| without LRF, defaults | 0.265 | 0.255 | 0.272 | 0.274 | |

On an idle machine (load 0.2-1.6, seeds 0 and 1) ISS takes 5.9x SBP's time per point with the
defaults on both seeds, 6.3-6.4x without the two options, 9.2-9.4x without LRF.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

import numpy as np
from scipy.spatial import cKDTree

from ._cloud import (
    CloudError,
    FloatArray,
    IntArray,
    Neighbours,
    VoxelSample,
    as_points,
    check_radius,
    radius_neighbours,
    voxel_keys,
    voxel_sample,
)
from .lrf import LocalFrames, local_frames, neighbour_offsets

N_BINS = 27
CENTRE_BIN = 13
# Bins of one 3x3 layer (index ix + 3 iy) going round the ring, and its centre.
RING_ORDER = np.array([0, 1, 2, 5, 8, 7, 6, 3])
LAYER_CENTRE = 4
N_LAYER_TYPES = 20  # ring code 0..9 times centre bit


def _layer_type_lut() -> IntArray:
    """Layer type (0..19) of each 9-bit layer code: 2 * riu2 ring code + centre bit."""
    codes = np.arange(512)
    ring = (codes[:, None] >> RING_ORDER[None, :]) & 1
    transitions = (ring != np.roll(ring, 1, axis=1)).sum(axis=1)
    riu2 = np.where(transitions <= 2, ring.sum(axis=1), 9)
    centre = (codes >> LAYER_CENTRE) & 1
    return (2 * riu2 + centre).astype(np.int64)


LAYER_TYPE_LUT = _layer_type_lut()
N_TYPES = N_LAYER_TYPES**3


def pattern_type(codes: IntArray, *, symmetric: bool = False) -> IntArray:
    """Uniform type (0..7999) of 27-bit patterns (z-layers bottom, middle, top); `symmetric`:
    the smaller of it and the type with the layers swapped (invariant to the sign of z)."""
    t = [LAYER_TYPE_LUT[(codes >> (9 * k)) & 511] for k in range(3)]
    up = (t[0] * N_LAYER_TYPES + t[1]) * N_LAYER_TYPES + t[2]
    if not symmetric:
        return up
    return np.minimum(up, (t[2] * N_LAYER_TYPES + t[1]) * N_LAYER_TYPES + t[0])


def is_uniform(codes: IntArray) -> np.ndarray:
    """True where all three z-layer rings of a pattern have at most two 0/1 transitions."""
    t = [LAYER_TYPE_LUT[(codes >> (9 * k)) & 511] // 2 for k in range(3)]
    return (t[0] < 9) & (t[1] < 9) & (t[2] < 9)


def occupancy_codes(local_m: FloatArray, nb: Neighbours, radius_m: float) -> IntArray:
    """27-bit occupancy pattern per query from neighbour offsets in its grid's frame (metres)."""
    cell = np.clip(np.floor((local_m + radius_m) * (1.5 / radius_m)), 0, 2).astype(np.int64)
    occ = np.bincount(
        nb.query * N_BINS + cell[:, 0] + 3 * cell[:, 1] + 9 * cell[:, 2], minlength=nb.n_query * N_BINS
    )
    occ = (occ.reshape(nb.n_query, N_BINS) > 0).astype(np.int64)
    occ[:, CENTRE_BIN] = 1
    return occ @ (np.int64(1) << np.arange(N_BINS, dtype=np.int64))


# For the axis-aligned variant: bit permutations that make the x, y or z axis the "up" axis.
def _axis_permutations() -> list[IntArray]:
    ix, iy, iz = np.meshgrid(np.arange(3), np.arange(3), np.arange(3), indexing="ij")
    src = (ix + 3 * iy + 9 * iz).ravel()
    perms = []
    for a, b, up in ((1, 2, 0), (2, 0, 1), (0, 1, 2)):
        idx = np.stack([ix, iy, iz])
        dst = (idx[a] + 3 * idx[b] + 9 * idx[up]).ravel()
        perm = np.empty(N_BINS, dtype=np.int64)
        perm[dst] = src  # new bit dst comes from old bit src
        perms.append(perm)
    return perms


AXIS_PERMUTATIONS = _axis_permutations()


def invariant_type(codes: IntArray) -> IntArray:
    """Type of axis-aligned patterns, invariant to the cube's rotations and mirror images."""
    bits = (codes[:, None] >> np.arange(N_BINS)[None, :]) & 1
    weights = np.int64(1) << np.arange(N_BINS, dtype=np.int64)
    best = np.full(len(codes), np.iinfo(np.int64).max)
    for perm in AXIS_PERMUTATIONS:
        permuted = bits[:, perm] @ weights
        t = [LAYER_TYPE_LUT[(permuted >> (9 * k)) & 511] for k in range(3)]
        up = (t[0] * N_LAYER_TYPES + t[1]) * N_LAYER_TYPES + t[2]
        down = (t[2] * N_LAYER_TYPES + t[1]) * N_LAYER_TYPES + t[0]
        best = np.minimum(best, np.minimum(up, down))
    return best


@dataclass(frozen=True, kw_only=True)
class SbpConfig:
    """SBP detector settings. Distances are fractions of `radius_m` unless named `_m`.

    radius_m: support radius r of the pattern (metres). use_lrf: grid in each point's LRF
    (True) or in the cloud's axes (False). support_spacing: voxel side of the subsample the
    patterns are computed on, as a fraction of r; None evaluates every input point against the
    full cloud (exact, slow). max_voxel_points: at large radii, shrink that voxel until its
    voxels hold about this many input points on average (about 4 point spacings; None: no
    limit), so that keypoint positions stay finer than the repeatability tolerance.
    neighbour_spacing: when the cap makes the query lattice finer than this fraction of r,
    the neighbours (support) come from a lattice of this side instead (None: the queries'
    own lattice). symmetric_type: LRF types invariant to the sign of the normal.
    saliency: "variation", surface variation of the LRF's covariance about the point, or
    "centred", about the neighbourhood's centroid (centred_variation; LRF variant only).
    rare_fraction: keep the points of the rarest types that together make up at most this
    fraction of the cloud. nms_radius: non-maximum suppression radius as a fraction of r.
    saliency_weight: weight of the continuous tie-breaker (surface variation, or centroid
    shift without LRF) added to the rarity -log p(type). refine_radius, refine_iterations:
    mean-shift refinement of keypoint positions over the subsample, radius in voxel sides
    (see refine_positions).
    """

    radius_m: float
    use_lrf: bool = True
    support_spacing: float | None = 0.5
    rare_fraction: float = 0.3
    nms_radius: float = 1.0
    saliency_weight: float = 1.0
    rarity_weight: float = 0.0
    refine_radius: float = 2.0
    refine_iterations: int = 10
    max_voxel_points: float | None = 6.0
    neighbour_spacing: float | None = 0.3
    symmetric_type: bool = True
    saliency: Literal["variation", "centred"] = "centred"
    min_neighbours: int = 5
    batch: int = 20000

    def __post_init__(self) -> None:
        check_radius(self.radius_m)
        if self.support_spacing is not None and not 0.0 < self.support_spacing <= 1.0:
            raise ValueError("support_spacing must be in (0, 1] (a fraction of the radius) or None")
        if not 0.0 < self.rare_fraction <= 1.0:
            raise ValueError("rare_fraction must be in (0, 1]")
        if self.nms_radius < 0:
            raise ValueError("nms_radius must be >= 0")
        if self.refine_iterations < 0:
            raise ValueError("refine_iterations must be >= 0")
        if self.max_voxel_points is not None and not self.max_voxel_points >= 1.0:
            raise ValueError("max_voxel_points must be >= 1 or None")
        if self.neighbour_spacing is not None and not 0.0 < self.neighbour_spacing <= 1.0:
            raise ValueError("neighbour_spacing must be in (0, 1] (a fraction of the radius) or None")
        if self.saliency not in ("variation", "centred"):
            raise ValueError(f"saliency must be 'variation' or 'centred', got {self.saliency!r}")


@dataclass(frozen=True)
class Patterns:
    """SBP patterns of a set of query points.

    points_m: (M, 3) where each pattern was evaluated; source_index: (M,) nearest input point;
    codes: (M,) 27-bit patterns; types: (M,) uniform types; saliency: (M,) tie-breaker in
    [0, 1]; valid: (M,) enough neighbours; rotation: (M, 3, 3) LRF columns x, y, z, or None.
    """

    points_m: FloatArray
    source_index: IntArray
    codes: IntArray
    types: IntArray
    saliency: FloatArray
    valid: np.ndarray
    rotation: FloatArray | None
    spacing_m: float | None = None


#: How the mean number of surface points per occupied voxel grows with the voxel side
#: (measured on the benchmark's meshes and views: about s^1.8, a little under a flat sheet's s^2).
VOXEL_POINTS_EXPONENT = 1.8


def support_voxels(points_m: FloatArray, config: SbpConfig) -> tuple[VoxelSample, float]:
    """The voxel subsample that patterns are computed on, and its side (metres): side
    support_spacing * r, shrunk so that occupied voxels hold about `max_voxel_points` input
    points on average (SbpConfig)."""
    side = (config.support_spacing or 1.0) * config.radius_m
    if config.max_voxel_points is not None:
        mean = len(points_m) / max(voxel_count(points_m, side), 1)
        if mean > config.max_voxel_points:
            side *= (config.max_voxel_points / mean) ** (1.0 / VOXEL_POINTS_EXPONENT)
    return voxel_sample(points_m, side), side


def voxel_count(points_m: FloatArray, side_m: float) -> int:
    """Number of occupied voxels of side `side_m` (the grid of voxel_sample), without the
    centroids: the cheap part of voxel_sample, for measuring the lattice's density."""
    return len(np.unique(voxel_keys(points_m, side_m)))


def voxel_centroids(points_m: FloatArray, side_m: float) -> FloatArray:
    """voxel_sample's centroids alone (no representative input points, about half its time)."""
    _, inverse = np.unique(voxel_keys(points_m, side_m), return_inverse=True)
    inverse = inverse.ravel()
    counts = np.bincount(inverse).astype(np.float64)
    return np.stack([np.bincount(inverse, weights=points_m[:, k]) for k in range(3)], 1) / counts[:, None]


def compute_patterns(points_m: object, config: SbpConfig) -> Patterns:
    """SBP patterns for the (subsampled) cloud `points_m` (N, 3), metres."""
    pts = as_points(points_m, min_points=1)
    r = config.radius_m
    spacing: float | None = None
    if config.support_spacing is None:
        queries = pts
        source = np.arange(len(pts), dtype=np.int64)
    else:
        vs, spacing = support_voxels(pts, config)
        queries = vs.centroids_m
        source = vs.representative
    support = queries
    if (
        spacing is not None
        and config.neighbour_spacing is not None
        and config.neighbour_spacing * r > 1.01 * spacing
    ):
        # A capped (fine) query lattice takes its neighbours from a coarser one (SbpConfig).
        support = voxel_centroids(pts, config.neighbour_spacing * r)
    tree = cKDTree(support)
    nb = radius_neighbours(queries, tree, r, batch=config.batch)
    counts = np.bincount(nb.query, minlength=len(queries))
    diff = neighbour_offsets(queries, support, nb)
    if config.use_lrf:
        frames = local_frames(queries, support, nb, r, min_neighbours=config.min_neighbours, diff=diff)
        rotation: FloatArray | None = frames.rotation
        valid = frames.valid
        if config.saliency == "centred":
            saliency = centred_variation(frames, nb, diff, r)
        else:
            saliency = np.clip(3.0 * frames.surface_variation, 0.0, 1.0)
        # Offsets in each query's frame: one gather of the frames and one einsum (about half
        # the time of lrf.to_local's three column gathers).
        codes = occupancy_codes(np.einsum("pj,pjk->pk", diff, frames.rotation[nb.query]), nb, r)
        types = pattern_type(codes, symmetric=config.symmetric_type)
    else:
        rotation = None
        valid = counts >= config.min_neighbours
        shift: FloatArray = np.stack(
            [np.bincount(nb.query, weights=diff[:, k], minlength=len(queries)) for k in range(3)], 1
        ) / np.maximum(counts, 1)[:, None].astype(np.float64)
        saliency = np.clip(np.linalg.norm(shift, axis=1) / r, 0.0, 1.0)
        codes = occupancy_codes(diff, nb, r)
        types = invariant_type(codes)
    return Patterns(queries, source, codes, types, saliency, valid, rotation, spacing)


def centred_variation(frames: LocalFrames, nb: Neighbours, diff: FloatArray, radius_m: float) -> FloatArray:
    """3 lambda_min / sum(lambda) in [0, 1] of the (r - d)-weighted covariance about the
    neighbourhood's centroid (ISS's and PCA's covariance), from the LRF's covariance about the
    query point (lrf.py): C_centroid = C_p - m m^T with m the weighted mean offset.

    About p, a point on an edge is as salient as a corner (the offset of the centroid adds
    to lambda_min), so the saliency is a ridge along every edge and NMS maxima slide along it;
    about the centroid the corner stands out. On a sphere it is about 2.7x lower.
    """
    n = nb.n_query
    w = np.maximum(radius_m - nb.dist_m, 0.0)
    wsum = np.maximum(np.bincount(nb.query, weights=w, minlength=n), 1e-300)
    sums = [np.bincount(nb.query, weights=w * diff[:, k], minlength=n) for k in range(3)]
    mean: FloatArray = np.stack(sums, 1) / wsum[:, None]
    ev, rot = frames.eigenvalues, frames.rotation  # ascending; columns x (largest), y, z (smallest)
    cov = sum(ev[:, 2 - i, None, None] * rot[:, :, i, None] * rot[:, None, :, i] for i in range(3))
    cov = (cov - mean[:, :, None] * mean[:, None, :]) / radius_m**2
    smallest, total = smallest_eigenvalue3(cov)
    return np.clip(3.0 * np.maximum(smallest, 0.0) / np.maximum(total, 1e-300), 0.0, 1.0)


def smallest_eigenvalue3(a: FloatArray) -> tuple[FloatArray, FloatArray]:
    """Smallest eigenvalue and trace of symmetric (N, 3, 3) matrices, by the trigonometric
    solution of lrf.symmetric_eig3 without its eigenvectors (which cost most of its time)."""
    q = np.trace(a, axis1=1, axis2=2) / 3.0
    a01, a02, a12 = a[:, 0, 1], a[:, 0, 2], a[:, 1, 2]
    b00, b11, b22 = a[:, 0, 0] - q, a[:, 1, 1] - q, a[:, 2, 2] - q
    p = np.sqrt((b00**2 + b11**2 + b22**2 + 2.0 * (a01**2 + a02**2 + a12**2)) / 6.0)
    det = b00 * (b11 * b22 - a12**2) - a01 * (a01 * b22 - a12 * a02) + a02 * (a01 * a12 - b11 * a02)
    half_det = np.clip(det / (2.0 * np.where(p > 0, p, 1.0) ** 3), -1.0, 1.0)
    smallest = q + 2.0 * p * np.cos(np.arccos(half_det) / 3.0 + 2.0 * np.pi / 3.0)
    return smallest, 3.0 * q


@dataclass(frozen=True)
class Keypoints:
    """Detected keypoints. points_m: (K, 3) positions (metres, input frame); indices: (K,) nearest
    input point; types, scores: (K,); rotation: (K, 3, 3) LRFs (None without LRF)."""

    points_m: FloatArray
    indices: IntArray
    types: IntArray
    scores: FloatArray
    rotation: FloatArray | None

    def __len__(self) -> int:
        return len(self.indices)


def rarity_scores(types: IntArray, valid: np.ndarray, rare_fraction: float) -> tuple[FloatArray, np.ndarray]:
    """-log p(type) per point and the mask of points whose type is among the rarest types that
    together hold at most `rare_fraction` of the valid points (at least the rarest type)."""
    n_valid = max(int(valid.sum()), 1)
    hist = np.bincount(types[valid], minlength=N_TYPES).astype(np.float64)
    rarity = -np.log(np.maximum(hist[types], 1.0) / n_valid)
    present = np.flatnonzero(hist)
    order = present[np.argsort(hist[present], kind="stable")]
    cumulative = np.cumsum(hist[order]) / n_valid
    n_rare = max(int(np.searchsorted(cumulative, rare_fraction, side="right")), 1)
    rare_type = np.zeros(N_TYPES, dtype=bool)
    rare_type[order[:n_rare]] = True
    return rarity, valid & rare_type[types]


def non_max_suppression(points_m: FloatArray, scores: FloatArray, radius_m: float) -> IntArray:
    """Indices of points whose score is a strict local maximum within `radius_m`.

    Ties are broken by index, so for every pair closer than the radius one of the two is
    suppressed: the survivors are pairwise at least `radius_m` apart.
    """
    if len(points_m) == 0 or radius_m <= 0:
        return np.arange(len(points_m), dtype=np.int64)
    tree = cKDTree(points_m)
    pairs = tree.query_pairs(radius_m, output_type="ndarray")
    i, j = pairs[:, 0], pairs[:, 1]  # i < j
    i_wins = (scores[i] > scores[j]) | ((scores[i] == scores[j]) & (i < j))
    suppressed = np.zeros(len(points_m), dtype=bool)
    suppressed[np.where(i_wins, j, i)] = True
    return np.flatnonzero(~suppressed).astype(np.int64)


def detect_keypoints(points_m: object, config: SbpConfig) -> Keypoints:
    """SBP keypoints of a cloud (N, 3), metres: rare uniform types, then NMS (see module doc)."""
    pats = compute_patterns(points_m, config)
    if not pats.valid.any():
        raise CloudError(
            f"radius {config.radius_m:g} m is too small: no point has {config.min_neighbours} neighbours"
        )
    rarity, candidate = rarity_scores(pats.types, pats.valid, config.rare_fraction)
    scores = config.rarity_weight * rarity + config.saliency_weight * pats.saliency
    cand = np.flatnonzero(candidate)
    keep = cand[non_max_suppression(pats.points_m[cand], scores[cand], config.nms_radius * config.radius_m)]
    rotation = None if pats.rotation is None else pats.rotation[keep]
    positions = pats.points_m[keep]
    if config.refine_radius > 0 and pats.spacing_m is not None:
        positions = refine_positions(
            pats.points_m,
            pats.saliency,
            positions,
            config.refine_radius * pats.spacing_m,
            iterations=config.refine_iterations,
        )
        if config.refine_iterations > 1:
            # Keypoints that climbed to the same mode are one keypoint.
            distinct = non_max_suppression(positions, scores[keep], pats.spacing_m)
            keep, positions = keep[distinct], positions[distinct]
            rotation = None if rotation is None else rotation[distinct]
    return Keypoints(positions, pats.source_index[keep], pats.types[keep], scores[keep], rotation)


def refine_positions(
    support_m: FloatArray,
    saliency: FloatArray,
    keypoints_m: FloatArray,
    radius_m: float,
    *,
    iterations: int = 1,
) -> FloatArray:
    """Sub-voxel keypoint positions by mean shift: each keypoint moves to the saliency-weighted
    mean of the support points within radius_m (weights saliency^2 times a triangular kernel),
    `iterations` times.

    Voxel centroids sit on a lattice that moves with the cloud's pose. One step averages the
    saliency peak over its neighbours, as sub-pixel refinement does in 2D; repeating it climbs
    to the mode of the saliency-weighted density, which no longer depends on the lattice point
    the keypoint started from. On the keypoint benchmark's scenes (seed 1, 8 scenes and
    views) ten steps over 2 voxel sides raised SBP's relative repeatability from 0.19 to 0.30
    at 9 mesh resolutions, where one step over 1.5 voxel sides gave 0.19.
    """
    if len(keypoints_m) == 0 or iterations <= 0:
        return keypoints_m
    # One neighbour search: the support points within 2 radii of each start serve every step
    # (a keypoint that drifts more than a radius sees a window cut at that bound).
    nb = radius_neighbours(keypoints_m, cKDTree(support_m), 2.0 * radius_m)
    sal2 = saliency[nb.support] ** 2
    keep = sal2 > 0  # zero-saliency points never pull
    query, sal2 = nb.query[keep], sal2[keep]
    cand = support_m[nb.support[keep]]
    out = keypoints_m.copy()
    for _ in range(iterations):
        delta = cand - out[query]
        w = sal2 * np.maximum(radius_m - np.sqrt(np.einsum("pk,pk->p", delta, delta)), 0.0)
        wsum = np.bincount(query, weights=w, minlength=len(out))
        ok = wsum > 0
        nxt = out.copy()
        for k in range(3):
            s = np.bincount(query, weights=w * cand[:, k], minlength=len(out))
            nxt[ok, k] = s[ok] / wsum[ok]
        step = float(np.abs(nxt - out).max(initial=0.0))
        out = nxt
        if step < 1e-3 * radius_m:  # converged: further steps move nothing measurable
            break
    return out
