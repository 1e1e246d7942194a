"""Binary descriptors: bit packing and exact Hamming matching with Lowe's ratio test.

Descriptors are rows of packed bytes (uint8, little-endian bit order within a byte). Nearest
neighbours come from faiss's brute-force binary index (:func:`knn_hamming`); `hamming_matrix`
is the all-pairs reference in numpy (uint64 words, XOR, np.bitwise_count).
"""

from __future__ import annotations

from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import dataclass
from typing import Any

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
        r = np.ones_like(self.distance)
        np.divide(self.distance, self.second, out=r, where=self.second > 0)
        return r

    def filtered(self, max_ratio: float) -> Matches:
        """Keep matches passing Lowe's ratio test (distance <= max_ratio * second)."""
        keep = np.flatnonzero(self.ratio <= max_ratio)
        return Matches(self.query[keep], self.train[keep], self.distance[keep], self.second[keep])

    def __len__(self) -> int:
        return len(self.query)


@contextmanager
def _faiss_threads(n: int) -> Iterator[Any]:
    """faiss with `n` OpenMP threads for the calls inside (OpenMP's setting is per calling thread).

    One thread by default: the console's calls are small (hundreds to a few thousand
    descriptors), where OpenMP's fork/join and spin-waiting on a busy 2-core machine cost more
    than they save."""
    import faiss

    before = faiss.omp_get_max_threads()
    if before == n:
        yield faiss
        return
    faiss.omp_set_num_threads(n)
    try:
        yield faiss
    finally:
        faiss.omp_set_num_threads(before)


def knn_hamming(
    query: U8, train: U8, k: int, *, threads: int = 1
) -> tuple[NDArray[np.int64], NDArray[np.int64]]:
    """The `k` nearest train descriptors of each query by Hamming distance, exact.

    Returns (indices, distances), both (len(query), min(k, len(train))), nearest first. Brute
    force in faiss's IndexBinaryFlat (SIMD popcount over 64-bit words, with kernels specialised
    for 8/16/20/32/64-byte codes; the default SBP descriptor is 32 bytes): no index to build,
    so the cost is the same whether the train set is a stored model or a fresh scene.
    """
    q = np.ascontiguousarray(query, dtype=np.uint8)
    t = np.ascontiguousarray(train, dtype=np.uint8)
    if q.ndim != 2 or t.ndim != 2:
        raise ValueError(f"descriptors must be (K, n_bytes), got shapes {q.shape} and {t.shape}")
    if q.shape[1] != t.shape[1]:
        raise ValueError(f"descriptor sizes differ: {q.shape[1]} vs {t.shape[1]} bytes")
    k = min(k, len(t))
    if len(q) == 0 or k <= 0:
        e = np.zeros((len(q), 0), dtype=np.int64)
        return e, e.copy()
    with _faiss_threads(threads) as faiss:
        index = faiss.IndexBinaryFlat(8 * q.shape[1])
        index.add(t)
        dist, idx = index.search(q, k)
    return idx.astype(np.int64), dist.astype(np.int64)


def match_hamming(query: U8, train: U8, *, max_ratio: float | None = 0.8, threads: int = 1) -> Matches:
    """Match each query descriptor to its nearest train descriptor by Hamming distance (exact).

    With `max_ratio`, keep only matches whose best distance is at most max_ratio times the
    second best (Lowe's ratio test); None keeps all. The two nearest neighbours come from
    :func:`knn_hamming`.
    """
    n = len(query)
    if n == 0 or len(train) == 0:
        e = np.zeros(0, dtype=np.int64)
        return Matches(e, e, np.zeros(0), np.zeros(0))
    idx, dist = knn_hamming(query, train, 2, threads=threads)
    second = dist[:, 1].astype(np.float64) if idx.shape[1] == 2 else np.full(n, np.inf)
    matches = Matches(np.arange(n, dtype=np.int64), idx[:, 0], dist[:, 0].astype(np.float64), second)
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
