"""Evaluate laser people detection and tracking on the real leg_tracker bags.

Person detection (the issue's metric): in each labelled scan, the ground-truth people are the
labelled leg centroids paired by :func:`pair_legs` (a pair's midpoint, or a lone leg). Labels
exist only inside the bag's arc, so detections count as false positives only inside that arc;
a detection matches a person within 0.3 m (one-to-one, Hungarian).

Tracking (CLEAR MOT) on the raw ``positive_N.bag`` scans: the labelled people of the scans
that the extraction kept (matched by header stamp; the other scans had nobody in the arc)
are linked over time into ground-truth tracks by nearest neighbour within 0.5 m (a gap of over
1 s starts a new id). The tracker runs on the whole scan; its tracks outside the arc (plus
0.3 m / 5 deg) are ignored, and unmatched ones inside the widened band are don't-care.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
import numpy.typing as npt
from scipy.optimize import linear_sum_assignment

from .bags import BagError, read_labelled_scans, read_scans, scan_topics
from .laser_legs import LegDetector, pair_legs
from .laser_training import LABEL_ARCS_DEG, LABEL_MAX_RANGE_M, arc_mask
from .mot import MotAccumulator, MotSummary
from .tracking import PeopleTracker, TrackerConfig

MATCH_RADIUS_M = 0.3


def _arc_for(bag: Path) -> tuple[float, float]:
    return LABEL_ARCS_DEG.get(bag.name.split("_extracted")[0].removesuffix(".bag"), (-15.0, 15.0))


def gt_people(legs_xy_m: npt.NDArray[np.float64]) -> npt.NDArray[np.float64]:
    """Labelled legs (K, 2) paired into people positions (P, 2)."""
    groups = pair_legs(legs_xy_m)
    return np.array([legs_xy_m[list(g)].mean(axis=0) for g in groups]).reshape(-1, 2)


def _match(
    gt: npt.NDArray[np.float64], det: npt.NDArray[np.float64], radius_m: float
) -> list[tuple[int, int]]:
    if not len(gt) or not len(det):
        return []
    d = np.hypot(*(gt[:, None, :] - det[None, :, :]).transpose(2, 0, 1))
    rows, cols = linear_sum_assignment(np.where(d <= radius_m, d, 1e6))
    return [(int(r), int(c)) for r, c in zip(rows, cols, strict=True) if d[r, c] <= radius_m]


def evaluate_detection(detector: LegDetector, bags: list[Path]) -> dict[str, Any]:
    """Person-level precision and recall in the labelled arcs of extracted bags."""
    tp = fp = n = 0
    per_bag: dict[str, dict[str, float]] = {}
    for bag in bags:
        arc = _arc_for(bag)
        b_tp = b_fp = b_n = 0
        for item in read_labelled_scans(bag):
            gt = gt_people(item.legs_xy_m)
            det = np.array([[p.x_m, p.y_m] for p in detector.detect(item.scan)]).reshape(-1, 2)
            inside = arc_mask(det, arc)
            band = arc_mask(det, arc, margin_deg=5.0, max_range_m=LABEL_MAX_RANGE_M + MATCH_RADIUS_M)
            matches = _match(gt, det[band], MATCH_RADIUS_M)
            matched = {int(np.flatnonzero(band)[c]) for _, c in matches}
            b_tp += len(matches)
            b_fp += sum(1 for j in np.flatnonzero(inside) if int(j) not in matched)
            b_n += len(gt)
        per_bag[bag.name] = {
            "precision": b_tp / (b_tp + b_fp) if b_tp + b_fp else 0.0,
            "recall": b_tp / b_n if b_n else 0.0,
            "n": b_n,
            "tp": b_tp,
            "fp": b_fp,
        }
        tp, fp, n = tp + b_tp, fp + b_fp, n + b_n
    return {
        "precision": tp / (tp + fp) if tp + fp else 0.0,
        "recall": tp / n if n else 0.0,
        "n": n,
        "tp": tp,
        "fp": fp,
        "per_bag": per_bag,
    }


def _link_gt(frames: list[npt.NDArray[np.float64]], stamps: list[float]) -> list[list[int]]:
    """Give ground-truth people ids by linking nearest neighbours frame to frame."""
    ids: list[list[int]] = []
    prev_xy = np.zeros((0, 2))
    prev_ids: list[int] = []
    prev_stamp = -np.inf
    next_id = 1
    for xy, stamp in zip(frames, stamps, strict=True):
        cur = [-1] * len(xy)
        if stamp - prev_stamp <= 1.0:
            for r, c in _match(prev_xy, xy, 0.5):
                cur[c] = prev_ids[r]
        for k in range(len(cur)):
            if cur[k] < 0:
                cur[k], next_id = next_id, next_id + 1
        ids.append(cur)
        if len(xy):
            prev_xy, prev_ids, prev_stamp = xy, cur, stamp
    return ids


def evaluate_tracking(
    detector: LegDetector, raw_bag: Path, extracted_bag: Path, *, config: TrackerConfig | None = None
) -> MotSummary:
    """CLEAR MOT of the leg detector + tracker over a raw bag (see the module docstring)."""
    labels = {
        round(item.scan.stamp_s, 6): gt_people(item.legs_xy_m) for item in read_labelled_scans(extracted_bag)
    }
    topics = scan_topics(raw_bag)
    if not topics:
        raise BagError(f"{raw_bag.name}: no LaserScan topic")
    arc = _arc_for(extracted_bag)
    scans = [scan for _, scan in read_scans(raw_bag, topics=topics[:1])]
    gts = [labels.get(round(s.stamp_s, 6), np.zeros((0, 2))) for s in scans]
    gt_ids = _link_gt(gts, [s.stamp_s for s in scans])
    tracker = PeopleTracker(config or TrackerConfig(frame_id="laser"))
    acc = MotAccumulator(threshold_m=0.5)
    for scan, gt, ids in zip(scans, gts, gt_ids, strict=True):
        tracks = tracker.update(detector.detect(scan), scan.stamp_s)
        xy = np.array([[t.x_m, t.y_m] for t in tracks]).reshape(-1, 2)
        band = arc_mask(xy, arc, margin_deg=5.0, max_range_m=LABEL_MAX_RANGE_M + 0.3)
        inside = arc_mask(xy, arc)
        acc.update(
            ids,
            gt,
            [t.track_id for t, b in zip(tracks, band, strict=True) if b],
            xy[band],
            hyp_ignorable=[not bool(i) for i, b in zip(inside, band, strict=True) if b],
        )
    return acc.summary()


def empty_room_people_per_scan(detector: LegDetector, bag: Path, topics: list[str]) -> dict[str, float]:
    """People the detector reports per scan in a bag recorded without people (every one is a
    false positive: furniture legs, door frames). The precision the labelled arcs cannot show."""
    counts = [len(detector.detect(scan)) for _, scan in read_scans(bag, topics=topics)]
    return {"people_per_scan": float(np.mean(counts)) if counts else 0.0, "n_scans": float(len(counts))}
