"""The SBP descriptor: a finer binary occupancy grid in the keypoint's LRF, packed into bytes.

Around keypoint p, neighbours of the full cloud within `radius_m` are expressed in p's SHOT
LRF (lrf.py) and dropped into an nx x ny x nz grid of bins over [-r, r]^2 x [-h, h]
(h = z_extent * r; offsets beyond +-h go to the outermost layer, so a strongly curved patch
still marks its extreme layers). Bit = bin occupied. On top of it come `height bits`: for each
(ix, iy) column, 1 when the column's mean height z is above the patch's mean height. They
are the sign of a coarse height map, which tells a bump from a dent in columns that the
occupancy grid sees as equally occupied, at 1/nz of the occupancy bits' cost.

Default 8 x 8 x 3 occupancy + 64 height bits = 256 bits = 32 bytes, against 1408 B for SHOT
(352 float32) and 132 B for FPFH (33 float32). 32 bytes is faiss's specialised Hamming kernel
(matching.py), about 2x faster per pair than 40 bytes. On the keypoint benchmark
(benchmarks/results/keypoints, seed 0, SBP keypoints at 9 mesh resolutions) the mean
precision-recall AUC is 0.103 for the default, 0.108 for 8 x 8 x 4 (40 B), 0.085 for
8 x 8 x 2 (24 B) and 0.068 for FPFH on the same keypoints.

`DescriptorConfig.compact` is the 16-byte layout: 8 x 8 x 1 column occupancy + 64 height bits,
a 3-level height map (empty, below, above the patch's mean). faiss's 16-byte kernel matches it
about 1.7x faster than 32 bytes, but it is clearly less distinctive: AUC 0.053 on the same run,
below FPFH's. It is for matching against large descriptor sets where time dominates;
registration keeps the default (on the sim views the compact one gave a false alarm where the
default gave none: benchmarks/results/registration).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.spatial import cKDTree

from ._cloud import CloudError, FloatArray, as_points, check_radius, radius_neighbours
from .lrf import local_frames, neighbour_offsets, to_local
from .matching import U8, pack_bits

SHOT_BYTES = 352 * 4
FPFH_BYTES = 33 * 4
COMPACT_GRID = (8, 8, 1)


@dataclass(frozen=True, kw_only=True)
class DescriptorConfig:
    """SBP descriptor settings: radius_m (metres), grid (nx, ny, nz), z_extent (fraction of r),
    height_bits (add one mean-height bit per column)."""

    radius_m: float
    grid: tuple[int, int, int] = (8, 8, 3)
    z_extent: float = 0.5
    height_bits: bool = True
    min_neighbours: int = 5

    def __post_init__(self) -> None:
        check_radius(self.radius_m)
        if len(self.grid) != 3 or min(self.grid) < 1:
            raise ValueError(f"grid must be three positive bin counts, got {self.grid}")
        if not 0.0 < self.z_extent <= 1.0:
            raise ValueError("z_extent must be in (0, 1]")

    @classmethod
    def compact(cls, radius_m: float) -> DescriptorConfig:
        """The 16-byte layout (module doc): column occupancy and height bits on an 8 x 8 grid."""
        return cls(radius_m=radius_m, grid=COMPACT_GRID, height_bits=True)

    @property
    def n_bits(self) -> int:
        nx, ny, nz = self.grid
        return nx * ny * nz + (nx * ny if self.height_bits else 0)

    @property
    def n_bytes(self) -> int:
        return (self.n_bits + 7) // 8


@dataclass(frozen=True)
class Descriptors:
    """SBP descriptors of K keypoints: packed (K, n_bytes) uint8; rotation (K, 3, 3) LRFs
    (columns x, y, z in the cloud frame); valid (K,) enough neighbours for a frame."""

    packed: U8
    rotation: FloatArray
    valid: np.ndarray


def compute_descriptors(
    points_m: object,
    keypoints_m: object,
    config: DescriptorConfig,
    *,
    tree: cKDTree | None = None,
    z_toward: FloatArray | None = None,
    up: FloatArray | None = None,
) -> Descriptors:
    """SBP descriptors at `keypoints_m` (K, 3) from the cloud `points_m` (N, 3), metres.

    `z_toward` (K, 3) orients each LRF's z (lrf.local_frames): towards the sensor on a depth
    view, outwards on an object model; `up` (3,) aligns x with gravity (lrf.local_frames)."""
    pts = as_points(points_m, name="points")
    kps = as_points(keypoints_m, name="keypoints", min_points=0)
    r = config.radius_m
    nx, ny, nz = config.grid
    if len(kps) == 0:
        return Descriptors(np.zeros((0, config.n_bytes), np.uint8), np.zeros((0, 3, 3)), np.zeros(0, bool))
    tree = tree if tree is not None else cKDTree(pts)
    nb = radius_neighbours(kps, tree, r)
    diff = neighbour_offsets(kps, pts, nb)
    frames = local_frames(
        kps, pts, nb, r, min_neighbours=config.min_neighbours, diff=diff, z_toward=z_toward, up=up
    )
    if not frames.valid.any():
        raise CloudError(f"descriptor radius {r:g} m is too small: no keypoint has enough neighbours")
    local = to_local(diff, nb, frames.rotation)
    h = config.z_extent * r
    ix = np.clip(np.floor((local[:, 0] + r) * (nx / (2 * r))), 0, nx - 1).astype(np.int64)
    iy = np.clip(np.floor((local[:, 1] + r) * (ny / (2 * r))), 0, ny - 1).astype(np.int64)
    iz = np.clip(np.floor((local[:, 2] + h) * (nz / (2 * h))), 0, nz - 1).astype(np.int64)
    k = len(kps)
    n_occ = nx * ny * nz
    bits = np.zeros((k, config.n_bits), dtype=bool)
    bits[nb.query, (iz * ny + iy) * nx + ix] = True
    if config.height_bits:
        col = nb.query * (nx * ny) + iy * nx + ix
        col_count = np.bincount(col, minlength=k * nx * ny).reshape(k, nx * ny)
        col_height = np.bincount(col, weights=local[:, 2], minlength=k * nx * ny).reshape(k, nx * ny)
        counts = np.maximum(frames.counts, 1)
        mean_height = np.bincount(nb.query, weights=local[:, 2], minlength=k) / counts
        occupied = col_count > 0
        above = col_height > mean_height[:, None] * col_count
        bits[:, n_occ:] = occupied & above
    bits[~frames.valid] = False
    return Descriptors(pack_bits(bits), frames.rotation, frames.valid)
