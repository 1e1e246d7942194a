"""Short-term validation, raise/lower with visibility, persistence, search — on synthetic frames."""

import math
import sqlite3
from pathlib import Path

import numpy as np
import pytest

from perception.objects.types import ObjectHypothesis
from perception.semantic_map import (
    MapConfig,
    MapStore,
    MapStoreError,
    SearchPolicy,
    SemanticMap,
    plan_active_search,
    search_looks,
    standing_places,
    where_is,
)
from robot_io.messages import CameraIntrinsics, RgbdFrame
from robot_io.world import Place

K = CameraIntrinsics.from_fov(width=64, height=48, hfov_rad=math.radians(58))
# optical camera at (0, 0, 1) looking along world +x: x_cam = -y, y_cam = -z, z_cam = +x
WORLD_FROM_CAMERA = np.array([[0, 0, 1, 0], [-1, 0, 0, 0], [0, -1, 0, 1.0], [0, 0, 0, 1]], np.float64)


def frame(stamp_s: float, depth_m: float | None = 3.0) -> RgbdFrame:
    d = np.zeros((48, 64), np.float32) if depth_m is None else np.full((48, 64), depth_m, np.float32)
    return RgbdFrame(stamp_s=stamp_s, rgb=np.zeros((48, 64, 3), np.uint8), depth_m=d, intrinsics=K,
                     world_from_camera=WORLD_FROM_CAMERA)  # fmt: skip


def hyp(cls: str, x: float, y: float = 0.0, z: float = 1.0, p: float = 0.9) -> ObjectHypothesis:
    rng = np.random.default_rng(0)
    pts = np.array([x, y, z]) + rng.normal(0, 0.01, (30, 3))
    return ObjectHypothesis.from_points(pts, semantic_class=cls, probability=p)


def test_single_and_sparse_detections_never_reach_the_map() -> None:
    m = SemanticMap(MapConfig(confirm_count=3, confirm_window_s=2.0))
    m.update(frame(0.0), [hyp("mug", 2.0)])
    assert m.objects() == [] and m.pending == 1
    m.update(frame(5.0), [hyp("mug", 2.0)])  # outside the window: the first sighting expired
    m.update(frame(10.0), [hyp("mug", 2.0)])
    assert m.objects() == []


def test_confirmation_needs_the_position_gate() -> None:
    m = SemanticMap(MapConfig(confirm_count=3, gate_m=0.1))
    for t, x in enumerate((2.5, 3.0, 3.5)):  # same class, never twice at one spot
        m.update(frame(t * 0.1), [hyp("mug", x)])
    assert m.objects() == []
    for t in range(3):
        u = m.update(frame(1 + t * 0.1), [hyp("mug", 2.0)])
    assert u.created and len(m.objects()) == 1
    o = m.objects()[0]
    assert o.semantic_class == "mug" and abs(o.position_m[0] - 2.0) < 0.02


# every frame's miss counts, however small the object looks (the 64x48 test camera sees a
# 4 cm mug at 2 m as 1 px): the tests of the two gates below turn them on
EVERY_MISS = MapConfig(miss_interval_s=0.0, min_miss_size_fraction=0.0)


def test_a_learned_detector_gets_the_weak_evidence_preset() -> None:
    from perception.objects.detectors import GroundTruthBoxes
    from perception.objects.labels import SemanticTable
    from perception.objects.segmentation import DetectorBoxes
    from perception.semantic_map import map_config_for

    class Learned:
        name = "yolov3-tiny"

        def detect(self, frame: RgbdFrame) -> list:  # type: ignore[type-arg]
            return []

    table = SemanticTable.load()
    assert map_config_for(DetectorBoxes(GroundTruthBoxes(), table)) == MapConfig()
    weak = map_config_for(DetectorBoxes(Learned(), table))
    assert weak.miss_on_odds and not MapConfig().miss_on_odds

    class Namer:
        def classify(self, crops: list) -> list:  # type: ignore[type-arg]
            return []

    relabel = map_config_for(DetectorBoxes(Learned(), table, namer=Namer()))  # type: ignore[arg-type]
    assert relabel.miss_on_odds and relabel.miss_factor < weak.miss_factor
    assert relabel.min_miss_size_fraction < weak.min_miss_size_fraction


def confirmed(m: SemanticMap, cls: str = "mug", x: float = 2.0) -> int:
    for t in range(m.config.confirm_count):
        m.update(frame(t * 0.1, depth_m=None), [hyp(cls, x)])
    near = [o for o in m.objects() if o.semantic_class == cls and abs(o.position_m[0] - x) < 0.05]
    assert len(near) == 1
    return near[0].id


def test_probability_rises_when_seen_and_falls_when_visible_but_absent() -> None:
    m = SemanticMap(EVERY_MISS)
    oid = confirmed(m)
    p0 = m.get(oid).probability  # type: ignore[union-attr]
    m.update(frame(1.0, depth_m=None), [hyp("mug", 2.02)])
    p1 = m.get(oid).probability  # type: ignore[union-attr]
    assert p1 > p0
    # the camera sees the spot: a wall behind it at 3 m, nothing detected -> lowered
    u = m.update(frame(2.0, depth_m=3.0), [])
    assert u.missed == (oid,)
    assert m.get(oid).probability < p1  # type: ignore[union-attr]
    # occluded (something at 1 m in front of it): no evidence either way
    p2 = m.get(oid).probability  # type: ignore[union-attr]
    m.update(frame(3.0, depth_m=1.0), [])
    assert m.get(oid).probability == p2  # type: ignore[union-attr]
    # no depth return: cannot tell
    m.update(frame(4.0, depth_m=None), [])
    assert m.get(oid).probability == p2  # type: ignore[union-attr]


def test_moved_object_fades_at_the_old_spot_and_appears_at_the_new() -> None:
    m = SemanticMap(EVERY_MISS)
    old = confirmed(m, x=2.0)
    t = 1.0
    while m.get(old) is not None:
        # the mug now stands 0.5 m to the left (y = +0.5), the old spot is empty
        m.update(frame(t, depth_m=3.0), [hyp("mug", 2.0, y=0.5)])
        t += 0.1
        assert t < 5, "the old candidate never faded"
    (new,) = m.where_is("mug")
    assert abs(new.position_m[1] - 0.5) < 0.05 and new.id != old


def test_a_miss_lowers_the_odds_and_counts_once_per_interval() -> None:
    m = SemanticMap(
        MapConfig(miss_interval_s=0.5, min_miss_size_fraction=0.0, miss_factor=0.5, miss_on_odds=True)
    )
    oid = confirmed(m)
    p0 = m.get(oid).probability  # type: ignore[union-attr]
    assert m.update(frame(1.0, depth_m=3.0), []).missed == (oid,)
    p1 = m.get(oid).probability  # type: ignore[union-attr]
    assert p1 / (1 - p1) == pytest.approx(0.5 * p0 / (1 - p0))  # the odds halve
    # more frames a moment later from the same pose: the same evidence, not counted again
    for t in (1.1, 1.2, 1.4):
        assert m.update(frame(t, depth_m=3.0), []).missed == ()
    assert m.get(oid).probability == p1  # type: ignore[union-attr]
    assert m.update(frame(1.5, depth_m=3.0), []).missed == (oid,)


def test_many_sightings_never_make_an_object_certain_so_it_can_still_move() -> None:
    """Hundreds of hits leave p at max_probability, not 1 (where odds are infinite and no miss
    could lower it): with the weak-evidence preset the old spot still fades once it is empty."""
    cfg = MapConfig(miss_interval_s=0.0, min_miss_size_fraction=0.0, miss_on_odds=True)
    m = SemanticMap(cfg)
    oid = confirmed(m)
    for i in range(300):
        m.update(frame(1.0 + i * 0.01, depth_m=None), [hyp("mug", 2.0, p=1.0)])
    assert m.get(oid).probability == pytest.approx(cfg.max_probability)  # type: ignore[union-attr]
    t = 10.0
    while m.get(oid) is not None:
        m.update(frame(t, depth_m=3.0), [])
        t += 0.1
        assert t < 13, "a much-seen object never faded from its empty spot"
    with pytest.raises(ValueError, match="max_probability"):
        MapConfig(max_probability=1.0)


def test_a_certain_object_from_a_map_stored_before_the_cap_can_still_fade(tmp_path: Path) -> None:
    """A stored p of exactly 1 (maps written before max_probability existed) is lowered to the
    cap on restore, so misses can lower it again."""
    import dataclasses

    cfg = MapConfig(miss_interval_s=0.0, min_miss_size_fraction=0.0, miss_on_odds=True)
    store = MapStore(tmp_path / "map.db")
    m = SemanticMap(cfg, store=store)
    oid = confirmed(m)
    certain = dataclasses.replace(m.get(oid), probability=1.0)  # type: ignore[type-var]
    store.write([certain], [], [])
    store.close()
    restored = SemanticMap(cfg, store=MapStore(tmp_path / "map.db"))
    assert restored.get(oid).probability == cfg.max_probability  # type: ignore[union-attr]
    restored.update(frame(10.0, depth_m=3.0), [])
    assert restored.get(oid).probability < cfg.max_probability  # type: ignore[union-attr]


def test_an_object_too_small_in_the_image_is_not_missed() -> None:
    # the 4 cm test mug at 2 m spans about 1 px of the 48 px high test image
    small = SemanticMap(MapConfig(miss_interval_s=0.0, min_miss_size_fraction=0.1))
    oid = confirmed(small)
    assert small.update(frame(1.0, depth_m=3.0), []).missed == ()
    big = SemanticMap(MapConfig(miss_interval_s=0.0, min_miss_size_fraction=0.01))
    oid = confirmed(big)
    assert big.update(frame(1.0, depth_m=3.0), []).missed == (oid,)


def test_persisted_per_update_and_restored(tmp_path: Path) -> None:
    db = tmp_path / "map.sqlite"
    m = SemanticMap(store=MapStore(db))
    oid = confirmed(m, "book", 2.5)
    m.update(frame(1.0, depth_m=None), [hyp("book", 2.5)])
    with sqlite3.connect(db) as c:
        assert c.execute("PRAGMA journal_mode").fetchone()[0] == "wal"
        assert c.execute("SELECT COUNT(*) FROM map_objects WHERE active=1").fetchone()[0] == 1
    restored = SemanticMap(store=MapStore(db))
    (o,) = restored.objects()
    assert o.id == oid and o.semantic_class == "book" and o.probability == m.get(oid).probability  # type: ignore[union-attr]
    assert [e.event for e in restored.history(oid)] == ["created", "seen"]
    assert confirmed(restored, "mug", 2.0) > oid  # new ids continue after the restored ones


def test_bad_hypotheses_and_failed_writes_leave_the_map_intact(tmp_path: Path) -> None:
    db = tmp_path / "map.sqlite"
    store = MapStore(db)
    m = SemanticMap(store=store)
    oid = confirmed(m)
    before = m.objects()
    nan = ObjectHypothesis(semantic_class="mug", probability=0.9, points_in_world=np.zeros((1, 3), np.float32),
                           centroid_m=(float("nan"), 0.0, 1.0), extent_m=(0.1, 0.1, 0.1))  # fmt: skip
    m.update(frame(1.0, depth_m=None), [nan])
    assert m.objects() == before
    store.close()  # the next write fails
    with pytest.raises(sqlite3.ProgrammingError):
        m.update(frame(2.0, depth_m=None), [hyp("mug", 2.0)])
    assert m.objects() == before
    assert SemanticMap(store=MapStore(db)).get(oid) == before[0]
    with pytest.raises(MapStoreError):
        MapStore(tmp_path)  # a directory is not a database


def test_passive_and_active_search() -> None:
    m = SemanticMap()
    a = confirmed(m, "mug", 2.0)
    b = confirmed(m, "mug", 3.5)
    m.update(frame(1.0, depth_m=None), [hyp("mug", 3.5)])  # raise b
    locs = where_is(m, "mug", area_of=lambda x, y: "kitchen" if x > 3 else "dining")
    assert [loc.object_id for loc in locs] == [b, a]
    assert locs[0].area == "kitchen" and locs[0].probability > locs[1].probability
    assert where_is(m, "unicorn") == []
    places = [("p1", 1.0, 0.0, 0.0), ("p2", 2.6, 0.0, 0.0), ("p3", 0.0, 3.0, 0.0)]
    plan = plan_active_search(m, "mug", robot_xy=(0.0, 0.0), places=places)
    assert plan[0].reason.startswith(f"candidate {b}") and plan[1].reason.startswith(f"candidate {a}")
    assert plan[-1].reason == "explore" and {v.name for v in plan} == {"p1", "p2", "p3"}
    # the viewpoint faces its target
    v = plan[0]
    assert v.target_m is not None
    assert abs(math.atan2(v.target_m[1] - v.y_m, v.target_m[0] - v.x_m) - v.yaw_rad) < 1e-9


def test_search_looks_skip_the_spot_tried_and_places_looked_around_from() -> None:
    """The candidate where the thing was not is not looked at again; an exploration place next
    to one looked around from is skipped; every viewpoint is looked from at each heading, up to
    the policy's number of viewpoints."""
    m = SemanticMap()
    a = confirmed(m, "mug", 2.0)
    places = [("p1", 1.0, 0.0, 0.0), ("p1b", 1.3, 0.0, 0.5), ("p2", 0.0, 3.0, 0.0), ("p3", 4.0, 3.0, 1.0)]
    spot = tuple(m.get(a).position_m[:2])
    around = SearchPolicy(headings_rad=(0.0, 1.0, -1.0), covered_m=0.8)
    looks = search_looks(m, "mug", robot_xy=(0.0, 0.0), places=places, policy=around)
    assert looks[0].viewpoint.reason.startswith(f"candidate {a}") and len(looks) % 3 == 0
    looks = search_looks(m, "mug", robot_xy=(0.0, 0.0), places=places, tried=[spot], policy=around)
    assert all(look.viewpoint.reason == "explore" for look in looks)
    names = [look.viewpoint.name for look in looks]
    # p1 saw the spot tried; p1b is 0.3 m from it, looked around from already
    assert names == ["p2"] * 3 + ["p3"] * 3
    assert [round(look.yaw_rad, 6) for look in looks[:3]] == [0.0, 1.0, -1.0]
    one = search_looks(m, "mug", robot_xy=(0.0, 0.0), places=places, tried=[spot],
                       policy=SearchPolicy(max_viewpoints=1, headings_rad=(0.0,)))  # fmt: skip
    assert [(look.viewpoint.name, look.yaw_rad) for look in one] == [("p2", 0.0)]
    # the default looks ahead only, from places 1.5 m apart
    looks = search_looks(
        m, "mug", robot_xy=(0.0, 0.0), places=[*places, ("p2b", 1.0, 3.0, 0.0)], tried=[spot]
    )
    assert [look.viewpoint.name for look in looks] == ["p2b", "p3"]  # p2 is 1 m from p2b
    with pytest.raises(ValueError, match="at least one viewpoint and one heading"):
        SearchPolicy(headings_rad=())
    spots = [Place(name=n, x_m=x, y_m=0.0, yaw_rad=0.0) for n, x in (("a", 0.0), ("b", 0.0), ("door", 1.0))]
    plan = type("Plan", (), {"places": spots})()
    assert standing_places(plan) == [("a", 0.0, 0.0, 0.0)]  # one per pose, no door


def test_config_validation() -> None:
    with pytest.raises(ValueError):
        MapConfig(confirm_count=0)
    with pytest.raises(ValueError):
        MapConfig(miss_factor=1.5)
    with pytest.raises(ValueError):
        MapConfig(miss_interval_s=-1.0)
    with pytest.raises(ValueError):
        MapConfig(min_miss_size_fraction=2.0)


def test_an_operators_class_sticks_and_the_detectors_sightings_still_find_the_object(tmp_path: Path) -> None:
    """The detector calls it a mug; the operator says it is a bowl. Later "mug" detections at
    that spot raise the bowl instead of validating a new mug there; the correction and the
    detector's class survive a restart; labelling it back as a mug clears detected_as."""
    m = SemanticMap(MapConfig(confirm_count=2), store=MapStore(tmp_path / "m.sqlite"))
    for t in range(2):
        m.update(frame(t * 0.1), [hyp("mug", 2.0)])
    (mug,) = m.objects()
    assert m.relabel(999, "bowl", 1.0) is None
    with pytest.raises(ValueError, match="empty"):
        m.relabel(mug.id, "  ", 1.0)
    bowl = m.relabel(mug.id, " Bowl ", 1.0)
    assert bowl is not None and (bowl.semantic_class, bowl.detected_as) == ("bowl", "mug")
    for t in range(4):
        u = m.update(frame(2.0 + t * 0.1), [hyp("mug", 2.01)])
        assert not u.created and u.seen == (mug.id,)
    (only,) = m.objects()
    assert only.semantic_class == "bowl" and only.probability > bowl.probability and m.pending == 0
    assert [o.id for o in m.where_is("bowl")] == [mug.id] and m.where_is("mug") == []
    assert "labelled" in [e.event for e in m.history(mug.id)]
    m.store.close()
    again = SemanticMap(MapConfig(confirm_count=2), store=MapStore(tmp_path / "m.sqlite"))
    (restored,) = again.objects()
    assert (restored.semantic_class, restored.detected_as) == ("bowl", "mug")
    back = again.relabel(mug.id, "mug", 3.0)
    assert back is not None and back.detected_as is None
    again.store.close()


def test_a_map_stored_before_relabelling_existed_opens_and_gains_the_column(tmp_path: Path) -> None:
    path = tmp_path / "old.sqlite"
    conn = sqlite3.connect(path)
    conn.executescript(
        "CREATE TABLE map_objects (id INTEGER PRIMARY KEY, semantic_class TEXT NOT NULL, x_m REAL NOT NULL,"
        " y_m REAL NOT NULL, z_m REAL NOT NULL, extent_json TEXT NOT NULL, probability REAL NOT NULL,"
        " first_seen_s REAL NOT NULL, last_seen_s REAL NOT NULL, n_seen INTEGER NOT NULL,"
        " active INTEGER NOT NULL DEFAULT 1);"
        "INSERT INTO map_objects VALUES (7, 'mug', 1, 2, 0.8, '[0.1, 0.1, 0.1]', 0.6, 0, 1, 3, 1);"
    )
    conn.commit()
    conn.close()
    store = MapStore(path)
    (old,) = store.load()
    assert (old.id, old.semantic_class, old.detected_as) == (7, "mug", None)
    m = SemanticMap(store=store)
    assert m.relabel(7, "cup", 2.0) is not None
    assert store.load()[0].detected_as == "mug"
    store.close()
