"""The HTTP API in front of the real simulated home and the real safety gate."""

import time

import pytest
from fastapi.testclient import TestClient
from starlette.testclient import WebSocketDenialResponse

from console.api import create_api
from console.runtime import ConsoleRuntime

TOKEN = "test-token-0123456789abcdef"
AUTH = {"Authorization": f"Bearer {TOKEN}"}


@pytest.fixture(scope="module")
def runtime():
    rt = ConsoleRuntime.from_name("sim", image_size=(160, 120), camera_rate_hz=10.0, seed=1)
    rt.start()
    yield rt
    rt.stop()


@pytest.fixture
def client(runtime):
    runtime.set_estop(False)
    runtime.teleop(0.0, 0.0)
    with TestClient(create_api(runtime, token=TOKEN)) as c:
        yield c


def wait_for(predicate, timeout_s=3.0):
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        value = predicate()
        if value:
            return value
        time.sleep(0.02)
    return predicate()


def test_health_and_status(client):
    assert client.get("/api/health").json() == {"status": "ok"}
    status = wait_for(lambda: (s := client.get("/api/status").json())["pose"] and s)
    assert status["backend"] == "sim" and status["connected"] is True
    assert set(status["pose"]) == {"x_m", "y_m", "yaw_rad"}
    assert status["estop"] is False
    assert "frames_per_s" in status and "latency_ms" in status
    assert status["devices"] == [  # what the simulated home can switch, all off at the start
        {"name": "lamp", "kind": "lamp", "on": False},
        {"name": "kitchen light", "kind": "light", "on": False},
        {"name": "dining light", "kind": "light", "on": False},
    ]


@pytest.mark.parametrize(
    ("path", "body"),
    [("/api/teleop", {"linear_mps": 0.1, "angular_radps": 0.0}), ("/api/estop", {"engaged": True})],
)
def test_posts_need_the_token(client, path, body):
    assert client.post(path, json=body).status_code == 401
    assert client.post(path, json=body, headers={"Authorization": "Bearer wrong"}).status_code == 401
    assert client.post(path, json=body, headers={"Authorization": TOKEN}).status_code == 401


@pytest.mark.parametrize(
    "body",
    [
        {"linear_mps": "fast", "angular_radps": 0},
        {"linear_mps": 100.0, "angular_radps": 0},
        {"linear_mps": 0.1},
        {"linear_mps": 0.1, "angular_radps": 0, "extra": 1},
        [1, 2],
    ],
)
def test_bad_teleop_bodies_get_422(client, body):
    response = client.post("/api/teleop", json=body, headers=AUTH)
    assert response.status_code == 422
    assert response.json()["detail"]


def test_non_json_and_oversized_bodies(client):
    r = client.post(
        "/api/teleop", content=b"\x00\xffnot json", headers={**AUTH, "Content-Type": "application/json"}
    )
    assert r.status_code == 422
    r = client.post(
        "/api/teleop",
        content=b"{" + b" " * 100_000 + b"}",
        headers={**AUTH, "Content-Type": "application/json"},
    )
    assert r.status_code == 413
    assert client.post("/api/estop", json={"engaged": "yes"}, headers=AUTH).status_code == 422


def test_teleop_is_clipped_and_moves_the_robot(client):
    start = client.get("/api/status").json()["pose"]
    r = client.post("/api/teleop", json={"linear_mps": 2.0, "angular_radps": 0.0}, headers=AUTH).json()
    assert r == {"linear_mps": 0.5, "angular_radps": 0.0, "clipped": True, "reason": r["reason"]}
    assert "0.5 m/s" in r["reason"]
    for _ in range(5):  # keep the watchdog fed
        time.sleep(0.1)
        client.post("/api/teleop", json={"linear_mps": 0.3, "angular_radps": 0.0}, headers=AUTH)
    end = client.get("/api/status").json()["pose"]
    moved = abs(end["x_m"] - start["x_m"]) + abs(end["y_m"] - start["y_m"])
    assert moved > 0.05


def test_estop_latches(client, runtime):
    assert client.post("/api/estop", json={"engaged": True}, headers=AUTH).json()["engaged"] is True
    for _ in range(5):
        r = client.post("/api/teleop", json={"linear_mps": 0.3, "angular_radps": 0.5}, headers=AUTH).json()
        assert (r["linear_mps"], r["angular_radps"]) == (0.0, 0.0) and r["clipped"]
        time.sleep(0.05)
    status = client.get("/api/status").json()
    assert status["estop"] is True and status["velocity"] == {"linear_mps": 0.0, "angular_radps": 0.0}
    assert client.post("/api/estop", json={"engaged": False}, headers=AUTH).json()["engaged"] is False
    r = client.post("/api/teleop", json={"linear_mps": 0.1, "angular_radps": 0.0}, headers=AUTH).json()
    assert r["linear_mps"] == 0.1 and not r["clipped"]


def test_watchdog_stops_the_robot_300_ms_after_the_last_teleop(client, runtime):
    client.post("/api/teleop", json={"linear_mps": 0.0, "angular_radps": 0.8}, headers=AUTH)
    sent_s = time.monotonic()
    assert wait_for(lambda: runtime.backend.latest_odometry.angular_radps != 0.0, 1.0)
    stopped = wait_for(lambda: runtime.gate.last_applied.source == "watchdog", 2.0)
    stopped_after_s = time.monotonic() - sent_s
    assert stopped, "the watchdog never fired"
    assert 0.28 <= stopped_after_s < 0.6, stopped_after_s
    assert wait_for(lambda: runtime.backend.latest_odometry.angular_radps == 0.0, 0.5)


def test_events_websocket_needs_a_token(client):
    with pytest.raises(WebSocketDenialResponse) as info, client.websocket_connect("/api/events"):
        pass
    assert info.value.status_code == 401
    with pytest.raises(WebSocketDenialResponse), client.websocket_connect("/api/events?token=wrong"):
        pass


def test_events_websocket_streams_status_and_takes_commands(client):
    with client.websocket_connect("/api/events", headers=AUTH) as ws:
        first = ws.receive_json()
        assert first["type"] == "status" and first["status"]["backend"] == "sim"
        ws.send_text("not json")
        replies = [ws.receive_json() for _ in range(3)]
        assert any(r["type"] == "error" and "not JSON" in r["detail"] for r in replies)
        ws.send_json({"type": "teleop", "linear_mps": 9.0, "angular_radps": 0.0})
        replies = [ws.receive_json() for _ in range(3)]
        assert any(r["type"] == "error" for r in replies)  # 9 m/s is outside the accepted range
    with client.websocket_connect("/api/events", subprotocols=[f"bearer.{TOKEN}"]) as ws:
        assert ws.receive_json()["type"] == "status"
