"""The study's grids and its selection of the best configuration per size interval."""

from perception.scene.study import SIZE_INTERVALS, StudyConfig, select_per_interval


def test_standard_grid_covers_schemes_sources_keypoints_and_baselines() -> None:
    specs = StudyConfig.standard().specs()
    names = {s.name for s in specs}
    assert len(names) == len(specs)
    assert {s.scheme for s in specs if s.source in ("rgb", "depth")} == {"x", "y", "xy"}
    assert {s.source for s in specs} == {"rgb", "depth", "cloud"}
    assert {s.keypoints for s in specs if s.source == "cloud" and not s.is_global} == {"dense", "iss"}
    assert {s.feature for s in specs if s.source == "cloud"} == {"fpfh", "spin", "esf", "vfh"}
    assert {s.feature for s in specs if s.source == "rgb"} == {"dsift", "orb", "brisk"}
    assert "rgb-dsift-D500-L2-xy" in names and "rgb-dsift-D10-L0-xy" in names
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
