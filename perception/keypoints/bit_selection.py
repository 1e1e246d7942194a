"""Choosing the bits of a binary descriptor from a larger candidate pool (ORB-style).

Rublee et al. (ORB, 2011) pick BRIEF's tests greedily: the most informative test first, then
each next one only if its correlation with every test already chosen stays under a cap, so
the chosen bits are informative and nearly independent. Here "informative" is supervised:
a bit is good when it differs between non-corresponding keypoints much more often than
between corresponding ones (P(differ | negative) - P(differ | positive)), which is what a
Hamming distance with a ratio test needs. descriptor.py's 16-byte layout is such a selection
from its POOL_FAMILIES; benchmarks/sbp_descriptor_study.py learns it.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray


@dataclass(frozen=True)
class Selection:
    """bits: chosen pool indices, best first; gain: P(differ | neg) - P(differ | pos) of each."""

    bits: NDArray[np.int64]
    gain: NDArray[np.float64]


def select_bits(
    differ_pos: np.ndarray, differ_neg: np.ndarray, samples: np.ndarray, n_bits: int, *, max_corr: float
) -> Selection:
    """Greedy decorrelated selection of up to `n_bits` pool bits.

    differ_pos: (P, B) bool, bit differs between the two descriptors of a corresponding pair;
    differ_neg: (N, B) bool, the same for non-corresponding pairs; samples: (S, B) bool,
    descriptors on which bit correlations are measured. Bits with no positive gain are never
    chosen, so fewer than n_bits may come back."""
    pos = np.asarray(differ_pos, dtype=bool)
    neg = np.asarray(differ_neg, dtype=bool)
    x = np.asarray(samples, dtype=np.float32)
    if pos.ndim != 2 or neg.ndim != 2 or x.ndim != 2 or not (pos.shape[1] == neg.shape[1] == x.shape[1]):
        raise ValueError(f"inputs must be (n, B) with one B: {pos.shape}, {neg.shape}, {x.shape}")
    if len(pos) == 0 or len(neg) == 0 or len(x) < 2:
        raise ValueError("need corresponding pairs, non-corresponding pairs and at least two samples")
    if not 0.0 < max_corr <= 1.0:
        raise ValueError("max_corr must be in (0, 1]")
    if n_bits < 1:
        raise ValueError(f"n_bits must be >= 1, got {n_bits}")
    gain = neg.mean(axis=0) - pos.mean(axis=0)
    z = (x - x.mean(axis=0)) / (x.std(axis=0) + 1e-9)
    chosen: list[int] = []
    for i in np.argsort(-gain, kind="stable"):
        if len(chosen) == n_bits or gain[i] <= 0.0:
            break
        if chosen and float(np.abs(z[:, chosen].T @ z[:, i]).max()) / len(z) > max_corr:
            continue
        chosen.append(int(i))
    idx = np.asarray(chosen, dtype=np.int64)
    return Selection(idx, gain[idx].astype(np.float64))
