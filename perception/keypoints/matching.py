"""Binary descriptors: bit packing and brute-force Hamming matching with Lowe's ratio test.

Descriptors are rows of packed bytes (uint8, little-endian bit order within a byte). For
matching they are viewed as uint64 words (zero-padded), XORed, and counted with
np.bitwise_count, in blocks of query rows so memory stays bounded. No loop per descriptor.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

U8 = NDArray[np.uint8]
U64 = NDArray[np.uint64]


def pack_bits(bits: np.ndarray) -> U8:
    """Pack a boolean (K, B) array into (K, ceil(B / 8)) bytes; bit b goes to byte b // 8, bit b % 8."""
    arr = np.asarray(bits, dtype=bool)
    if arr.ndim != 2:
        raise ValueError(f"bits must be (K, B), got shape {arr.shape}")
    return np.packbits(arr, axis=1, bitorder="little")


def unpack_bits(packed: U8, n_bits: int) -> np.ndarray:
    """Inverse of pack_bits: (K, n_bytes) uint8 -> (K, n_bits) bool."""
    return np.unpackbits(np.asarray(packed, dtype=np.uint8), axis=1, count=n_bits, bitorder="little").astype(
        bool
    )


def as_words(packed: U8) -> U64:
    """View packed bytes (K, n_bytes) as (K, ceil(n_bytes / 8)) uint64 words, zero-padded."""
    arr = np.ascontiguousarray(packed, dtype=np.uint8)
    if arr.ndim != 2:
        raise ValueError(f"descriptors must be (K, n_bytes), got shape {arr.shape}")
    pad = (-arr.shape[1]) % 8
    if pad:
        arr = np.concatenate([arr, np.zeros((arr.shape[0], pad), dtype=np.uint8)], axis=1)
    return np.ascontiguousarray(arr).view(np.uint64)


def hamming_matrix(a: U8, b: U8) -> NDArray[np.uint16]:
    """All-pairs Hamming distances (len(a), len(b)) between packed descriptors."""
    wa, wb = as_words(a), as_words(b)
    if wa.shape[1] != wb.shape[1]:
        raise ValueError(f"descriptor sizes differ: {a.shape[1]} vs {b.shape[1]} bytes")
    out = np.zeros((len(wa), len(wb)), dtype=np.uint16)
    for w in range(wa.shape[1]):
        out += np.bitwise_count(wa[:, w, None] ^ wb[None, :, w])
    return out


@dataclass(frozen=True)
class Matches:
    """Nearest-neighbour matches from query to train descriptors.

    query, train: (M,) indices; distance, second: (M,) best and second-best distances (bits for
    Hamming, feature units for float descriptors). `ratio` = distance / second (1 when the second
    distance is 0, i.e. an exact tie, which the ratio test rejects).
    """

    query: NDArray[np.int64]
    train: NDArray[np.int64]
    distance: NDArray[np.float64]
    second: NDArray[np.float64]

    @property
    def ratio(self) -> NDArray[np.float64]:
        with np.errstate(divide="ignore", invalid="ignore"):
            r = np.where(self.second > 0, self.distance / self.second, 1.0)
        return r

    def filtered(self, max_ratio: float) -> Matches:
        """Keep matches passing Lowe's ratio test (distance <= max_ratio * second)."""
        keep = self.ratio <= max_ratio
        return Matches(self.query[keep], self.train[keep], self.distance[keep], self.second[keep])

    def __len__(self) -> int:
        return len(self.query)


def _best_two(dist: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Per row: argmin, min and second min of a distance block (second = inf for one column)."""
    idx = np.argmin(dist, axis=1)
    rows = np.arange(len(dist))
    best = dist[rows, idx].astype(np.float64)
    if dist.shape[1] < 2:
        return idx, best, np.full(len(dist), np.inf)
    masked = dist.copy()
    masked[rows, idx] = np.iinfo(masked.dtype).max if masked.dtype.kind in "ui" else np.inf
    return idx, best, masked.min(axis=1).astype(np.float64)


def _tile_rows(n_train: int, n_words: int) -> int:
    """Query rows per tile so that one (rows, n_train) uint64 temporary stays in the L2 cache."""
    return int(np.clip(65536 // max(n_train, 1), 4, 4096)) if n_words else 4


def match_hamming(
    query: U8, train: U8, *, max_ratio: float | None = 0.8, block: int | None = None
) -> Matches:
    """Match each query descriptor to its nearest train descriptor by Hamming distance (exact).

    With `max_ratio`, keep only matches whose best distance is at most max_ratio times the
    second best (Lowe's ratio test); None keeps all. Brute force over uint64 words, in query
    tiles sized for the cache (`block` overrides the tile height), with preallocated XOR /
    popcount buffers and uint8 distances when descriptors have at most 255 bits: about 3
    numpy passes per word and pair, no temporary larger than the tile.
    """
    wq, wt = as_words(query), as_words(train)
    if wq.shape[1] != wt.shape[1]:
        raise ValueError(f"descriptor sizes differ: {query.shape[1]} vs {train.shape[1]} bytes")
    n, n_words = wq.shape
    if n == 0 or len(wt) == 0:
        e = np.zeros(0, dtype=np.int64)
        return Matches(e, e, np.zeros(0), np.zeros(0))
    n_train = len(wt)
    columns = np.ascontiguousarray(wt.T)  # (W, T): one contiguous row per word
    acc_dtype = np.uint8 if np.asarray(query).shape[1] * 8 <= 255 else np.uint16
    tile = block or _tile_rows(n_train, n_words)
    xor = np.empty((tile, n_train), dtype=np.uint64)
    ones = np.empty((tile, n_train), dtype=np.uint8)
    acc = np.empty((tile, n_train), dtype=acc_dtype)
    idx = np.empty(n, dtype=np.int64)
    best = np.empty(n)
    second = np.full(n, np.inf)
    top = np.iinfo(acc_dtype).max
    for start in range(0, n, tile):
        q = wq[start : start + tile]
        m = len(q)
        x, o, a = xor[:m], ones[:m], acc[:m]
        for w in range(n_words):
            np.bitwise_xor(q[:, w, None], columns[w][None, :], out=x)
            if w == 0:
                np.bitwise_count(x, out=a)
            else:
                np.bitwise_count(x, out=o)
                np.add(a, o, out=a)
        i = np.argmin(a, axis=1)
        rows = np.arange(m)
        idx[start : start + m] = i
        best[start : start + m] = a[rows, i]
        if n_train > 1:
            a[rows, i] = top
            second[start : start + m] = a.min(axis=1)
    matches = Matches(np.arange(n, dtype=np.int64), idx, best, second)
    return matches if max_ratio is None else matches.filtered(max_ratio)


def match_float(
    query: NDArray[np.floating], train: NDArray[np.floating], *, max_ratio: float | None = 0.8
) -> Matches:
    """Nearest neighbours of float descriptors (e.g. FPFH) by Euclidean distance, KD-tree (k=2)."""
    from scipy.spatial import cKDTree

    q = np.asarray(query, dtype=np.float64)
    t = np.asarray(train, dtype=np.float64)
    if len(q) == 0 or len(t) == 0:
        e = np.zeros(0, dtype=np.int64)
        return Matches(e, e, np.zeros(0), np.zeros(0))
    k = 2 if len(t) > 1 else 1
    dist, idx = cKDTree(t).query(q, k=k)
    dist = dist.reshape(len(q), k)
    idx = idx.reshape(len(q), k)
    second = dist[:, 1] if k == 2 else np.full(len(q), np.inf)
    m = Matches(np.arange(len(q), dtype=np.int64), idx[:, 0].astype(np.int64), dist[:, 0], second)
    return m if max_ratio is None else m.filtered(max_ratio)
