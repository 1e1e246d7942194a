"""The study's grids and its selection of the best configuration per size interval."""

import dataclasses
import itertools
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from perception.scene import study
from perception.scene.bovw import pyramid_from_levels, pyramid_level_histograms, pyramid_size, spatial_pyramid
from perception.scene.dataset import load_dataset, load_frame
from perception.scene.descriptors import DescriptorSpec, ExtractParams, FrameView, encode, postprocess
from perception.scene.study import SIZE_INTERVALS, StudyConfig, build_bank, select_per_interval, vectors_for


def test_standard_grid_covers_schemes_sources_keypoints_and_baselines() -> None:
    specs = StudyConfig.standard().specs()
    names = {s.name for s in specs}
    assert len(names) == len(specs)
    assert {s.scheme for s in specs if s.source in ("rgb", "depth") and not s.is_global} == {"x", "y", "xy"}
    assert {s.source for s in specs} == {"rgb", "depth", "cloud"}
    assert {s.keypoints for s in specs if s.source == "cloud" and not s.is_global} == {"dense", "iss"}
    assert {s.feature for s in specs if s.source == "cloud"} == {"fpfh", "spin", "esf", "vfh"}
    assert {s.feature for s in specs if s.source == "rgb"} == {
        "dsift",
        "sift",
        "orb",
        "brisk",
        "cnn",
        "cnn192",
        "cnn160",
    }
    # the whole grid: every |D|, L and scheme for every 2D feature (L 0 once: it is the same for all schemes)
    for src, feat in itertools.product(("rgb", "depth"), ("dsift", "sift", "orb", "brisk")):
        got = {(s.words, s.level, s.scheme) for s in specs if (s.source, s.feature) == (src, feat)}
        assert got == {(d, lv, sc) for d in (10, 20, 50, 100, 200, 500) for lv in range(4) for sc in ("x", "y", "xy")
                       if lv > 0 or sc == "xy"}  # fmt: skip
    cloud = {
        (s.feature, s.keypoints, s.words, s.level) for s in specs if s.source == "cloud" and not s.is_global
    }
    assert len(cloud) == 2 * 2 * 6 * 3
    assert ("rgb-cnn192", "depth-dsift-D200-L1-xy") in StudyConfig.standard().extra_pairs
    assert len(StudyConfig.quick().specs()) < len(specs)
    full = StudyConfig(words=(10, 20, 50, 100, 200, 500), levels=(0, 1, 2, 3)).specs()
    assert {(s.words, s.level) for s in full if s.name.startswith("rgb-dsift")} == {
        (d, lv) for d in (10, 20, 50, 100, 200, 500) for lv in range(4)
    }


def test_selection_picks_the_best_cv_per_source_and_interval() -> None:
    rows = [
        {
            "descriptor": "a",
            "source": "rgb",
            "size": 50,
            "classifier": "svm",
            "cv_accuracy": 0.6,
            "test_accuracy": 0.5,
        },
        {
            "descriptor": "b",
            "source": "rgb",
            "size": 80,
            "classifier": "knn",
            "cv_accuracy": 0.7,
            "test_accuracy": 0.4,
        },
        {
            "descriptor": "c",
            "source": "rgb",
            "size": 500,
            "classifier": "svm",
            "cv_accuracy": 0.5,
            "test_accuracy": 0.9,
        },
        {
            "descriptor": "d",
            "source": "depth",
            "size": 50,
            "classifier": "svm",
            "cv_accuracy": None,
            "test_accuracy": 0.9,
        },
    ]
    sel = {(s["source"], tuple(s["interval"])): s["descriptor"] for s in select_per_interval(rows)}
    assert sel == {
        ("rgb", SIZE_INTERVALS[0]): "b",
        ("rgb", SIZE_INTERVALS[1]): "c",
        ("depth", SIZE_INTERVALS[0]): "d",
    }


def test_batch_pyramids_equal_the_per_frame_pyramid_at_every_level() -> None:
    rng = np.random.default_rng(1)
    counts = np.array([5, 0, 40, 13])
    off = np.concatenate([[0], np.cumsum(counts)])
    for scheme, dims in (("xy", 2), ("x", 2), ("y", 2), ("xyz", 3)):
        words = rng.integers(0, 7, int(counts.sum()))
        pos = rng.random((int(counts.sum()), dims)).astype(np.float32)
        levels = pyramid_level_histograms(words, pos, counts, dictionary_size=7, max_level=3, scheme=scheme)
        for level in range(4):
            batch = pyramid_from_levels(levels, level)
            assert batch.shape == (4, pyramid_size(7, level, scheme))
            for i in range(4):
                one = spatial_pyramid(
                    words[off[i] : off[i + 1]],
                    pos[off[i] : off[i + 1]],
                    dictionary_size=7,
                    level=level,
                    scheme=scheme,
                )
                np.testing.assert_array_equal(batch[i], one)
    with pytest.raises(ValueError, match="counts"):
        pyramid_level_histograms(words, pos, counts + 1, dictionary_size=7, max_level=1, scheme="xy")


SPECS = ("rgb-dsift-D10-L1-xy", "rgb-dsift-D20-L0-xy", "depth-dsift-D10-L1-x", "cloud-vfh")


def _same_bank(a: study.FeatureBank, b: study.FeatureBank) -> None:
    assert a.words.keys() == b.words.keys() and a.globals_.keys() == b.globals_.keys()
    for k in a.words:
        np.testing.assert_array_equal(a.words[k], b.words[k])
    for k in a.positions:
        np.testing.assert_array_equal(a.positions[k], b.positions[k])
        np.testing.assert_array_equal(a.counts[k], b.counts[k])
    for k in a.globals_:
        np.testing.assert_array_equal(a.globals_[k], b.globals_[k])


def test_cached_bank_equals_the_plain_one_resumes_and_refuses_other_inputs(
    tiny_sim: Path, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    ds = load_dataset(tiny_sim)
    specs = [DescriptorSpec.parse(n) for n in SPECS]
    train = np.arange(16)
    kw: dict[str, Any] = {"dictionary_frames": 6, "seed": 0}
    plain, dicts = build_bank(ds, specs, train, ExtractParams(), **kw)
    cache = tmp_path / "cache"
    cached, _ = build_bank(ds, specs, train, ExtractParams(), cache=cache, chunk=10, **kw)
    _same_bank(plain, cached)
    assert plain.counts["rgb-dsift"].shape == (24,) and set(dicts) == {
        ("rgb-dsift", 10),
        ("rgb-dsift", 20),
        ("depth-dsift", 10),
    }
    # the vectors of every level come from one word map
    spec = specs[0]
    rows = [encode(spec, dicts[("rgb-dsift", 10)], FrameView(load_frame(s, intrinsics=ds.intrinsics), ExtractParams()).local(spec))
            for s in ds.samples[:3]]  # fmt: skip
    np.testing.assert_allclose(vectors_for(spec, cached)[:3], postprocess(np.stack(rows)), rtol=1e-6)
    loads = []
    real_load = study.load_frame
    monkeypatch.setattr(study, "load_frame", lambda *a, **k: loads.append(1) or real_load(*a, **k))
    again, _ = build_bank(ds, specs, train, ExtractParams(), cache=cache, chunk=10, **kw)
    _same_bank(plain, again)
    assert loads == []  # everything from the cache
    # one more descriptor: only it is computed (one read per frame)
    more, _ = build_bank(
        ds, [*specs, DescriptorSpec.parse("cloud-esf")], train, ExtractParams(), cache=cache, chunk=10, **kw
    )
    assert len(loads) == 24 and more.globals_["cloud-esf"].shape == (24, 640)
    with pytest.raises(ValueError, match="other inputs"):
        build_bank(ds, specs, train, ExtractParams(step_px=6), cache=cache, chunk=10, **kw)


def test_study_resumes_from_its_cache_and_clc_reuses_the_parts(
    tiny_sim: Path, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    ds = load_dataset(tiny_sim)
    split = study.split_by_sequence(ds, ["seq02"])
    cfg = StudyConfig(
        explicit=SPECS[:3],
        classifiers=("svm", "knn"),
        dictionary_frames=6,
        extra_pairs=((SPECS[0], SPECS[1]),),
    )
    phases: list[list[str]] = []
    first = study.run_study(
        ds, cfg, split=split, cache=tmp_path / "c", on_phase=lambda r: phases.append(r["phases_done"])
    )
    assert phases == [["svm"], ["svm", "knn"]]
    assert len(first["rows"]) == 6 and {c["pair"] for c in first["combinations"]} == {
        "same-source",
        "different-source",
    }
    # CLC from the stored probabilities is the CLC of freshly fitted parts
    bank, _ = build_bank(
        ds,
        [DescriptorSpec.parse(n) for n in SPECS[:3]],
        split.train,
        ExtractParams(),
        dictionary_frames=6,
        seed=0,
    )
    xs = [vectors_for(DescriptorSpec.parse(n), bank) for n in SPECS[:2]]
    fresh, p_fresh = study._fit_eval(xs, split, "svm", "clc", 0)
    clc = next(
        c
        for c in first["combinations"]
        if c["combination"] == "clc" and set(c["descriptors"]) == set(SPECS[:2])
    )
    assert (clc["test_accuracy"], clc["cv_accuracy"]) == (fresh["test_accuracy"], fresh["cv_accuracy"])
    stored = study.RowStore(tmp_path / "c" / "results", None)
    np.testing.assert_allclose(stored.probas[clc["id"]]["test"], p_fresh["test"])
    # a rerun fits nothing and gives the same result
    monkeypatch.setattr(study, "fit_classifier", lambda *a, **k: pytest.fail("refitted"))
    again = study.run_study(ds, cfg, split=split, cache=tmp_path / "c")
    assert again["rows"] == first["rows"] and again["combinations"] == first["combinations"]
    # with no time left, a larger grid reports what the cache holds and counts the rest
    more = dataclasses.replace(cfg, explicit=(*SPECS[:3], "rgb-dsift-D10-L0-xy"))
    part = study.run_study(ds, more, split=split, cache=tmp_path / "c", time_limit_s=0)
    assert sorted(r["id"] for r in part["rows"]) == sorted(r["id"] for r in first["rows"])
    assert part["not_done"] == {"svm": 1, "knn": 1, "pairs": 0}


def test_pair_candidates_one_per_feature_family_and_size_cap() -> None:
    def row(name: str, size: int, cv: float) -> dict[str, Any]:
        s = DescriptorSpec.parse(name)
        return {"descriptor": name, "source": s.source, "feature": s.feature, "keypoints": s.keypoints,
                "size": size, "cv_accuracy": cv}  # fmt: skip

    rows = [row("rgb-cnn192", 1280, 0.9), row("rgb-cnn", 1280, 0.89), row("rgb-dsift-D500-L3-xy", 42500, 0.95),
            row("rgb-dsift-D200-L1-xy", 1000, 0.7), row("rgb-orb-D10-L0-xy", 10, 0.6), row("depth-orb-D10-L0-xy", 10, 0.5)]  # fmt: skip
    names = [r["descriptor"] for r in study.pair_candidates(rows, 2, 10_000)]
    assert names == ["depth-orb-D10-L0-xy", "rgb-cnn192", "rgb-dsift-D200-L1-xy"]


def test_benchmark_split_keeps_every_nth_training_frame_and_all_test_frames(tiny_sim: Path) -> None:
    ds = load_dataset(tiny_sim)
    sub, split = study.benchmark_split(ds, ["seq01"], train_stride=2)
    assert len(split.test) == 8 and len(split.train) == 8
    assert all(sub.samples[i].index % 2 == 0 for i in split.train)
    with pytest.raises(ValueError, match="seq09"):
        study.benchmark_split(ds, ["seq09"])


def test_size_cap_and_the_study_solver_settings() -> None:
    cfg = dataclasses.replace(StudyConfig.standard(), max_size=10_000)
    specs = cfg.specs()
    assert specs and max(s.size for s in specs) <= 10_000
    assert "rgb-dsift-D500-L3-xy" not in {s.name for s in specs} and "rgb-dsift-D500-L1-xy" in {
        s.name for s in specs
    }
    p = StudyConfig.standard().classifier_params("svm")
    assert (p.kind, p.solver) == ("svm", "exact")  # the benchmark's SVM, at every size
    assert StudyConfig().classifier_params("knn").kind == "knn"


def test_rows_of_another_solver_are_refitted() -> None:
    exact = StudyConfig.standard().classifier_params("svm")
    old = StudyConfig(svm_solver="liblinear").classifier_params("svm")
    assert study._fresh({"solver": "svm-exact"}, exact)
    assert not study._fresh({"solver": "svm-auto-2000"}, exact) and study._fresh(
        {"solver": "svm-auto-2000"}, old
    )
    assert not study._fresh({}, exact)  # untagged rows were made with 20 liblinear dual epochs
    assert not study._fresh(None, exact)


def test_another_svm_solver_refits_the_svm_rows_and_pairs_only(
    tiny_sim: Path, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    ds = load_dataset(tiny_sim)
    split = study.split_by_sequence(ds, ["seq02"])
    cfg = StudyConfig(explicit=(SPECS[0], SPECS[2]), classifiers=("svm", "knn"), dictionary_frames=6)
    first = study.run_study(ds, cfg, split=split, cache=tmp_path / "c")
    assert {r["solver"] for r in first["rows"]} == {"svm-exact", "knn"}
    assert {c["solver"] for c in first["combinations"]} == {"svm-exact"}
    fits: list[str] = []
    real_fit = study.fit_classifier

    def counting(*a: Any, **k: Any) -> Any:
        fits.append(k["params"].kind)
        return real_fit(*a, **k)

    monkeypatch.setattr(study, "fit_classifier", counting)
    old = study.run_study(
        ds, dataclasses.replace(cfg, svm_solver="liblinear"), split=split, cache=tmp_path / "c"
    )
    # 2 SVM rows and the DLC pair refitted (the CLC pair reuses the parts' new probabilities),
    # the k-NN rows reused
    assert fits == ["svm"] * 3
    assert {r["solver"] for r in old["rows"]} == {"svm-auto-2000", "knn"}
    assert {c["solver"] for c in old["combinations"]} == {"svm-auto-2000"}
