"""Laser leg detection: segmentation, features, the numpy forest, the shipped model on real bags."""

from pathlib import Path

import numpy as np
import pytest

from perception.people.bags import BagError, read_labelled_scans
from perception.people.forest import ModelFileError, forest_from_sklearn, load_forest, save_forest
from perception.people.laser_clusters import FEATURE_NAMES, ScanCluster, cluster_features, segment_scan
from perception.people.laser_eval import evaluate_detection
from perception.people.laser_legs import DEFAULT_MODEL_PATH, LegDetector, LegDetectorConfig, pair_legs
from perception.people.laser_training import (
    TEST_NEGATIVE_TOPICS,
    ClusterSet,
    cluster_metrics,
    negative_bag_clusters,
    pick_threshold,
    positive_bag_clusters,
    resample_scan,
)
from perception.people.types import PeopleInputError
from robot_io.messages import MessageError
from tests.perception.people.conftest import make_scan

F = {name: i for i, name in enumerate(FEATURE_NAMES)}


def _ray_circle(angles: np.ndarray, centre: tuple[float, float], radius: float) -> np.ndarray:
    """Range along each ray to a circle (inf where it misses)."""
    d = np.stack([np.cos(angles), np.sin(angles)], axis=1)
    c = np.asarray(centre)
    b = d @ c
    disc = b**2 - (c @ c - radius**2)
    with np.errstate(invalid="ignore"):
        r = b - np.sqrt(disc)
    return np.where(disc >= 0, r, np.inf)


def _two_legs_and_wall_scan() -> tuple[np.ndarray, np.ndarray]:
    angles = -np.pi / 2 + np.radians(0.35) * np.arange(515)
    ranges = np.full(angles.size, 4.0)  # a circular "wall" 4 m away
    for centre in ((1.5, 0.15), (1.5, -0.15)):
        ranges = np.minimum(ranges, _ray_circle(angles, centre, 0.06))
    return angles, ranges


def test_segmentation_splits_legs_from_wall_and_skips_invalid_returns() -> None:
    _, ranges = _two_legs_and_wall_scan()
    ranges[10:20] = np.nan
    ranges[30:35] = np.inf
    clusters = segment_scan(make_scan(ranges))
    centroids = np.array([c.centroid for c in clusters])
    legs = centroids[np.hypot(*centroids.T) < 2.0]
    assert len(legs) == 2
    assert np.allclose(sorted(legs[:, 1]), [-0.15, 0.15], atol=0.04)
    assert all(np.all(np.isfinite(c.points)) for c in clusters)
    # The wall (rays 2.4 cm apart at 4 m) is split by the gaps the invalid returns leave
    # (10 and 5 rays: 0.24 m and 0.15 m > 0.13 m) and where the legs cut it: 5 wall pieces.
    assert len(clusters) == 2 + 5


def test_segmentation_of_empty_and_all_invalid_scans() -> None:
    assert segment_scan(make_scan(np.full(100, np.nan))) == []
    assert segment_scan(make_scan(np.full(100, np.inf))) == []
    with pytest.raises(PeopleInputError):
        segment_scan(make_scan(np.ones(10)), jump_m=0)
    with pytest.raises(MessageError, match="empty"):
        make_scan(np.zeros(0))
    with pytest.raises(MessageError, match="dtype"):
        make_scan(np.ones(10)).__class__(**{**make_scan(np.ones(10)).__dict__, "ranges_m": np.ones(10)})


def _cluster(points: np.ndarray) -> ScanCluster:
    return ScanCluster(indices=np.arange(10, 10 + len(points)), points=points)


def test_features_separate_a_circle_arc_from_a_line() -> None:
    r = 0.1
    t = np.linspace(np.pi * 0.6, np.pi * 1.4, 15)  # the near side of a leg at x = 2
    arc = np.stack([2.0 + r * np.cos(t), r * np.sin(t)], axis=1)
    line = np.stack([np.full(15, 2.0), np.linspace(-0.2, 0.2, 15)], axis=1)
    ranges = np.full(50, np.nan)
    fa = cluster_features(_cluster(arc), ranges)
    fl = cluster_features(_cluster(line), ranges)
    assert fa.shape == (len(FEATURE_NAMES),)
    assert fa[F["n_points"]] == 15
    assert fa[F["circularity_m2"]] < 1e-10  # points lie exactly on a circle
    assert fa[F["linearity_m2"]] > 1e-3
    assert fl[F["linearity_m2"]] < 1e-12
    assert fl[F["width_m"]] == pytest.approx(0.4)
    assert fa[F["width_m"]] == pytest.approx(2 * r * np.sin(0.4 * np.pi))
    # Menger curvature of points on a circle is 1/r at every interior point.
    assert abs(fa[F["mean_curvature_per_m"]]) == pytest.approx((15 - 2) / 15 / r, rel=1e-6)
    assert abs(fl[F["mean_curvature_per_m"]]) < 1e-6
    assert fa[F["range_m"]] == pytest.approx(np.hypot(*np.median(arc, axis=0)))
    # Inscribed angle: pi on a line, pi - (arc angle)/2 on an arc.
    assert fl[F["inscribed_angle_mean_rad"]] * 15 / 13 == pytest.approx(np.pi)
    with pytest.raises(PeopleInputError):
        cluster_features(_cluster(line[:2]), ranges)


def test_pair_legs() -> None:
    legs = np.array([[1.0, 0.0], [1.0, 0.3], [3.0, 0.0], [5.0, 5.0], [3.2, 0.1]])
    assert sorted(pair_legs(legs)) == [(0, 1), (2, 4), (3,)]
    assert pair_legs(np.zeros((0, 2))) == []


def test_numpy_forest_equals_sklearn_and_round_trips(tmp_path: Path) -> None:
    ensemble = pytest.importorskip("sklearn.ensemble", reason="training extra: pip install scikit-learn")
    RandomForestClassifier = ensemble.RandomForestClassifier

    rng = np.random.default_rng(0)
    x = rng.normal(size=(400, len(FEATURE_NAMES)))
    y = (x[:, 0] + 0.5 * x[:, 3] ** 2 > 0.3).astype(int)
    model = RandomForestClassifier(n_estimators=7, max_depth=6, random_state=0).fit(x, y)
    forest = forest_from_sklearn(model, feature_names=FEATURE_NAMES, threshold=0.5)
    xt = rng.normal(size=(300, len(FEATURE_NAMES)))
    want = model.predict_proba(xt.astype(np.float32))[:, 1]
    assert np.allclose(forest.predict_proba(xt), want, atol=1e-6)
    path = tmp_path / "f.json.gz"
    sha = save_forest(forest, path, meta={"k": 1})
    assert save_forest(forest, tmp_path / "g.json.gz", meta={"k": 1}) == sha  # deterministic bytes
    loaded, meta = load_forest(path)
    assert meta["sha256"] == sha and meta["k"] == 1
    assert np.allclose(loaded.predict_proba(xt), want, atol=1e-5)
    with pytest.raises(PeopleInputError, match="shape"):
        loaded.predict_proba(np.zeros((3, 4)))
    path.write_bytes(path.read_bytes()[:-3] + b"abc")
    with pytest.raises(ModelFileError, match="SHA-256"):
        load_forest(path)
    with pytest.raises(ModelFileError, match="not found"):
        load_forest(tmp_path / "missing.json.gz")


def test_shipped_model_is_small_and_checksummed() -> None:
    assert DEFAULT_MODEL_PATH.stat().st_size < 3_000_000
    forest, meta = load_forest(DEFAULT_MODEL_PATH)
    assert forest.feature_names == FEATURE_NAMES
    assert "positive_4" not in meta["train_bags"]
    assert "negative_2:/rear_scan" not in meta["train_bags"]


def test_detector_handles_nan_and_empty_scans() -> None:
    det = LegDetector.load()
    assert det.detect(make_scan(np.full(300, np.nan))) == []
    _, ranges = _two_legs_and_wall_scan()
    people = det.detect(make_scan(ranges))
    assert all(np.isfinite([p.x_m, p.y_m]).all() for p in people)
    with pytest.raises(PeopleInputError, match="LaserScan"):
        det.detect(np.ones(10))  # type: ignore[arg-type]


def test_bag_without_expected_topics_is_a_clear_error(leg_bags: Path) -> None:
    with pytest.raises(BagError, match="expected topics /training_scan"):
        read_labelled_scans(leg_bags / "negative_2.bag")
    with pytest.raises(BagError, match="not found"):
        read_labelled_scans(leg_bags / "nope.bag")


def test_shipped_model_on_held_out_bag(leg_bags: Path) -> None:
    """positive_4 and negative_2's rear laser were not used for training the shipped model."""
    forest, _ = load_forest(DEFAULT_MODEL_PATH)
    test = ClusterSet.concat(
        [
            positive_bag_clusters(leg_bags / "positive_4_extracted.bag", (-15.0, 10.0)),
            negative_bag_clusters(leg_bags / "negative_2.bag", TEST_NEGATIVE_TOPICS),
        ]
    )
    m = cluster_metrics(forest, test)
    assert m["n_positive"] > 350 and m["n_empty"] > 10_000
    # Measured: recall 0.92, F1 0.14 against all 19.7k held-out negatives (chair and table legs
    # of cluttered rooms look like legs in one scan at the validation-chosen threshold 0.25;
    # the static map and the tracker remove most).
    assert m["all"]["recall"] > 0.85
    assert m["all"]["f1"] > 0.12
    people = evaluate_detection(LegDetector(forest), [leg_bags / "positive_4_extracted.bag"])
    assert people["n"] == 295
    # Measured: precision 1.000, recall 0.919 (the target: both >= 0.85).
    assert people["precision"] >= 0.95 and people["recall"] >= 0.85


def test_far_legs_of_a_coarse_laser_pair_into_a_person() -> None:
    """At 5.5 m a 0.5 deg laser gets 2-3 returns per leg: too few for the forest, but two such
    clusters at leg spacing are a (low-confidence) person; one small cluster alone is not."""
    angles = -np.pi / 2 + np.radians(0.5) * np.arange(361)
    ranges = np.full(angles.size, np.inf)
    for centre in ((5.5, 0.15), (5.5, -0.15)):  # feet apart mid-stride: two clusters
        ranges = np.minimum(ranges, _ray_circle(angles, centre, 0.065))
    scan = make_scan(ranges, inc=np.radians(0.5))
    assert {c.indices.size for c in segment_scan(scan, min_points=2)} <= {2, 3}
    (person,) = LegDetector.load().detect(scan)
    assert (person.x_m, person.y_m) == pytest.approx((5.47, 0.0), abs=0.05)
    assert person.confidence == pytest.approx(0.3)
    assert LegDetector.load(config=LegDetectorConfig(far_pair_min_range_m=None)).detect(scan) == []
    one = np.minimum(np.full(angles.size, np.inf), _ray_circle(angles, (5.5, 0.1), 0.065))
    assert LegDetector.load().detect(make_scan(one, inc=np.radians(0.5))) == []


def test_threshold_is_chosen_on_validation_points_only() -> None:
    curve = [
        {"threshold": t, "precision": p, "recall": r, "f1": 2 * p * r / (p + r)}
        for t, p, r in ((0.5, 1.0, 0.70), (0.3, 0.99, 0.88), (0.25, 0.99, 0.91), (0.1, 0.8, 0.97))
    ]
    assert pick_threshold(curve, target_recall=0.9, min_precision=0.9) == 0.25
    assert pick_threshold(curve, target_recall=0.99, min_precision=0.9) == 0.25  # best F1
    _, meta = load_forest(DEFAULT_MODEL_PATH)
    sel = meta["threshold_selection"]
    assert meta["threshold"] == sel["threshold"] and "positive_4" not in sel["folds"]
    assert pick_threshold(sel["validation"], target_recall=0.9, min_precision=0.9) == meta["threshold"]


def test_resampled_scan_is_a_coarser_laser_over_the_same_view() -> None:
    _, ranges = _two_legs_and_wall_scan()
    scan = make_scan(ranges)
    coarse = resample_scan(scan, 0.5)
    assert coarse.angle_increment_rad == pytest.approx(np.radians(0.5))
    assert coarse.angles_rad[-1] <= scan.angles_rad[-1] + 1e-9
    assert coarse.ranges_m.size == 360  # 514 rays of 0.35 deg span 179.55 deg
    legs = [c for c in segment_scan(coarse) if np.hypot(*c.centroid) < 2.0]
    assert len(legs) == 2 and all(c.indices.size < 12 for c in legs)
    with pytest.raises(ValueError, match="coarser"):
        resample_scan(scan, 0.2)
