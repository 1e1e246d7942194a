"""Visual dictionaries (k-means words), word assignment and spatial pyramids.

A pyramid of level L over positions normalised to [0, 1) per axis: level l splits each
*divided* axis into 2^l cells (scheme ``x``: columns, ``y``: rows, ``xy``: both, for images;
``xyz`` and single axes for clouds). Each cell's word histogram is L1-normalised, weighted by
1/2^(L-l) (Lazebnik et al. 2006, as the thesis uses it) and all levels are concatenated, so
an ``xy`` pyramid has |D| * sum_l 4^l = |D| * (4^(L+1) - 1) / 3 values; its finest level
alone has |D| * 2^(2L) (the size quoted for the thesis's descriptors). ``levels="top"``
keeps only the finest level, giving exactly |D| * 2^(2L).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

SCHEMES: dict[str, tuple[int, ...]] = {
    "x": (0,), "y": (1,), "z": (2,), "xy": (0, 1), "xz": (0, 2), "yz": (1, 2), "xyz": (0, 1, 2),
}  # fmt: skip


@dataclass(frozen=True)
class VisualDictionary:
    """centers float32 (|D|, d): the words; assignment is to the nearest centre (Euclidean)."""

    centers: npt.NDArray[np.float32]

    @property
    def size(self) -> int:
        return int(self.centers.shape[0])

    def assign(self, descriptors: npt.NDArray[np.float32]) -> npt.NDArray[np.int64]:
        """Word index (N,) of each descriptor (N, d)."""
        if descriptors.shape[0] == 0:
            return np.zeros(0, np.int64)
        c = self.centers
        # argmin ||x - c||^2 = argmin (||c||^2 - 2 x.c)
        scores = descriptors @ (-2.0 * c.T) + np.einsum("ij,ij->i", c, c)[None, :]
        return np.argmin(scores, axis=1).astype(np.int64)


def fit_dictionary(
    descriptors: npt.NDArray[np.float32], size: int, *, seed: int = 0, max_samples: int = 20_000
) -> VisualDictionary:
    """k-means (scikit-learn MiniBatchKMeans, seeded) over at most ``max_samples`` descriptors."""
    from sklearn.cluster import MiniBatchKMeans

    if descriptors.ndim != 2 or len(descriptors) == 0:
        raise ValueError("no training descriptors to build a dictionary from")
    rng = np.random.default_rng(seed)
    x = descriptors
    if len(x) > max_samples:
        x = x[rng.choice(len(x), max_samples, replace=False)]
    k = min(size, len(np.unique(x, axis=0)) if len(x) < 4 * size else size)
    if k < size:
        raise ValueError(f"only {k} distinct training descriptors for a dictionary of {size} words")
    km = MiniBatchKMeans(n_clusters=size, random_state=seed, batch_size=2048, n_init=1, max_iter=50)
    km.fit(x.astype(np.float32))
    return VisualDictionary(np.asarray(km.cluster_centers_, np.float32))


def pyramid_size(words: int, level: int, scheme: str, *, levels: str = "all") -> int:
    """Length of a pyramid descriptor (see the module docstring)."""
    axes = len(SCHEMES[scheme])
    if levels == "top":
        return words * 2 ** (axes * level)
    return words * sum(2 ** (axes * lv) for lv in range(level + 1))


def spatial_pyramid(
    words: npt.NDArray[np.int64],
    positions: npt.NDArray[np.floating],
    *,
    dictionary_size: int,
    level: int,
    scheme: str,
    levels: str = "all",
) -> npt.NDArray[np.float32]:
    """Pyramid histogram of word ids (N,) at normalised ``positions`` (N, k) in [0, 1)."""
    if scheme not in SCHEMES:
        raise ValueError(f"unknown pyramid scheme {scheme!r}; known: {', '.join(SCHEMES)}")
    axes = SCHEMES[scheme]
    if positions.shape[0] and max(axes) >= positions.shape[1]:
        raise ValueError(f"scheme {scheme!r} needs {max(axes) + 1}-D positions, got {positions.shape[1]}-D")
    parts: list[npt.NDArray[np.float32]] = []
    first = level if levels == "top" else 0
    pos = np.clip(np.asarray(positions, np.float64), 0.0, 1.0 - 1e-9)
    for lv in range(first, level + 1):
        splits = 2**lv
        cell = np.zeros(len(words), np.int64)
        for a in axes:
            cell = cell * splits + (pos[:, a] * splits).astype(np.int64)
        n_cells = splits ** len(axes)
        hist = np.bincount(cell * dictionary_size + words, minlength=n_cells * dictionary_size)
        hist = hist.reshape(n_cells, dictionary_size).astype(np.float32)
        sums = hist.sum(axis=1, keepdims=True)
        hist = np.divide(hist, sums, out=np.zeros_like(hist), where=sums > 0)
        weight = 1.0 if levels == "top" else 1.0 / 2 ** (level - lv)
        parts.append((hist * weight).ravel())
    return np.concatenate(parts).astype(np.float32)


def pyramid_level_histograms(
    words: npt.NDArray[np.integer],
    positions: npt.NDArray[np.floating],
    counts: npt.NDArray[np.integer],
    *,
    dictionary_size: int,
    max_level: int,
    scheme: str,
) -> list[npt.NDArray[np.float32]]:
    """Per-level cell histograms of many frames at once, for every level 0..``max_level``:
    entry l is (N, cells_l * |D|), each cell L1-normalised and not yet weighted. ``words``
    (M,) and ``positions`` (M, k) are all frames' features concatenated; ``counts`` (N,) says
    how many belong to each frame, in order. :func:`pyramid_from_levels` turns them into
    the pyramid of any level <= ``max_level``, equal to :func:`spatial_pyramid` per frame."""
    if scheme not in SCHEMES:
        raise ValueError(f"unknown pyramid scheme {scheme!r}; known: {', '.join(SCHEMES)}")
    axes = SCHEMES[scheme]
    n = len(counts)
    if int(np.sum(counts)) != len(words) or len(words) != len(positions):
        raise ValueError(
            f"counts sum to {int(np.sum(counts))} for {len(words)} words, {len(positions)} positions"
        )
    if len(positions) and max(axes) >= positions.shape[1]:
        raise ValueError(f"scheme {scheme!r} needs {max(axes) + 1}-D positions, got {positions.shape[1]}-D")
    frame = np.repeat(np.arange(n, dtype=np.int64), counts)
    w = np.asarray(words, np.int64)
    pos = np.clip(np.asarray(positions, np.float64), 0.0, 1.0 - 1e-9)
    out: list[npt.NDArray[np.float32]] = []
    for lv in range(max_level + 1):
        splits = 2**lv
        cell = np.zeros(len(w), np.int64)
        for a in axes:
            cell = cell * splits + (pos[:, a] * splits).astype(np.int64)
        n_cells = splits ** len(axes)
        flat = (frame * n_cells + cell) * dictionary_size + w
        hist = np.bincount(flat, minlength=n * n_cells * dictionary_size).astype(np.float32)
        hist = hist.reshape(n, n_cells, dictionary_size)
        sums = hist.sum(axis=2, keepdims=True)
        hist = np.divide(hist, sums, out=np.zeros_like(hist), where=sums > 0)
        out.append(hist.reshape(n, n_cells * dictionary_size))
    return out


def pyramid_from_levels(levels: list[npt.NDArray[np.float32]], level: int) -> npt.NDArray[np.float32]:
    """The (N, size) pyramids of ``level`` from :func:`pyramid_level_histograms`' output."""
    if not 0 <= level < len(levels):
        raise ValueError(f"level {level} not in the {len(levels)} computed levels")
    parts = [levels[lv] * np.float32(1.0 / 2 ** (level - lv)) for lv in range(level + 1)]
    return np.concatenate(parts, axis=1).astype(np.float32)
