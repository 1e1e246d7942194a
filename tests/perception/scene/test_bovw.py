"""Dictionaries, word assignment and spatial pyramids on hand-made cases."""

import numpy as np
import pytest

from perception.scene.bovw import VisualDictionary, fit_dictionary, pyramid_size, spatial_pyramid


def test_assign_picks_the_nearest_centre() -> None:
    d = VisualDictionary(np.array([[0.0, 0.0], [10.0, 0.0], [0.0, 10.0]], np.float32))
    x = np.array([[1.0, 1.0], [9.0, -1.0], [2.0, 7.0], [5.1, 0.0]], np.float32)
    assert d.assign(x).tolist() == [0, 1, 2, 1]
    assert d.assign(np.zeros((0, 2), np.float32)).shape == (0,)


def test_fit_dictionary_is_seeded_and_finds_clusters() -> None:
    rng = np.random.default_rng(0)
    centres = np.array([[0, 0], [5, 5], [-5, 5]], np.float32)
    x = (centres[rng.integers(0, 3, 900)] + rng.normal(0, 0.2, (900, 2))).astype(np.float32)
    a, b = fit_dictionary(x, 3, seed=1), fit_dictionary(x, 3, seed=1)
    assert np.array_equal(a.centers, b.centers)
    found = np.sort(a.centers[np.lexsort(a.centers.T)], axis=0)
    assert np.allclose(found, np.sort(centres[np.lexsort(centres.T)], axis=0), atol=0.1)
    with pytest.raises(ValueError, match=r"distinct"):
        fit_dictionary(np.zeros((20, 2), np.float32), 10)


@pytest.mark.parametrize(
    ("scheme", "level", "size"), [("xy", 0, 5), ("xy", 1, 25), ("xy", 2, 105), ("x", 2, 35), ("y", 3, 75)]
)
def test_pyramid_sizes(scheme: str, level: int, size: int) -> None:
    assert pyramid_size(5, level, scheme) == size
    v = spatial_pyramid(
        np.zeros(3, np.int64), np.full((3, 2), 0.3), dictionary_size=5, level=level, scheme=scheme
    )
    assert v.shape == (size,)


def test_top_level_only_has_the_thesis_size() -> None:
    for words in (10, 20, 50, 100, 200, 500):
        for level in range(4):
            assert pyramid_size(words, level, "xy", levels="top") == words * 2 ** (2 * level)


def test_pyramid_cells_weights_and_normalisation() -> None:
    # 2 words; points: word 0 top-left, word 1 twice bottom-right
    words = np.array([0, 1, 1])
    pos = np.array([[0.1, 0.1], [0.9, 0.8], [0.7, 0.9]])
    v = spatial_pyramid(words, pos, dictionary_size=2, level=1, scheme="xy")
    level0, level1 = v[:2], v[2:].reshape(4, 2)
    assert level0 == pytest.approx([0.5 * 1 / 3, 0.5 * 2 / 3])  # weight 1/2^(L-0) = 1/2
    # cells in row-major (x-major here: cell = ix * 2 + iy); (0,0) has word 0, (1,1) word 1
    assert level1[0].tolist() == [1.0, 0.0]
    assert level1[3].tolist() == [0.0, 1.0]
    assert level1[1].sum() == 0 and level1[2].sum() == 0
    # X splits only columns: both right-hand points share one cell
    vx = spatial_pyramid(words, pos, dictionary_size=2, level=1, scheme="x")
    assert vx[2:].reshape(2, 2).tolist() == [[1.0, 0.0], [0.0, 1.0]]
    # Y splits rows: same here; swapping coordinates must swap X and Y pyramids
    vy = spatial_pyramid(words, pos[:, ::-1], dictionary_size=2, level=1, scheme="y")
    assert np.array_equal(vx, vy)


def test_pyramid_rejects_bad_scheme() -> None:
    with pytest.raises(ValueError, match=r"scheme"):
        spatial_pyramid(np.zeros(1, np.int64), np.zeros((1, 2)), dictionary_size=2, level=1, scheme="q")
    with pytest.raises(ValueError, match=r"3-D"):
        spatial_pyramid(np.zeros(1, np.int64), np.zeros((1, 2)), dictionary_size=2, level=1, scheme="xyz")
