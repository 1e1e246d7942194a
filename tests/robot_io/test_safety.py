"""The safety gate with a controllable clock, in front of a recording backend.

The backend here is a test double of the interface on purpose: these tests are about the
gate's decisions, one command at a time. The gate in front of the real simulator is
exercised in tests/console/test_api.py.
"""

import pytest

from robot_io.backend import RobotBackend
from robot_io.messages import Command, GoTo, Say, Stop, SwitchDevice, VelocityCommand
from robot_io.safety import SafetyGate, SafetyLimits


class RecordingBackend(RobotBackend):
    name = "recording"

    def __init__(self) -> None:
        super().__init__()
        self.received: list[Command] = []

    def connect(self) -> None: ...
    def disconnect(self) -> None: ...

    @property
    def is_connected(self) -> bool:
        return True

    def send(self, command: Command) -> Command:
        self.received.append(command)
        return command


class Clock:
    def __init__(self) -> None:
        self.now = 100.0

    def __call__(self) -> float:
        return self.now


@pytest.fixture
def rig():
    backend, clock = RecordingBackend(), Clock()
    return backend, clock, SafetyGate(backend, clock=clock)


def v(lin: float, ang: float = 0.0) -> VelocityCommand:
    return VelocityCommand(linear_mps=lin, angular_radps=ang)


def test_within_limits_passes_unchanged(rig):
    backend, _, gate = rig
    result = gate.send(v(0.2, -0.5))
    assert result.applied == v(0.2, -0.5) and not result.clipped and result.reason is None
    assert backend.received == [v(0.2, -0.5)]


def test_velocity_is_clipped_to_default_limits(rig):
    backend, _, gate = rig
    result = gate.send(v(2.0, -3.0))
    assert result.applied == v(0.5, -1.0)
    assert result.clipped and "linear" in result.reason and "angular" in result.reason
    assert backend.received == [v(0.5, -1.0)]


def test_configurable_limits():
    backend = RecordingBackend()
    gate = SafetyGate(backend, limits=SafetyLimits(max_linear_mps=0.2, max_angular_radps=0.3))
    assert gate.send(v(-1.0, 1.0)).applied == v(-0.2, 0.3)
    with pytest.raises(ValueError):
        SafetyLimits(max_linear_mps=0)


def test_estop_latches_until_released(rig):
    backend, clock, gate = rig
    gate.send(v(0.3))
    gate.engage_estop("test")
    assert isinstance(backend.received[-1], Stop)
    for _ in range(5):
        clock.now += 0.1
        result = gate.send(v(0.3, 0.5))
        assert result.applied == v(0.0, 0.0) and result.clipped
        assert result.reason == "emergency stop engaged"
    assert gate.send(GoTo(x_m=1.0, y_m=1.0)).applied is None
    switch = gate.send(SwitchDevice(device="lamp", on=True))  # the home is not worked either
    assert switch.applied is None and switch.reason == "emergency stop engaged"
    assert not any(isinstance(c, SwitchDevice) for c in backend.received)
    assert gate.estop_engaged
    gate.release_estop()
    assert not gate.estop_engaged
    assert gate.send(v(0.3)).applied == v(0.3)


def test_say_and_stop_pass_during_estop(rig):
    _, _, gate = rig
    gate.engage_estop()
    assert gate.send(Say(text="hello")).applied == Say(text="hello")
    assert isinstance(gate.send(Stop()).applied, Stop)


def test_watchdog_stops_after_300_ms_of_silence(rig):
    backend, clock, gate = rig
    gate.send(v(0.3))
    clock.now += 0.29
    assert gate.check_watchdog() is None
    gate.send(v(0.3))  # a resend restarts the timer
    clock.now += 0.25
    assert gate.check_watchdog() is None
    clock.now += 0.06
    stop = gate.check_watchdog()
    assert stop is not None and stop.source == "watchdog" and isinstance(stop.applied, Stop)
    assert isinstance(backend.received[-1], Stop)
    clock.now += 1.0
    assert gate.check_watchdog() is None  # only once


def test_watchdog_ignores_a_robot_at_rest(rig):
    backend, clock, gate = rig
    gate.send(v(0.0))
    clock.now += 5.0
    assert gate.check_watchdog() is None
    assert backend.received == [v(0.0)]


def test_watchdog_thread_fires_in_real_time():
    import time

    backend = RecordingBackend()
    gate = SafetyGate(backend, limits=SafetyLimits(watchdog_timeout_s=0.05))
    gate.start_watchdog(period_s=0.01)
    try:
        gate.send(v(0.2))
        deadline = time.monotonic() + 2.0
        while not isinstance(backend.received[-1], Stop) and time.monotonic() < deadline:
            time.sleep(0.01)
        assert isinstance(backend.received[-1], Stop)
    finally:
        gate.stop_watchdog()
