"""A ROS 2 robot behind zenoh-bridge-ros2dds, with no robot agent: a real Zenoh peer that
publishes what the bridge routes (CDR from rosbags' own serializer on ``<ns>/<topic>`` keys,
16UC1 depth as ROS 2 camera drivers publish it) and takes ``<ns>/cmd_vel``. The console
watches it and drives it with no setting beyond --connect and --namespace."""

import dataclasses
import os
import subprocess
import threading
import time

import numpy as np
import pytest

from robot_io import ros_msgs as rm
from robot_io.messages import RgbdFrame
from robot_io.sim import SimBackend
from robot_io.zenoh.keys import zenoh_config
from tests.support import HRI, api_post, api_status, free_port, wait_until

NS = "bridged"


def _depth_16uc1(frame: RgbdFrame):
    """Depth in millimetres, the encoding of most ROS 2 RGB-D drivers."""
    mm = np.clip(np.rint(np.nan_to_num(frame.depth_m) * 1000.0), 0, 65535).astype("<u2")
    h, w = mm.shape
    return rm._t(rm.IMAGE)(
        header=rm.header(frame.stamp_s, frame.frame_id), height=h, width=w, encoding="16UC1",
        is_bigendian=0, step=w * 2, data=mm.view(np.uint8).reshape(-1),
    )  # fmt: skip


def _ros2_robot(session, stop: threading.Event) -> None:
    """Publish the simulated robot's sensors as a bridged ROS 2 robot would, at 10 Hz."""
    sim = SimBackend(image_size=(32, 24), camera_rate_hz=10.0, laser_rate_hz=10.0, realtime=False)
    queue = sim.subscribe(maxsize=100)
    sim.connect()
    store = rm.typestore()
    while not stop.is_set():
        sim.step(0.1)
        while (obs := queue.get(timeout_s=0)) is not None:
            obs = dataclasses.replace(obs, stamp_s=time.time())
            for m in rm.observation_messages(obs):
                msg = _depth_16uc1(obs) if m.topic == rm.TOPIC_DEPTH else m.msg
                session.put(f"{NS}/{m.topic}", bytes(store.serialize_cdr(msg, m.msgtype)))
        time.sleep(0.1)


@pytest.mark.slow
def test_bridged_ros2_robot_is_watched_and_driven(tmp_path):
    import zenoh

    zport, port = free_port(), free_port()
    session = zenoh.open(zenoh_config(listen=f"tcp/127.0.0.1:{zport}"))
    twists: list[tuple[float, float, float]] = []
    store = rm.typestore()

    def on_cmd_vel(sample) -> None:
        twist = store.deserialize_cdr(sample.payload.to_bytes(), rm.TWIST)
        twists.append((time.monotonic(), twist.linear.x, twist.angular.z))

    sub = session.declare_subscriber(f"{NS}/cmd_vel", on_cmd_vel)
    stop = threading.Event()
    robot = threading.Thread(target=_ros2_robot, args=(session, stop), daemon=True)
    robot.start()
    env = {**os.environ, "HRI_DATA_DIR": str(tmp_path), "HRI_TOKEN": "bridge-test-token"}
    console = subprocess.Popen(
        [HRI, "run", "--backend", "zenoh", "--connect", f"tcp/127.0.0.1:{zport}", "--namespace", NS,
         "--headless", "--port", str(port)],
        stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, env=env,
    )  # fmt: skip
    try:
        assert wait_until(
            lambda: api_status(port)["connected"] and api_status(port)["frames_per_s"] > 0, 60
        ), "the console never saw the bridged robot's frames"
        link = api_status(port)["link"]
        assert link["link_up"] and link["peer"] == "ros2" and link["holder"] is None
        assert link["decode_errors"] == 0 and link["reconnects"] == 0

        body = {"linear_mps": 0.2, "angular_radps": 0.1}
        applied = api_post(port, "/api/teleop", body, "bridge-test-token")
        assert applied["linear_mps"] == pytest.approx(0.2) and not applied["clipped"]
        assert wait_until(
            lambda: any(x == pytest.approx(0.2) and z == pytest.approx(0.1) for _, x, z in twists), 5
        )
        sent_at = next(t for t, x, _ in twists if x == pytest.approx(0.2))
        # No more teleop: the console's watchdog sends the robot a zero Twist.
        assert wait_until(lambda: twists[-1][1:] == (0.0, 0.0), 3)
        stop_at = next(t for t, x, z in twists if t > sent_at and (x, z) == (0.0, 0.0))
        # The watchdog fires after 0.3 s of quiet; the rest is slack for a loaded CI machine
        # (0.6 s failed once there). Without the watchdog nothing would stop it at all. It took
        # 1.2 s in 3 of 5 runs on an idle machine while a feature thread converted EfficientNet
        # (`import onnx` holds the GIL for ~1.2 s); the console now does that before it starts.
        assert stop_at - sent_at < 1.0
    finally:
        console.terminate()
        console.wait(10)
        stop.set()
        robot.join(5)
        sub.undeclare()
        session.close()
