"""The use case Granny Annie as a scored scenario: real speech (espeak-ng), the real recogniser,
parser and executor, the simulated home's ground truth as the referee."""

import contextlib
import json
import math
import time

import pytest
from fastapi.testclient import TestClient

from console.api import create_api
from console.command_feature import CommandFeature
from console.runtime import ConsoleRuntime
from console.scenarios import GrannyAnnie, GrannyTask, ScenarioError, ScenarioFeature, load_tasks, mapped_home
from tests.console.test_cli import run_hri

TOKEN = "scenario-test-token-0123456789"
AUTH = {"Authorization": f"Bearer {TOKEN}"}


def _console():
    runtime = ConsoleRuntime.from_name("sim", image_size=(64, 48), camera_rate_hz=2.0, seed=0)
    feature = CommandFeature(runtime)
    runtime.add_feature(feature)
    return runtime, feature


@contextlib.contextmanager
def _served_console():
    """A started console with the scenario feature, and an API client to it."""
    runtime, feature = _console()
    scenario = ScenarioFeature(runtime, feature)
    runtime.add_feature(scenario)
    runtime.start()
    try:
        with TestClient(create_api(runtime, token=TOKEN)) as client:
            yield scenario, client
    finally:
        runtime.stop()


def test_the_default_script_spoken_end_to_end():
    """`hri scenario granny --json`: the five requests, said by espeak-ng and heard by
    pocketsphinx. The lamp is switched on at its switch (the sim's ground truth says so), and
    the thing the home does not have (glasses) is said to be unknown, not placed somewhere."""
    result = run_hri("scenario", "granny", "--json", timeout_s=400)
    assert result.returncode == 0, result.stderr[-3000:]
    report = json.loads(result.stdout.strip().splitlines()[-1])
    assert report["state"] == "done" and report["spoken"] is True
    got = {t["say"]: (t["achievements"], t["penalties"]) for t in report["tasks"]}
    assert got == {
        "bring me the coffee mug": (["understood", "picked up", "delivered"], []),
        "where is the banana": (["understood", "told where"], []),
        "switch on the lamp": (["understood", "switched"], []),
        "where are my glasses": (["said unknown"], []),
        "bring me the water bottle": (["understood", "picked up", "delivered"], []),
    }
    assert (report["achievements"], report["max_achievements"], report["penalties"]) == (11, 11, 0)
    mug = next(t for t in report["tasks"] if t["target"] == "coffee mug")
    assert mug["heard"] == "bring me the coffee mug" and mug["picked_up"] == ["coffee mug"]
    assert any(
        "kitchen counter" in s for t in report["tasks"] if t["target"] == "banana" for s in t["robot_said"]
    )
    # the progress lines went to stderr, one per request
    assert result.stderr.count(" heard ") == 5


def test_wrong_things_are_penalised_by_the_ground_truth():
    """Requests that do not say what the task wants: the robot does what was said, and the
    referee scores it against what was wanted."""
    runtime, feature = _console()
    runtime.start()
    try:
        tasks = [
            GrannyTask("where is the laptop", "find", "banana"),  # names the coffee table: wrong
            GrannyTask("where is my phone", "find", "phone"),  # the home has none
            GrannyTask("turn on the tv", "device", "tv"),  # the home has none
            GrannyTask("turn on the kitchen light", "device", "lamp"),  # switches the wrong one
            GrannyTask("switch off the lamp", "device", "lamp", state="off"),  # it is off already
            GrannyTask("bring me the banana", "bring", "coffee mug"),  # fetches the banana
        ]
        report = GrannyAnnie(runtime, feature, tasks=tasks, spoken=False).run()
    finally:
        runtime.stop()
    assert report.state == "done", report.error
    laptop, phone, tv, light, lamp, banana = report.tasks
    assert (laptop.achievements, laptop.penalties) == (["understood"], ["wrong place"])
    assert (phone.achievements, phone.penalties, phone.max_achievements) == (["said unknown"], [], 1)
    assert (tv.achievements, tv.penalties, tv.max_achievements) == (["said unknown"], [], 1)
    assert tv.reply.startswith("Sorry, I cannot switch on the tv")
    assert (light.achievements, light.penalties) == ([], ["wrong device"])
    assert "kitchen light" in light.note
    assert (lamp.achievements, lamp.penalties) == (["understood", "switched"], [])
    assert lamp.reply == "The lamp is already off."
    assert banana.picked_up == ["banana"]
    assert (banana.achievements, banana.penalties) == ([], ["wrong object"])
    # Granny took what she was handed: it is beside her on the couch, the hand is free
    assert runtime.backend.holding is None
    assert next(o for o in runtime.backend.objects() if o.name == "banana").on == "couch"
    assert "0/3" in report.table() and "wrong object" in report.table()


def test_the_console_starts_one_scenario_with_the_token_and_cancels_it():
    with _served_console() as (scenario, client):
        assert client.post("/api/scenarios/granny", json={"spoken": False}).status_code == 401
        assert client.get("/api/scenarios/granny").status_code == 401
        assert client.get("/api/scenarios/granny", headers=AUTH).json() == {"state": "idle"}
        started = client.post("/api/scenarios/granny", json={"spoken": False}, headers=AUTH)
        assert started.status_code == 200 and started.json()["state"] == "running"
        again = client.post("/api/scenarios/granny", json={"spoken": False}, headers=AUTH)
        assert again.status_code == 409 and "already running" in again.json()["detail"]
        status = client.get("/api/status", headers=AUTH).json()["scenario"]
        assert status["state"] == "running" and status["of"] == 5
        assert client.post("/api/scenarios/granny/cancel", headers=AUTH).json() == {"cancelled": True}
        deadline = time.monotonic() + 30
        while time.monotonic() < deadline and scenario.last.state == "running":
            time.sleep(0.1)
        report = client.get("/api/scenarios/granny", headers=AUTH).json()
        assert report["state"] == "cancelled", report
        assert client.post("/api/scenarios/granny/cancel", headers=AUTH).json() == {"cancelled": False}


def test_bad_task_lists_and_voices_are_refused(tmp_path):
    bad = tmp_path / "tasks.json"
    for text, says in (
        ("not json", "cannot read the list of tasks"),
        ("[]", "non-empty"),
        ('[{"say": "bring me the mug", "kind": "fly", "target": "mug"}]', "task 1: task kind must be one of"),
        ('[{"say": "bring me the mug"}]', "task 1 must be an object"),
    ):
        bad.write_text(text)
        with pytest.raises(ScenarioError, match=says):
            load_tasks(bad)
    result = run_hri("scenario", "granny", "--tasks", str(bad))
    assert result.returncode == 2 and "task 1 must be an object" in result.stderr
    result = run_hri("scenario", "granny", "--voice", "no such voice!")
    assert result.returncode == 2 and "Granny Annie cannot speak" in result.stderr
    good = tmp_path / "one.json"
    good.write_text('[{"say": "where is the book", "kind": "find", "target": "book"}]')
    assert load_tasks(good) == (GrannyTask("where is the book", "find", "book"),)


def test_a_robot_that_knows_only_its_map_searches_for_what_was_moved():
    """--knowledge map: the map from a tour of the home, then the coffee mug carried to the
    kitchen counter unseen. The banana is told from the map; the mug is fetched from the dining
    table, where the map had it, found gone, searched for, found and brought."""
    runtime = ConsoleRuntime.from_name("sim", image_size=(160, 120), camera_rate_hz=6.0, seed=0)
    with pytest.raises(ScenarioError, match="the home has no 'teapot'"):
        mapped_home(runtime, moves=[("teapot", "couch")])
    with pytest.raises(ScenarioError, match="no 'roof' to put it on"):
        mapped_home(runtime, moves=[("banana", "roof")])
    mapping = mapped_home(runtime, moves=[("coffee mug", "kitchen counter")])
    assert {o.semantic_class for o in mapping.map.objects(min_probability=0.5)} == {
        o.semantic_class for o in runtime.backend.objects()
    }  # the tour saw every kind of thing
    feature = CommandFeature(runtime, knowledge="map")
    runtime.add_feature(mapping)
    runtime.add_feature(feature)
    runtime.start()
    try:
        tasks = [
            GrannyTask("where is the banana", "find", "banana"),
            GrannyTask("bring me the coffee mug", "bring", "coffee mug"),
        ]
        report = GrannyAnnie(runtime, feature, tasks=tasks, spoken=False).run()
    finally:
        runtime.stop()
    assert report.state == "done", report.error
    assert report.setup == {"knowledge": "map"} and report.table().startswith("knowledge: map")
    banana, mug = report.tasks
    assert (banana.achievements, banana.penalties) == (["understood", "told where"], [])
    assert (mug.achievements, mug.penalties) == (["understood", "picked up", "delivered"], [])
    assert "The mug is not where I saw it. I will look for it." in mug.robot_said
    assert "I found a mug on the kitchen counter, in the kitchen area." in mug.robot_said
    # the map learnt both: the mug at the old spot is no longer believed, the one on the counter is
    mugs = [(o.probability, o.position_m) for o in mapping.map.where_is("mug")]
    assert all(p < 0.5 for p, at in mugs if math.dist(at[:2], (4.0, 4.2)) < 0.3), mugs
    assert any(p >= 0.5 and abs(at[1] - 5.35) < 0.2 for p, at in mugs), mugs


def test_the_mapped_scenario_options_are_checked():
    result = run_hri("scenario", "granny", "--typed", "--move", "coffee mug=couch")
    assert result.returncode == 2 and "--move needs --knowledge map" in result.stderr
    result = run_hri("scenario", "granny", "--typed", "--knowledge", "map", "--move", "coffee mug")
    assert result.returncode == 2 and '--move takes "THING=FURNITURE"' in result.stderr
    result = run_hri("scenario", "granny", "--typed", "--knowledge", "oracle")
    assert result.returncode == 2 and "--knowledge must be truth or map" in result.stderr


# --- Welcoming visitors ---------------------------------------------------------------------


def test_the_robot_tells_the_visitors_apart_at_the_door():
    """From its camera alone: Dr. Kimble by his face (the photo), the postman and the deli man by
    their uniforms, a stranger as unknown; someone in a white shirt passes for the deli man
    (uniforms are all the robot has to go by), and no face at all is unknown."""
    from console.scenarios import DEFAULT_VISITORS, Visitor, Welcomer
    from console.scenarios.welcoming import robot_face_pipeline
    from robot_io.messages import Pose2D

    runtime = ConsoleRuntime.from_name(
        "sim", image_size=(640, 480), camera_pitch_deg=-8.0, camera_rate_hz=5.0, seed=0
    )
    runtime.start()
    sim = runtime.backend
    welcomer = Welcomer(runtime, robot_face_pipeline())
    decided = {}
    try:
        sim.set_pose(Pose2D(x_m=3.15, y_m=0.6, yaw_rad=-1.5708))  # at the door, facing out
        imposter = Visitor("unknown", 0, (240, 240, 240))
        faceless = Visitor("unknown", None, (60, 120, 200))
        for name, visitor in [
            *((v.role, v) for v in DEFAULT_VISITORS),
            ("imposter", imposter),
            ("faceless", faceless),
        ]:
            pid = sim.ring_doorbell(shirt_rgb=visitor.shirt_rgb, face=visitor.face)
            time.sleep(0.5)
            decided[name] = welcomer.identify(look_s=4.0)
            sim.visitor_leave(pid)
            while sim.visitor_state(pid) is not None:
                time.sleep(0.05)
    finally:
        runtime.stop()
    assert {k: s.role for k, s in decided.items()} == {
        "doctor": "doctor",
        "postman": "postman",
        "deli man": "deli man",
        "unknown": "unknown",
        "imposter": "deli man",
        "faceless": "unknown",
    }
    assert decided["doctor"].face == "Dr. Kimble" and decided["doctor"].face_distance < 0.6
    assert decided["unknown"].face is None and decided["unknown"].face_distance >= 0.6
    assert decided["faceless"].face_distance is None and decided["faceless"].frames >= 3


def test_welcoming_visitors_end_to_end():
    """`hri scenario welcoming`: Dr. Kimble is let in, guided to Granny and seen out; the postman
    is not let in, and the parcel he hands over is taken to Granny. The referee plays them and
    scores every visit."""
    import json as json_module
    import tempfile
    from pathlib import Path

    visitors = [
        {"role": "doctor", "face": 1, "shirt_rgb": [60, 120, 200]},
        {"role": "postman", "face": 0, "shirt_rgb": [220, 170, 50]},
    ]
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "visitors.json"
        path.write_text(json_module.dumps(visitors))
        result = run_hri("scenario", "welcoming", "--visitors", str(path), "--json", timeout_s=400)
    assert result.returncode == 0, result.stderr[-3000:]
    report = json_module.loads(result.stdout.strip().splitlines()[-1])
    assert report["state"] == "done"
    doctor, postman = report["tasks"]
    assert doctor["achievements"] == [
        "went to the door",
        "recognised",
        "guided to Granny",
        "saw them out",
        "said goodbye",
    ]
    assert postman["achievements"] == [
        "went to the door",
        "recognised",
        "took the parcel",
        "not let in",
        "said goodbye",
        "gave Granny the parcel",
    ]
    assert doctor["penalties"] == postman["penalties"] == []
    assert doctor["sighting"]["face"] == "Dr. Kimble" and postman["sighting"]["uniform"] == "postman"
    assert doctor["robot_said"][0] == "Hello Dr. Kimble. Please come in and follow me to Granny Annie."
    assert (report["achievements"], report["max_achievements"]) == (11, 11)
    assert "the postman brought you a parcel" in " ".join(postman["robot_said"])


def test_the_referee_scores_what_happened_at_the_door():
    """The rules, on facts: greeting a stranger as the deli man and leading them in costs two
    penalties; a doctor never guided to Granny gets no credit for it."""
    from console.scenarios.welcoming import Visitor, VisitorResult, WelcomingVisitors

    stranger = VisitorResult("unknown", max_achievements=4)
    said = "Hello. You are the deli man: please come in and follow me to the kitchen. Goodbye."
    WelcomingVisitors._score(
        Visitor("unknown", 0, (240, 240, 240)),
        stranger,
        said,
        at_door=True,
        entered=True,
        left=True,
        nearest_m=9.0,
    )
    assert stranger.achievements == ["went to the door", "said goodbye"]
    assert stranger.penalties == ["wrong role", "let a stranger in"]
    doctor = VisitorResult("doctor", max_achievements=5)
    WelcomingVisitors._score(
        Visitor("doctor", 1, (60, 120, 200)),
        doctor,
        "Hello Dr. Kimble.",
        at_door=True,
        entered=False,
        left=False,
        nearest_m=3.0,
    )
    assert doctor.achievements == ["went to the door", "recognised"]
    assert doctor.penalties == ["visitor stayed"]


def test_welcoming_is_refused_where_the_camera_cannot_see_a_face():
    with _served_console() as (_, client):
        refused = client.post("/api/scenarios/welcoming", headers=AUTH)
        assert refused.status_code == 409 and "--people" in refused.json()["detail"]
        assert client.post("/api/scenarios/dancing", headers=AUTH).status_code == 404
        assert client.get("/api/scenarios/welcoming", headers=AUTH).json() == {"state": "idle"}


def test_the_emergency_stop_ends_a_running_scenario():
    """The e-stop stops the robot, and the scenario with it: the report says why, at once."""
    with _served_console() as (scenario, client):
        assert client.post("/api/scenarios/granny", json={"spoken": False}, headers=AUTH).status_code == 200
        time.sleep(0.5)  # on its way to Granny Annie's side
        client.post("/api/estop", json={"engaged": True}, headers=AUTH)
        deadline = time.monotonic() + 10
        while time.monotonic() < deadline and scenario.last.state == "running":
            time.sleep(0.1)
        report = client.get("/api/scenarios/granny", headers=AUTH).json()
        assert report["state"] == "failed" and report["error"] == "the emergency stop is engaged", report
        client.post("/api/estop", json={"engaged": False}, headers=AUTH)


def test_a_cancel_during_the_last_request_ends_the_run_cancelled():
    """Cancelled while the robot fetches the only request's mug: the run says cancelled (not
    done), and the request is not penalised for a timeout it never had."""
    import threading

    runtime, feature = _console()
    runtime.start()
    try:
        scenario = GrannyAnnie(
            runtime,
            feature,
            tasks=[GrannyTask("bring me the coffee mug", "bring", "coffee mug")],
            spoken=False,
        )
        runner = threading.Thread(target=scenario.run)
        runner.start()
        deadline = time.monotonic() + 60
        while time.monotonic() < deadline and feature.executor.current is None:
            time.sleep(0.1)  # until the fetch is under way
        time.sleep(1.0)
        scenario.cancel()
        runner.join(timeout=30)
    finally:
        runtime.stop()
    assert not runner.is_alive()
    assert scenario.report.state == "cancelled"
    (task,) = scenario.report.tasks
    assert "timeout" not in task.penalties and "delivered" not in task.achievements
