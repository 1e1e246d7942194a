"""Recording: a sim session as ROS 2 messages in MCAP, read back with the mcap reader, replayed
bit for bit; a kill -9 mid-recording leaves a readable file; damage is reported and skipped."""

import os
import signal
import subprocess
import time

import numpy as np
import pytest

from robot_io.messages import Observation, RgbdFrame, Say, VelocityCommand
from robot_io.recording import McapConfig, RecordingBackend, iter_mcap, recording_backend, scan_mcap
from robot_io.replay import ReplayBackend
from robot_io.sim import SimBackend
from tests.support import HRI, free_port

EXPECTED_TYPES = {
    "/camera/color/image_raw": "sensor_msgs/msg/Image",
    "/camera/depth/image_raw": "sensor_msgs/msg/Image",
    "/camera/color/camera_info": "sensor_msgs/msg/CameraInfo",
    "/scan": "sensor_msgs/msg/LaserScan",
    "/odom": "nav_msgs/msg/Odometry",
    "/tf": "tf2_msgs/msg/TFMessage",
    "/cmd_vel": "geometry_msgs/msg/Twist",
    "/say": "std_msgs/msg/String",
}


def _record_sim(path, seconds=1.2):
    """Step a non-realtime sim, recording; returns the observations it published."""
    sim = SimBackend(
        image_size=(32, 24), camera_rate_hz=10.0, laser_rate_hz=10.0, odom_rate_hz=20.0, realtime=False
    )
    backend = recording_backend(sim, mcap_path=path, mcap_config=McapConfig(chunk_size_bytes=16 * 1024))
    assert isinstance(backend, RecordingBackend)
    seen = sim.subscribe(maxsize=10_000)
    backend.connect()
    backend.send(VelocityCommand(linear_mps=0.2, angular_radps=0.3))
    backend.send(Say(text="hello there"))
    for _ in range(int(seconds / 0.05)):
        sim.step(0.05)
        backend.send(VelocityCommand(linear_mps=0.2, angular_radps=0.3))
    time.sleep(0.2)
    backend.disconnect()
    published: list[Observation] = []
    while (obs := seen.get(timeout_s=0)) is not None:
        published.append(obs)
    return published


def test_sim_session_reads_back_with_the_mcap_reader_and_replays_bit_for_bit(tmp_path):
    from mcap.reader import make_reader
    from mcap_ros2.decoder import DecoderFactory

    path = tmp_path / "session.mcap"
    published = _record_sim(path)
    frames = [o for o in published if isinstance(o, RgbdFrame)]
    assert len(frames) >= 10

    with open(path, "rb") as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        summary = reader.get_summary()
        assert summary is not None and summary.statistics.chunk_count > 1  # chunked
        assert {c.compression for c in summary.chunk_indexes} == {"zstd"}
        schemas = {s.id: s for s in summary.schemas.values()}
        channels = {c.topic: c for c in summary.channels.values()}
        for topic, msgtype in EXPECTED_TYPES.items():
            schema = schemas[channels[topic].schema_id]
            assert (schema.name, schema.encoding, channels[topic].message_encoding) == (
                msgtype,
                "ros2msg",
                "cdr",
            )
            assert schema.data  # embedded definition
        label = schemas[channels["/hri/scene_label"].schema_id]
        assert label.encoding == "jsonschema" and channels["/hri/scene_label"].message_encoding == "json"
        colors, depths, twists, says = [], [], [], []
        for schema, channel, _msg, decoded in reader.iter_decoded_messages(topics=list(EXPECTED_TYPES)):
            assert schema is not None
            if channel.topic == "/camera/color/image_raw":
                assert decoded.encoding == "rgb8"
                colors.append(bytes(decoded.data))
            elif channel.topic == "/camera/depth/image_raw":
                assert decoded.encoding == "32FC1"
                depths.append(bytes(decoded.data))
            elif channel.topic == "/cmd_vel":
                twists.append((decoded.linear.x, decoded.angular.z))
            elif channel.topic == "/say":
                says.append(decoded.data)
    assert colors == [f.rgb.tobytes() for f in frames]
    assert depths == [f.depth_m.tobytes() for f in frames]
    assert says == ["hello there"]
    assert len(twists) >= 20 and twists[0] == pytest.approx((0.2, 0.3))

    replay = ReplayBackend(path, rate=4.0, restamp=False)
    queue = replay.subscribe(kinds=(RgbdFrame,), maxsize=1000)
    replay.connect()
    deadline = time.monotonic() + 10
    while not replay.timeline()["finished"] and time.monotonic() < deadline:
        time.sleep(0.05)
    replay.disconnect()
    replayed = []
    while (obs := queue.get(timeout_s=0)) is not None:
        replayed.append(obs)
    assert len(replayed) == len(frames)
    for a, b in zip(frames, replayed, strict=True):
        assert np.array_equal(a.rgb, b.rgb) and np.array_equal(a.depth_m, b.depth_m)
        assert a.intrinsics == b.intrinsics and a.stamp_s == pytest.approx(b.stamp_s, abs=1e-6)
        assert np.allclose(a.world_from_camera, b.world_from_camera, atol=1e-9)


def test_rerun_file_is_written(tmp_path):
    pytest.importorskip("rerun")
    sim = SimBackend(image_size=(32, 24), camera_rate_hz=10.0, realtime=False)
    backend = recording_backend(sim, rerun_path=tmp_path / "s.rrd")
    backend.connect()
    backend.send(Say(text="hello"))
    for _ in range(6):
        sim.step(0.05)
    time.sleep(0.2)
    backend.disconnect()
    data = (tmp_path / "s.rrd").read_bytes()
    assert data[:3] == b"RRF" and len(data) > 2000


def test_kill_9_mid_recording_leaves_a_readable_file(tmp_path):
    from mcap.records import Schema
    from mcap_ros2.decoder import DecoderFactory

    path = tmp_path / "crash.mcap"
    env = {**os.environ, "HRI_DATA_DIR": str(tmp_path)}
    args = [
        "run",
        "--headless",
        "--port",
        str(free_port()),
        "--width",
        "64",
        "--height",
        "48",
        "--record",
        str(path),
    ]
    proc = subprocess.Popen([HRI, *args], stdout=subprocess.PIPE, stderr=subprocess.STDOUT, env=env)
    try:
        deadline = time.monotonic() + 40
        while time.monotonic() < deadline and (not path.exists() or path.stat().st_size < 40_000):
            time.sleep(0.1)
        time.sleep(1.5)  # mid-recording: chunks are closed every second
        assert path.exists() and path.stat().st_size >= 40_000
    finally:
        proc.send_signal(signal.SIGKILL)
        proc.wait(10)
        assert proc.stdout is not None
        proc.stdout.close()
    problems: list[str] = []
    factory = DecoderFactory()
    ids: dict[str, int] = {}
    counts: dict[str, int] = {}
    for message in iter_mcap(path, problems=problems):
        schema_id = ids.setdefault(message.schema_name, len(ids) + 1)  # the factory caches by id
        schema = Schema(
            id=schema_id, name=message.schema_name, encoding=message.schema_encoding, data=message.schema_data
        )
        if message.message_encoding == "cdr":
            factory.decoder_for("cdr", schema)(message.data)  # every recovered message decodes
        counts[message.topic] = counts.get(message.topic, 0) + 1
    assert problems and str(path) in problems[0] and "byte" in problems[0]
    assert counts.get("/camera/color/image_raw", 0) >= 3 and counts.get("/odom", 0) >= 20, counts


def test_corrupt_chunk_is_reported_and_skipped(tmp_path):
    path = tmp_path / "session.mcap"
    _record_sim(path, seconds=1.0)
    good = scan_mcap(path)
    assert good.complete and good.messages > 50
    data = bytearray(path.read_bytes())
    middle = len(data) // 3
    data[middle : middle + 64] = bytes(64)  # zero a stretch inside some chunk
    bad = tmp_path / "bad.mcap"
    bad.write_bytes(bytes(data))
    damaged = scan_mcap(bad)
    assert damaged.problems and str(bad) in damaged.problems[0] and "byte" in damaged.problems[0]
    assert 0 < damaged.messages < good.messages
    truncated = tmp_path / "cut.mcap"
    truncated.write_bytes(bytes(path.read_bytes()[: len(data) // 2]))
    cut = scan_mcap(truncated)
    assert not cut.complete and "truncated" in cut.problems[0] and 0 < cut.messages < good.messages


def test_fast_image_cdr_is_byte_identical_to_rosbags():
    from robot_io import ros_msgs as rm
    from robot_io.messages import CameraIntrinsics

    rng = np.random.default_rng(0)
    frame = RgbdFrame(
        stamp_s=12.345678,
        rgb=rng.integers(0, 255, (47, 63, 3), dtype=np.uint8),
        depth_m=rng.random((47, 63)).astype(np.float32),
        intrinsics=CameraIntrinsics.from_fov(width=63, height=47, hfov_rad=1.0),
        world_from_camera=np.eye(4),
        frame_id="cam_x",
    )
    for message in rm.rgbd_messages(frame) + rm.rgbd_messages(frame, compressed=True):
        ours = rm.serialize(message.msg, message.msgtype)
        assert ours == bytes(rm.typestore().serialize_cdr(message.msg, message.msgtype)), message.topic
