"""Thrust limits: symmetric for the HPDC1500, asymmetric for the T200 (weaker in reverse), in
the bank, the plant and a mission's saturation."""

from __future__ import annotations

import pytest

from hilbridge.mission import build_plan
from hilbridge.model.plant import Plant
from hilbridge.model.vehicle import Vehicle, load_vehicle
from hilbridge.profiles import load_mission_profile

FORWARD, REVERSE = 51.436, 39.908  # T200 at 16 V (bluerov2_heavy.toml)


@pytest.fixture(scope="module")
def bluerov() -> Vehicle:
    return load_vehicle("bluerov2_heavy")


def test_symmetric_limit_unchanged(vehicle: Vehicle) -> None:
    bank = vehicle.thrusters
    assert bank.max_reverse_thrust_n == bank.max_thrust_n == 44.13
    assert bank.saturate([50.0, -50.0, 10.0, -10.0, 44.13, -44.13]) == (
        44.13,
        -44.13,
        10.0,
        -10.0,
        44.13,
        -44.13,
    )
    assert bank.rpm(-44.13) == -4500.0 and bank.rpm(44.13) == 4500.0


def test_asymmetric_limit(bluerov: Vehicle) -> None:
    bank = bluerov.thrusters
    assert (bank.max_thrust_n, bank.max_reverse_thrust_n) == (FORWARD, REVERSE)
    assert bank.saturate([60.0, -60.0, 45.0, -45.0, -39.0, 0.0, 51.0, -40.0]) == (
        FORWARD,
        -REVERSE,
        45.0,
        -REVERSE,
        -39.0,
        0.0,
        51.0,
        -REVERSE,
    )
    # each direction reaches the rated speed at its own limit
    assert bank.rpm(FORWARD) == pytest.approx(3500.0)
    assert bank.rpm(-REVERSE) == pytest.approx(-3500.0)


def test_plant_and_mission_saturate_in_reverse(bluerov: Vehicle) -> None:
    plant = Plant(bluerov, 1_000_000, 0)
    assert plant.set_command([-45.0] * 8) == (-REVERSE,) * 8
    for _ in range(2000):  # 20 time constants: the thrust has reached the command
        plant.step()
    assert plant.thrust == pytest.approx((-REVERSE,) * 8)
    plan = build_plan(load_mission_profile("bluerov2_dive_turn"), bluerov.thrusters)
    assert plan.thruster_names == bluerov.thrusters.names
    assert not any(s.saturated for s in plan.segments)


def test_a_command_sent_again_changes_nothing(bluerov: Vehicle) -> None:
    # the same tuple again, an equal one anew (a setpoint resent), then a list of the same
    # values: the plant's command stays the one it saturated; a new value replaces it
    plant = Plant(bluerov, 1_000_000, 0)
    first = plant.set_command((-45.0, 10.0) + (0.0,) * 6)
    assert first == (-REVERSE, 10.0) + (0.0,) * 6
    assert plant.set_command((-45.0, 10.0) + (0.0,) * 6) is first
    assert plant.set_command(tuple([-45.0, 10.0] + [0.0] * 6)) is first
    assert plant.set_command([-45.0, 10.0] + [0.0] * 6) == first  # saturated again, equal
    assert plant.command is first
    assert plant.set_command((5.0,) * 8) == (5.0,) * 8 == plant.command
