"""A real robot agent and real console processes over Zenoh on loopback: drive, one lease for
two consoles, kill -9 the driving console (robot stops within 300 ms), kill the agent (link
down, then back when it returns)."""

import os
import signal
import subprocess
import threading
import time

import pytest

from robot_io import ros_msgs as rm
from robot_io.zenoh.keys import zenoh_config
from tests.support import HRI, api_post, api_status, free_port, wait_until

NS = "t_link"


def _agent(port: int) -> subprocess.Popen:
    args = [HRI, "robot-agent", "--listen", f"tcp/127.0.0.1:{port}", "--namespace", NS]
    args += ["--width", "32", "--height", "24", "--camera-rate-hz", "5", "--lease-s", "1.0"]
    return subprocess.Popen(args, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)


def _console(zport: int, port: int, data_dir) -> subprocess.Popen:
    args = [HRI, "run", "--backend", "zenoh", "--connect", f"tcp/127.0.0.1:{zport}", "--namespace", NS]
    args += ["--headless", "--port", str(port)]
    env = {**os.environ, "HRI_DATA_DIR": str(data_dir)}
    return subprocess.Popen(args, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, env=env)


def _teleop(port: int, token: str, linear: float) -> dict:
    return api_post(port, "/api/teleop", {"linear_mps": linear, "angular_radps": 0.0}, token)


def _link(port: int) -> dict:
    return api_status(port).get("link", {})


@pytest.mark.slow
def test_agent_and_consoles_over_zenoh(tmp_path):
    zenoh = pytest.importorskip("zenoh")
    zport, port_a, port_b = free_port(), free_port(), free_port()
    procs = [_agent(zport)]
    a_dir, b_dir = tmp_path / "a", tmp_path / "b"
    a_dir.mkdir()
    b_dir.mkdir()
    procs += [_console(zport, port_a, a_dir), _console(zport, port_b, b_dir)]
    odom: list[tuple[float, float]] = []
    lock = threading.Lock()
    conf = zenoh_config(connect=f"tcp/127.0.0.1:{zport}", mode="client")
    session = None
    try:
        assert wait_until(lambda: _link(port_a).get("link_up") and _link(port_b).get("link_up"), 40)
        token_a = (a_dir / "token").read_text().strip()
        token_b = (b_dir / "token").read_text().strip()
        session = zenoh.open(conf)

        def on_odom(sample):
            msg = rm.deserialize(sample.payload.to_bytes(), rm.ODOMETRY)
            with lock:
                odom.append((time.monotonic(), float(msg.twist.twist.linear.x)))

        sub = session.declare_subscriber(f"{NS}/odom", on_odom)
        assert wait_until(lambda: len(odom) > 10, 10)
        counts = lambda: api_status(port_a)["counts"]  # noqa: E731
        assert wait_until(lambda: counts()["frames"] > 0 and counts()["scans"] > 0, 10)  # sensors flow

        # console A drives and so holds the lease; B sees who holds it and is refused
        for _ in range(10):
            assert not _teleop(port_a, token_a, 0.2)["clipped"]
            time.sleep(0.1)
        with lock:
            assert odom[-1][1] == pytest.approx(0.2)
        a_id = _link(port_a)["console_id"]
        assert wait_until(lambda: _link(port_b)["holder"] == a_id and _link(port_a)["in_control"], 2)
        refused = _teleop(port_b, token_b, 0.3)
        assert refused["clipped"] and "held by" in refused["reason"]

        # kill -9 the driving console mid-stream: the agent's watchdog stops the base
        for _ in range(5):
            _teleop(port_a, token_a, 0.2)
            time.sleep(0.05)
        killed_at = time.monotonic()
        procs[1].send_signal(signal.SIGKILL)
        procs[1].wait(5)
        assert wait_until(lambda: any(t > killed_at and v == 0.0 for t, v in list(odom)), 3)
        with lock:
            stopped_at = next(t for t, v in odom if t > killed_at and v == 0.0)
        assert stopped_at - killed_at < 0.3

        # A's lease lapses: B may drive now
        assert wait_until(lambda: _link(port_b)["holder"] is None, 3)
        assert not _teleop(port_b, token_b, 0.1)["clipped"]
        assert wait_until(lambda: _link(port_b)["in_control"], 2)

        # the agent dies: B reports the link down, and up again when the agent returns
        sub.undeclare()
        session.close()
        session = None
        procs[0].send_signal(signal.SIGKILL)
        procs[0].wait(5)
        assert wait_until(lambda: not _link(port_b)["link_up"], 3)
        assert api_status(port_b)["connected"] is False
        procs[0] = _agent(zport)
        assert wait_until(lambda: _link(port_b)["link_up"], 30)
    finally:
        if session is not None:
            session.close()
        for proc in procs:
            if proc.poll() is None:
                proc.send_signal(signal.SIGKILL)
                proc.wait(5)
