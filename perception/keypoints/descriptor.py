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
precision-recall AUC is 0.144 for the default, 0.156 for 8 x 8 x 4 (40 B), 0.115 for
8 x 8 x 2 (24 B) and 0.087 for FPFH on the same keypoints.

`DescriptorConfig.compact` is the 16-byte layout: 128 bits *selected* from a pool of 1088
candidate bits (POOL_FAMILIES: occupancy grids of 2-4 layers, column occupancy, and column
heights against several thresholds on 8 x 8 and 4 x 4 grids), ORB-style: greedily the bits
that differ most more often between non-corresponding than between corresponding keypoints,
skipping any bit correlated above a cap with one already chosen (bit_selection.py). The
selection ships as sbp16_bits.json and was learned on seven YCB meshes that the keypoint
benchmark does not use (benchmarks/sbp_descriptor_study.py rebuilds it). faiss's 16-byte
kernel matches it about 1.7x faster than 32 bytes (5.7x faster than FPFH), and it is as
distinctive as the 32-byte layout: mean AUC 0.156 vs 0.144 on the benchmark's seed 0, 0.199
vs 0.204 on seed 1 (FPFH 0.087, 0.095). The earlier hand-made 16-byte layout, 8 x 8 x 1
occupancy + height bits, is `DescriptorConfig(grid=(8, 8, 1))`: 0.092 on seed 0.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from functools import cache
from pathlib import Path

import numpy as np
from scipy.spatial import cKDTree

from ._cloud import CloudError, FloatArray, IntArray, as_points, check_radius, radius_neighbours
from .lrf import local_frames, neighbour_offsets, to_local
from .matching import U8, pack_bits

SHOT_BYTES = 352 * 4
FPFH_BYTES = 33 * 4
COMPACT_BITS_FILE = Path(__file__).with_name("sbp16_bits.json")


@dataclass(frozen=True)
class BitFamily:
    """One family of candidate bits over an nx x ny grid of columns in the LRF (x, y in [-r, r]).

    kind "occupancy": bin (ix, iy, iz) of an nx x ny x nz grid holds a neighbour (z over
    [-h, h], h = z_extent * r, outer layers take what lies beyond); "column": column (ix, iy)
    holds a neighbour; "height": column (ix, iy) holds neighbours whose mean height z, relative
    to the patch's mean height, exceeds threshold * r."""

    kind: str
    nx: int
    ny: int
    nz: int = 1
    threshold: float = 0.0

    @property
    def n_bits(self) -> int:
        return self.nx * self.ny * (self.nz if self.kind == "occupancy" else 1)


#: The candidate pool the 16-byte layout is selected from, in bit order (1088 bits).
POOL_FAMILIES: tuple[BitFamily, ...] = (
    BitFamily("occupancy", 8, 8, 2),
    BitFamily("occupancy", 8, 8, 3),
    BitFamily("occupancy", 8, 8, 4),
    BitFamily("column", 8, 8),
    *(BitFamily("height", 8, 8, threshold=t) for t in (-0.15, -0.06, 0.0, 0.06, 0.15)),
    *(BitFamily("height", 4, 4, threshold=t) for t in (-0.1, -0.03, 0.03, 0.1)),
    BitFamily("occupancy", 4, 4, 4),
)
POOL_BITS = sum(f.n_bits for f in POOL_FAMILIES)


def pool_indices(kind: str, nx: int, ny: int, nz: int = 1, threshold: float = 0.0) -> np.ndarray:
    """Pool bit indices of the family (kind, nx, ny, nz, threshold) in POOL_FAMILIES."""
    start = 0
    for fam in POOL_FAMILIES:
        if fam == BitFamily(kind, nx, ny, nz, threshold):
            return np.arange(start, start + fam.n_bits)
        start += fam.n_bits
    raise ValueError(f"no {kind} family {nx}x{ny}x{nz} at threshold {threshold} in the pool")


@cache
def compact_bits() -> tuple[int, ...]:
    """The shipped 128-bit selection from the pool (sbp16_bits.json)."""
    data = json.loads(COMPACT_BITS_FILE.read_text())
    bits = tuple(int(b) for b in data["bits"])
    if data.get("pool") != pool_fingerprint() or data.get("pool_bits") != POOL_BITS:
        raise ValueError(
            f"{COMPACT_BITS_FILE} was learned on another bit pool than the descriptor's ({POOL_BITS} bits); "
            "rebuild it with benchmarks/sbp_descriptor_study.py --write"
        )
    if (
        not bits
        or len(set(bits)) != len(bits)
        or len(bits) != data.get("n_bits")
        or not 0 <= min(bits) <= max(bits) < POOL_BITS
    ):
        raise ValueError(
            f"{COMPACT_BITS_FILE}: bits must be {data.get('n_bits')} distinct indices into the pool"
        )
    return bits


def pool_fingerprint() -> list[str]:
    """The pool's families in order, as stored beside a selection: indices are only meaningful
    for the pool they were chosen from."""
    return [repr(f) for f in POOL_FAMILIES]


@dataclass(frozen=True, kw_only=True)
class DescriptorConfig:
    """SBP descriptor settings: radius_m (metres), grid (nx, ny, nz), z_extent (fraction of r),
    height_bits (add one mean-height bit per column); `bits`, when given, replaces the grid
    layout by these bits of the candidate pool (POOL_FAMILIES), in this order."""

    radius_m: float
    grid: tuple[int, int, int] = (8, 8, 3)
    z_extent: float = 0.5
    height_bits: bool = True
    min_neighbours: int = 5
    bits: tuple[int, ...] | None = None

    def __post_init__(self) -> None:
        check_radius(self.radius_m)
        if len(self.grid) != 3 or min(self.grid) < 1:
            raise ValueError(f"grid must be three positive bin counts, got {self.grid}")
        if not 0.0 < self.z_extent <= 1.0:
            raise ValueError("z_extent must be in (0, 1]")
        if self.bits is not None and (not self.bits or min(self.bits) < 0 or max(self.bits) >= POOL_BITS):
            raise ValueError(f"bits must be indices into the {POOL_BITS}-bit pool")

    @classmethod
    def compact(cls, radius_m: float) -> DescriptorConfig:
        """The 16-byte layout (module doc): 128 bits selected from the candidate pool."""
        return cls(radius_m=radius_m, bits=compact_bits())

    @property
    def n_bits(self) -> int:
        if self.bits is not None:
            return len(self.bits)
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
    if config.bits is not None:
        bits = pool_bits(local / r, nb.query, len(kps), config.z_extent, config.bits)
    else:
        bits = _grid_bits(local / r, nb.query, len(kps), config)
    bits[~frames.valid] = False
    return Descriptors(pack_bits(bits), frames.rotation, frames.valid)


def _columns(local: FloatArray, nx: int, ny: int) -> tuple[IntArray, IntArray]:
    """Column indices (ix, iy) of neighbours in local coordinates scaled by 1/r."""
    ix = np.clip(np.floor((local[:, 0] + 1.0) * (nx / 2.0)), 0, nx - 1).astype(np.int64)
    iy = np.clip(np.floor((local[:, 1] + 1.0) * (ny / 2.0)), 0, ny - 1).astype(np.int64)
    return ix, iy


def _layers(local: FloatArray, nz: int, z_extent: float) -> IntArray:
    return np.clip(np.floor((local[:, 2] + z_extent) * (nz / (2.0 * z_extent))), 0, nz - 1).astype(np.int64)


def _occupancy(
    local: FloatArray,
    query: IntArray,
    k: int,
    ix: IntArray,
    iy: IntArray,
    grid: tuple[int, int, int],
    z_extent: float,
) -> np.ndarray:
    """(k, nx * ny * nz) bins of an nx x ny x nz grid that hold a neighbour."""
    nx, ny, nz = grid
    bits = np.zeros((k, nx * ny * nz), dtype=bool)
    bits[query, (_layers(local, nz, z_extent) * ny + iy) * nx + ix] = True
    return bits


def _grid_bits(local: FloatArray, query: IntArray, k: int, config: DescriptorConfig) -> np.ndarray:
    """The grid layout: nx x ny x nz occupancy, then one mean-height bit per column."""
    nx, ny, _ = config.grid
    ix, iy = _columns(local, nx, ny)
    occupancy = _occupancy(local, query, k, ix, iy, config.grid, config.z_extent)
    if not config.height_bits:
        return occupancy
    count, height = _column_heights(local, query, k, ix, iy, nx, ny)
    return np.concatenate([occupancy, (count > 0) & (height > 0.0)], axis=1)


def _column_heights(
    local: FloatArray, query: IntArray, k: int, ix: IntArray, iy: IntArray, nx: int, ny: int
) -> tuple[IntArray, FloatArray]:
    """Per keypoint and column (k, nx * ny): neighbour count, and mean height relative to the
    patch's mean height (0 where the column is empty)."""
    col = query * (nx * ny) + iy * nx + ix
    count = np.bincount(col, minlength=k * nx * ny).reshape(k, nx * ny)
    total = np.bincount(col, weights=local[:, 2], minlength=k * nx * ny).reshape(k, nx * ny)
    patch_mean = np.bincount(query, weights=local[:, 2], minlength=k) / np.maximum(
        np.bincount(query, minlength=k), 1
    )
    height = np.divide(total, count, out=np.zeros_like(total), where=count > 0) - patch_mean[:, None]
    return count, np.where(count > 0, height, 0.0)


def pool_bits(
    local: FloatArray, query: IntArray, k: int, z_extent: float, select: tuple[int, ...] | None = None
) -> np.ndarray:
    """Candidate bits (POOL_FAMILIES) of k patches, or only the `select`ed ones in that order.

    local: (P, 3) neighbour offsets in their keypoint's LRF divided by the radius; query: (P,)
    their keypoint. Families none of whose bits are selected are not computed."""
    wanted = None if select is None else np.asarray(select, dtype=np.int64)
    parts: list[np.ndarray] = []
    start = 0
    columns: dict[tuple[int, int], tuple[IntArray, IntArray]] = {}
    heights: dict[tuple[int, int], tuple[IntArray, FloatArray]] = {}
    for fam in POOL_FAMILIES:
        stop = start + fam.n_bits
        needed = wanted is None or bool(((wanted >= start) & (wanted < stop)).any())
        if not needed:
            parts.append(np.zeros((k, fam.n_bits), dtype=bool))
            start = stop
            continue
        key = (fam.nx, fam.ny)
        if key not in columns:
            columns[key] = _columns(local, fam.nx, fam.ny)
        ix, iy = columns[key]
        if fam.kind == "occupancy":
            block = _occupancy(local, query, k, ix, iy, (fam.nx, fam.ny, fam.nz), z_extent)
        else:
            if key not in heights:
                heights[key] = _column_heights(local, query, k, ix, iy, fam.nx, fam.ny)
            count, height = heights[key]
            block = count > 0 if fam.kind == "column" else (count > 0) & (height > fam.threshold)
        parts.append(block)
        start = stop
    bits = np.concatenate(parts, axis=1)
    return bits if wanted is None else bits[:, wanted]
