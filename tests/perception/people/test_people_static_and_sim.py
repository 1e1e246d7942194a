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
    assert {"mota", "motp_m", "id_switches", "crossings", "n_ground_truth"} <= set(report)
    assert report["n_ground_truth"] > 0 and report["mota"] <= 1.0 and report["matches"] > 0
    bad = subprocess.run(
        [HRI, "people", "eval-sim", "--people", "0"], capture_output=True, text=True, timeout=60
    )
    assert bad.returncode == 2 and "--people" in bad.stderr
