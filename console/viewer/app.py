"""The viser server and the display loop that feeds it.

The display loop runs on its own thread at up to ``rate_hz`` and only ever reads the latest
snapshot: a slow browser or a failed render logs a warning and drops a frame; it never
blocks the ingest loop, the safety watchdog or the robot.
"""

from __future__ import annotations

import logging
import threading
import time

import viser

from ..features import Panel
from ..runtime import ConsoleRuntime
from .panels import AccessPanel, SafetyPanel, StatusPanel, TeleopPanel
from .scene import SceneView

log = logging.getLogger(__name__)


class ViewerApp:
    def __init__(
        self,
        runtime: ConsoleRuntime,
        *,
        token: str,
        host: str = "127.0.0.1",
        port: int = 8081,
        rate_hz: float = 30.0,
        max_points: int = 350_000,
    ) -> None:
        self.runtime = runtime
        self.rate_hz = rate_hz
        self.server = viser.ViserServer(host=host, port=port, label="HRI Console", verbose=False)
        self.server.gui.configure_theme(control_width="medium", dark_mode=False, show_logo=False)
        self.safety = SafetyPanel(self.server.gui, runtime)
        self.status = StatusPanel(self.server.gui, runtime)
        self.scene = SceneView(self.server, runtime.backend.floor_plan, max_points=max_points)
        self.panels: list[Panel] = [p for f in runtime.features if (p := f.panel(self.server)) is not None]
        self._token = token
        self._client_panels: dict[int, list[Panel]] = {}
        self._clients_lock = threading.Lock()
        self.server.on_client_connect(self._on_connect)
        self.server.on_client_disconnect(self._on_disconnect)
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._loop, name="viewer", daemon=True)

    def _on_connect(self, client: viser.ClientHandle) -> None:
        def unlock() -> None:
            panels: list[Panel] = [TeleopPanel(client.gui, self.runtime)]
            panels += [p for f in self.runtime.features if (p := f.controls(client.gui)) is not None]
            with self._clients_lock:
                self._client_panels[client.client_id] = panels
            self.runtime.events.add("system", f"3D view client {client.client_id} unlocked the controls")

        AccessPanel(client.gui, self._token, unlock)

    def _on_disconnect(self, client: viser.ClientHandle) -> None:
        with self._clients_lock:
            self._client_panels.pop(client.client_id, None)

    @property
    def port(self) -> int:
        return self.server.get_port()

    def stats(self) -> dict[str, int]:
        return {
            "clients": len(self.server.get_clients()),
            "frames_sent": self.scene.frames_sent,
            "points_sent": self.scene.points_sent,
        }

    def start(self) -> None:
        self.runtime.latency_at_ingest = False
        self.runtime.viewer_stats = self.stats
        self._thread.start()

    def stop(self) -> None:
        self._stop.set()
        self._thread.join(timeout=2.0)
        self.server.stop()

    def _loop(self) -> None:
        period = 1.0 / self.rate_hz
        state = self.runtime.state
        shown_frame = shown_scan = shown_odom = None
        next_panel_s = next_feature_s = 0.0
        while not self._stop.is_set():
            start = time.monotonic()
            try:
                odom, frame, scan = state.latest_odometry, state.latest_rgbd, state.latest_scan
                if odom is not None and odom is not shown_odom:
                    self.scene.update_odometry(odom)
                    shown_odom = odom
                if frame is not None and frame is not shown_frame:
                    self.scene.update_rgbd(frame)
                    state.record_delivery(frame)
                    shown_frame = frame
                if scan is not None and scan is not shown_scan:
                    self.scene.update_scan(scan)
                    shown_scan = scan
                if start >= next_feature_s:
                    next_feature_s = start + 0.1
                    with self._clients_lock:
                        client_panels = [p for ps in self._client_panels.values() for p in ps]
                    for panel in (*self.panels, *client_panels):
                        panel.refresh()
                if start >= next_panel_s:
                    self.status.refresh()
                    self.safety.refresh()
                    devices = getattr(self.runtime.backend, "devices", None)
                    if callable(devices):  # the lamps and lights, and whether they are on
                        self.scene.update_devices(devices())
                    next_panel_s = start + 0.5
            except Exception:
                log.warning("display update failed; dropping this frame", exc_info=True)
            self._stop.wait(max(0.0, period - (time.monotonic() - start)))
