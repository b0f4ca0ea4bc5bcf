"""Shared fixtures: the shipped profiles, and variants of them written as real TOML files."""

from __future__ import annotations

import os
from collections.abc import Callable, Iterator
from dataclasses import replace
from pathlib import Path

import pytest
from hypothesis import settings

from hilbridge.model.environment import Environment
from hilbridge.model.vehicle import Vehicle, load_vehicle
from hilbridge.profiles import load_environment_profile, load_vehicle_profile, shipped_profiles_dir
from hilbridge.profiles.vehicle import VehicleProfile
from tests.leaks import Snapshot, leaks_since

# Hypothesis runs the same examples every time (the suite is deterministic, like the emulator);
# HYPOTHESIS_PROFILE=explore draws new ones, for hunting bugs by hand.
settings.register_profile("deterministic", derandomize=True, deadline=None)
settings.register_profile("explore", deadline=None, max_examples=1000)
settings.load_profile(os.environ.get("HYPOTHESIS_PROFILE", "deterministic"))

# The suite's real-time runs (every `hilbridge run` and replay it starts: subprocesses inherit
# this) sleep to each deadline instead of spinning its last 0.5 ms, which burns half a core
# per run on a machine the suite's workers share (hilbridge.runtime.clock). Tests of the wait
# itself choose it explicitly; HILBRIDGE_WAIT=hybrid on the command line runs the suite with
# the product's default.
os.environ.setdefault("HILBRIDGE_WAIT", "sleep")


@pytest.fixture(scope="module")
def product_wait() -> Iterator[None]:
    """The product's default wait (hybrid) for a module's real-time runs: the runs with onboard
    software whose results are the real-time fidelity (under the sleep wait the paper
    experiment's onboard k_L came out 6 % high, in 2 suite runs of 2)."""
    with pytest.MonkeyPatch.context() as mp:
        mp.setenv("HILBRIDGE_WAIT", "hybrid")
        yield


@pytest.fixture(autouse=True)
def no_leaks(request: pytest.FixtureRequest) -> Iterator[None]:
    """Fail a test that leaves a pty, socket, pipe, file, thread, child process or python-can
    virtual channel open (tests/leaks.py). ``@pytest.mark.leaks_ok("why")`` exempts one."""
    before = Snapshot.take()
    yield
    marker = request.node.get_closest_marker("leaks_ok")
    leaked = leaks_since(before)
    if leaked and marker is None:
        pytest.fail("left open: " + "; ".join(leaked), pytrace=False)


PROFILES = shipped_profiles_dir()
VEHICLE_TOML = PROFILES / "vehicles" / "adelaide_auv.toml"
MISSION_TOML = PROFILES / "missions" / "step_thrust.toml"


@pytest.fixture(scope="session")
def vehicle() -> Vehicle:
    return load_vehicle("adelaide_auv")


@pytest.fixture(scope="session")
def tank_water() -> Environment:
    return Environment.from_profile(load_environment_profile("dsto_tank_water"))


def vehicle_variant(env: Environment, **sections: dict[str, object]) -> Vehicle:
    """The shipped vehicle with some fields of some sections replaced, e.g.
    ``vehicle_variant(env, damping={"linear": (0,) * 6})``."""
    profile: VehicleProfile = load_vehicle_profile("adelaide_auv")
    changes = {name: replace(getattr(profile, name), **fields) for name, fields in sections.items()}
    return Vehicle(replace(profile, **changes), env)


@pytest.fixture
def write_variant(tmp_path: Path) -> Callable[[Path, list[tuple[str, str]], str], Path]:
    """Copy a shipped TOML into tmp_path with text replacements (each must match once)."""

    def write(source: Path, edits: list[tuple[str, str]], name: str = "variant.toml") -> Path:
        text = source.read_text()
        for old, new in edits:
            assert text.count(old) == 1, f"edit {old!r} must match exactly once"
            text = text.replace(old, new)
        out = tmp_path / name
        out.write_text(text)
        return out

    return write
