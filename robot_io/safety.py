"""The one safety gate every command passes before any backend sees it.

- Velocity limits: linear and angular speeds are clipped to configured bounds.
- Emergency stop: engaging it stops the base at once and latches; while engaged every motion
  command is replaced by a stop, and a goal, a grasp, a put-down or the switching of a device
  is refused. Only an explicit ``release_estop`` clears it.
- Teleop watchdog: when the operator's velocity stream goes quiet for longer than
  ``watchdog_timeout_s`` while the base is moving, the gate stops the base itself.

Time comes from an injectable clock so the behaviour can be tested without sleeping.
"""

from __future__ import annotations

import logging
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass
from typing import Literal

from .backend import RobotBackend
from .messages import AppliedCommand, Command, GoTo, PickUp, PutDown, Stop, SwitchDevice, VelocityCommand

log = logging.getLogger(__name__)

Source = Literal["operator", "watchdog", "estop", "executor"]


@dataclass(frozen=True, kw_only=True)
class SafetyLimits:
    max_linear_mps: float = 0.5
    max_angular_radps: float = 1.0
    watchdog_timeout_s: float = 0.3

    def __post_init__(self) -> None:
        if self.max_linear_mps <= 0 or self.max_angular_radps <= 0:
            raise ValueError("velocity limits must be positive")
        if self.watchdog_timeout_s <= 0:
            raise ValueError("watchdog_timeout_s must be positive")


def _clip(value: float, bound: float) -> float:
    return max(-bound, min(bound, value))


class SafetyGate:
    """Wraps a backend; use ``send`` instead of the backend's own."""

    def __init__(
        self,
        backend: RobotBackend,
        *,
        limits: SafetyLimits | None = None,
        clock: Callable[[], float] = time.monotonic,
    ) -> None:
        self.backend = backend
        self.limits = limits or SafetyLimits()
        self._clock = clock
        self._lock = threading.RLock()
        self._estop_engaged = False
        self._estop_reason: str | None = None
        self._last_velocity_s: float | None = None
        self._moving = False
        self.last_applied: AppliedCommand | None = None
        self._watchdog_thread: threading.Thread | None = None
        self._watchdog_stop = threading.Event()

    # --- e-stop --------------------------------------------------------------------------

    @property
    def estop_engaged(self) -> bool:
        return self._estop_engaged

    @property
    def estop_reason(self) -> str | None:
        return self._estop_reason

    def engage_estop(self, reason: str = "emergency stop") -> AppliedCommand:
        """Stop now and latch. Idempotent."""
        with self._lock:
            self._estop_engaged = True
            self._estop_reason = reason
            return self._apply(Stop(reason=reason), Stop(reason=reason), source="estop", reason=reason)

    def release_estop(self) -> None:
        """Clear the latch. The base stays still until a new command arrives."""
        with self._lock:
            if self._estop_engaged:
                log.info("emergency stop released")
            self._estop_engaged = False
            self._estop_reason = None
            self._last_velocity_s = None

    # --- commands ------------------------------------------------------------------------

    def send(self, command: Command, *, source: Source = "operator") -> AppliedCommand:
        """Check ``command`` against the limits and the e-stop, then pass it on."""
        with self._lock:
            if isinstance(command, VelocityCommand):
                return self._send_velocity(command, source)
            if isinstance(command, GoTo | PickUp | PutDown | SwitchDevice) and self._estop_engaged:
                return self._refuse(command, source, "emergency stop engaged")
            return self._apply(command, command, source=source)

    def _send_velocity(self, command: VelocityCommand, source: Source) -> AppliedCommand:
        self._last_velocity_s = self._clock()
        if self._estop_engaged:
            zero = VelocityCommand(linear_mps=0.0, angular_radps=0.0)
            return self._apply(command, zero, source=source, reason="emergency stop engaged")
        lin = _clip(command.linear_mps, self.limits.max_linear_mps)
        ang = _clip(command.angular_radps, self.limits.max_angular_radps)
        reasons = []
        if lin != command.linear_mps:
            reasons.append(f"linear speed limited to {self.limits.max_linear_mps} m/s")
        if ang != command.angular_radps:
            reasons.append(f"angular speed limited to {self.limits.max_angular_radps} rad/s")
        applied = VelocityCommand(linear_mps=lin, angular_radps=ang)
        return self._apply(command, applied, source=source, reason="; ".join(reasons) or None)

    def _refuse(self, command: Command, source: Source, reason: str) -> AppliedCommand:
        result = AppliedCommand(requested=command, applied=None, clipped=True, reason=reason, source=source)
        self.last_applied = result
        return result

    def _apply(
        self, requested: Command, applied: Command, *, source: Source, reason: str | None = None
    ) -> AppliedCommand:
        actual = self.backend.send(applied)
        if isinstance(actual, VelocityCommand):
            self._moving = not actual.is_zero
        elif isinstance(actual, Stop):
            self._moving = False
        clipped = actual != requested
        if clipped and reason is None:
            reason = actual.reason if isinstance(actual, Stop) else "changed by the backend"
        result = AppliedCommand(
            requested=requested, applied=actual, clipped=clipped, reason=reason, source=source
        )
        self.last_applied = result
        return result

    # --- watchdog ------------------------------------------------------------------------

    def check_watchdog(self) -> AppliedCommand | None:
        """Stop the base if teleop went quiet while moving. Returns the stop it sent, if any."""
        with self._lock:
            if not self._moving or self._last_velocity_s is None:
                return None
            quiet_s = self._clock() - self._last_velocity_s
            if quiet_s <= self.limits.watchdog_timeout_s:
                return None
            reason = f"teleop watchdog: no velocity command for {quiet_s * 1000:.0f} ms"
            log.warning(reason)
            self._last_velocity_s = None
            return self._apply(Stop(reason=reason), Stop(reason=reason), source="watchdog", reason=reason)

    def start_watchdog(self, *, period_s: float = 0.02) -> None:
        """Check the watchdog on a background thread every ``period_s``."""
        if self._watchdog_thread is not None:
            return
        self._watchdog_stop.clear()

        def loop() -> None:
            while not self._watchdog_stop.wait(period_s):
                try:
                    self.check_watchdog()
                except Exception:  # the watchdog must outlive a failing backend
                    log.exception("watchdog check failed")

        self._watchdog_thread = threading.Thread(target=loop, name="teleop-watchdog", daemon=True)
        self._watchdog_thread.start()

    def stop_watchdog(self) -> None:
        self._watchdog_stop.set()
        if self._watchdog_thread is not None:
            self._watchdog_thread.join(timeout=1.0)
            self._watchdog_thread = None
