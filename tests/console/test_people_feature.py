"""The people feature on the real simulator: tracks via GET /api/people, face enrolment through
the API with the sim's face textures, the token on every command, following a person."""

import math
import time

import numpy as np
import pytest
from fastapi.testclient import TestClient

from console.api import create_api
from console.app import VISITOR_CAMERA_PITCH_DEG, ConsoleOptions
from console.executor import TaskExecutor
from console.people_feature import PeopleFeature, PeopleFeatureConfig, track_to_dict
from console.runtime import ConsoleRuntime
from console.world_model import ConsoleWorldModel
from dialogue.frames import CommandFrame
from dialogue.grounding import ground_frame
from perception.people import PeoplePipeline, PipelineConfig
from perception.people.laser_legs import LegDetector
from robot_io.messages import GoTo, Pose2D
from robot_io.sim import SimBackend
from tests.support import free_port

TOKEN = "people-feature-test-token-0123"
AUTH = {"Authorization": f"Bearer {TOKEN}"}


def _drive(sim: SimBackend, feature: PeopleFeature, seconds: float, *, dt: float = 0.1) -> None:
    """Step the simulation, letting the feature's worker take each scan before the next."""
    for _ in range(round(seconds / dt)):
        before = feature.scans
        sim.step(dt)
        deadline = time.monotonic() + 2.0
        while feature.scans == before and time.monotonic() < deadline:
            time.sleep(0.005)


def test_tracks_near_the_walkers_and_commands_need_the_token(tmp_path):
    sim = SimBackend(realtime=False, people=3, seed=0, image_size=(64, 48), camera_rate_hz=1.0)
    sim.set_pose(Pose2D(x_m=5.3, y_m=0.35, yaw_rad=3 * math.pi / 4))  # a corner, facing the room
    runtime = ConsoleRuntime(sim)
    feature = PeopleFeature(runtime, data_dir=tmp_path, faces=False, config=PeopleFeatureConfig(colour=False))
    runtime.add_feature(feature)
    runtime.start()
    try:
        _drive(sim, feature, 12.0)
        with TestClient(create_api(runtime, token=TOKEN)) as client:
            body = client.get("/api/people").json()
            people = body["people"]
            assert people, "nobody tracked after 12 s"
            walkers = [(p.x_m, p.y_m) for p in sim.people_states() if p.in_room]
            for person in people:
                assert person["name"] == "unknown" and person["identity"] is None
                pos, vel = person["position"], person["velocity"]
                assert all(math.isfinite(v) for v in (pos["x_m"], pos["y_m"], vel["vx_mps"], vel["vy_mps"]))
                gap = min(math.hypot(pos["x_m"] - x, pos["y_m"] - y) for x, y in walkers)
                assert gap < 0.5, f"track {person['id']} is {gap:.2f} m from every walker"
                assert 0 < person["confidence"] <= 1 and len(person["trail"]) >= 2
            assert runtime.status()["people"]["count"] == len(people)
            assert client.post("/api/people/enroll", json={"name": "Eileen"}).status_code == 401
            assert client.delete("/api/people/identities/Eileen").status_code == 401
            assert (
                client.post("/api/people/identities/Eileen/rename", json={"new_name": "x"}).status_code == 401
            )
            # faces are off here: a clear refusal, not a crash
            refused = client.post("/api/people/enroll", json={"name": "Eileen"}, headers=AUTH)
            assert refused.status_code == 400 and "face recognition is off" in refused.json()["detail"]
        entities = feature.entities()
        assert {e.type for e in entities} == {"person"} and len(entities) == len(people)
        import viser

        server = viser.ViserServer(host="127.0.0.1", port=free_port(), verbose=False)
        try:
            scene = feature.panel(server)
            scene.refresh()
            assert set(scene._shown) == {p["id"] for p in people}
            assert scene._shown[people[0]["id"]][1].text == f"{people[0]['id']}: unknown"
            assert "unknown at" in scene.list.content
            feature.controls(server.gui).refresh()  # faces off: the panel says why
        finally:
            server.stop()
    finally:
        runtime.stop()


@pytest.fixture
def facing_walker(tmp_path):
    """The robot 1.9 m in front of walker 1 (seed 5: waiting at (2.2, 2.9), facing +y), with the
    simulator camera `hri run --people 1` gives (tilted up, 640x480: the head is in view); laser
    tracking from the first scan (no static-map warm-up), frames and faces on every frame."""
    pytest.importorskip("dlib")
    options = ConsoleOptions(people=1, seed=5, camera_rate_hz=10.0).backend_options()
    sim = SimBackend(realtime=False, **options)
    sim.set_pose(Pose2D(x_m=2.2, y_m=4.8, yaw_rad=-math.pi / 2))
    runtime = ConsoleRuntime(sim)
    pipeline = PeoplePipeline(
        scan_detectors=[LegDetector.load()], config=PipelineConfig(static_map=None, face_every_n_frames=1)
    )
    feature = PeopleFeature(
        runtime,
        data_dir=tmp_path,
        pipeline=pipeline,
        config=PeopleFeatureConfig(colour=False, frame_period_s=0.0, enroll_frames=1, face_every_n_frames=1),
    )
    runtime.add_feature(feature)
    runtime.start()
    yield sim, runtime, feature
    runtime.stop()


def test_enrol_the_face_in_view_then_recognise_it(facing_walker, tmp_path):
    sim, runtime, feature = facing_walker
    _drive(sim, feature, 0.4)
    assert feature.tracks, "the walker in front is not tracked"
    with TestClient(create_api(runtime, token=TOKEN)) as client:
        enrolled = client.post("/api/people/enroll", json={"name": "Eileen"}, headers=AUTH)
        assert enrolled.status_code == 200, enrolled.text
        assert enrolled.json()["name"] == "Eileen" and enrolled.json()["n_embeddings"] == 1
        _drive(sim, feature, 0.3)
        names = [p["name"] for p in client.get("/api/people").json()["people"]]
        assert names == ["Eileen"]
        ids = client.get("/api/people/identities").json()["identities"]
        assert ids == [{"name": "Eileen", "n_embeddings": 1, "created_s": ids[0]["created_s"]}]  # no vectors
        renamed = client.post(
            "/api/people/identities/Eileen/rename", json={"new_name": "Annie"}, headers=AUTH
        )
        assert renamed.status_code == 200 and renamed.json()["name"] == "Annie"
        assert [p["name"] for p in client.get("/api/people").json()["people"]] == ["Annie"]
        assert (
            client.post(
                "/api/people/identities/Nobody/rename", json={"new_name": "B"}, headers=AUTH
            ).status_code
            == 404
        )
        assert client.delete("/api/people/identities/Annie", headers=AUTH).json() == {"deleted": "Annie"}
        assert client.get("/api/people/identities").json()["identities"] == []
        assert client.delete("/api/people/identities/Annie", headers=AUTH).status_code == 404
        assert client.post("/api/people/enroll", json={"name": ""}, headers=AUTH).status_code == 422
    assert (tmp_path / "faces.db").stat().st_mode & 0o777 == 0o600


def test_enrol_refuses_when_no_face_is_in_view(facing_walker):
    sim, runtime, feature = facing_walker
    sim.set_pose(Pose2D(x_m=2.2, y_m=4.8, yaw_rad=math.pi / 2))  # facing the wall
    _drive(sim, feature, 0.2)
    with TestClient(create_api(runtime, token=TOKEN)) as client:
        r = client.post("/api/people/enroll", json={"name": "Eileen"}, headers=AUTH)
    assert r.status_code == 400 and "no face in view" in r.json()["detail"]


def test_follow_a_named_person_then_stop_on_estop(facing_walker):
    sim, runtime, feature = facing_walker
    _drive(sim, feature, 0.4)
    feature.enroll("Annie")
    _drive(sim, feature, 0.3)
    world = ConsoleWorldModel(sim, sources=[feature.entities])
    executor = TaskExecutor(runtime, world)
    frame = CommandFrame("Cotheme", {"Cotheme": "Annie"})
    plan = executor.plan(frame, ground_frame(frame, world.entities()))
    assert plan.problem is None and plan.steps[0].follow is not None
    executor.start([plan])
    deadline = time.monotonic() + 5
    while not isinstance(runtime.gate.last_applied.applied if runtime.gate.last_applied else None, GoTo):
        assert time.monotonic() < deadline, "no GoTo towards the person"
        time.sleep(0.02)
    goal = runtime.gate.last_applied.applied
    person = feature.tracks[0]
    assert math.hypot(goal.x_m - person.x_m, goal.y_m - person.y_m) == pytest.approx(1.0, abs=0.1)
    runtime.set_estop(True)
    executor._thread.join(timeout=3)
    assert executor.last_result == "aborted: emergency stop" and executor.current is None
    nobody = CommandFrame("Cotheme", {"Cotheme": "Grace"})
    assert executor.plan(nobody, ground_frame(nobody, world.entities())).problem == "I cannot see Grace"


def test_console_sim_camera_sees_visitors_faces_only_with_people():
    """`hri run` keeps the simulator's camera (15 deg down, 320x240) without people; with
    --people it tilts up and renders 640x480 so faces are in view; explicit options win."""
    assert "camera_pitch_deg" not in ConsoleOptions().backend_options()
    assert ConsoleOptions().backend_options()["image_size"] == (320, 240)
    visitors = ConsoleOptions(people=2).backend_options()
    assert visitors["camera_pitch_deg"] == VISITOR_CAMERA_PITCH_DEG and visitors["image_size"] == (640, 480)
    mine = ConsoleOptions(people=2, camera_pitch_deg=5.0, image_size=(320, 240)).backend_options()
    assert mine["camera_pitch_deg"] == 5.0 and mine["image_size"] == (320, 240)
    with pytest.raises(ValueError, match="colour_detectors"):
        PeopleFeatureConfig(colour_detectors=("sift",))


def test_track_json_is_never_nan():
    from perception.people.types import Identity, Track

    t = Track(track_id=1, stamp_s=0.0, x_m=1.0, y_m=2.0, vx_mps=0.0, vy_mps=0.0, position_std_m=0.1,
              confidence=0.5, hits=3, misses=0, confirmed=True, trail=((1.0, 2.0),),
              identity=Identity(name="unknown", confidence=1.0, distance=math.inf, stamp_s=0.0))  # fmt: skip
    d = track_to_dict(t)
    assert d["identity"]["distance"] is None and not any(
        isinstance(v, float) and not np.isfinite(v) for v in d["position"].values() if isinstance(v, float)
    )
