"""`hri map eval --sim` end to end (oracle boxes: fast), moved objects, passive search CLI."""

import json
import subprocess
from pathlib import Path

from perception.objects.types import ObjectHypothesis
from perception.semantic_map import MapStore, SemanticMap
from tests.support import HRI


def test_eval_sim_detector_json_with_moved_objects() -> None:
    out = subprocess.run(
        [HRI, "map", "eval", "--sim", "--seed", "0", "--method", "detector", "--detector", "ground-truth", "--moved", "--json"],
        capture_output=True, text=True, timeout=240, check=True,
    )  # fmt: skip
    r = json.loads(out.stdout)
    assert {"precision", "recall", "centroid_error_m", "per_class", "ms_per_frame"} <= set(r)
    assert r["recall"] >= 0.9 and r["precision"] >= 0.9 and r["centroid_error_m"] <= 0.10
    assert r["tour"]["places_driven"] >= 8  # the robot drove with GoTo
    # the objects a COCO detector can name, scored apart (the oracle finds them all)
    cc = r["coco_classes"]
    assert cc["classes"] == ["banana", "book", "bottle", "laptop", "mug"] and cc["ground_truth"] == 5
    assert cc["recall"] == 1.0
    m = r["moved_scenario"]
    assert m["moved"] and m["adapted"] == len(m["moved"]), m
    assert m["recall"] >= 0.9


def test_eval_needs_sim_and_a_known_method() -> None:
    r = subprocess.run([HRI, "map", "eval"], capture_output=True, text=True, timeout=60)
    assert r.returncode == 2 and "--sim" in r.stderr
    r = subprocess.run(
        [HRI, "map", "eval", "--sim", "--method", "magic"], capture_output=True, text=True, timeout=60
    )
    assert r.returncode == 2 and "unknown method" in r.stderr
    r = subprocess.run(
        [HRI, "map", "eval", "--sim", "--verify-boxes", "--relabel-boxes"],
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert r.returncode == 2 and "exclude each other" in r.stderr
    r = subprocess.run(
        [HRI, "map", "eval", "--sim", "--method", "rgs", "--relabel-boxes"],
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert r.returncode == 2 and "apply to --method detector" in r.stderr


def test_where_on_a_stored_map(tmp_path: Path) -> None:
    import numpy as np

    from robot_io.messages import CameraIntrinsics, RgbdFrame

    db = tmp_path / "map.sqlite"
    m = SemanticMap(store=MapStore(db))
    k = CameraIntrinsics.from_fov(width=32, height=24, hfov_rad=1.0)
    for t in range(3):
        f = RgbdFrame(stamp_s=t * 0.1, rgb=np.zeros((24, 32, 3), np.uint8), depth_m=np.zeros((24, 32), np.float32),
                      intrinsics=k, world_from_camera=np.eye(4))  # fmt: skip
        h = ObjectHypothesis.from_points(np.array([[1.0, 2.0, 0.8]]), semantic_class="mug", probability=0.9)
        m.update(f, [h])
    r = subprocess.run([HRI, "map", "where", "mug", "--db", str(db), "--json"], capture_output=True, text=True,
                       timeout=60, check=True)  # fmt: skip
    (loc,) = json.loads(r.stdout)
    assert loc["semantic_class"] == "mug" and np.allclose(loc["position_m"], [1.0, 2.0, 0.8])
    r = subprocess.run(
        [HRI, "map", "where", "mug", "--db", str(tmp_path / "none.sqlite")],
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert r.returncode == 2 and "not found" in r.stderr


def test_active_search_in_the_sim_finds_a_moved_mug() -> None:
    """`hri map search mug --sim --move-to "coffee table"`: after a tour the mug is carried to
    the coffee table; the search (the console's policy) looks where the map had it first, then
    explores, and finds it within 10 cm of where it is."""
    out = subprocess.run(
        [HRI, "map", "search", "mug", "--sim", "--move-to", "coffee table", "--json"],
        capture_output=True, text=True, timeout=240, check=True,
    )  # fmt: skip
    r = json.loads(out.stdout)
    assert r["found"] and r["error_m"] < 0.10, r
    first, *_, last = r["viewpoints"]
    assert first["reason"].startswith("candidate") and not first["found"]  # the old spot: gone
    assert last["found"] and last["name"] == "coffee table"
    assert r["sim_time_s"] > 0
    bad = subprocess.run([HRI, "map", "search", "sofa", "--sim"], capture_output=True, text=True, timeout=60)
    assert bad.returncode == 2 and "the sim has no object of class 'sofa'" in bad.stderr
