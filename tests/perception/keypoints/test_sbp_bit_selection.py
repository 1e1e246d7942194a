"""The learned 16-byte layout: its candidate pool, the shipped selection, and the selector
(descriptor.py, bit_selection.py)."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from scipy.spatial import cKDTree

from perception.keypoints import DescriptorConfig, compute_descriptors
from perception.keypoints import descriptor as desc
from perception.keypoints._cloud import radius_neighbours
from perception.keypoints.bit_selection import select_bits
from perception.keypoints.lrf import local_frames, neighbour_offsets, to_local
from perception.keypoints.matching import unpack_bits


def _local_patches(
    points: np.ndarray, kps: np.ndarray, r: float
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    nb = radius_neighbours(kps, cKDTree(points), r)
    diff = neighbour_offsets(kps, points, nb)
    frames = local_frames(kps, points, nb, r, min_neighbours=5, diff=diff)
    return to_local(diff, nb, frames.rotation) / r, nb.query, frames.valid


def test_pool_contains_the_grid_layouts_bit_for_bit(bunny_res3: np.ndarray) -> None:
    """The pool's 8x8x3 occupancy and height>0 families are exactly the 32-byte layout, and its
    column and height>0 families exactly the old 16-byte one: the pool is the same geometry."""
    r = 0.015
    kps = bunny_res3[::40]
    local, query, valid = _local_patches(bunny_res3, kps, r)
    pool = desc.pool_bits(local, query, len(kps), 0.5)
    assert pool.shape == (len(kps), desc.POOL_BITS) == (len(kps), 1088)
    pool[~valid] = False
    h0 = desc.pool_indices("height", 8, 8)
    for cfg, layout in (
        (DescriptorConfig(radius_m=r), np.concatenate([desc.pool_indices("occupancy", 8, 8, 3), h0])),
        (
            DescriptorConfig(radius_m=r, grid=(8, 8, 1)),
            np.concatenate([desc.pool_indices("column", 8, 8), h0]),
        ),
    ):
        got = unpack_bits(compute_descriptors(bunny_res3, kps, cfg).packed, cfg.n_bits)
        np.testing.assert_array_equal(got, pool[:, layout])


def test_selected_bits_equal_the_pool_columns_and_skip_unused_families(bunny_res3: np.ndarray) -> None:
    kps = bunny_res3[::40]
    local, query, _ = _local_patches(bunny_res3, kps, 0.015)
    full = desc.pool_bits(local, query, len(kps), 0.5)
    pick = (5, 700, 3, 1087)
    np.testing.assert_array_equal(desc.pool_bits(local, query, len(kps), 0.5, pick), full[:, list(pick)])


def test_compact_layout_is_the_shipped_selection() -> None:
    data = json.loads(desc.COMPACT_BITS_FILE.read_text())
    cfg = DescriptorConfig.compact(0.01)
    assert cfg.bits == tuple(data["bits"]) and cfg.n_bits == 128 and cfg.n_bytes == 16
    assert len(set(cfg.bits)) == 128 and data["pool_bits"] == desc.POOL_BITS
    # learned on meshes the keypoint benchmark does not use (the files, not only the names)
    import sys

    sys.path.insert(0, str(Path(__file__).resolve().parents[3] / "benchmarks"))
    import keypoints as bench
    import sbp_descriptor_study as study

    assert set(data["train_models"]) == set(study.TRAIN_MODEL_FILES)
    assert not set(study.TRAIN_MODEL_FILES.values()) & set(bench.MODEL_FILES.values())


def test_a_selection_file_for_another_pool_is_refused(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    bad = tmp_path / "bits.json"
    monkeypatch.setattr(desc, "COMPACT_BITS_FILE", bad)
    good = json.loads((Path(desc.__file__).with_name("sbp16_bits.json")).read_text())
    # same size, another family order: the indices would point at other bits
    reordered = good | {"pool": good["pool"][::-1]}
    for data, match in (
        (good | {"pool_bits": 999}, "another bit pool"),
        (reordered, "another bit pool"),
        (good | {"bits": good["bits"][:-1] + good["bits"][:1]}, "distinct"),
    ):
        bad.write_text(json.dumps(data))
        desc.compact_bits.cache_clear()
        try:
            with pytest.raises(ValueError, match=match):
                DescriptorConfig.compact(0.01)
        finally:
            desc.compact_bits.cache_clear()
    with pytest.raises(ValueError, match="indices"):
        DescriptorConfig(radius_m=0.01, bits=(desc.POOL_BITS,))


def test_select_bits_prefers_informative_independent_bits() -> None:
    """Bits 0-3 separate pairs (they differ far more often on negatives), bit 4 is a copy of bit
    0, bits 5-7 differ more often on corresponding pairs than on others (negative gain): the
    selector takes 0-3, skips the copy as correlated, and never takes a bit without gain."""
    rng = np.random.default_rng(0)
    n = 4000
    samples = rng.uniform(size=(n, 8)) < 0.5
    samples[:, 4] = samples[:, 0]
    pos = rng.uniform(size=(n, 8)) < np.array([0.05, 0.1, 0.15, 0.2, 0.05, 0.6, 0.6, 0.6])
    neg = rng.uniform(size=(n, 8)) < np.array([0.5, 0.5, 0.5, 0.5, 0.5, 0.4, 0.4, 0.4])
    pos[:, 4] = pos[:, 0]
    neg[:, 4] = neg[:, 0]
    sel = select_bits(pos, neg, samples, 8, max_corr=0.5)
    assert sorted(sel.bits.tolist()) == [0, 1, 2, 3] or sorted(sel.bits.tolist()) == [1, 2, 3, 4]
    assert sel.bits[0] in (0, 4) and np.all(np.diff(sel.gain) <= 1e-12) and np.all(sel.gain > 0)
    assert len(select_bits(pos, neg, samples, 2, max_corr=0.5).bits) == 2
    with pytest.raises(ValueError, match="max_corr"):
        select_bits(pos, neg, samples, 2, max_corr=0.0)
    with pytest.raises(ValueError, match="one B"):
        select_bits(pos[:, :3], neg, samples, 2, max_corr=0.5)
    with pytest.raises(ValueError, match="n_bits"):
        select_bits(pos, neg, samples, -1, max_corr=0.5)


def test_the_study_learns_a_selection_from_a_tiny_training_set(shared_data: Path) -> None:
    """benchmarks/sbp_descriptor_study.py end to end on one scene and one view of two training
    meshes: corresponding pairs exist, the learned bits index the pool, and its AUC is scored."""
    import sys

    sys.path.insert(0, str(Path(__file__).resolve().parents[3] / "benchmarks"))
    import sbp_descriptor_study as study

    data = study.build_sets(("banana", "brick"), study.TRAIN_MODEL_FILES, 3, n_scenes=1, n_views=1)
    pos, neg = study.pair_bits(data, np.random.default_rng(0))
    assert len(pos) > 10 and len(neg) > len(pos) and pos.shape[1] == desc.POOL_BITS
    bits = study.learn([data], 0.65)
    assert (
        0 < len(bits) <= study.N_BITS and len(set(bits.tolist())) == len(bits) and bits.max() < desc.POOL_BITS
    )
    auc = study.mean_auc(data, bits)
    assert set(auc) == {"Retrieval|0.1", "Retrieval|0.3", "Retrieval|0.5", "RandomViews|0.1", "RandomViews|0.3",
                        "RandomViews|0.5", "mean"}  # fmt: skip
    assert all(0.0 <= v <= 1.0 for v in auc.values())
    # the study's bits are the package's: its patches, cut to the shipped layout, are the
    # compact descriptor of the same keypoints
    from perception.keypoints.matching import unpack_bits

    model = study.bench.sample_surface(study.bench.load_meshes(
        study.bench.BenchConfig(models=("banana",)), study.bench.shared_data_dir(), study.TRAIN_MODEL_FILES
    )["banana"], 3000, 1)  # fmt: skip
    p = study.patches(model, study.SCALE_MR * study.MR_M)
    cfg = DescriptorConfig.compact(2 * study.SCALE_MR * study.MR_M)
    got = unpack_bits(compute_descriptors(model, p.keypoints_m, cfg).packed, cfg.n_bits)
    np.testing.assert_array_equal(got, p.bits[:, list(cfg.bits or ())])
