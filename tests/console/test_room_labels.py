"""Room labels: the live camera's frames kept as the room the operator names, on the real
simulated home, through the API (token), into SQLite and PNG files, exported as the dataset
`hri scene train` reads."""

import io
import json
import time
import zipfile

import numpy as np
import pytest
from fastapi.testclient import TestClient

from console import room_labels
from console.api import create_api
from console.room_labels import RoomLabelFeature, RoomLabelStore
from console.runtime import ConsoleRuntime
from perception.scene.dataset import load_dataset
from robot_io.messages import Pose2D
from tests.console.test_cli import run_hri

TOKEN = "rooms-test-token-0123456789"
AUTH = {"Authorization": f"Bearer {TOKEN}"}


@pytest.fixture
def console(tmp_path):
    runtime = ConsoleRuntime.from_name("sim", image_size=(64, 48), camera_rate_hz=10.0, seed=0)
    feature = RoomLabelFeature(tmp_path, rate_hz=5.0)
    runtime.add_feature(feature)
    runtime.start()
    try:
        with TestClient(create_api(runtime, token=TOKEN)) as client:
            yield runtime, feature, client
    finally:
        runtime.stop()


def _label(client, feature, room, frames):
    started = client.post("/api/annotations/rooms", json={"room": room}, headers=AUTH)
    assert started.status_code == 200, started.text
    deadline = time.monotonic() + 30
    while time.monotonic() < deadline and feature.status()["frames"] < frames:
        time.sleep(0.05)
    return started.json()


def test_the_operator_labels_three_rooms_and_trains_on_the_export(console, tmp_path):
    runtime, feature, client = console
    sim = runtime.backend
    assert client.post("/api/annotations/rooms", json={"room": "kitchen"}).status_code == 401
    for bad in ("   ", "x" * 60, "kitchen; DROP TABLE"):
        refused = client.post("/api/annotations/rooms", json={"room": bad}, headers=AUTH)
        assert refused.status_code == 422 and "a room is 1-48 letters" in refused.text
    assert client.get("/api/annotations/rooms/export", headers=AUTH).status_code == 409  # nothing yet

    living = sim.floor_plan.place("living room")
    sim.set_pose(Pose2D(x_m=living.x_m, y_m=living.y_m, yaw_rad=living.yaw_rad))
    assert _label(client, feature, "Living  Room", 3)["labelling"] == "living room"
    kitchen = sim.floor_plan.place("kitchen")
    sim.set_pose(Pose2D(x_m=kitchen.x_m, y_m=kitchen.y_m, yaw_rad=kitchen.yaw_rad))
    time.sleep(0.3)  # the frames of the move stay out: the range ends when the next begins
    _label(client, feature, "kitchen", 3)
    dining = sim.floor_plan.place("dining")
    sim.set_pose(Pose2D(x_m=dining.x_m, y_m=dining.y_m, yaw_rad=dining.yaw_rad))
    time.sleep(0.3)
    _label(client, feature, "dining", 3)
    stopped = client.post("/api/annotations/rooms", json={"room": None}, headers=AUTH).json()
    assert stopped["labelling"] is None
    count = stopped["count"]
    time.sleep(0.5)
    assert feature.store.count() == count  # nothing is kept after Stop
    status = client.get("/api/status").json()["room_labels"]
    assert status["by_room"].keys() == {"dining", "kitchen", "living room"} and status["count"] == count

    listed = client.get("/api/annotations/rooms", headers=AUTH).json()
    assert [(r["room"], r["frames"] >= 3) for r in listed["sequences"]] == [
        ("living room", True),
        ("kitchen", True),
        ("dining", True),
    ]
    assert sum(r["frames"] for r in listed["sequences"]) == count

    # the download is the dataset: labels.csv, intrinsics.json, colour and 16-bit depth PNGs
    download = client.get("/api/annotations/rooms/export", headers=AUTH)
    assert download.status_code == 200 and download.headers["content-type"] == "application/zip"
    zipfile.ZipFile(io.BytesIO(download.content)).extractall(tmp_path / "unzipped")
    dataset = load_dataset(tmp_path / "unzipped" / "room-labels")
    assert dataset.classes == ("dining", "kitchen", "living room") and len(dataset) == count
    assert {s.sequence for s in dataset.samples} == {r["sequence"] for r in listed["sequences"]}
    assert dataset.intrinsics == sim.intrinsics
    import cv2

    first = dataset.samples[0]
    rgb = cv2.imread(str(first.rgb_path))
    depth = cv2.imread(str(first.depth_path), cv2.IMREAD_UNCHANGED)
    assert rgb.shape == (48, 64, 3) and depth.dtype == np.uint16 and depth.max() > 0

    # the trainer reads it back, and the model knows the rooms it was shown (a calibration
    # fold holding out a whole room once made every room come out as another: 0%)
    model = tmp_path / "rooms.npz"
    # (a handful of 64x48 frames: a global descriptor, too few local features for a dictionary)
    trained = run_hri(
        "scene", "train", "--data", str(dataset.root), "--out", str(model), "--descriptor", "rgb-cnn192"
    )
    assert trained.returncode == 0, trained.stderr[-2000:]
    scored = run_hri("scene", "eval", "--model", str(model), "--data", str(dataset.root), "--json")
    assert json.loads(scored.stdout.strip().splitlines()[-1])["accuracy"] > 0.8

    # what was acknowledged is on disk: a store opened afresh on the files has every frame
    again = RoomLabelStore(tmp_path / "annotations.sqlite", tmp_path / "room_frames")
    assert again.count() == count
    again.close()

    # a range is forgotten with its images; an unknown one is a 404
    living_range = listed["sequences"][0]["sequence"]
    deleted = client.delete(f"/api/annotations/rooms/{living_range}", headers=AUTH).json()
    assert deleted["deleted"] == listed["sequences"][0]["frames"]
    assert not (tmp_path / "room_frames" / living_range).exists()
    assert client.delete("/api/annotations/rooms/nope", headers=AUTH).status_code == 404
    assert feature.store.by_room().keys() == {"dining", "kitchen"}


def test_a_full_store_stops_labelling_and_says_why(console, monkeypatch):
    _, feature, client = console
    monkeypatch.setattr(room_labels, "MAX_FRAMES", 2)
    _label(client, feature, "dining", 2)
    deadline = time.monotonic() + 10
    while time.monotonic() < deadline and feature.status()["labelling"] is not None:
        time.sleep(0.05)
    status = feature.status()
    assert status["labelling"] is None and status["count"] == 2
    assert "holds 2 labelled frames" in status["error"]


def test_the_cli_lists_and_exports_what_the_console_labelled(console, tmp_path):
    _, feature, client = console
    _label(client, feature, "living room", 2)
    client.post("/api/annotations/rooms", json={"room": None}, headers=AUTH)
    listed = run_hri("scene", "labels", "list", "--data-dir", str(tmp_path), "--json")
    assert listed.returncode == 0, listed.stderr
    body = json.loads(listed.stdout)
    assert body["by_room"] == {"living room": feature.store.count()}
    out = tmp_path / "dataset"
    exported = run_hri("scene", "labels", "export", "--data-dir", str(tmp_path), "--out", str(out))
    assert exported.returncode == 0 and "hri scene train --data" in exported.stdout
    assert len(load_dataset(out)) == feature.store.count()
    again = run_hri("scene", "labels", "export", "--data-dir", str(tmp_path), "--out", str(out))
    assert again.returncode == 2 and "a dataset is already there" in again.stderr
    missing = run_hri("scene", "labels", "list", "--data-dir", str(tmp_path / "none"))
    assert missing.returncode == 2 and "no labels at" in missing.stderr
