"""The simulated home as a whole: floor plan, objects, pick/place, people, determinism,
configuration and the realtime thread."""

import math
import time

import numpy as np
import pytest

from perception.geometry import depth_to_points, transform_points
from robot_io import LaserScan, Odometry, RgbdFrame, VelocityCommand, create_backend, ros_msgs
from robot_io.messages import Pose2D, Stop, SwitchDevice
from robot_io.sim import SimBackend, SimConfig, SimConfigError


def test_floor_plan_has_the_testbed_layout() -> None:
    plan = SimBackend(realtime=False).floor_plan
    assert plan.bounds_m() == (0.0, 0.0, 5.95, 5.65)
    assert {a.name for a in plan.areas} == {"dining", "kitchen", "living room"}
    names = {p.name for p in plan.places}
    assert {"dining", "kitchen", "living room", "door", "table", "sink", "coffee machine", "couch",
            "coffee table", "bookshelf"} <= names  # fmt: skip
    classes = {b.semantic_class for b in plan.furniture}
    assert {"table", "chair", "sink", "coffee machine", "couch", "bookshelf"} <= classes
    for p in plan.places:  # every place is in the room and names its area
        assert plan.area_at(p.x_m, p.y_m) is not None
    assert plan.area_at(1.0, 5.0) == "kitchen" and plan.area_at(4.0, 4.0) == "dining"


def test_objects_sit_on_furniture() -> None:
    sim = SimBackend(realtime=False)
    objs = {o.name: o for o in sim.objects()}
    assert {"coffee mug", "water bottle", "laptop", "book"} <= set(objs)
    assert len(objs) >= 8 and len({o.id for o in objs.values()}) == len(objs)
    assert objs["coffee mug"].on == "dining table" and objs["coffee mug"].z_m == pytest.approx(0.75)
    assert objs["laptop"].on == "coffee table" and objs["book"].on == "bookshelf"
    assert {"banana", "cracker box"} <= {o.semantic_class for o in objs.values()}


def test_pick_and_place_change_the_scene() -> None:
    sim = SimBackend(realtime=False)
    table = sim.floor_plan.place("table")
    assert table is not None
    mug = next(o for o in sim.objects() if o.name == "coffee mug")
    assert not sim.pick("coffee mug")  # too far from the start
    sim.set_pose(Pose2D(x_m=table.x_m, y_m=table.y_m, yaw_rad=table.yaw_rad))
    assert mug.id in sim.render_rgbd().ground_truth.instance_ids  # type: ignore[union-attr]
    assert sim.pick("coffee mug")
    assert not sim.pick("mustard bottle")  # one hand
    held = sim.holding
    assert held is not None and held.id == mug.id and held.on is None
    assert mug.id not in sim.render_rgbd().ground_truth.instance_ids  # type: ignore[union-attr]
    # it rides along
    sim.send(VelocityCommand(linear_mps=-0.3, angular_radps=0.0))
    for _ in range(20):
        sim.step(0.05)
    sim.send(Stop())
    moved = next(o for o in sim.objects() if o.id == mug.id)
    assert moved.y_m == pytest.approx(sim.pose.y_m, abs=1e-6)
    coffee_table = sim.floor_plan.place("coffee table")
    assert coffee_table is not None
    sim.set_pose(Pose2D(x_m=coffee_table.x_m, y_m=coffee_table.y_m, yaw_rad=coffee_table.yaw_rad))
    assert sim.place("coffee table")
    placed = next(o for o in sim.objects() if o.id == mug.id)
    assert placed.on == "coffee table" and placed.z_m == pytest.approx(0.45) and not placed.held
    assert sim.holding is None and not sim.place()
    assert mug.id in sim.render_rgbd().ground_truth.instance_ids  # type: ignore[union-attr]


def test_people_walk_in_and_appear_in_laser_and_ground_truth() -> None:
    sim = SimBackend(realtime=False, people=3, seed=4, image_size=(160, 120))
    sim.set_pose(Pose2D(x_m=3.15, y_m=2.6, yaw_rad=-math.pi / 2))  # watching the door
    states0 = {p.id: p for p in sim.people_states()}
    assert len(states0) == 3 and all(pid > 1000 for pid in states0)
    outside0 = {pid for pid, p in states0.items() if not p.in_room}
    assert outside0  # some start in the hallway
    seen_frames = 0
    entered: set[int] = set()
    laser_hits = 0
    for _ in range(40):
        for _ in range(15):
            sim.step(0.05)
        entered |= {p.id for p in sim.people_states() if p.in_room and p.id in outside0}
        frame = sim.render_rgbd()
        gt = frame.ground_truth
        assert gt is not None
        if not gt.people_ids:
            continue
        seen_frames += 1
        states = {p.id: p for p in sim.people_states()}
        scan = sim.render_scan()
        pts = scan.points_in_world()
        for pid in gt.people_ids:
            assert gt.instance_classes[pid] == "person" and states[pid].visible
            p = states[pid]
            # pixels of this person lie on their body
            xyz, valid = depth_to_points(frame.depth_m, frame.intrinsics)
            sel = (gt.instance_ids.ravel() == pid) & valid
            world = transform_points(frame.world_from_camera, xyz[sel])
            if len(world):
                assert np.hypot(world[:, 0] - p.x_m, world[:, 1] - p.y_m).max() < 0.25
                assert world[:, 2].max() < 1.75
            if len(pts) and np.hypot(pts[:, 0] - p.x_m, pts[:, 1] - p.y_m).min() < 0.22:
                laser_hits += 1
    assert entered, "nobody came in through the door"
    assert seen_frames >= 5 and laser_hits >= 3


def test_deterministic_under_seed() -> None:
    a = SimBackend(realtime=False, people=3, seed=11, depth_noise_m=0.005)
    b = SimBackend(realtime=False, people=3, seed=11, depth_noise_m=0.005)
    for sim in (a, b):
        sim.send(VelocityCommand(linear_mps=0.2, angular_radps=0.4))
        for _ in range(100):
            sim.step(0.05)
    assert a.people_states() == b.people_states() and a.pose == b.pose
    fa, fb = a.render_rgbd(), b.render_rgbd()
    assert np.array_equal(fa.rgb, fb.rgb) and np.array_equal(fa.depth_m, fb.depth_m)
    assert np.array_equal(fa.ground_truth.instance_ids, fb.ground_truth.instance_ids)  # type: ignore[union-attr]
    c = SimBackend(realtime=False, people=3, seed=12)
    for _ in range(100):
        c.step(0.05)
    assert [(p.x_m, p.y_m) for p in c.people_states()] != [(p.x_m, p.y_m) for p in a.people_states()]


@pytest.mark.parametrize(
    ("options", "match"),
    [
        ({"camera_rate_hz": 0.0}, "camera_rate_hz"),
        ({"image_size": (4, 4)}, "image_size"),
        ({"image_size": (320.0, 240)}, "image_size"),
        ({"people": -1}, "people"),
        ({"depth_min_m": 5.0}, "depth_min_m"),
        ({"depth_noise_m": -0.1}, "depth_noise_m"),
        ({"devices_on": "lamp"}, "devices_on must be a list"),
    ],
)
def test_bad_config_raises_a_clear_error(options: dict, match: str) -> None:
    with pytest.raises(SimConfigError, match=match):
        SimConfig(**options)


def test_unknown_option_is_refused() -> None:
    with pytest.raises(SimConfigError, match="unknown SimConfig option"):
        SimBackend(realtime=False, colour="red")


def test_realtime_thread_publishes_all_streams() -> None:
    sim = create_backend("sim", image_size=(160, 120), camera_rate_hz=15.0, people=1, seed=3)
    assert isinstance(sim, SimBackend)
    queue = sim.subscribe(maxsize=1000)
    sim.connect()
    try:
        assert sim.is_connected
        sim.send(VelocityCommand(linear_mps=0.2, angular_radps=0.0))
        time.sleep(1.0)
    finally:
        sim.disconnect()
        sim.disconnect()
    assert not sim.is_connected
    got: dict[type, int] = {}
    while (obs := queue.get(timeout_s=0.0)) is not None:
        got[type(obs)] = got.get(type(obs), 0) + 1
    assert got.get(Odometry, 0) >= 10 and got.get(LaserScan, 0) >= 3 and got.get(RgbdFrame, 0) >= 3
    assert sim.pose.y_m > 2.0  # it drove north
    odom = sim.latest_odometry
    assert odom.stamp_s == pytest.approx(time.time(), abs=5.0)
    x = sim.pose
    time.sleep(0.1)
    assert sim.pose == x  # stopped with the thread


def test_a_failing_render_does_not_stop_the_loop(caplog: pytest.LogCaptureFixture) -> None:
    sim = SimBackend(image_size=(160, 120), camera_rate_hz=30.0)

    def broken(*args: object, **kwargs: object) -> None:
        raise RuntimeError("renderer exploded")

    sim._renderer.render = broken  # type: ignore[method-assign,assignment]
    queue = sim.subscribe(kinds=(Odometry,), maxsize=1000)
    with caplog.at_level("ERROR", logger="robot_io.sim.backend"):
        sim.connect()
        time.sleep(0.5)
        sim.disconnect()
    assert len(queue) >= 5
    assert "renderer exploded" in caplog.text


def test_a_visitor_rings_waits_outside_walks_where_sent_and_leaves() -> None:
    """The Welcoming-visitors scenario's visitors: they wait outside the door, facing the robot,
    walk only where they are sent (through the doorway the robot cannot pass), and are gone
    once they have walked out."""
    sim = SimBackend(realtime=False, people=0, image_size=(64, 48))
    sim.set_pose(Pose2D(x_m=3.15, y_m=0.6, yaw_rad=-math.pi / 2))
    pid = sim.ring_doorbell(shirt_rgb=(220, 170, 50), face=0)
    assert len(sim.doorbell) == 1
    waiting = sim.visitor_state(pid)
    assert waiting is not None and not waiting.in_room and waiting.y_m < 0
    for _ in range(40):
        sim.step(0.05)
    still = sim.visitor_state(pid)
    assert still is not None and (still.x_m, still.y_m) == (waiting.x_m, waiting.y_m)  # no wandering
    assert abs(still.yaw_rad - math.pi / 2) < 0.05  # facing the robot, north of them
    assert sim.visitor_walk_to(pid, 2.2, 2.9)
    for _ in range(40):
        sim.step(0.05)
    blocked = sim.visitor_state(pid)
    assert blocked is not None and not blocked.in_room  # the robot in the doorway: they wait
    sim.set_pose(Pose2D(x_m=4.5, y_m=2.5, yaw_rad=0.0))  # out of the way
    for _ in range(200):
        sim.step(0.05)
    inside = sim.visitor_state(pid)
    assert inside is not None and inside.in_room and math.hypot(inside.x_m - 2.2, inside.y_m - 2.9) < 0.2
    assert sim.visitor_leave(pid)
    for _ in range(300):
        sim.step(0.05)
        if sim.visitor_state(pid) is None:
            break
    assert sim.visitor_state(pid) is None
    assert not sim.visitor_walk_to(pid, 2.2, 2.9) and not sim.visitor_leave(pid)  # gone
    assert not sim.visitor_walk_to(12345, 2.2, 2.9)  # nobody of that id


def test_an_object_handed_to_the_robot_rides_in_its_hand_and_can_be_put_down() -> None:
    sim = SimBackend(realtime=False, people=0, image_size=(64, 48))
    couch = next(p for p in sim.floor_plan.places if p.name == "couch")
    sim.set_pose(Pose2D(x_m=couch.x_m, y_m=couch.y_m, yaw_rad=couch.yaw_rad))
    assert sim.hand_to_robot("parcel", semantic_class="parcel")
    held = sim.holding
    assert held is not None and held.name == "parcel" and held.held and held.z_m > 0.5
    assert not sim.hand_to_robot("another parcel", semantic_class="parcel")  # the hand is full
    assert sim.place(on="couch")
    parcel = next(o for o in sim.objects() if o.name == "parcel")
    assert sim.holding is None and parcel.on == "couch" and not parcel.held


def test_a_device_is_switched_only_from_its_switch_and_a_lamp_lights_the_room() -> None:
    """The lamp by the couch: out of reach it is refused (and stays off); at its switch it goes
    on, its shade and the wall beside it get brighter in the camera, and the ground truth says
    it is on. The command travels to a robot agent as JSON on hri/command unchanged."""
    sim = SimBackend(realtime=False, people=0, image_size=(160, 120), camera_pitch_deg=0.0)
    assert [(d.name, d.kind, d.on) for d in sim.devices()] == [
        ("lamp", "lamp", False), ("kitchen light", "light", False), ("dining light", "light", False),
    ]  # fmt: skip
    refused = sim.send(SwitchDevice(device="lamp", on=True))  # from the start pose, 3 m away
    assert isinstance(refused, Stop) and "out of reach" in refused.reason
    assert isinstance(sim.send(SwitchDevice(device="tv", on=True)), Stop)
    lamp = sim.floor_plan.device("the lamp")
    assert lamp is not None
    at = lamp.switch_place
    sim.set_pose(Pose2D(x_m=at.x_m + 0.3, y_m=at.y_m - 0.1, yaw_rad=math.pi * 0.8))  # the lamp in view
    dark = sim.render_rgbd()
    assert sim.send(SwitchDevice(device="lamp", on=True)) == SwitchDevice(device="lamp", on=True)
    lit = sim.render_rgbd()
    assert next(d for d in sim.devices() if d.name == "lamp").on
    brighter = lit.rgb.astype(int).sum(axis=2) - dark.rgb.astype(int).sum(axis=2)
    assert brighter.min() >= 0 and (brighter > 30).mean() > 0.05, (brighter > 30).mean()
    np.testing.assert_array_equal(lit.depth_m, dark.depth_m)  # light, not geometry
    assert sim.send(SwitchDevice(device="lamp", on=False)) == SwitchDevice(device="lamp", on=False)
    np.testing.assert_array_equal(sim.render_rgbd().rgb, dark.rgb)  # off again: as before
    # over the network: the same command comes out of the robot agent's decoder
    (message,) = ros_msgs.command_messages(SwitchDevice(device="lamp", on=True), stamp_s=0.0)
    assert message.topic == ros_msgs.TOPIC_COMMAND
    assert ros_msgs.command_from_ros(message.topic, message.msg) == SwitchDevice(device="lamp", on=True)
    # the lamp's foot is in the way: driving into it bumps, and the base stops short of it
    sim.set_pose(Pose2D(x_m=0.9, y_m=2.75, yaw_rad=math.pi))
    sim.connect()
    sim.send(VelocityCommand(linear_mps=0.3, angular_radps=0.0))
    for _ in range(150):
        sim.step(0.02)
    assert sim.bumped and sim.pose.x_m > 0.25 + 0.15 + 0.2
    # switched on from the start
    assert next(d for d in SimBackend(realtime=False, devices_on=("lamp",)).devices() if d.on).name == "lamp"
    with pytest.raises(SimConfigError, match="no device"):
        SimBackend(realtime=False, devices_on=("tv",))
