"""Objects known from the semantic map, and searched for where they are not: the real parser,
the real simulated home, the real map pipeline on the
simulator's ground-truth boxes, and the real gate. A search that finds a moved thing and brings
it is tested with Granny Annie (tests/console/test_scenarios.py)."""

import math
import time
from collections.abc import Iterator
from contextlib import contextmanager

import pytest
from fastapi.testclient import TestClient

import console.executor as executor_module
from console.api import create_api
from console.app import ConsoleOptions
from console.command_feature import CommandFeature
from console.map_feature import MapFeature
from console.runtime import ConsoleRuntime
from console.world_model import MAP_OBJECT, ConsoleWorldModel
from perception.objects.detectors import GroundTruthBoxes
from perception.objects.labels import SemanticTable
from perception.objects.segmentation import DetectorBoxes
from perception.semantic_map import MapPipeline, SearchPolicy, SemanticMap
from perception.semantic_map.sim_eval import move_objects
from robot_io.messages import Pose2D

TOKEN = "search-test-token-0123456789abcdef"
AUTH = {"Authorization": f"Bearer {TOKEN}"}
AT_TABLE = Pose2D(x_m=4.3, y_m=3.4, yaw_rad=math.pi / 2)  # the dining table's place, facing it
DINING = Pose2D(x_m=3.0, y_m=3.5, yaw_rad=0.0)
OLD_MUG_M = (4.0, 4.2)  # the coffee mug on the dining table


@pytest.fixture(scope="module")
def parser():
    from dialogue.nlu.parser import FrameParser

    return FrameParser.load()


@contextmanager
def console(parser, *, move_mug_to: str | None = None, knowledge: str = "auto") -> Iterator[tuple]:
    """A console whose map saw the dining table (the mug and the mustard bottle) from its place
    before it started, and nothing else; then, unseen by the robot, the mug was carried to
    `move_mug_to`. The robot starts in the dining area."""
    runtime = ConsoleRuntime.from_name("sim", image_size=(160, 120), camera_rate_hz=6.0, seed=3)
    sim = runtime.backend
    pipeline = MapPipeline(DetectorBoxes(GroundTruthBoxes(), SemanticTable.load()), SemanticMap())
    sim.set_pose(AT_TABLE)
    for _ in range(5):  # before the sim's own thread runs: stepped here
        sim.step(0.2)
        pipeline.process(sim.render_rgbd())
    assert {o.semantic_class for o in pipeline.map.objects(min_probability=0.5)} == {"mug", "mustard bottle"}
    if move_mug_to is not None:
        assert move_objects(sim, [("coffee mug", move_mug_to)]) == ["coffee mug"]
    sim.set_pose(DINING)
    mapping = MapFeature(pipeline, rate_hz=4.0, method="detector")
    feature = CommandFeature(runtime, parser=parser, knowledge=knowledge)  # type: ignore[arg-type]
    runtime.add_feature(mapping)
    runtime.add_feature(feature)
    runtime.start()
    try:
        with TestClient(create_api(runtime, token=TOKEN)) as client:
            yield runtime, feature, client, pipeline.map
    finally:
        runtime.set_estop(False)
        runtime.stop()


def command(client, text):
    response = client.post("/api/command", json={"text": text}, headers=AUTH)
    assert response.status_code == 200, response.text
    return response.json()


def said(runtime) -> list[str]:
    return [text for _, text in runtime.backend.spoken]


def mugs(semantic_map: SemanticMap, near: tuple[float, float]) -> list[float]:
    """The probabilities of the map's mugs within 0.3 m of `near`."""
    return [o.probability for o in semantic_map.where_is("mug") if math.dist(o.position_m[:2], near) < 0.3]


def test_the_robot_knows_what_its_map_has_seen_and_only_that(parser) -> None:
    with console(parser, move_mug_to="kitchen counter") as (_, feature, client, _):
        assert client.get("/api/status", headers=AUTH).json()["dialogue"]["knowledge"] == "map"
        objects = [e for e in feature.world.entities() if e.id.startswith("object:")]
        assert sorted(e.type for e in objects) == ["mug", "mustard bottle"]
        assert all(e.id.startswith(MAP_OBJECT) for e in objects)
        # where the map saw it, though it was moved since: the robot has not looked again
        body = command(client, "where is the mug?")
        assert body["actions"][-1]["text"] == "The mug is on the dining table, in the dining area."
        # by a name the recogniser files under its class, too
        body = command(client, "where is the coffee mug?")
        assert body["actions"][-1]["text"].endswith("is on the dining table, in the dining area."), body
        # the banana, on the kitchen counter in the simulator's truth, is not known
        body = command(client, "where is the banana?")
        assert "kitchen" not in body["reply"] and "do not know where the banana" in body["reply"]
        # what the map has none of yet is looked for, and the mug is fetched from where the map has it
        (bring,) = feature.executor.plan_all(list(parser.parse("bring me the banana").frames))
        assert [step.description for step in bring.steps][:1] == ["look for the banana"]
        assert bring.steps[0].search is not None and bring.steps[0].search.pick
        plan = feature.executor.plan_all(list(parser.parse("pick up the mug").frames))[0]
        pick = plan.steps[-1]
        assert pick.command.target == "mug" and pick.search is not None
        assert math.dist(pick.search.tried_m, OLD_MUG_M) < 0.1
    with console(parser, knowledge="truth") as (_, feature, client, _):  # the simulator's truth
        assert feature.status()["knowledge"] == "truth"
        body = command(client, "where is the banana?")
        assert body["actions"][-1]["text"] == "The banana is on the kitchen counter, in the kitchen area."


def test_find_looks_for_what_the_map_has_not_seen(parser) -> None:
    """ "find the banana" and the map has none: the robot looks, finds it on the kitchen
    counter, goes to it and says so, picking nothing up; the map then has it."""
    with console(parser) as (runtime, feature, client, semantic_map):
        body = command(client, "find the banana")
        assert body["reply"] == "I will look for the banana."
        assert feature.executor.wait(90)
        assert feature.executor.last_result == "done"
        assert said(runtime)[-2:] == [
            "I have not seen a banana yet. I will look for one.",
            "I found a banana on the kitchen counter, in the kitchen area.",
        ]
        assert runtime.backend.holding is None
        assert [o.semantic_class for o in semantic_map.where_is("banana") if o.probability >= 0.5] == [
            "banana"
        ]
        body = command(client, "where is the banana?")
        assert body["actions"][-1]["text"] == "The banana is on the kitchen counter, in the kitchen area."


def test_a_search_that_finds_nothing_says_so(parser, monkeypatch: pytest.MonkeyPatch) -> None:
    """One standing place looked from (the first the policy gives, by the kitchen), and the mug
    is on the coffee table, out of view from there: the robot says it could not find one,
    holding nothing."""
    monkeypatch.setattr(executor_module, "SEARCH_POLICY", SearchPolicy(max_viewpoints=1))
    with console(parser, move_mug_to="coffee table") as (runtime, feature, client, semantic_map):
        command(client, "pick up the mug")
        assert feature.executor.wait(60)
        assert feature.executor.last_result == "no mug found"
        assert said(runtime)[-1] == "Sorry, I could not find a mug."
        assert runtime.backend.holding is None
        assert all(p < 0.5 for p in mugs(semantic_map, OLD_MUG_M))


def test_the_emergency_stop_ends_a_search(parser) -> None:
    with console(parser, move_mug_to="coffee table") as (runtime, feature, client, _):
        command(client, "pick up the mug")
        deadline = time.monotonic() + 30
        while time.monotonic() < deadline and "I will look for it" not in " ".join(said(runtime)):
            time.sleep(0.05)
        time.sleep(0.5)  # on its way to the first place to look from
        runtime.set_estop(True)
        assert feature.executor.wait(3)
        assert feature.executor.last_result == "aborted: emergency stop"
        pose = runtime.backend.pose
        time.sleep(0.5)
        assert math.dist((pose.x_m, pose.y_m), (runtime.backend.pose.x_m, runtime.backend.pose.y_m)) < 0.01


def test_knowledge_is_checked() -> None:
    from robot_io.sim import SimBackend

    with pytest.raises(ValueError, match="knowledge must be one of auto, truth, map"):
        ConsoleWorldModel(SimBackend(realtime=False), knowledge="oracle")  # type: ignore[arg-type]
    with pytest.raises(ValueError, match="--knowledge must be auto, truth or map"):
        ConsoleOptions(knowledge="oracle")  # type: ignore[arg-type]
    with pytest.raises(ValueError, match="--knowledge map needs a semantic map: add --map"):
        ConsoleOptions(knowledge="map")
    assert ConsoleOptions(knowledge="map", map_method="detector").knowledge == "map"
    world = ConsoleWorldModel(SimBackend(realtime=False))
    assert world.objects_from == "truth"  # no map: the truth, as before
    assert "coffee mug" in {n for e in world.entities() for n in e.lexical_references}


def test_of_two_mugs_the_map_cannot_tell_apart_the_likelier_is_fetched(parser) -> None:
    """The map has seen a mug at two spots: "pick up the mug" goes for the more probable one
    (searching on from there), not asking "which mug: the mug or the mug?"; "where is the mug"
    answers with that one, and, asked long after the map saw it, says when it saw it there."""
    from console.executor import TaskExecutor
    from tests.perception.semantic_map.test_lifelong import confirmed, frame, hyp

    semantic_map = SemanticMap()
    confirmed(semantic_map, "mug", 2.0)
    likelier = confirmed(semantic_map, "mug", 3.5)
    semantic_map.update(frame(1.0, depth_m=None), [hyp("mug", 3.5)])  # seen once more
    runtime = ConsoleRuntime.from_name("sim", image_size=(32, 24), seed=3)
    world = ConsoleWorldModel(runtime.backend, semantic_map=lambda: semantic_map, knowledge="map")
    (plan,) = TaskExecutor(runtime, world).plan_all(list(parser.parse("pick up the mug").frames))
    assert plan.problem is None, plan.problem
    pick = plan.steps[-1]
    assert pick.command.target == "mug" and pick.search is not None
    assert math.dist(pick.search.tried_m, semantic_map.get(likelier).position_m[:2]) < 1e-9
    # asked where it is five minutes after the map last saw it: said as seen then, not as there
    semantic_map.update(frame(301.0, depth_m=None), [])
    (where,) = TaskExecutor(runtime, world).plan_all(list(parser.parse("where is the mug").frames))
    assert where.answer is not None and where.answer.startswith("I last saw the mug "), where.answer
    assert where.answer.endswith(", five minutes ago."), where.answer


def test_how_long_ago_is_said() -> None:
    from console.executor import _ago

    assert [_ago(s) for s in (30, 60, 150, 3600, 7300, 90000, 3 * 86400)] == [
        "just now", "a minute ago", "two minutes ago", "an hour ago", "two hours ago", "a day ago", "three days ago",
    ]  # fmt: skip
