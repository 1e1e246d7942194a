"""Kalman multi-person tracker and the CLEAR MOT metrics."""

from pathlib import Path

import numpy as np
import pytest

from perception.people.laser_eval import evaluate_tracking
from perception.people.laser_legs import LegDetector
from perception.people.mot import MotAccumulator
from perception.people.tracking import PeopleTracker, TrackerConfig
from perception.people.types import Identity, PeopleInputError, PersonDetection


def _det(x: float, y: float, t: float, conf: float = 0.9) -> PersonDetection:
    return PersonDetection(stamp_s=t, x_m=x, y_m=y, confidence=conf)


# --- CLEAR MOT on hand-computed cases -----------------------------------------------------


def test_mot_perfect_tracking() -> None:
    acc = MotAccumulator(threshold_m=0.5)
    for t in range(5):
        acc.update([1, 2], [[t, 0], [t, 1]], [7, 8], [[t, 0], [t, 1]])
    s = acc.summary()
    assert (s.mota, s.motp_m, s.id_switches, s.false_positives, s.misses) == (1.0, 0.0, 0, 0, 0)
    assert s.n_ground_truth == 10 and s.matches == 10


def test_mot_misses_false_positives_and_distance() -> None:
    acc = MotAccumulator(threshold_m=0.5)
    acc.update([1, 2], [[0, 0], [5, 5]], [10, 11], [[0.1, 0.0], [9.0, 9.0]])  # 1 match (0.1), 1 miss, 1 FP
    acc.update([1], [[0, 0]], [10], [[0, 0.3]])  # match (0.3)
    acc.update([1], [[0, 0]], [], np.zeros((0, 2)))  # miss
    s = acc.summary()
    assert (s.misses, s.false_positives, s.id_switches, s.matches, s.n_ground_truth) == (2, 1, 0, 2, 4)
    assert s.mota == pytest.approx(1 - 3 / 4)
    assert s.motp_m == pytest.approx(0.2)


def test_mot_counts_an_id_switch_once_and_keeps_correspondences() -> None:
    acc = MotAccumulator(threshold_m=1.0)
    acc.update([1], [[0, 0]], [5, 6], [[0.4, 0.0], [2.0, 0.0]])  # 1 <-> 5; 6 is a FP
    # Hyp 6 is now closer, but 5 is still within the threshold: CLEAR MOT keeps 1 <-> 5.
    acc.update([1], [[0, 0]], [5, 6], [[0.6, 0], [0.1, 0]])
    assert acc.id_switches == 0
    acc.update([1], [[0, 0]], [6], [[0.1, 0]])  # 5 gone: 1 <-> 6 is a switch
    acc.update([1], [[0, 0]], [6], [[0.1, 0]])  # and stays 6: no new switch
    acc.update([1], [[0, 0]], [], np.zeros((0, 2)))  # a miss
    acc.update([1], [[0, 0]], [6], [[0.0, 0]])  # back to 6 after the gap: no switch
    s = acc.summary()
    assert (s.id_switches, s.false_positives, s.misses) == (1, 2, 1)
    assert s.mota == pytest.approx(1 - (1 + 2 + 1) / 6)


def test_mot_swapped_ids_between_two_people() -> None:
    acc = MotAccumulator(threshold_m=0.5)
    acc.update([1, 2], [[0, 0], [1, 0]], [10, 20], [[0, 0], [1, 0]])
    acc.update([1, 2], [[0, 0], [1, 0]], [20, 10], [[0, 0], [1, 0]])  # tracker swapped them
    assert acc.summary().id_switches == 2


def test_mot_ignorable_hypotheses_and_bad_input() -> None:
    acc = MotAccumulator()
    acc.update([1], [[0, 0]], [1, 2], [[0, 0], [3, 3]], hyp_ignorable=[False, True])
    assert acc.summary().false_positives == 0
    with pytest.raises(PeopleInputError, match="NaN"):
        acc.update([1], [[np.nan, 0]], [], np.zeros((0, 2)))
    with pytest.raises(PeopleInputError, match="unique"):
        acc.update([1, 1], [[0, 0], [1, 1]], [], np.zeros((0, 2)))
    with pytest.raises(PeopleInputError, match=r"\(2, 2\)"):
        acc.update([1, 2], [[0, 0]], [], np.zeros((0, 2)))


# --- tracker --------------------------------------------------------------------------------


def _xy(p: np.ndarray) -> tuple[float, float]:
    return float(p[0]), float(p[1])


def _crossing_walkers(seed: int, *, miss_p: float = 0.15, noise_m: float = 0.05, n_steps: int = 120):
    """Four people at 1-1.4 m/s whose paths cross in the middle of a 6 x 6 m room, seen at
    10 Hz with Gaussian noise, missed detections and one clutter detection every few steps."""
    rng = np.random.default_rng(seed)
    dt = 0.1
    starts = np.array([[-3.0, -3.0], [3.0, -3.0], [-3.0, 0.2], [0.3, 3.0]])
    vel = np.array([[1.0, 1.0], [-1.0, 1.0], [1.4, 0.0], [0.0, -1.3]]) * 0.5
    frames = []
    for k in range(n_steps):
        t = k * dt
        gt = starts + vel * t
        dets = [
            _det(*_xy(p + rng.normal(0, noise_m, 2)), t, conf=float(rng.uniform(0.6, 1.0)))
            for p in gt
            if rng.random() > miss_p
        ]
        if rng.random() < 0.3:
            dets.append(_det(*_xy(rng.uniform(-3, 3, 2)), t, conf=0.5))
        frames.append((t, gt, dets))
    return frames


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_tracker_keeps_ids_through_crossing_paths(seed: int) -> None:
    tracker = PeopleTracker(TrackerConfig(birth_hits=3, max_misses=5))
    acc = MotAccumulator(threshold_m=0.5)
    for t, gt, dets in _crossing_walkers(seed):
        tracks = tracker.update(dets, t)
        acc.update([1, 2, 3, 4], gt, [tr.track_id for tr in tracks], [[tr.x_m, tr.y_m] for tr in tracks])
        for tr in tracks:
            assert np.isfinite([tr.x_m, tr.y_m, tr.vx_mps, tr.vy_mps]).all()
    s = acc.summary()
    assert s.mota > 0.85, s
    assert s.id_switches <= 1, s
    assert s.motp_m < 0.1


def test_track_state_velocity_trail_and_identity() -> None:
    tracker = PeopleTracker(TrackerConfig(birth_hits=3, trail_length=5))
    assert tracker.update([_det(0, 0, 0.0)], 0.0) == []  # tentative until 3 hits
    tracker.update([_det(0.1, 0, 0.1)], 0.1)
    for k in range(2, 20):
        tracks = tracker.update([_det(0.1 * k, 0.0, 0.1 * k)], 0.1 * k)
    (tr,) = tracks
    assert tr.track_id == 1 and tr.confirmed
    assert tr.vx_mps == pytest.approx(1.0, abs=0.1) and abs(tr.vy_mps) < 0.05
    assert len(tr.trail) == 5 and tr.trail[-1][0] == pytest.approx(1.9, abs=0.05)
    assert tracker.set_identity(1, Identity(name="doctor", confidence=0.9, distance=0.3, stamp_s=2.0))
    assert not tracker.set_identity(99, Identity(name="x", confidence=0.9, distance=0.3, stamp_s=2.0))
    assert tracker.settled()[1][0] >= 1.5  # walking: it settled only at its latest 0.3 m
    tracks = tracker.update([], 2.0)
    assert tracks[0].identity is not None and tracks[0].identity.name == "doctor"
    for k in range(10):  # coasts through max_misses (10) misses, then dies
        assert tracks, k
        tracks = tracker.update([], 2.1 + 0.1 * k)
    assert tracks == []


def test_tracker_bad_input() -> None:
    tracker = PeopleTracker()
    tracker.update([_det(0, 0, 1.0)], 1.0)
    with pytest.raises(PeopleInputError, match="backwards"):
        tracker.update([], 0.5)
    with pytest.raises(PeopleInputError, match="finite"):
        tracker.update([], float("nan"))
    with pytest.raises(PeopleInputError, match="finite"):
        _det(float("nan"), 0, 1.0)
    with pytest.raises(PeopleInputError, match="PersonDetection"):
        tracker.update([(1.0, 2.0)], 2.0)  # type: ignore[list-item]
    with pytest.raises(PeopleInputError):
        TrackerConfig(birth_hits=0)


def test_tracking_on_real_laser_bag(leg_bags: Path) -> None:
    """Detector + tracker on real scans. positive_2 is one of the shipped model's training
    bags, so this checks the tracking pipeline, not the classifier's generalisation (the
    held-out numbers come from `hri people eval-laser --cross-validate`)."""
    s = evaluate_tracking(
        LegDetector.load(), leg_bags / "positive_2.bag", leg_bags / "positive_2_extracted.bag"
    )
    assert s.n_frames == 243 and s.n_ground_truth == 83
    assert s.mota > 0.7 and s.id_switches <= 1 and s.motp_m < 0.1
