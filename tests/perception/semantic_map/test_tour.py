"""The evaluation tour's inspection viewpoints: derived from the floor plan's furniture only."""

import math

from perception.semantic_map.sim_eval import SURFACE_CLASSES, inspection_views, nearest_first
from robot_io.sim import home


def test_inspection_views_face_every_support_surface_from_free_floor() -> None:
    plan = home.floor_plan()
    views = inspection_views(plan, distance_m=0.9, clearance_m=0.3)
    surfaces = {b.name for b in plan.furniture if b.semantic_class in SURFACE_CLASSES}
    seen = set()
    for name, x, y, yaw in views:
        owner = next(b for b in plan.furniture if name.startswith(b.name + " side"))
        seen.add(owner.name)
        # the base is clear of every piece of furniture and inside the room
        for b in plan.furniture:
            c, s = math.cos(b.yaw_rad), math.sin(b.yaw_rad)
            u = c * (x - b.center_m[0]) + s * (y - b.center_m[1])
            v = -s * (x - b.center_m[0]) + c * (y - b.center_m[1])
            gap = math.hypot(max(abs(u) - b.size_m[0] / 2, 0.0), max(abs(v) - b.size_m[1] / 2, 0.0))
            assert gap >= 0.3 - 1e-9, (name, b.name)
        assert 0.3 <= x <= home.ROOM_X_M - 0.3 and 0.3 <= y <= home.ROOM_Y_M - 0.3
        # it faces its furniture: 1 m straight ahead lies on it
        px, py = x + math.cos(yaw), y + math.sin(yaw)
        c, s = math.cos(owner.yaw_rad), math.sin(owner.yaw_rad)
        u = c * (px - owner.center_m[0]) + s * (py - owner.center_m[1])
        v = -s * (px - owner.center_m[0]) + c * (py - owner.center_m[1])
        assert abs(u) <= owner.size_m[0] / 2 and abs(v) <= owner.size_m[1] / 2, name
    assert seen == surfaces  # every table, the counter, the couch and the bookshelf
    # the long counter is looked at from several spots along it
    assert sum(n.startswith("kitchen counter") for n, *_ in views) >= 3


def test_nearest_first_orders_a_greedy_route() -> None:
    views = [("far", 5.0, 0.0, 0.0), ("near", 1.0, 0.0, 0.0), ("mid", 3.0, 0.0, 0.0)]
    assert [v[0] for v in nearest_first(views, (0.0, 0.0))] == ["near", "mid", "far"]


def test_training_crops_include_a_detector_methods_proposals() -> None:
    """`hri map train-head --detector-proposals`: the boxes that relabelling names are also
    training crops, each labelled by the object covering it (or background)."""
    import math

    import numpy as np

    from perception.objects.detectors import GroundTruthBoxes
    from perception.objects.labels import SemanticTable
    from perception.objects.segmentation import DetectorBoxes
    from perception.semantic_map.sim_eval import proposals_for, training_crops
    from robot_io.messages import Pose2D
    from robot_io.sim import SimBackend

    sim = SimBackend(realtime=False)
    sim.set_pose(Pose2D(x_m=4.3, y_m=3.4, yaw_rad=math.pi / 2))  # the dining table: mug, mustard bottle
    frame = sim.render_rgbd()
    props = proposals_for(frame, [DetectorBoxes(GroundTruthBoxes(), SemanticTable.load())])
    assert len(props) == 2 and all(p.objectness == 1.0 for p in props)
    crops = training_crops(frame, props, np.random.default_rng(0))
    # 3 crops per visible object (its box and two jittered), then the 2 proposals, labelled
    assert sorted(lab for _, lab in crops[-2:]) == ["mug", "mustard bottle"]
