"""Descriptor packing, Hamming distances and ratio-test matching (matching.py, descriptor.py)."""

from __future__ import annotations

import numpy as np
import pytest

from perception.keypoints import (
    DescriptorConfig,
    compute_descriptors,
    hamming_matrix,
    match_hamming,
    pack_bits,
)
from perception.keypoints.matching import as_words, knn_hamming, match_float, unpack_bits


def _naive_hamming(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    out = np.zeros((len(a), len(b)), dtype=int)
    for i, x in enumerate(a):
        for j, y in enumerate(b):
            out[i, j] = sum(bin(int(u) ^ int(v)).count("1") for u, v in zip(x, y, strict=True))
    return out


def test_pack_roundtrip_and_word_view() -> None:
    rng = np.random.default_rng(0)
    bits = rng.uniform(size=(7, 77)) < 0.5
    packed = pack_bits(bits)
    assert packed.shape == (7, 10) and packed.dtype == np.uint8
    np.testing.assert_array_equal(unpack_bits(packed, 77), bits)
    assert as_words(packed).shape == (7, 2)
    assert bool(packed[0, 0] & 1) == bits[0, 0]  # little-endian bit order


def test_hamming_matrix_matches_naive() -> None:
    rng = np.random.default_rng(1)
    a = rng.integers(0, 256, size=(13, 40), dtype=np.uint8)
    b = rng.integers(0, 256, size=(9, 40), dtype=np.uint8)
    np.testing.assert_array_equal(hamming_matrix(a, b), _naive_hamming(a, b))


def test_match_hamming_ratio_test() -> None:
    rng = np.random.default_rng(2)
    train = rng.integers(0, 256, size=(50, 40), dtype=np.uint8)
    # Queries: train rows with 3 flipped bits -> clear nearest neighbour.
    query = train[:20].copy()
    query[:, 0] ^= 0b111
    m = match_hamming(query, train, max_ratio=0.8)
    np.testing.assert_array_equal(m.train, np.arange(20))
    np.testing.assert_array_equal(m.distance, 3)
    # Ambiguous: two identical train rows -> ratio 1 -> rejected.
    dup = np.vstack([train[:1], train[:1], train[1:]])
    assert len(match_hamming(train[:1], dup, max_ratio=0.8)) == 0
    assert len(match_hamming(train[:1], dup, max_ratio=None)) == 1
    naive = _naive_hamming(query, train)
    full = match_hamming(query, train, max_ratio=None)
    np.testing.assert_array_equal(full.distance, naive.min(axis=1))
    np.testing.assert_array_equal(full.second, np.sort(naive, axis=1)[:, 1])


@pytest.mark.parametrize("n_bytes", [32, 40, 5])
def test_knn_hamming_is_exact(n_bytes: int) -> None:
    """faiss's kernels (specialised for 32 bytes, generic for 40 and 5) agree with the naive count."""
    rng = np.random.default_rng(n_bytes)
    query = rng.integers(0, 256, size=(37, n_bytes), dtype=np.uint8)
    train = rng.integers(0, 256, size=(120, n_bytes), dtype=np.uint8)
    idx, dist = knn_hamming(query, train, 3)
    naive = _naive_hamming(query, train)
    assert idx.shape == dist.shape == (37, 3)
    np.testing.assert_array_equal(dist, np.sort(naive, axis=1)[:, :3])
    np.testing.assert_array_equal(np.take_along_axis(naive, idx, axis=1), dist)
    # k larger than the train set: all of it, nearest first.
    idx, dist = knn_hamming(query[:2], train[:2], 5)
    assert idx.shape == (2, 2) and np.all(np.diff(dist, axis=1) >= 0)
    with pytest.raises(ValueError, match="sizes differ"):
        knn_hamming(query, train[:, :-1], 2)


def test_match_hamming_single_train_row() -> None:
    rng = np.random.default_rng(4)
    train = rng.integers(0, 256, size=(1, 32), dtype=np.uint8)
    m = match_hamming(train, train, max_ratio=None)
    assert m.train.tolist() == [0] and np.isinf(m.second).all()
    assert len(match_hamming(train[:0], train)) == 0 and len(match_hamming(train, train[:0])) == 0


def test_match_float_nearest() -> None:
    rng = np.random.default_rng(3)
    train = rng.normal(size=(30, 33))
    m = match_float(train[:5] + 1e-3, train, max_ratio=0.8)
    np.testing.assert_array_equal(m.train, np.arange(5))


def test_descriptor_size_and_self_match(bunny_res3: np.ndarray) -> None:
    cfg = DescriptorConfig(radius_m=0.015)
    assert cfg.n_bytes == 32 and cfg.n_bits == 256
    kps = bunny_res3[::50]
    d = compute_descriptors(bunny_res3, kps, cfg)
    assert d.packed.shape == (len(kps), 32)
    m = match_hamming(d.packed, d.packed, max_ratio=None)
    np.testing.assert_array_equal(m.distance, 0)


def test_compact_descriptor_is_16_bytes_and_still_finds_its_twin(bunny_res3: np.ndarray) -> None:
    """The 16-byte layout on a rotated, noisy copy: most keypoints' nearest descriptor is their
    own counterpart (chance would be 1 in 95), close to the 32-byte default's rate."""
    from scipy.spatial.transform import Rotation

    rng = np.random.default_rng(0)
    rot = Rotation.random(random_state=1).as_matrix()
    moved = bunny_res3 @ rot.T + rng.normal(0.0, 2e-4, bunny_res3.shape)
    kps = bunny_res3[::20]
    hit_rate = {}
    for cfg in (DescriptorConfig(radius_m=0.015), DescriptorConfig.compact(0.015)):
        a = compute_descriptors(bunny_res3, kps, cfg).packed
        b = compute_descriptors(moved, kps @ rot.T, cfg).packed
        assert a.shape == (len(kps), cfg.n_bytes)
        m = match_hamming(a, b, max_ratio=None)
        hit_rate[cfg.n_bytes] = float(np.mean(m.train == m.query))
    assert set(hit_rate) == {16, 32}
    assert hit_rate[16] >= 0.3 and hit_rate[16] >= 0.7 * hit_rate[32]
