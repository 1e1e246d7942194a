"""The use case Granny Annie as a scored scenario: real speech (espeak-ng), the real recogniser,
parser and executor, the simulated home's ground truth as the referee."""

import json
import time

import pytest
from fastapi.testclient import TestClient

from console.api import create_api
from console.command_feature import CommandFeature
from console.runtime import ConsoleRuntime
from console.scenarios import GrannyAnnie, GrannyTask, ScenarioError, ScenarioFeature, load_tasks
from tests.console.test_cli import run_hri

TOKEN = "scenario-test-token-0123456789"
AUTH = {"Authorization": f"Bearer {TOKEN}"}


def _console():
    runtime = ConsoleRuntime.from_name("sim", image_size=(64, 48), camera_rate_hz=2.0, seed=0)
    feature = CommandFeature(runtime)
    runtime.add_feature(feature)
    return runtime, feature


def test_the_default_script_spoken_end_to_end():
    """`hri scenario granny --json`: the five requests, said by espeak-ng and heard by
    pocketsphinx. What the home cannot do (it has no lamp) is understood but not achieved, and
    the thing it does not have (glasses) is said to be unknown, not placed somewhere."""
    result = run_hri("scenario", "granny", "--json", timeout_s=400)
    assert result.returncode == 0, result.stderr[-3000:]
    report = json.loads(result.stdout.strip().splitlines()[-1])
    assert report["state"] == "done" and report["spoken"] is True
    got = {t["say"]: (t["achievements"], t["penalties"]) for t in report["tasks"]}
    assert got == {
        "bring me the coffee mug": (["understood", "picked up", "delivered"], []),
        "where is the banana": (["understood", "told where"], []),
        "switch on the lamp": (["understood"], []),
        "where are my glasses": (["said unknown"], []),
        "bring me the water bottle": (["understood", "picked up", "delivered"], []),
    }
    assert (report["achievements"], report["max_achievements"], report["penalties"]) == (10, 11, 0)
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
            GrannyTask("turn on the tv", "device", "tv"),
            GrannyTask("bring me the banana", "bring", "coffee mug"),  # fetches the banana
        ]
        report = GrannyAnnie(runtime, feature, tasks=tasks, spoken=False).run()
    finally:
        runtime.stop()
    assert report.state == "done", report.error
    laptop, phone, tv, banana = report.tasks
    assert (laptop.achievements, laptop.penalties) == (["understood"], ["wrong place"])
    assert (phone.achievements, phone.penalties, phone.max_achievements) == (["said unknown"], [], 1)
    assert (tv.achievements, tv.penalties) == (["understood"], [])
    assert tv.reply.startswith("Sorry") and "no devices" in tv.note
    assert banana.picked_up == ["banana"]
    assert (banana.achievements, banana.penalties) == ([], ["wrong object"])
    # Granny took what she was handed: it is beside her on the couch, the hand is free
    assert runtime.backend.holding is None
    assert next(o for o in runtime.backend.objects() if o.name == "banana").on == "couch"
    assert "0/3" in report.table() and "wrong object" in report.table()


def test_the_console_starts_one_scenario_with_the_token_and_cancels_it():
    runtime, feature = _console()
    scenario = ScenarioFeature(runtime, feature)
    runtime.add_feature(scenario)
    runtime.start()
    try:
        with TestClient(create_api(runtime, token=TOKEN)) as client:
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
    finally:
        runtime.stop()


def test_bad_task_lists_and_voices_are_refused(tmp_path):
    bad = tmp_path / "tasks.json"
    for text, says in (
        ("not json", "cannot read"),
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
