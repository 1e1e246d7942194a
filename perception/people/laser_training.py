"""Train and evaluate the leg classifier on the real leg_tracker bags.

Data (``../shared/data/laser/leg_tracker``, Leigh et al., ICRA 2015, BSD-3-Clause):

* ``positive_N_extracted.bag``: ``/training_scan`` with ``/leg_cluster_positions``, the
  centroids of all clusters inside a fixed arc in front of the laser (-15..15 deg, -15..10 deg
  for bag 4, closer than 5 m) where a person walked. Those clusters are the positives.
* ``negative_2.bag``: three lasers of a robot moving through rooms with no people; every
  cluster is a negative.
* Clusters of a positive bag well outside its arc (10 deg margin, >1 m from any labelled leg)
  are used as *assumed* negatives: the room's furniture and walls. This is an assumption
  (nobody else walked there), documented in the metrics as ``background``.

Splits are by bag, never by frame: the model is trained on some positive bags and tested on
another; negatives train on ``negative_2``'s left and right lasers and test on its rear laser.
"""

from __future__ import annotations

import dataclasses
import math
import os
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import numpy.typing as npt

from robot_io.messages import LaserScan

from .bags import BagError, read_labelled_scans, read_scans
from .forest import Forest, forest_from_sklearn, save_forest
from .laser_clusters import FEATURE_NAMES, scan_cluster_features


def default_data_dir() -> Path:
    """``$HRI_SHARED_DATA/laser/leg_tracker``, else ``../shared/data/laser/leg_tracker`` beside
    the repository."""
    root = Path(os.environ.get("HRI_SHARED_DATA", Path(__file__).resolve().parents[3] / "shared" / "data"))
    return root / "laser" / "leg_tracker"


LABEL_ARCS_DEG: dict[str, tuple[float, float]] = {
    "positive_1": (-15.0, 15.0),
    "positive_2": (-15.0, 15.0),
    "positive_3": (-15.0, 15.0),
    "positive_4": (-15.0, 10.0),
}
LABEL_MAX_RANGE_M = 5.0
NEGATIVE_BAG = "negative_2"
TRAIN_NEGATIVE_TOPICS = ("/left_scan", "/right_scan")
TEST_NEGATIVE_TOPICS = ("/rear_scan",)
DEFAULT_TRAIN_BAGS = ("positive_1", "positive_2", "positive_3")
DEFAULT_TEST_BAGS = ("positive_4",)
MATCH_RADIUS_M = 0.05
"""A cluster is the labelled leg when its centroid lies this close (labels are centroids)."""
BACKGROUND_MARGIN_DEG = 10.0
BACKGROUND_MIN_LEG_DISTANCE_M = 1.0


@dataclass(frozen=True, kw_only=True)
class ClusterSet:
    """Features (N, F) with labels (N,) and the kind of each row: "leg", "background" (assumed
    negative of a positive bag) or "empty" (negative bag)."""

    features: npt.NDArray[np.float64]
    labels: npt.NDArray[np.bool_]
    kinds: npt.NDArray[np.str_]

    @staticmethod
    def concat(sets: list[ClusterSet]) -> ClusterSet:
        return ClusterSet(
            features=np.concatenate([s.features for s in sets]),
            labels=np.concatenate([s.labels for s in sets]),
            kinds=np.concatenate([s.kinds for s in sets]),
        )


def arc_mask(
    xy_m: npt.NDArray[np.float64],
    arc_deg: tuple[float, float],
    *,
    margin_deg: float = 0.0,
    max_range_m: float = LABEL_MAX_RANGE_M,
) -> npt.NDArray[np.bool_]:
    """Points (N, 2, laser frame) inside the labelled arc widened by ``margin_deg``."""
    ang = np.degrees(np.arctan2(xy_m[:, 1], xy_m[:, 0]))
    rng = np.hypot(xy_m[:, 0], xy_m[:, 1])
    return (ang > arc_deg[0] - margin_deg) & (ang < arc_deg[1] + margin_deg) & (rng < max_range_m)


def resample_scan(scan: LaserScan, resolution_deg: float) -> LaserScan:
    """The scan as a coarser laser would see it: rays every ``resolution_deg`` over the same
    field of view, each taking the range of the nearest original ray. Used to train on the
    sparser returns of lasers like the simulator's (0.5 deg) from the real 0.35 deg bags."""
    inc = math.radians(resolution_deg)
    if inc < scan.angle_increment_rad:
        raise ValueError(
            f"can only resample to a coarser resolution than {math.degrees(scan.angle_increment_rad):.3f} deg"
        )
    span = (scan.ranges_m.size - 1) * scan.angle_increment_rad
    n = int(span // inc) + 1
    src = np.rint(np.arange(n) * inc / scan.angle_increment_rad).astype(np.int64)
    return dataclasses.replace(
        scan, ranges_m=scan.ranges_m[np.minimum(src, scan.ranges_m.size - 1)], angle_increment_rad=inc
    )


def positive_bag_clusters(
    bag: Path, arc_deg: tuple[float, float], *, resample_deg: tuple[float, ...] = ()
) -> ClusterSet:
    """Leg clusters (labelled) and assumed-negative background clusters of one extracted bag;
    with ``resample_deg``, also those of each scan resampled to those resolutions."""
    feats, labels, kinds = [], [], []
    items = read_labelled_scans(bag)
    views = [(it.scan, it.legs_xy_m) for it in items]
    views += [(resample_scan(it.scan, res), it.legs_xy_m) for res in resample_deg for it in items]
    for scan, legs_xy in views:
        clusters, f = scan_cluster_features(scan)
        if not clusters:
            continue
        c = np.stack([k.centroid for k in clusters])
        d = np.hypot(*(c[:, None, :] - legs_xy[None, :, :]).transpose(2, 0, 1)).min(axis=1)
        leg = d < MATCH_RADIUS_M
        far_out = ~arc_mask(c, arc_deg, margin_deg=BACKGROUND_MARGIN_DEG, max_range_m=np.inf)
        background = far_out & (d > BACKGROUND_MIN_LEG_DISTANCE_M)
        keep = leg | background
        feats.append(f[keep])
        labels.append(leg[keep])
        kinds.append(np.where(leg[keep], "leg", "background"))
    if not feats:
        raise BagError(f"{bag.name}: no labelled scans")
    return ClusterSet(
        features=np.concatenate(feats), labels=np.concatenate(labels), kinds=np.concatenate(kinds)
    )


def negative_bag_clusters(
    bag: Path, topics: tuple[str, ...], *, resample_deg: tuple[float, ...] = ()
) -> ClusterSet:
    """Every cluster of the given laser topics of a bag without people (and of the scans
    resampled to ``resample_deg``)."""
    scans = [scan for _, scan in read_scans(bag, topics=list(topics))]
    scans += [resample_scan(s, res) for res in resample_deg for s in scans]
    feats = [scan_cluster_features(scan)[1] for scan in scans]
    x = np.concatenate(feats) if feats else np.zeros((0, len(FEATURE_NAMES)))
    return ClusterSet(features=x, labels=np.zeros(len(x), dtype=bool), kinds=np.full(len(x), "empty"))


def bag_path(bag_dir: Path, name: str) -> Path:
    """The file of a bag named like ``positive_4`` (its extracted version) or ``negative_2``."""
    path = bag_dir / f"{name}_extracted.bag" if name.startswith("positive") else bag_dir / f"{name}.bag"
    if not path.is_file():
        raise BagError(f"bag not found: {path} (is ../shared/data/laser/leg_tracker there?)")
    return path


def prf(labels: npt.NDArray[np.bool_], predicted: npt.NDArray[np.bool_]) -> dict[str, float]:
    """Precision, recall and F1 of boolean predictions, with the counts."""
    tp = int((labels & predicted).sum())
    fp = int((~labels & predicted).sum())
    fn = int((labels & ~predicted).sum())
    p = tp / (tp + fp) if tp + fp else 0.0
    r = tp / (tp + fn) if tp + fn else 0.0
    f1 = 2 * p * r / (p + r) if p + r else 0.0
    return {"precision": p, "recall": r, "f1": f1, "tp": tp, "fp": fp, "fn": fn}


def cluster_metrics(forest: Forest, data: ClusterSet) -> dict[str, Any]:
    """P/R/F1 of the forest on held-out clusters: overall and per negative kind."""
    pred = forest.predict(data.features)
    out: dict[str, Any] = {"all": prf(data.labels, pred), "n_positive": int(data.labels.sum())}
    for kind in ("background", "empty"):
        sel = (data.kinds == "leg") | (data.kinds == kind)
        if (data.kinds == kind).any():
            out[f"vs_{kind}"] = prf(data.labels[sel], pred[sel])
            out[f"n_{kind}"] = int((data.kinds == kind).sum())
    return out


@dataclass(frozen=True, kw_only=True)
class TrainConfig:
    """Forest size (kept small: the file ships in the repository, < 3 MB)."""

    n_trees: int = 60
    max_depth: int = 12
    min_samples_leaf: int = 2
    threshold: float | None = None
    """Leg probability threshold; None chooses it by leave-one-bag-out validation over the
    training bags (:func:`choose_threshold`), never looking at the test bags."""
    target_recall: float = 0.9
    """:func:`choose_threshold` takes the highest candidate whose validation person recall
    reaches this (while validation precision stays >= ``min_precision``)."""
    min_precision: float = 0.9
    threshold_candidates: tuple[float, ...] = (0.5, 0.45, 0.4, 0.35, 0.3, 0.25, 0.2, 0.15, 0.12, 0.1)
    augment_resolutions_deg: tuple[float, ...] = (0.5,)
    """Training scans are also resampled to these angular resolutions (the bags' laser has
    0.35 deg; the simulator's, like a SICK LMS 200's, 0.5 deg: legs a few returns wide)."""
    train_bags: tuple[str, ...] = DEFAULT_TRAIN_BAGS
    test_bags: tuple[str, ...] = DEFAULT_TEST_BAGS
    extra: dict[str, Any] = field(default_factory=dict)


def fit_forest(train: ClusterSet, *, seed: int, config: TrainConfig) -> Forest:
    """Fit a scikit-learn random forest with balanced class weights (legs are ~2% of the
    clusters); decide at ``config.threshold`` (0.5 when None; :func:`train_laser_model` chooses
    it by leave-one-bag-out validation). (An out-of-bag-F1 threshold was tried and over-fitted:
    consecutive scans of one walk make out-of-bag samples look unseen.)"""
    try:
        from sklearn.ensemble import RandomForestClassifier
    except ImportError as exc:  # pragma: no cover
        raise ImportError("training the leg model needs scikit-learn: pip install scikit-learn") from exc
    model = RandomForestClassifier(
        n_estimators=config.n_trees,
        max_depth=config.max_depth,
        min_samples_leaf=config.min_samples_leaf,
        class_weight="balanced_subsample",
        random_state=seed,
        n_jobs=1,
    )
    model.fit(train.features.astype(np.float32), train.labels.astype(np.int64))
    threshold = 0.5 if config.threshold is None else config.threshold
    forest = forest_from_sklearn(model, feature_names=FEATURE_NAMES, threshold=threshold)
    sample = train.features[:: max(1, len(train.features) // 2000)]
    if not np.allclose(
        forest.predict_proba(sample), model.predict_proba(sample.astype(np.float32))[:, 1], atol=1e-5
    ):
        raise RuntimeError("numpy forest disagrees with scikit-learn; the conversion is broken")
    return forest


def load_split(
    bag_dir: Path,
    positive_bags: tuple[str, ...],
    negative_topics: tuple[str, ...],
    *,
    resample_deg: tuple[float, ...] = (),
) -> ClusterSet:
    """Clusters of the named positive bags plus the negative bag's given lasers."""
    sets = [
        positive_bag_clusters(
            bag_path(bag_dir, b), LABEL_ARCS_DEG.get(b, (-15.0, 15.0)), resample_deg=resample_deg
        )
        for b in positive_bags
    ]
    sets.append(
        negative_bag_clusters(bag_path(bag_dir, NEGATIVE_BAG), negative_topics, resample_deg=resample_deg)
    )
    return ClusterSet.concat(sets)


def pick_threshold(curve: list[dict[str, float]], *, target_recall: float, min_precision: float) -> float:
    """From validation points (keys threshold, precision, recall, f1): the highest threshold
    with recall >= ``target_recall`` and precision >= ``min_precision``, else the best F1."""
    if not curve:
        raise ValueError("no validation points")
    ok = [c for c in curve if c["recall"] >= target_recall and c["precision"] >= min_precision]
    best = max(ok, key=lambda c: c["threshold"]) if ok else max(curve, key=lambda c: c["f1"])
    return float(best["threshold"])


def choose_threshold(
    bag_dir: Path, *, seed: int, config: TrainConfig, train_negatives: ClusterSet | None = None
) -> dict[str, Any]:
    """Pick the leg probability threshold on the training bags only: for each training bag,
    fit a forest on the other training bags (+ negative_2's training lasers) and measure
    person-level precision and recall on it at every candidate threshold (pooled over the
    folds). Returns ``threshold`` (the highest candidate with recall >= ``target_recall`` and
    precision >= ``min_precision``; else the one with the best F1) and the validation curve."""
    from .laser_eval import evaluate_detection
    from .laser_legs import LegDetector, LegDetectorConfig

    names = tuple(config.train_bags)
    if len(names) < 2:
        raise BagError("choosing the threshold needs at least two training bags (one is held out per fold)")
    aug = config.augment_resolutions_deg
    pos = {
        b: positive_bag_clusters(bag_path(bag_dir, b), LABEL_ARCS_DEG.get(b, (-15.0, 15.0)), resample_deg=aug)
        for b in names
    }
    neg = train_negatives or negative_bag_clusters(
        bag_path(bag_dir, NEGATIVE_BAG), TRAIN_NEGATIVE_TOPICS, resample_deg=aug
    )
    totals = {th: [0, 0, 0] for th in config.threshold_candidates}  # tp, fp, n
    fold_cfg = TrainConfig(**{**config.__dict__, "threshold": 0.5})
    for held in names:
        forest = fit_forest(
            ClusterSet.concat([pos[b] for b in names if b != held] + [neg]), seed=seed, config=fold_cfg
        )
        for th in config.threshold_candidates:
            det = LegDetector(forest, config=LegDetectorConfig(threshold=th))
            res = evaluate_detection(det, [bag_path(bag_dir, held)])
            t = totals[th]
            t[0], t[1], t[2] = t[0] + res["tp"], t[1] + res["fp"], t[2] + res["n"]
    curve: list[dict[str, float]] = []
    for th, (tp, fp, n) in totals.items():
        p = tp / (tp + fp) if tp + fp else 0.0
        r = tp / n if n else 0.0
        curve.append(
            {"threshold": th, "precision": p, "recall": r, "f1": 2 * p * r / (p + r) if p + r else 0.0}
        )
    best = pick_threshold(curve, target_recall=config.target_recall, min_precision=config.min_precision)
    return {"threshold": best, "rule": "highest threshold with validation recall >= "
            f"{config.target_recall} and precision >= {config.min_precision}, else best F1",
            "validation": curve, "folds": list(names)}  # fmt: skip


def train_laser_model(
    bag_dir: Path | None = None,
    out_path: Path | None = None,
    seed: int = 0,
    *,
    config: TrainConfig | None = None,
) -> dict[str, Any]:
    """Train the leg forest on ``config.train_bags`` (+ negative_2 left/right lasers), test it on
    ``config.test_bags`` (+ negative_2 rear laser), write it to ``out_path`` with its metadata
    and SHA-256. Returns the metadata (held-out metrics included). Deterministic for a seed."""
    from .laser_legs import DEFAULT_MODEL_PATH

    config = config or TrainConfig()
    bag_dir = bag_dir or default_data_dir()
    out_path = out_path or DEFAULT_MODEL_PATH
    train = load_split(
        bag_dir, config.train_bags, TRAIN_NEGATIVE_TOPICS, resample_deg=config.augment_resolutions_deg
    )
    test = load_split(bag_dir, config.test_bags, TEST_NEGATIVE_TOPICS)
    chosen: dict[str, Any] | None = None
    if config.threshold is None:
        chosen = choose_threshold(bag_dir, seed=seed, config=config)
        config = TrainConfig(**{**config.__dict__, "threshold": chosen["threshold"]})
    forest = fit_forest(train, seed=seed, config=config)
    meta: dict[str, Any] = {
        "what": "random forest leg/not-leg classifier over laser cluster features",
        "feature_names": list(FEATURE_NAMES),
        "seed": seed,
        "n_trees": config.n_trees,
        "max_depth": config.max_depth,
        "threshold": forest.threshold,
        "threshold_selection": chosen or "fixed by the caller",
        "train_bags": list(config.train_bags) + [f"{NEGATIVE_BAG}:{t}" for t in TRAIN_NEGATIVE_TOPICS],
        "test_bags": list(config.test_bags) + [f"{NEGATIVE_BAG}:{t}" for t in TEST_NEGATIVE_TOPICS],
        "n_train": {"leg": int(train.labels.sum()), "not_leg": int((~train.labels).sum())},
        "held_out": cluster_metrics(forest, test),
        "data": "github.com/angusleigh/leg_tracker training bags (Leigh et al., ICRA 2015), BSD-3-Clause",
    }
    save_forest(forest, out_path, meta=meta)
    return meta


def cross_validate(
    bag_dir: Path | None = None, *, seed: int = 0, config: TrainConfig | None = None
) -> list[dict[str, Any]]:
    """Leave-one-positive-bag-out: for each labelled bag, train on the others (+ negative_2
    left/right lasers) and test on it (+ negative_2 rear laser). Returns one entry per fold
    with the held-out cluster metrics and the fold's forest (key ``forest``)."""
    config = config or TrainConfig()
    bag_dir = bag_dir or default_data_dir()
    names = tuple(LABEL_ARCS_DEG)
    pos = {b: positive_bag_clusters(bag_path(bag_dir, b), LABEL_ARCS_DEG[b]) for b in names}
    neg_train = negative_bag_clusters(bag_path(bag_dir, NEGATIVE_BAG), TRAIN_NEGATIVE_TOPICS)
    neg_test = negative_bag_clusters(bag_path(bag_dir, NEGATIVE_BAG), TEST_NEGATIVE_TOPICS)
    folds = []
    for held in names:
        train = ClusterSet.concat([pos[b] for b in names if b != held] + [neg_train])
        forest = fit_forest(train, seed=seed, config=config)
        metrics = cluster_metrics(forest, ClusterSet.concat([pos[held], neg_test]))
        folds.append({"held_out": held, "clusters": metrics, "forest": forest})
    return folds
