"""Recordings open in Foxglove: read with the readers Foxglove itself uses (@mcap/core,
@mcap/support, @foxglove/rosmsg2-serialization; tools/foxglove-check), every message decodes
with its embedded schema, and a recording cut short still streams up to the damage."""

import json
import os
import shutil
import subprocess
import time
from pathlib import Path

import pytest

from robot_io.messages import RgbdFrame, Say, VelocityCommand
from robot_io.recording import McapConfig, recording_backend
from robot_io.recording.perception import MapObjectRecord, PerceptionSnapshot, PersonRecord
from robot_io.sim import SimBackend
from tests.support import HRI, free_port

ROOT = Path(__file__).resolve().parents[2]
CHECK = ROOT / "tools" / "foxglove-check"

pytestmark = pytest.mark.skipif(
    shutil.which("node") is None or not (CHECK / "node_modules").is_dir(),
    reason="needs Node.js and `npm ci` in tools/foxglove-check (scripts/setup.sh does both)",
)


def foxglove(path: Path, *, stream: bool = False) -> dict:
    args = ["node", str(CHECK / "check.mjs"), str(path)] + (["--stream"] if stream else [])
    done = subprocess.run(args, capture_output=True, text=True, timeout=120)
    assert done.returncode == 0, done.stderr
    return json.loads(done.stdout)


SNAPSHOT = PerceptionSnapshot(
    stamp_s=1_800_000_000.5,
    scene_label="kitchen",
    scene_probabilities={"kitchen": 0.7, "dining": 0.2, "living room": 0.1},
    scene_model="sim_home",
    objects=(
        MapObjectRecord(3, "coffee mug", 0.8, (1.0, 2.0, 0.9), (0.1, 0.1, 0.12)),
        MapObjectRecord(7, "book", 0.35, (4.0, 1.0, 0.5), (0.2, 0.15, 0.04)),
    ),
    people=(PersonRecord(12, "Annie", (2.5, 3.0), (0.1, -0.2), 0.9),),
)


def _record(path: Path, *, steps: int = 20) -> list[RgbdFrame]:
    sim = SimBackend(image_size=(40, 30), camera_rate_hz=10.0, laser_rate_hz=10.0, realtime=False)
    backend = recording_backend(sim, mcap_path=path, mcap_config=McapConfig(chunk_size_bytes=8 * 1024))
    seen = sim.subscribe(kinds=(RgbdFrame,), maxsize=1000)
    backend.connect()
    backend.send(Say(text="hello"))
    for _ in range(steps):
        sim.step(0.05)
        backend.send(VelocityCommand(linear_mps=0.1, angular_radps=0.2))
    backend.record_snapshot(SNAPSHOT)
    time.sleep(0.2)
    backend.disconnect()
    frames = []
    while (frame := seen.get(timeout_s=0)) is not None:
        frames.append(frame)
    return frames


def test_every_message_decodes_with_foxglove_readers(tmp_path):
    path = tmp_path / "session.mcap"
    frames = _record(path)
    report = foxglove(path)
    assert report["errors"] == []
    assert report["profile"] == "ros2" and report["compression"] == ["zstd"] and report["chunks"] > 1
    channels = report["channels"]
    for topic, entry in channels.items():
        assert entry["decoded"] == entry["messages"] > 0, topic
    expected = {
        "/camera/color/image_raw": ("sensor_msgs/msg/Image", "ros2msg", "cdr"),
        "/camera/depth/image_raw": ("sensor_msgs/msg/Image", "ros2msg", "cdr"),
        "/camera/color/camera_info": ("sensor_msgs/msg/CameraInfo", "ros2msg", "cdr"),
        "/scan": ("sensor_msgs/msg/LaserScan", "ros2msg", "cdr"),
        "/odom": ("nav_msgs/msg/Odometry", "ros2msg", "cdr"),
        "/tf": ("tf2_msgs/msg/TFMessage", "ros2msg", "cdr"),
        "/cmd_vel": ("geometry_msgs/msg/Twist", "ros2msg", "cdr"),
        "/hri/markers": ("visualization_msgs/msg/MarkerArray", "ros2msg", "cdr"),
        "/hri/scene": ("hri.SceneEstimate", "jsonschema", "json"),
        "/hri/map/objects": ("hri.MapObjects", "jsonschema", "json"),
        "/hri/people": ("hri.PeopleTracks", "jsonschema", "json"),
    }
    for topic, (schema, schema_encoding, message_encoding) in expected.items():
        entry = channels[topic]
        assert (entry["schema"], entry["schemaEncoding"], entry["messageEncoding"]) == (
            schema,
            schema_encoding,
            message_encoding,
        ), topic

    color = channels["/camera/color/image_raw"]
    assert color["messages"] == len(frames)
    first = color["first"]
    assert (first["width"], first["height"], first["encoding"]) == (40, 30, "rgb8")
    assert first["data"] == {"$bytes": 40 * 30 * 3} and first["header"]["frame_id"] == frames[0].frame_id
    depth = channels["/camera/depth/image_raw"]["first"]
    assert depth["encoding"] == "32FC1" and depth["data"] == {"$bytes": 40 * 30 * 4}
    assert channels["/cmd_vel"]["last"]["linear"]["x"] == pytest.approx(0.1)

    markers = channels["/hri/markers"]["last"]["markers"]
    assert markers[0]["action"] == 3  # DELETEALL: stale objects never linger in the viewer
    texts = sorted(m["text"] for m in markers if m["text"])
    assert texts == ["#12 Annie", "book 0.35", "coffee mug 0.80"]
    mug = next(m for m in markers if m["ns"] == "map/objects" and m["id"] == 3)
    assert (mug["type"], mug["pose"]["position"], mug["header"]["frame_id"]) == (
        1,
        {"x": 1.0, "y": 2.0, "z": 0.9},
        "world",
    )
    assert channels["/hri/map/objects"]["last"] == SNAPSHOT.objects_json()
    assert channels["/hri/people"]["last"] == SNAPSHOT.people_json()
    assert channels["/hri/scene"]["last"]["label"] == "kitchen"


def test_recording_cut_short_streams_up_to_the_damage(tmp_path):
    path = tmp_path / "session.mcap"
    _record(path, steps=30)
    whole = foxglove(path)
    data = path.read_bytes()
    cut = tmp_path / "cut.mcap"
    cut.write_bytes(data[: len(data) * 2 // 3])  # what a crash mid-chunk leaves

    report = foxglove(cut, stream=True)
    assert report["errors"] == [] and report["complete"] is False
    decoded = sum(c["decoded"] for c in report["channels"].values())
    total = sum(c["messages"] for c in whole["channels"].values())
    assert 0.3 * total < decoded < total  # everything before the cut, nothing invented


def test_console_recording_carries_perception_for_foxglove_and_rerun(tmp_path):
    """`hri run --record --rerun --map detector`: scene, map objects and people reach both files."""
    mcap_path, rrd_path = tmp_path / "run.mcap", tmp_path / "run.rrd"
    done = subprocess.run(
        [HRI, "run", "--headless", "--duration-s", "5", "--record", str(mcap_path), "--rerun", str(rrd_path),
         "--map", "detector", "--port", str(free_port())],
        capture_output=True, text=True, timeout=150, env={**os.environ, "HRI_DATA_DIR": str(tmp_path)},
    )  # fmt: skip
    assert done.returncode == 0, done.stderr[-2000:]
    report = foxglove(mcap_path)
    assert report["errors"] == []
    channels = report["channels"]
    for topic in ("/hri/scene", "/hri/map/objects", "/hri/people", "/hri/markers"):
        assert channels[topic]["decoded"] >= 1, topic
    assert set(channels["/hri/scene"]["last"]["probabilities"]) == {"dining", "kitchen", "living room"}

    from rerun.chunk import RrdReader

    paths = {str(chunk.entity_path) for chunk in RrdReader(rrd_path).stream()}
    assert {"/world/points", "/world/map/objects", "/world/people", "/scene/estimate"} <= paths
    assert any(p.startswith("/scene/probabilities/") for p in paths)
