"""The thruster controller's rules: arming, clamping, the command watchdog."""

from __future__ import annotations

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from hilbridge.devices.thruster_logic import ThrusterControllerLogic
from hilbridge.model.vehicle import Vehicle
from hilbridge.protocols.thruster_messages import (
    ArmCommand,
    SetpointCommand,
    SetpointMode,
    ThrusterFault,
)

MS = 1_000_000


def thrust(n: int, newtons: float, counter: int = 0) -> SetpointCommand:
    return SetpointCommand(n, SetpointMode.THRUST, newtons, 0, counter)


def level(n: int, lvl: int) -> SetpointCommand:
    return SetpointCommand(n, SetpointMode.SPEED_LEVEL, 0.0, lvl, 0)


@pytest.fixture
def logic(vehicle: Vehicle) -> ThrusterControllerLogic:
    return ThrusterControllerLogic(vehicle.thrusters, 500 * MS)


def test_disarmed_ignores_setpoints_and_flags_them(logic: ThrusterControllerLogic) -> None:
    out = logic.handle(thrust(1, 5.0), 0)
    assert logic.command() == (0.0,) * 6
    assert logic.faults[0] & ThrusterFault.NOT_ARMED
    assert "not armed" in out[0].message
    logic.handle(ArmCommand(True), MS)
    assert not logic.faults[0] & ThrusterFault.NOT_ARMED
    logic.handle(thrust(1, 5.0), 2 * MS)
    assert logic.command()[0] == 5.0


def test_speed_levels_are_table_vi(logic: ThrusterControllerLogic) -> None:
    logic.handle(ArmCommand(True), 0)
    logic.handle(level(1, 3), 0)
    logic.handle(level(2, -2), 0)
    assert logic.command()[:2] == (9.43, -6.12)


def test_out_of_range_setpoints_are_clamped_and_flagged(logic: ThrusterControllerLogic) -> None:
    logic.handle(ArmCommand(True), 0)
    out = logic.handle(thrust(3, 49.0), 0)  # within the wire's ±50 N, above the 44.13 N rating
    assert logic.command()[2] == 44.13
    assert logic.faults[2] & ThrusterFault.SETPOINT_CLAMPED and logic.clamped_count == 1
    assert "clamped to +44.13 N" in out[0].message
    logic.handle(level(4, 5), 0)  # beyond Table VI
    assert logic.command()[3] == 9.43
    logic.handle(thrust(3, 1.0), 0)
    assert not logic.faults[2] & ThrusterFault.SETPOINT_CLAMPED  # cleared by a valid one


def test_watchdog_drives_to_zero_and_recovers(logic: ThrusterControllerLogic) -> None:
    logic.handle(ArmCommand(True), 0)
    logic.handle(thrust(1, 8.0), 0)
    logic.handle(thrust(2, 8.0), 0)
    assert logic.check_watchdog(500 * MS) == []  # exactly the timeout: still fed
    out = logic.check_watchdog(501 * MS)
    assert "watchdog" in out[0].message and logic.watchdog_tripped
    assert logic.command() == (0.0,) * 6
    assert all(f & ThrusterFault.WATCHDOG_TIMEOUT for f in logic.faults)
    assert logic.check_watchdog(600 * MS) == []  # trips once
    logic.handle(thrust(1, 4.0), 700 * MS)
    assert not logic.watchdog_tripped and logic.watchdog_trip_count == 1
    assert logic.command()[:2] == (4.0, 0.0)  # HT2 stays at zero until it is commanded again
    status = logic.controller_status(3)
    assert status.watchdog_trip_count == 1 and status.armed and not status.watchdog_tripped


def test_disarm_zeroes_everything(logic: ThrusterControllerLogic) -> None:
    logic.handle(ArmCommand(True), 0)
    logic.handle(thrust(5, -3.0), 0)
    logic.handle(ArmCommand(False), MS)
    assert logic.command() == (0.0,) * 6 and not logic.armed
    assert logic.check_watchdog(10_000 * MS) == []  # a disarmed controller has no watchdog


def test_a_speed_level_for_thrusters_without_levels_is_refused_not_a_crash() -> None:
    """The BlueROV2 Heavy's T200s have an ESC curve, not the paper's speed levels."""
    from hilbridge.model.vehicle import load_vehicle

    logic = ThrusterControllerLogic(load_vehicle("bluerov2_heavy").thrusters, 500 * MS)
    logic.handle(ArmCommand(True), 0)
    out = logic.handle(level(1, 2), 0)
    assert logic.command() == (0.0,) * 8 and logic.malformed_count == 1
    assert "no speed levels" in out[-1].message
    logic.handle(thrust(1, 5.0), MS)  # newtons still work
    assert logic.command()[0] == 5.0


_STEPS = st.lists(
    st.tuples(
        st.sampled_from(["arm", "disarm", "setpoint", "bad_setpoint", "wait"]),
        st.integers(0, 900 * MS),
    ),
    max_size=30,
)


@settings(deadline=None)
@given(steps=_STEPS, armed=st.booleans())
def test_the_watchdogs_due_time_says_when_its_check_trips(
    vehicle: Vehicle, steps: list[tuple[str, int]], armed: bool
) -> None:
    # the controller's tick calls check_watchdog only once t > watchdog_due_ns: the check must
    # trip exactly then, whatever came before (arming, setpoints, trips, a thruster it lacks);
    # and command() is the setpoints, as one tuple that changes only with them
    logic = ThrusterControllerLogic(vehicle.thrusters, 500 * MS, armed)
    t = 0
    for what, dt in steps:
        t += dt
        before = logic.command()
        if what == "arm" or what == "disarm":
            logic.handle(ArmCommand(what == "arm"), t)
        elif what == "setpoint":
            logic.handle(thrust(2, 3.0), t)
        elif what == "bad_setpoint":
            logic.handle(thrust(99, 3.0), t)
        else:
            due = logic.watchdog_due_ns
            assert bool(logic.check_watchdog(t)) is (t > due)
        assert logic.command() == tuple(logic.setpoints_n)
        if what in ("wait", "bad_setpoint"):
            assert logic.command() is before or logic.watchdog_tripped
