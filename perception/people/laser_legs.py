"""People from a 2D laser scan: segment, classify clusters as legs, pair legs into people.

The classifier is a random forest over the geometric cluster features of
:mod:`perception.people.laser_clusters`, trained on real labelled scans (Leigh et al.'s
leg_tracker data; see :mod:`perception.people.laser_training`). The shipped model is
``models/leg_forest.json.gz`` with its SHA-256 in ``models/leg_forest.meta.json``.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np
import numpy.typing as npt

from robot_io.messages import LaserScan

from .forest import Forest, load_forest
from .laser_clusters import FEATURE_NAMES, scan_cluster_features, segment_scan
from .types import LegDetection, PeopleInputError, PersonDetection

DEFAULT_MODEL_PATH = Path(__file__).with_name("models") / "leg_forest.json.gz"


@dataclass(frozen=True, kw_only=True)
class LegDetectorConfig:
    """Segmentation and pairing parameters (metres)."""

    jump_m: float = 0.13
    min_points: int = 3
    max_range_m: float = 8.0
    """Clusters farther than this are ignored (legs are a few rays wide there)."""
    max_pair_distance_m: float = 0.6
    """Two legs closer than this are paired into one person."""
    single_leg_min_probability: float = 0.0
    """An unpaired leg is reported as a person only at or above this leg probability (and the
    threshold). 0: the threshold alone decides, which is what the training's validation chose
    the threshold for (half the labelled scans show one leg only)."""
    single_leg_penalty: float = 0.7
    """Confidence factor for a person seen as one leg (the other is occluded)."""
    threshold: float | None = None
    """Leg probability threshold; None uses the one chosen at training time."""
    pair_min_probability: float | None = None
    """With a value, two clusters below ``threshold`` but both at or above this probability
    still make a person when they pair at leg spacing (0.1 m to ``max_pair_distance_m``):
    far legs are 3-4 returns wide and score low on their own. None: only legs above
    ``threshold`` pair."""

    far_pair_min_range_m: float | None = 4.5
    """Beyond this range a leg is only 2-3 returns of a 0.5 deg laser, too few for the forest
    (trained on legs closer than 5 m): two such small clusters (at most 0.2 m wide) at leg
    spacing (0.1-0.45 m) are a person with confidence ``far_pair_confidence``. None: off."""
    far_pair_confidence: float = 0.3

    def __post_init__(self) -> None:
        if self.jump_m <= 0 or self.max_pair_distance_m <= 0 or self.max_range_m <= 0:
            raise PeopleInputError("jump_m, max_pair_distance_m and max_range_m must be positive")
        if self.min_points < 3:
            raise PeopleInputError(f"min_points must be at least 3, got {self.min_points}")


def pair_legs(
    legs_xy_m: npt.NDArray[np.float64], *, max_pair_distance_m: float = 0.6
) -> list[tuple[int, ...]]:
    """Group leg positions (K, 2) into people: closest pairs first, each leg used once.

    Returns index tuples, (i, j) for a pair and (i,) for a leg left alone.
    """
    legs_xy_m = np.asarray(legs_xy_m, dtype=np.float64).reshape(-1, 2)
    k = legs_xy_m.shape[0]
    if k == 0:
        return []
    d = np.hypot(*(legs_xy_m[:, None, :] - legs_xy_m[None, :, :]).transpose(2, 0, 1))
    iu, ju = np.triu_indices(k, 1)
    order = np.argsort(d[iu, ju], kind="stable")
    used = np.zeros(k, dtype=bool)
    groups: list[tuple[int, ...]] = []
    for o in order:
        i, j = int(iu[o]), int(ju[o])
        if d[i, j] > max_pair_distance_m:
            break
        if not used[i] and not used[j]:
            used[i] = used[j] = True
            groups.append((i, j))
    groups.extend((i,) for i in range(k) if not used[i])
    return groups


class LegDetector:
    """Detect legs and people in LaserScans with a trained forest.

    ``detect_legs`` gives leg clusters in the laser frame; ``detect`` gives people in the
    frame of ``scan.world_from_laser`` (``world``), z = 0 on the laser plane.
    """

    def __init__(self, forest: Forest, *, config: LegDetectorConfig | None = None) -> None:
        if forest.feature_names != FEATURE_NAMES:
            raise PeopleInputError(
                "the model was trained on other features than this code computes; retrain it "
                "with `hri people train-laser`"
            )
        self.forest = forest
        self.config = config or LegDetectorConfig()

    @classmethod
    def load(cls, path: Path | None = None, *, config: LegDetectorConfig | None = None) -> LegDetector:
        """Load the shipped model (or ``path``), checking its SHA-256."""
        forest, _ = load_forest(path or DEFAULT_MODEL_PATH)
        return cls(forest, config=config)

    @property
    def threshold(self) -> float:
        return self.forest.threshold if self.config.threshold is None else self.config.threshold

    def leg_probabilities(
        self, scan: LaserScan
    ) -> tuple[npt.NDArray[np.float64], npt.NDArray[np.int64], npt.NDArray[np.float64]]:
        """Centroids (C, 2, laser frame) of the clusters within range, their point counts (C,)
        and leg probabilities (C,)."""
        if not isinstance(scan, LaserScan):
            raise PeopleInputError(f"expected a robot_io LaserScan, got {type(scan).__name__}")
        cfg = self.config
        clusters, feats = scan_cluster_features(scan, jump_m=cfg.jump_m, min_points=cfg.min_points)
        if not clusters:
            return np.zeros((0, 2)), np.zeros(0, dtype=np.int64), np.zeros(0)
        centroids = np.stack([c.centroid for c in clusters])
        counts = np.array([c.indices.size for c in clusters], dtype=np.int64)
        near = np.hypot(*centroids.T) <= cfg.max_range_m
        return centroids[near], counts[near], self.forest.predict_proba(feats[near])

    def detect_legs(self, scan: LaserScan) -> list[LegDetection]:
        """Clusters classified as legs (probability >= threshold), laser frame."""
        centroids, counts, prob = self.leg_probabilities(scan)
        keep = prob >= self.threshold
        return [
            LegDetection(x_m=float(c[0]), y_m=float(c[1]), probability=float(p), n_points=int(n))
            for c, p, n in zip(centroids[keep], prob[keep], counts[keep], strict=True)
        ]

    def detect(self, scan: LaserScan) -> list[PersonDetection]:
        """People in the scan: paired legs (midpoint) or a confident single leg."""
        cfg = self.config
        centroids, _, all_prob = self.leg_probabilities(scan)
        floor = (
            self.threshold
            if cfg.pair_min_probability is None
            else min(cfg.pair_min_probability, self.threshold)
        )
        keep = all_prob >= floor
        xy, prob = centroids[keep].reshape(-1, 2), all_prob[keep]
        people: list[PersonDetection] = []
        centres: list[tuple[npt.NDArray[np.float64], float]] = []
        rot, trans = scan.world_from_laser[:3, :3], scan.world_from_laser[:3, 3]
        for group in pair_legs(xy, max_pair_distance_m=cfg.max_pair_distance_m):
            idx = list(group)
            if len(idx) == 1:
                if prob[idx[0]] < max(cfg.single_leg_min_probability, self.threshold):
                    continue
                conf = float(prob[idx[0]]) * cfg.single_leg_penalty
            else:
                weak = prob[idx].max() < self.threshold or prob[idx].min() < self.threshold
                if weak and float(np.hypot(*(xy[idx[0]] - xy[idx[1]]))) < 0.1:
                    continue
                conf = float(prob[idx].mean())
            centres.append((xy[idx].mean(axis=0), conf))
        if cfg.far_pair_min_range_m is not None:
            centres.extend(self._far_pairs(scan, [c for c, _ in centres]))
        for centre, conf in centres:
            p_world = rot @ np.array([centre[0], centre[1], 0.0]) + trans
            people.append(
                PersonDetection(
                    stamp_s=scan.stamp_s,
                    x_m=float(p_world[0]),
                    y_m=float(p_world[1]),
                    z_m=float(p_world[2]),
                    confidence=min(max(conf, 0.0), 1.0),
                    sources=("laser",),
                    frame_id="world",
                )
            )
        return people

    def _far_pairs(
        self, scan: LaserScan, found: list[npt.NDArray[np.float64]]
    ) -> list[tuple[npt.NDArray[np.float64], float]]:
        """People as two small far clusters at leg spacing (see ``far_pair_min_range_m``), laser
        frame, away from the people already ``found``."""
        cfg = self.config
        assert cfg.far_pair_min_range_m is not None
        small = []
        for c in segment_scan(scan, jump_m=cfg.jump_m, min_points=2):
            if c.indices.size > 3:
                continue
            centre = c.centroid
            rng = float(np.hypot(*centre))
            if (
                cfg.far_pair_min_range_m <= rng <= cfg.max_range_m
                and np.hypot(*(c.points[-1] - c.points[0])) <= 0.2
            ):
                small.append(centre)
        xy = np.array(small).reshape(-1, 2)
        done = np.array(found).reshape(-1, 2)
        out = []
        for group in pair_legs(xy, max_pair_distance_m=0.45):
            if len(group) != 2 or np.hypot(*(xy[group[0]] - xy[group[1]])) < 0.1:
                continue
            centre = xy[list(group)].mean(axis=0)
            if len(done) and np.hypot(*(done - centre).T).min() < 0.3:
                continue
            out.append((centre, cfg.far_pair_confidence))
        return out
