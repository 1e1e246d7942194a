"""Replay: ROS 1 laser bags and RGB-D folders through the console runtime; controls; bad input."""

import time

import cv2
import numpy as np
import pytest
from fastapi.testclient import TestClient

from console.api import create_api
from console.replay_feature import ReplayFeature
from console.runtime import ConsoleRuntime
from robot_io import ros_msgs as rm
from robot_io.backend import BackendError, create_backend
from robot_io.messages import CameraIntrinsics, LaserScan, RgbdFrame
from robot_io.recording import McapWriter
from robot_io.replay import ReplayBackend, ReplayConfig, ReplayError, open_source

TOKEN = "replay-test-token-0123456789"


def _wait(cond, timeout_s=10.0):
    deadline = time.monotonic() + timeout_s
    while not cond() and time.monotonic() < deadline:
        time.sleep(0.05)
    return cond()


def test_ros1_laser_bag_through_the_console_runtime(shared_data):
    bag = shared_data / "laser" / "leg_tracker" / "positive_2.bag"
    runtime = ConsoleRuntime(create_backend("replay", source=bag, rate=4.0), backend_name="replay")
    runtime.start()
    try:
        assert _wait(lambda: runtime.state.counts()["scans"] >= 20)
        scan = runtime.state.latest_scan
        assert isinstance(scan, LaserScan) and scan.ranges_m.size > 100
        assert abs(scan.stamp_s - time.time()) < 2.0  # re-stamped to wall time
        assert runtime.backend.original_stamps["LaserScan"] < 1.5e9  # 2014, kept
        timeline = runtime.backend.timeline()
        assert timeline["kind"] == "ros1 bag" and 30 < timeline["duration_s"] < 35
        assert runtime.status()["connected"]
    finally:
        runtime.stop()


def test_open3d_rgbd_folder_through_the_console_runtime(shared_data):
    folder = shared_data / "rgbd" / "open3d_testdata" / "RGBD"
    backend = ReplayBackend(folder, rate=4.0, restamp=False)
    runtime = ConsoleRuntime(backend, backend_name="replay")
    frames = backend.subscribe(kinds=(RgbdFrame,), maxsize=10)
    runtime.start()
    try:
        assert _wait(lambda: backend.timeline()["finished"])
        assert runtime.state.counts()["frames"] == 5
    finally:
        runtime.stop()
    first = frames.get(timeout_s=0)
    assert first is not None
    assert first.intrinsics == CameraIntrinsics(fx=525.0, fy=525.0, cx=319.5, cy=239.5, width=640, height=480)
    assert first.world_from_camera[0, 3] == pytest.approx(-0.31057997014702826)  # trajectory.log, frame 0
    raw = cv2.imread(str(folder / "depth" / "00000.png"), cv2.IMREAD_UNCHANGED)
    assert np.array_equal(first.depth_m, raw.astype(np.float32) * np.float32(0.001))
    assert first.rgb.shape == (480, 640, 3) and first.rgb.mean() > 10


def test_controls_pause_step_seek_rate(shared_data):
    bag = shared_data / "laser" / "leg_tracker" / "positive_1.bag"
    backend = ReplayBackend(bag, start_paused=True)
    backend.connect()
    try:
        time.sleep(0.3)
        assert backend.published == 0 and not backend.timeline()["playing"]
        backend.step()
        assert _wait(lambda: backend.published == 1, 3)
        backend.seek(10.0)
        backend.step()
        assert _wait(lambda: backend.published == 2, 3)
        assert backend.timeline()["position_s"] == pytest.approx(10.0, abs=0.3)
        backend.set_rate(4.0)
        backend.play()
        time.sleep(1.0)
        backend.pause()
        played = backend.published - 2
        assert played >= 15  # ~4 s of a ~7.5 Hz scan stream in one wall second
        position = backend.timeline()["position_s"]
        assert 12.0 < position < 16.0
        time.sleep(0.3)
        assert backend.published - 2 == played  # paused
        with pytest.raises(ReplayError):
            backend.set_rate(8.0)
    finally:
        backend.disconnect()


def test_replay_api_needs_the_token_and_drives_the_timeline(shared_data):
    bag = shared_data / "laser" / "leg_tracker" / "positive_1.bag"
    runtime = ConsoleRuntime(ReplayBackend(bag), backend_name="replay")
    runtime.add_feature(ReplayFeature(runtime))
    runtime.start()
    try:
        with TestClient(create_api(runtime, token=TOKEN)) as client:
            assert client.post("/api/replay", json={"action": "pause"}).status_code == 401
            auth = {"Authorization": f"Bearer {TOKEN}"}
            body = client.post("/api/replay", json={"action": "pause"}, headers=auth).json()
            assert body["playing"] is False
            body = client.post("/api/replay", json={"action": "seek", "t_s": 5.0}, headers=auth).json()
            assert body["position_s"] == pytest.approx(5.0)
            assert (
                client.post("/api/replay", json={"action": "rate", "rate": 9}, headers=auth).status_code
                == 422
            )
            assert client.post("/api/replay", json={"action": "seek"}, headers=auth).status_code == 422
            status = client.get("/api/status").json()
            assert status["replay"]["duration_s"] > 10 and status["replay"]["rate"] == 1.0
    finally:
        runtime.stop()


def test_tum_folder_with_groundtruth(tmp_path):
    rng = np.random.default_rng(0)
    (tmp_path / "rgb").mkdir()
    (tmp_path / "depth").mkdir()
    rgb_lines, depth_lines, gt_lines = [], [], []
    for i in range(3):
        t = 1305031102.0 + i / 30
        color = rng.integers(0, 255, (24, 32, 3), dtype=np.uint8)
        depth = rng.integers(1000, 20000, (24, 32), dtype=np.uint16)
        cv2.imwrite(str(tmp_path / "rgb" / f"{t:.6f}.png"), color[:, :, ::-1])
        cv2.imwrite(str(tmp_path / "depth" / f"{t:.6f}.png"), depth)
        rgb_lines.append(f"{t + 0.004:.6f} rgb/{t:.6f}.png")
        depth_lines.append(f"{t:.6f} depth/{t:.6f}.png")
        gt_lines.append(f"{t:.4f} {i} 2.0 1.0 0 0 0 1")
    (tmp_path / "rgb.txt").write_text("# colour\n" + "\n".join(rgb_lines))
    (tmp_path / "depth.txt").write_text("# depth\n" + "\n".join(depth_lines))
    (tmp_path / "groundtruth.txt").write_text("# tx ty tz qx qy qz qw\n" + "\n".join(gt_lines))
    source = open_source(ReplayConfig(source=tmp_path), lambda text: None)
    items = list(source.items(0.0, lambda text: None))
    assert len(items) == 3 and source.info.kind == "TUM RGB-D folder"
    frame = items[2].observation
    assert isinstance(frame, RgbdFrame)
    raw = cv2.imread(str(tmp_path / "depth" / depth_lines[2].split("/")[1]), cv2.IMREAD_UNCHANGED)
    assert np.allclose(frame.depth_m, raw / 5000.0, atol=1e-6)
    assert frame.world_from_camera[:3, 3] == pytest.approx([2.0, 2.0, 1.0])
    assert frame.intrinsics.width == 32 and frame.intrinsics.fx == pytest.approx(525 * 32 / 640)


def test_organized_pcd_sequence(shared_data):
    folder = shared_data / "clouds" / "pcl" / "grabber_sequences"
    source = open_source(ReplayConfig(source=folder), lambda text: None)
    assert source.info.frames == 3 and source.info.end_s - source.info.start_s == pytest.approx(
        0.518, abs=0.01
    )
    frame = source.load(0)  # type: ignore[attr-defined]
    assert frame.depth_m.shape == (480, 640) and frame.intrinsics.cx == 320.0  # from pclzf/*.xml
    assert 0.6 < float(frame.depth_m[frame.depth_m > 0].min()) < float(frame.depth_m.max()) < 2.0


def test_bad_input_is_a_clear_message(tmp_path, shared_data):
    with pytest.raises(ReplayError, match="not found"):
        ReplayBackend(tmp_path / "missing.mcap")
    (tmp_path / "empty").mkdir()
    with pytest.raises(ReplayError, match="not a known RGB-D folder"):
        ReplayBackend(tmp_path / "empty")
    cut = tmp_path / "cut.bag"
    cut.write_bytes((shared_data / "laser" / "leg_tracker" / "positive_2.bag").read_bytes()[:5000])
    with pytest.raises(ReplayError, match=r"cut\.bag"):
        ReplayBackend(cut)
    with pytest.raises(BackendError, match="needs a source"):
        create_backend("replay")
    bad_config = tmp_path / "replay.toml"
    bad_config.write_text('[topics]\ncolour = "/x"\n')
    with pytest.raises(ReplayError, match="colour"):
        ReplayBackend(shared_data / "laser" / "leg_tracker" / "positive_2.bag", config=bad_config)


def _scan(stamp_s: float) -> LaserScan:
    return LaserScan(
        stamp_s=stamp_s,
        ranges_m=np.full(10, 2.0, np.float32),
        angle_min_rad=-0.5,
        angle_increment_rad=0.1,
        range_min_m=0.1,
        range_max_m=5.0,
        world_from_laser=np.eye(4),
    )


def test_out_of_order_stamps_and_unknown_types_are_reported_and_played(tmp_path):
    path = tmp_path / "odd.mcap"
    writer = McapWriter(path)
    for t in (1.0, 1.1, 0.5, 1.2):  # one message out of order
        for message in rm.scan_messages(_scan(100.0 + t)):
            writer.write_ros(message)
    writer.write_json("/something/else", "x.Unknown", {"type": "object"}, 101.0, {"a": 1})
    writer.close()
    config = tmp_path / "replay.json"
    config.write_text('{"rate": 4.0, "restamp": false, "topics": {"world_frame": "world"}}')
    backend = ReplayBackend(path, config=config)
    queue = backend.subscribe(kinds=(LaserScan,), maxsize=10)
    backend.connect()
    try:
        assert _wait(lambda: backend.timeline()["finished"], 5)
    finally:
        backend.disconnect()
    stamps = []
    while (scan := queue.get(timeout_s=0)) is not None:
        stamps.append(round(scan.stamp_s - 100.0, 3))
    assert stamps == [1.0, 1.1, 0.5, 1.2]
    assert backend.out_of_order == 1
    assert any("out of order" in p and str(path) in p and "byte" in p for p in backend.problems)
    assert "/something/else" in backend.source.info.describe()  # listed as not played
