"""Static-clutter birth filter, bad scans through the whole pipeline, and `hri people eval-sim`."""

import json
import math
import subprocess

import numpy as np
import pytest

from perception.people import LegDetector, PeoplePipeline, PeopleTracker, PersonDetection
from perception.people.bags import BagError, read_labelled_scans
from perception.people.static_map import StaticMap, StaticMapConfig
from perception.people.types import PeopleInputError
from robot_io.messages import LaserScan, MessageError
from tests.perception.people.conftest import make_scan
from tests.support import HRI, ROOT


def _scan_with_post(stamp_s: float, post_at_deg: float = 0.0) -> LaserScan:
    """A wall 4 m away and a thin post 2 m away at ``post_at_deg``; 0.35 deg rays."""
    n = 514
    ranges = np.full(n, 4.0, np.float32)
    angles = -np.pi / 2 + np.radians(0.35) * np.arange(n)
    ranges[np.abs(np.degrees(angles) - post_at_deg) < 1.5] = 2.0
    scan = make_scan(ranges)
    return LaserScan(**{**scan.__dict__, "stamp_s": stamp_s})


def test_static_map_marks_what_stays_and_forgets_what_left():
    m = StaticMap(StaticMapConfig(tau_s=1.0, warmup_s=0.5))
    post = np.array([[2.0, 0.0]])
    assert not m.is_static(post, 0.0).any()  # no scans yet: nothing known (camera-only pipelines)
    for k in range(30):
        m.add_scan(_scan_with_post(0.1 * k))
    assert m.is_static(post, 3.0).all()
    assert not m.is_static(np.array([[1.0, 1.0]]), 3.0).any()  # never hit
    for k in range(30, 90):  # the post is gone
        m.add_scan(_scan_with_post(0.1 * k, post_at_deg=60.0))
    assert not m.is_static(post, 9.0).any()
    with pytest.raises(PeopleInputError):
        StaticMapConfig(static_fraction=0.0)


def test_clutter_is_what_stays_static_with_no_track_near():
    """A post seen for 5 s with nobody near becomes clutter; one with a track on it does not
    (a person standing still); clutter ends when the cell stops being static."""
    cfg = StaticMapConfig(tau_s=1.0, warmup_s=0.5, clutter_after_s=2.0)
    post = np.array([[2.0, 0.0]])
    alone, watched = StaticMap(cfg), StaticMap(cfg)
    for k in range(50):
        for m, tracks in ((alone, np.zeros((0, 2))), (watched, post)):
            m.add_scan(_scan_with_post(0.1 * k))
            m.mark_clutter(tracks)
        if k == 20:  # static, but not yet for clutter_after_s
            assert alone.is_static(post, 2.0).all() and not alone.is_clutter(post, 2.0).any()
    assert alone.is_clutter(post, 4.9).all() and not alone.is_clutter(np.array([[1.0, 1.0]]), 4.9).any()
    assert watched.is_static(post, 4.9).all() and not watched.is_clutter(post, 4.9).any()
    for k in range(50, 90):  # the post is gone
        alone.add_scan(_scan_with_post(0.1 * k, post_at_deg=60.0))
        alone.mark_clutter(np.zeros((0, 2)))
    assert not alone.is_clutter(post, 8.9).any()


def test_a_track_dragged_onto_clutter_dies_there():
    """A person walks past a post and leaves the laser's view; the post's leg-like detection
    must not keep their track alive (the door-frame tracks of the simulator)."""

    class Scripted:
        def __init__(self) -> None:
            self.k = 0

        def detect(self, scan: LaserScan) -> list[PersonDetection]:
            dets = [PersonDetection(stamp_s=scan.stamp_s, x_m=2.0, y_m=0.0, sources=("laser",))]
            if 100 <= self.k < 130:  # walking towards the post at 1 m/s, then gone
                dets.append(
                    PersonDetection(
                        stamp_s=scan.stamp_s, x_m=2.0, y_m=-3.1 + 0.1 * self.k - 10.0, sources=("laser",)
                    )
                )
            self.k += 1
            return dets

    pipeline = PeoplePipeline(scan_detectors=[Scripted()])
    person_ids = set()
    for k in range(200):
        tracks = pipeline.step(0.1 * k, scan=_scan_with_post(0.1 * k))
        if 100 <= k < 130:
            person_ids |= {t.track_id for t in tracks}
        assert all(math.hypot(t.x_m - 2.0, t.y_m) > 0.3 for t in tracks) or k < 135, k
    assert person_ids, "the walking person was never tracked"
    assert tracks == []


def test_tracker_never_starts_a_track_where_birth_is_refused():
    tracker = PeopleTracker()
    dets = [PersonDetection(stamp_s=0.0, x_m=1.0, y_m=0.0)]
    for k in range(5):
        d = [PersonDetection(stamp_s=0.1 * k, x_m=1.0, y_m=0.0)]
        assert tracker.update(d, 0.1 * k, can_birth=[False]) == []
    with pytest.raises(PeopleInputError):
        tracker.update(dets, 1.0, can_birth=[True, False])


def test_bad_scans_through_the_pipeline_never_give_nan_tracks():
    pipeline = PeoplePipeline(scan_detectors=[LegDetector.load()])
    rng = np.random.default_rng(3)
    for k in range(40):
        ranges = rng.uniform(0.5, 6.0, 514).astype(np.float32)
        ranges[rng.random(514) < 0.3] = np.nan
        ranges[rng.random(514) < 0.2] = np.inf
        ranges[rng.random(514) < 0.05] = -1.0
        if k % 7 == 0:
            ranges[:] = np.nan  # nothing valid
        scan = LaserScan(**{**make_scan(ranges).__dict__, "stamp_s": 0.1 * k})
        for t in pipeline.step(scan.stamp_s, scan=scan):
            assert all(math.isfinite(v) for v in (t.x_m, t.y_m, t.vx_mps, t.vy_mps, t.position_std_m))
    with pytest.raises(MessageError, match="must not be empty"):  # refused where it is made
        make_scan(np.zeros(0, np.float32))


def test_a_bag_without_the_labelled_topics_is_a_clear_error(tmp_path):
    from tests.support import SHARED_DATA

    negative = SHARED_DATA / "laser" / "leg_tracker" / "negative_2.bag"
    if not negative.is_file():
        pytest.skip("leg_tracker bags not here")
    with pytest.raises(BagError, match="expected topics /training_scan"):
        read_labelled_scans(negative)


def test_eval_sim_cli_reports_clear_mot_json():
    out = subprocess.run(
        [HRI, "people", "eval-sim", "--seed", "1", "--people", "2", "--duration-s", "15", "--json"],
        capture_output=True, text=True, timeout=170, cwd=ROOT, check=True,
    )  # fmt: skip
    report = json.loads(out.stdout)
    assert {"mota", "motp_m", "id_switches", "crossings", "n_ground_truth", "id_switches_by_kind"} <= set(
        report
    )
    assert sum(report["id_switches_by_kind"].values()) == report["id_switches"]
    assert report["n_ground_truth"] > 0 and report["mota"] <= 1.0 and report["matches"] > 0
    bad = subprocess.run(
        [HRI, "people", "eval-sim", "--people", "0"], capture_output=True, text=True, timeout=60
    )
    assert bad.returncode == 2 and "--people" in bad.stderr


def test_sim_tracking_quality_on_four_walkers():
    """Seed 1, the first 40 s (the benchmark uses seed 0, 120 s). Measured: MOTA 0.83, 6 switches
    (2 near another walker, 4 after the walker was unseen for over 2 s), 29 false positives
    (2.5 %: far furniture taken for a pair of far legs); with the door-frame tracks and the
    0.5-threshold model it was MOTA ~0.4."""
    from console.commands.people import evaluate_sim

    r = evaluate_sim(seed=1, people=4, duration_s=40.0)
    assert r["mota"] >= 0.75
    assert r["false_positives"] <= 0.04 * r["n_ground_truth"]
    assert r["id_switches_by_kind"]["near_another_person"] <= max(r["crossings"], 1)
