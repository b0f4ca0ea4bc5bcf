"""PhysicsStep's hot path (SensorSuite.sample_hot: the ADXL202 alone due, no fault acting)
logs the same bytes and delivers the same readings as the general one (sample_due's Samples
walked by PhysicsStep._sample)."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import pytest

from hilbridge.log.recorder import Recorder
from hilbridge.model.vehicle import Vehicle
from hilbridge.runtime.step import PhysicsStep
from hilbridge.scenarios.profile import Fault, FaultKind
from hilbridge.scenarios.timeline import FaultTimeline

STEP_NS = 1_000_000


def run(
    vehicle: Vehicle, out: Path, deliver: tuple[str, ...], hot: bool, faults: bool
) -> tuple[list[tuple[Any, ...]], int]:
    """400 steps of a thrust square wave: the deliveries, and how many steps sample_hot took."""
    taken = 0
    deliveries: list[tuple[Any, ...]] = []
    # a fault on a sensor the run does not have: a timeline that exists but never acts on one
    timeline = FaultTimeline(
        (Fault(FaultKind.SENSOR_BIAS_STEP, 0.2, 0.1, "nothing", "accel", 1.0),), seed=0
    )
    with Recorder(out) as rec:
        step = PhysicsStep.of(
            vehicle, STEP_NS, 3, rec, faults=timeline if faults else None, deliver=deliver
        )
        suite = step.sensors
        real = suite.sample_hot

        def counted(*a: Any) -> Any:
            nonlocal taken
            got = real(*a) if hot else None
            taken += got is not None
            return got

        suite.sample_hot = counted  # type: ignore[method-assign]
        for k in range(400):
            t = k * STEP_NS
            if faults:
                timeline.advance(t)
            step.plant.set_command((20.0 if k % 200 < 100 else -10.0,) * len(step.plant.names))
            deliveries += [(t, *d) for d in step(t)]
    return deliveries, taken


@pytest.mark.parametrize("faults", [False, True])
@pytest.mark.parametrize("deliver", [("adxl202",), ("adxl202", "compass"), ("compass",)])
def test_the_hot_path_logs_and_delivers_what_the_general_one_does(
    vehicle: Vehicle, tmp_path: Path, deliver: tuple[str, ...], faults: bool
) -> None:
    fast, fast_taken = run(vehicle, tmp_path / "fast.mcap", deliver, True, faults)
    slow, slow_taken = run(vehicle, tmp_path / "slow.mcap", deliver, False, faults)
    # most steps: the ADXL202 alone due, no fault on (one is, for a tenth of a second)
    assert slow_taken == 0 and fast_taken > (150 if faults else 250)
    assert fast == slow and len(fast) > 0
    assert (tmp_path / "fast.mcap").read_bytes() == (tmp_path / "slow.mcap").read_bytes()
