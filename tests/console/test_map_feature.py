"""The semantic-map console feature: frames in, API out, viser markers and panel, opt-in."""

import math
from pathlib import Path

import pytest
from fastapi import FastAPI, HTTPException
from fastapi.testclient import TestClient

from console.map_feature import MapFeature, map_features
from perception.objects.detectors import GroundTruthBoxes
from perception.objects.labels import SemanticTable
from perception.objects.segmentation import DetectorBoxes
from perception.semantic_map import MapPipeline, MapStore, SemanticMap
from robot_io.messages import Pose2D
from tests.support import free_port


@pytest.fixture
def feature(tmp_path: Path) -> MapFeature:
    from robot_io.sim import SimBackend

    sim = SimBackend(realtime=False)
    sim.set_pose(Pose2D(x_m=4.3, y_m=3.4, yaw_rad=math.pi / 2))
    pipe = MapPipeline(
        DetectorBoxes(GroundTruthBoxes(), SemanticTable.load()),
        SemanticMap(store=MapStore(tmp_path / "m.sqlite")),
    )
    f = MapFeature(pipe, rate_hz=1000.0, method="detector")
    for _ in range(4):
        sim.step(0.1)
        f.process(sim.render_rgbd())
    return f


def _no_token() -> None:
    return None


def test_api_serves_the_map(feature: MapFeature) -> None:
    app = FastAPI()
    app.include_router(feature.router(_no_token))
    client = TestClient(app)
    objs = client.get("/api/map/objects").json()["objects"]
    assert {o["class"] for o in objs} == {"mug", "mustard bottle"}
    for o in objs:
        assert set(o) >= {"class", "position", "extent", "probability", "last_seen_s"}
        assert 0 < o["probability"] <= 1 and len(o["position"]) == 3
    where = client.get("/api/map/where", params={"cls": "mug"}).json()
    assert where["locations"][0]["semantic_class"] == "mug"
    oid = objs[0]["id"]
    hist = client.get(f"/api/map/objects/{oid}/history").json()["history"]
    assert hist[0]["event"] == "created"
    assert client.get("/api/map/objects/999/history").status_code == 404
    assert feature.status()["objects"] == 2 and feature.status()["frames"] == 4
    assert {e.type for e in feature.entities()} == {"mug", "mustard bottle"}
    assert client.post("/api/map/clear").json()["objects"] == 0


def test_viser_markers_and_panel(feature: MapFeature) -> None:
    import viser

    server = viser.ViserServer(port=free_port(), verbose=False)
    try:
        panel = feature.panel(server)
        panel.refresh()
        assert set(panel._nodes) == {o.id for o in feature.map.objects()}
        box, _label, p = next(iter(panel._nodes.values()))
        assert box.name.startswith("/world/map/objects/") and 0 < p <= 1
        oid = next(iter(panel._nodes))
        panel.show(oid)
        assert "p =" in panel.selected.content and "created" in panel.selected.content
        assert "mug" in panel.classes.content
        feature.map.clear()
        feature.version += 1
        panel.refresh()
        assert panel._nodes == {}
    finally:
        server.stop()


def test_the_operator_corrects_an_objects_class_and_it_stays_corrected(feature: MapFeature) -> None:
    """Through the API (token) and the 3D view's controls (the object last clicked): the map
    object the ground-truth detector calls a mug becomes a cup; the detector's next frames
    raise the cup and make no new mug; the panel says what it was detected as."""
    import viser

    from robot_io.sim import SimBackend

    def require_token() -> None:
        raise HTTPException(401, "missing or wrong token")

    app = FastAPI()
    app.include_router(feature.router(require_token))
    locked = TestClient(app)
    mug = next(o for o in feature.map.objects() if o.semantic_class == "mug")
    assert locked.post(f"/api/map/objects/{mug.id}/class", json={"class": "cup"}).status_code == 401
    open_app = FastAPI()
    open_app.include_router(feature.router(_no_token))
    client = TestClient(open_app)
    assert client.post("/api/map/objects/999/class", json={"class": "cup"}).status_code == 404
    bad = client.post(f"/api/map/objects/{mug.id}/class", json={"class": "cup; DROP"})
    assert bad.status_code == 422 and "a class is 1-40 letters" in bad.text
    body = client.post(f"/api/map/objects/{mug.id}/class", json={"class": "Coffee Cup"}).json()
    assert (body["class"], body["detected_as"]) == ("coffee cup", "mug")

    server = viser.ViserServer(port=free_port(), verbose=False)
    try:
        panel, controls = feature.panel(server), feature.controls(server.gui)
        controls.apply()
        assert "click an object" in controls.state.content
        panel.show(mug.id)  # what a click on its box does
        assert "detected as mug" in panel.selected.content
        controls.cls.value = "cup"
        controls.apply()
        assert controls.state.content == f"#{mug.id} is a **cup** (detected as mug)"
    finally:
        server.stop()
    sim = SimBackend(realtime=False)
    sim.set_pose(Pose2D(x_m=4.3, y_m=3.4, yaw_rad=math.pi / 2))
    seen = feature.map.get(mug.id).n_seen
    for _ in range(4):
        sim.step(0.1)
        feature.process(sim.render_rgbd())
    assert {o.semantic_class for o in feature.map.objects()} == {"cup", "mustard bottle"}
    assert feature.map.get(mug.id).n_seen > seen
    assert {e.type for e in feature.entities()} == {"cup", "mustard bottle"}  # "where is the cup"


def test_opt_in_and_bad_models(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    class Options:
        data_dir = tmp_path

    monkeypatch.delenv("HRI_MAP", raising=False)
    assert map_features(None, Options()) == []
    monkeypatch.setenv("HRI_MAP", "detector")
    monkeypatch.setenv("HRI_MAP_DETECTOR", "ground-truth")
    (f,) = map_features(None, Options())
    assert isinstance(f, MapFeature) and (tmp_path / "semantic_map.sqlite").is_file()
    f.close()
    monkeypatch.setenv("HRI_MAP_BOXES", "magic")
    assert map_features(None, Options()) == []  # an unknown box mode turns the feature off
    monkeypatch.delenv("HRI_MAP_BOXES")
    monkeypatch.setenv("HRI_MAP", "rgs")
    monkeypatch.setenv("HRI_MODELS_DIR", str(tmp_path / "models"))
    (tmp_path / "models").mkdir()
    (tmp_path / "models" / "efficientnet_lite0.onnx").write_bytes(b"corrupt")
    assert map_features(None, Options()) == []  # a corrupt model turns the feature off, with a warning
