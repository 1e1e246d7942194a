"""GUI panels of the 3D view: always-visible emergency stop, status, teleop."""

from __future__ import annotations

import logging
import secrets
from collections.abc import Callable

import viser

from ..runtime import ConsoleRuntime

log = logging.getLogger(__name__)

TELEOP_HZ = 10.0  # hold-to-move resend rate; well inside the 300 ms watchdog


class SafetyPanel:
    """The EMERGENCY STOP button sits first, outside any folder, so it is always visible.
    Anyone who sees the 3D view may stop the robot; releasing needs the unlocked controls."""

    def __init__(self, gui: viser.GuiApi, runtime: ConsoleRuntime) -> None:
        self._runtime = runtime
        self.estop = gui.add_button("EMERGENCY STOP", color="red", icon=viser.Icon.HAND_STOP, order=0)
        self.estop.on_click(lambda _event: runtime.set_estop(True, who="3D view"))

    def refresh(self) -> None:
        pass


class AccessPanel:
    """Per browser tab: controls that move the robot appear only after the access token is
    entered, as the HTTP API demands it for every command."""

    def __init__(self, gui: viser.GuiApi, token: str, on_unlock: Callable[[], None]) -> None:
        self._token = token
        self._on_unlock = on_unlock
        with gui.add_folder("Controls (locked)", order=3) as self.folder:
            self.entry = gui.add_text("Access token", initial_value="", hint="printed by `hri run`")
            self.unlock = gui.add_button("Unlock controls", icon=viser.Icon.LOCK_OPEN)
            self.message = gui.add_markdown("Stopping needs no token; moving the robot does.")
        self.unlock.on_click(lambda _event: self._try())
        self.unlocked = False

    def _try(self) -> None:
        if secrets.compare_digest(self.entry.value.strip().encode(), self._token.encode()):
            self.unlocked = True
            self.folder.remove()
            self._on_unlock()
        else:
            self.message.content = "**Wrong token.**"

    def refresh(self) -> None:
        pass


class StatusPanel:
    def __init__(self, gui: viser.GuiApi, runtime: ConsoleRuntime) -> None:
        self._runtime = runtime
        with gui.add_folder("Status", order=2):
            self._text = gui.add_markdown("starting…")

    def refresh(self) -> None:
        s = self._runtime.status()
        pose = s["pose"]
        pose_text = (
            "–"
            if pose is None
            else f"x {pose['x_m']:.2f} m, y {pose['y_m']:.2f} m, yaw {pose['yaw_rad']:.2f} rad"
        )
        latency = (
            "–" if s["latency_ms"] is None else f"{s['latency_ms']:.0f} ms (p95 {s['latency_p95_ms']:.0f})"
        )
        estop = "**ENGAGED**" if s["estop"] else "released"
        self._text.content = (
            f"| | |\n|---|---|\n"
            f"| backend | {s['backend']} ({'connected' if s['connected'] else 'DISCONNECTED'}) |\n"
            f"| camera | {s['frames_per_s']:.1f} fps |\n"
            f"| latency | {latency} |\n"
            f"| pose | {pose_text} |\n"
            f"| room | {s['room'] or '–'} |\n"
            f"| e-stop | {estop} |\n"
        )


class TeleopPanel:
    """Hold a direction button to move; releasing it stops the base (the watchdog fires
    300 ms after the last resend), and Stop stops at once."""

    def __init__(self, gui: viser.GuiApi, runtime: ConsoleRuntime) -> None:
        self._runtime = runtime
        limits = runtime.gate.limits
        with gui.add_folder("Teleop", order=3):
            self.release = gui.add_button("Release e-stop", color="gray", visible=False)
            self.speed = gui.add_slider(
                "Speed (m/s)",
                min=0.05,
                max=limits.max_linear_mps,
                step=0.05,
                initial_value=min(0.3, limits.max_linear_mps),
            )
            self.turn = gui.add_slider(
                "Turn (rad/s)",
                min=0.1,
                max=limits.max_angular_radps,
                step=0.1,
                initial_value=min(0.6, limits.max_angular_radps),
            )
            self.buttons = {
                "forward": gui.add_button("Forward", icon=viser.Icon.ARROW_UP, hint="hold to drive"),
                "left": gui.add_button("Turn left", icon=viser.Icon.ARROW_LEFT, hint="hold to turn"),
                "right": gui.add_button("Turn right", icon=viser.Icon.ARROW_RIGHT, hint="hold to turn"),
                "back": gui.add_button("Back", icon=viser.Icon.ARROW_DOWN, hint="hold to reverse"),
            }
            self.stop = gui.add_button("Stop", icon=viser.Icon.PLAYER_STOP)
        for direction, button in self.buttons.items():
            button.on_hold(self._drive_callback(direction), callback_hz=TELEOP_HZ)
        self.stop.on_click(lambda _event: self._stop())
        self.release.on_click(lambda _event: runtime.set_estop(False, who="3D view"))

    def refresh(self) -> None:
        self.release.visible = self._runtime.gate.estop_engaged

    def _stop(self) -> None:
        self._runtime.teleop(0.0, 0.0)

    def _drive_callback(self, direction: str) -> Callable[[object], None]:
        def drive(_event: object) -> None:
            v, w = float(self.speed.value), float(self.turn.value)
            linear, angular = {
                "forward": (v, 0.0),
                "back": (-v, 0.0),
                "left": (0.0, w),
                "right": (0.0, -w),
            }[direction]
            self._runtime.teleop(linear, angular)

        return drive
