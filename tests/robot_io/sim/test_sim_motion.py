"""The simulated base: velocity commands, collisions with walls and furniture, GoTo."""

import math

import pytest

from robot_io.messages import GoTo, Pose2D, Say, Stop, VelocityCommand
from robot_io.sim import SimBackend
from robot_io.sim.home import ROOM_X_M


def run(sim: SimBackend, seconds: float, dt_s: float = 0.05) -> None:
    for _ in range(round(seconds / dt_s)):
        sim.step(dt_s)


def drive_to_goal(sim: SimBackend, goal: GoTo, timeout_s: float = 60.0) -> None:
    assert sim.send(goal) == goal
    t = 0.0
    while sim.goal_status == "active" and t < timeout_s:
        sim.step(0.05)
        t += 0.05


def test_velocity_applies_until_changed() -> None:
    sim = SimBackend(realtime=False)
    sim.set_pose(Pose2D(x_m=3.0, y_m=2.0, yaw_rad=0.0))
    cmd = VelocityCommand(linear_mps=0.5, angular_radps=0.0)
    assert sim.send(cmd) == cmd
    run(sim, 2.0)
    assert sim.pose.x_m == pytest.approx(4.0, abs=1e-6)
    odom = sim.odometry()
    assert odom.linear_mps == 0.5 and odom.pose == sim.pose
    assert isinstance(sim.send(Stop()), Stop)
    run(sim, 1.0)
    assert sim.pose.x_m == pytest.approx(4.0, abs=1e-6)
    sim.send(VelocityCommand(linear_mps=0.0, angular_radps=math.pi / 2))
    run(sim, 1.0)
    assert sim.pose.yaw_rad == pytest.approx(math.pi / 2, abs=1e-6)


def test_collision_stops_the_robot_at_a_wall() -> None:
    sim = SimBackend(realtime=False)
    sim.set_pose(Pose2D(x_m=3.0, y_m=2.0, yaw_rad=0.0))
    sim.send(VelocityCommand(linear_mps=0.5, angular_radps=0.0))
    run(sim, 10.0)
    r = sim.config.robot_radius_m
    assert sim.pose.x_m == pytest.approx(ROOM_X_M - r, abs=0.01)
    assert sim.pose.x_m <= ROOM_X_M - r
    odom = sim.odometry()
    assert odom.linear_mps == 0.0 and odom.angular_radps == 0.0
    assert sim.bumped
    # pushing on does not go through; backing off works
    sim.send(VelocityCommand(linear_mps=0.3, angular_radps=0.0))
    run(sim, 1.0)
    assert sim.pose.x_m <= ROOM_X_M - r
    sim.send(VelocityCommand(linear_mps=-0.3, angular_radps=0.0))
    run(sim, 1.0)
    assert sim.pose.x_m == pytest.approx(ROOM_X_M - r - 0.3, abs=0.02)


def test_collision_stops_the_robot_at_furniture() -> None:
    sim = SimBackend(realtime=False)
    table = next(b for b in sim.floor_plan.furniture if b.name == "dining table")
    south_edge = table.center_m[1] - table.size_m[1] / 2
    sim.set_pose(Pose2D(x_m=table.center_m[0], y_m=3.0, yaw_rad=math.pi / 2))
    sim.send(VelocityCommand(linear_mps=0.4, angular_radps=0.0))
    run(sim, 5.0)
    assert sim.pose.y_m == pytest.approx(south_edge - sim.config.robot_radius_m, abs=0.01)
    assert sim.odometry().linear_mps == 0.0


def test_the_robot_cannot_leave_through_the_door() -> None:
    sim = SimBackend(realtime=False)
    door = sim.floor_plan.place("door")
    assert door is not None
    sim.set_pose(Pose2D(x_m=door.x_m, y_m=door.y_m, yaw_rad=-math.pi / 2))
    sim.send(VelocityCommand(linear_mps=0.5, angular_radps=0.0))
    run(sim, 4.0)
    assert sim.pose.y_m == pytest.approx(sim.config.robot_radius_m, abs=0.01)


@pytest.mark.parametrize("name", ["kitchen counter", "bookshelf", "couch"])
def test_goto_reaches_a_named_place(name: str) -> None:
    sim = SimBackend(realtime=False)
    place = sim.floor_plan.place(name)
    assert place is not None
    drive_to_goal(sim, GoTo(x_m=place.x_m, y_m=place.y_m, yaw_rad=place.yaw_rad))
    assert sim.goal_status == "reached"
    assert math.hypot(sim.pose.x_m - place.x_m, sim.pose.y_m - place.y_m) < 0.05
    assert abs(math.remainder(sim.pose.yaw_rad - place.yaw_rad, 2 * math.pi)) < 0.05
    assert not sim.bumped  # the planned path kept clear of everything
    assert sim.odometry().linear_mps == 0.0


def test_goto_without_a_path_is_refused() -> None:
    sim = SimBackend(realtime=False)
    applied = sim.send(GoTo(x_m=0.45, y_m=1.5))  # inside the couch
    assert isinstance(applied, Stop) and "no path" in applied.reason
    assert sim.goal_status == "unreachable"
    assert isinstance(sim.send(GoTo(x_m=20.0, y_m=20.0)), Stop)


def test_stop_and_velocity_cancel_a_goal() -> None:
    sim = SimBackend(realtime=False)
    sim.send(GoTo(x_m=1.3, y_m=4.5))
    run(sim, 0.5)
    assert sim.goal_status == "active"
    sim.send(Stop(reason="operator"))
    assert sim.goal_status == "idle"
    pose = sim.pose
    run(sim, 1.0)
    assert sim.pose == pose


def test_say_is_recorded() -> None:
    sim = SimBackend(realtime=False)
    run(sim, 0.5)
    assert sim.send(Say(text="Hello Annie")) == Say(text="Hello Annie")
    assert sim.spoken == [(pytest.approx(0.5), "Hello Annie")]


def test_goto_gets_there_with_people_walking_about() -> None:
    sim = SimBackend(realtime=False, people=3, seed=0)
    for name in ("sink", "door"):
        place = sim.floor_plan.place(name)
        assert place is not None
        drive_to_goal(sim, GoTo(x_m=place.x_m, y_m=place.y_m, yaw_rad=place.yaw_rad), timeout_s=40.0)
        assert sim.goal_status == "reached", sim.goal_failure


def test_goto_to_and_from_the_lamp_arrives_without_a_bump() -> None:
    """The lamp's switch to and from every named place of the home: reached, and the base
    never touches furniture. The follower used to cut the coffee table's corner on the way from
    it to the lamp, and from the lamp to the door (2 of the 156 trips between any two places,
    lamp included; all 156 are clean now, checked once, 17 s: too slow to run every time)."""
    sim = SimBackend(realtime=False, image_size=(32, 24))
    sim.connect()
    places = {p.name: p for p in sim.floor_plan.places}
    places["lamp's switch"] = sim.floor_plan.device("lamp").switch_place
    failed = []
    for a, start in places.items():
        for b, goal in places.items():
            if a == b or "lamp's switch" not in (a, b) or (start.x_m, start.y_m) == (goal.x_m, goal.y_m):
                continue
            sim.set_pose(Pose2D(x_m=start.x_m, y_m=start.y_m, yaw_rad=start.yaw_rad))
            sim.bumped = False
            sim.send(GoTo(x_m=goal.x_m, y_m=goal.y_m, yaw_rad=goal.yaw_rad))
            for _ in range(4000):
                sim.step(0.02)
                if sim.goal_status != "active":
                    break
            if sim.goal_status != "reached" or sim.bumped:
                failed.append((a, b, sim.goal_status, sim.goal_failure))
    assert not failed
