"""Features plug into the runtime, the API and the status; a failing feature never stops it."""

import time

from fastapi import APIRouter, Depends
from fastapi.testclient import TestClient

from console.api import create_api
from console.features import Feature
from console.runtime import ConsoleRuntime
from robot_io.messages import LaserScan, Observation

TOKEN = "feature-test-token-0123456789"


class CountScans(Feature):
    name = "scan_counter"
    kinds = (LaserScan,)

    def __init__(self) -> None:
        self.count = 0
        self.fail_every = 0

    def process(self, observation: Observation) -> None:
        assert isinstance(observation, LaserScan)
        self.count += 1
        if self.fail_every and self.count % self.fail_every == 0:
            raise ValueError("deliberate failure")

    def status(self):
        return {"count": self.count}

    def router(self, require_token):
        router = APIRouter()

        @router.post("/api/scan_counter/reset", dependencies=[Depends(require_token)])
        def reset() -> dict[str, int]:
            self.count = 0
            return {"count": 0}

        return router


def test_feature_worker_status_and_routes():
    runtime = ConsoleRuntime.from_name("sim", image_size=(64, 48), camera_rate_hz=5.0)
    feature = CountScans()
    feature.fail_every = 3
    runtime.add_feature(feature)
    runtime.start()
    try:
        deadline = time.monotonic() + 5
        while feature.count < 7 and time.monotonic() < deadline:
            time.sleep(0.05)
        assert feature.count >= 7  # kept going past the failures
        with TestClient(create_api(runtime, token=TOKEN)) as client:
            status = client.get("/api/status").json()
            assert status["scan_counter"]["count"] >= 7
            assert status["workers"]["scan_counter"]["errors"] >= 2
            assert client.post("/api/scan_counter/reset").status_code == 401
            ok = client.post("/api/scan_counter/reset", headers={"Authorization": f"Bearer {TOKEN}"})
            assert ok.json() == {"count": 0}
        assert any("deliberate failure" in e.text for e in runtime.events.since(0)[1])
    finally:
        runtime.stop()
