"""Where the tick goes: the phases' work in /runtime/ticks of a real run, and the rule that
classifies an overrun tick (hilbridge.runtime.stats.classify_overrun) on made-up ticks."""

from __future__ import annotations

from pathlib import Path

import pytest

from hilbridge.log.bus_schemas import TICKS_SCHEMA
from hilbridge.runtime.stats import PHASES, TickStats, classify_overrun

US = 1_000
PERIOD = 1_000 * US


def _us(*values: int) -> tuple[int, ...]:
    return tuple(v * US for v in values)


USUAL = _us(20, 25, 15, 30, 1)  # 91 µs: a tick that fits


def test_a_real_run_records_each_phase_every_second(tmp_path: Path) -> None:
    from hilbridge.log.reader import open_log
    from tests.integration.bridge_process import bridge_profile, cli

    out = tmp_path / "run.mcap"
    done = cli(
        "run",
        "--duration",
        "2.5",
        "--no-camera",
        "--bridge",
        str(bridge_profile(tmp_path)),
        "--out",
        str(out),
        "--run-dir",
        str(tmp_path / "run"),
    )
    assert done.returncode == 0, done.stderr
    ticks = [m.data for m in open_log(out).iter_messages(["/runtime/ticks"])]
    assert len(ticks) >= 2
    for t in ticks:
        for name in PHASES:
            p50, p99 = t[f"phase_{name}_p50_ns"], t[f"phase_{name}_p99_ns"]
            assert 0 <= p50 <= p99
            assert p50 <= t["work_max_ns"]  # a phase is part of the tick's work
        assert t["phase_plant_p50_ns"] > 0 and t["phase_sensors_p50_ns"] > 0
        assert sum(t[f"phase_{n}_p50_ns"] for n in PHASES) <= t["ticks"] * t["work_max_ns"]


def test_the_schema_names_every_phase() -> None:
    props = TICKS_SCHEMA["properties"]
    assert {f"phase_{n}_{q}_ns" for n in PHASES for q in ("p50", "p99")} <= set(props)


def test_stats_summarise_the_phases_per_second_and_for_the_run() -> None:
    stats = TickStats()
    for k in range(1000):
        stats.record(0, 100 * US, False)
        stats.record_phases(k, 2 * k, 3, 4, 0 if k < 980 else 500)
    second = stats.roll()
    assert second.phase_p50_ns == {"input": 500, "plant": 1000, "sensors": 3, "devices": 4,
                                   "logging": 0}  # fmt: skip
    assert second.phase_p99_ns["logging"] == 500 and second.phase_p99_ns["input"] == 989
    assert second.as_dict()["phase_plant_p50_ns"] == 1000
    assert stats.last_phase_p50 == (500, 1000, 3, 4, 0)
    assert stats.run_summary().phase_p50_ns["plant"] == 1000


def test_the_run_summary_takes_the_median_of_the_seconds_phases() -> None:
    stats = TickStats()
    assert stats.run_summary().phase_p50_ns == {}  # no second rolled yet
    for plant_ns in (40_050, 10_000, 30_070, 20_000, 50_000):  # a second each, one tick
        stats.record(0, 100 * US, False)
        stats.record_phases(1 * US, plant_ns, 1 * US, 1 * US, 1 * US, 0)
        stats.roll()
    run = stats.run_summary()
    # the median second's, at 100 ns resolution (as the run's lateness quantiles)
    assert run.phase_p50_ns["plant"] == 30_000 and run.phase_p99_ns["plant"] == 30_000
    assert run.phase_p50_ns["input"] == 1 * US


def test_the_run_statistics_do_not_grow_with_the_seconds() -> None:
    """A soak of an hour rolls 3,600 seconds: what the run keeps of them must not grow (a list
    of each second's phase figures grew 0.8 KB a second, 2.8 MiB an hour)."""
    import gc
    import tracemalloc

    stats = TickStats()

    def seconds(n: int, offset: int) -> None:
        for k in range(n):
            for j in range(3):
                stats.record(k, 1000 + j, False)
                stats.record_phases(*_us(20, 25 + (k + offset) % 7, 15, 30, 1), 0)
            stats.roll()

    seconds(50, 0)
    tracemalloc.start()
    try:
        seconds(50, 3)  # every bin this run will use is made
        gc.collect()  # (a full collection also empties the free lists: count what stays)
        before = tracemalloc.get_traced_memory()[0]
        seconds(3000, 5)
        gc.collect()
        grown = tracemalloc.get_traced_memory()[0] - before
    finally:
        tracemalloc.stop()
    assert grown < 20_000, f"the run's statistics grew {grown} B over 3,000 seconds"
    assert stats.run_summary().ticks == 3 * 3100


@pytest.mark.parametrize(
    ("work", "cpu", "wall", "phases", "medians", "expected"),
    [
        # 300 µs on the CPU over 1.6 ms of wall time: the processor was taken away
        (1_200 * US, 300 * US, 1_600 * US, _us(20, 25, 15, 1_100, 1), USUAL, "descheduled"),
        # on the CPU all along, its phases 12x their medians: the same work, slowed
        (1_100 * US, 1_500 * US, 1_550 * US, tuple(12 * p for p in USUAL), USUAL, "stretched"),
        # the usual mix itself needs more than the period: hilbridge's own
        (1_100 * US, 1_500 * US, 1_550 * US, _us(400, 400, 300, 50, 0), _us(400, 400, 400), "own"),
        # descheduled first, even when the medians are over the budget (a shared processor
        # inflates them too)
        (1_300 * US, 100 * US, 1_600 * US, (), _us(600, 600), "descheduled"),
        # on the CPU, 1.6x its usual work, the budget exceeded: not "many times", so own
        (1_100 * US, 1_500 * US, 1_550 * US, tuple(int(1.6 * p) for p in USUAL), USUAL, "own"),
        # one phase many times its own median (devices 900 µs, usually 200), the tick 2.1x
        # its medians: at that phase's usual pace it fits, so stretched in that phase
        (
            1_120 * US,
            1_100 * US,
            1_130 * US,
            _us(50, 30, 20, 900, 100),
            _us(45, 30, 23, 200, 227),
            "stretched",
        ),
        # ... but not when the tick would not have fit even at that phase's usual pace
        (
            1_700 * US,
            1_680 * US,
            1_710 * US,
            _us(850, 30, 20, 650, 150),
            _us(300, 30, 23, 200, 150),
            "own",
        ),
        # a phase usually empty (0 µs) that did 50 µs is not stretched by it (floor 20 µs)
        (
            1_100 * US,
            1_500 * US,
            1_550 * US,
            (*(int(1.6 * p) for p in USUAL[:4]), 50 * US),
            (*USUAL[:4], 0),
            "own",
        ),
        # a fast clock (no CPU time): descheduled cannot be told, the phases still can
        (1_100 * US, -1, 0, tuple(5 * p for p in USUAL), USUAL, "stretched"),
        # the first second, no medians yet, on the CPU: not classified
        (1_100 * US, 1_500 * US, 1_550 * US, USUAL, (), "unclassified"),
    ],
)
def test_the_overrun_rule(
    work: int,
    cpu: int,
    wall: int,
    phases: tuple[int, ...],
    medians: tuple[int, ...],
    expected: str,
) -> None:
    assert classify_overrun(work, cpu, wall, phases, medians, PERIOD) == expected


def test_a_tick_that_only_carries_an_earlier_ticks_lateness_is_a_late_start() -> None:
    """The ticks that catch up after a stall: on the CPU, their usual work (well within the
    period), but they start late; the stall is the tick's before them, not their own."""
    usual = sum(USUAL)
    args = (usual, usual, usual, USUAL, USUAL, PERIOD)
    assert classify_overrun(*args, lateness_ns=2_000 * US) == "late start"
    # its own work over the period at its usual pace, started late or not: its own
    own = (1_100 * US, 1_150 * US, 1_150 * US, tuple(int(1.6 * p) for p in USUAL), USUAL)
    assert classify_overrun(*own, PERIOD, lateness_ns=300 * US) == "own"
    # descheduled and stretched keep their order before it
    assert classify_overrun(usual, usual // 4, usual, USUAL, USUAL, PERIOD,
                            lateness_ns=2_000 * US) == "descheduled"  # fmt: skip
    slow = tuple(5 * p for p in USUAL)
    assert classify_overrun(sum(slow), sum(slow), sum(slow), slow, USUAL, PERIOD,
                            lateness_ns=900 * US) == "stretched"  # fmt: skip


def test_a_stall_that_makes_a_run_of_late_ticks_counts_once() -> None:
    stats = TickStats()
    ms = 1_000_000
    # one 4 ms stall: four late ticks catching up (4, 3, 2, 1.2 ms), then a lone 0.6 ms one
    for late in (0, 0, 4 * ms, 3 * ms, 2 * ms, 1.2 * ms, 0, 0.6 * ms, 0):
        stats.record(int(late), 50_000, late > 0)
    s = stats.roll()
    assert (s.stalls_over_0_5ms, s.stalls_over_1ms, s.stalls_over_3ms) == (2, 1, 1)
    assert stats.run_summary().stalls_over_1ms == 1


def test_a_ticks_medians_are_those_of_the_ticks_with_its_phase_mix() -> None:
    """Every tenth tick sends a report (mix 0x10): its devices phase is 300 µs, the others'
    30 µs. Its reference is the ticks that sent one too, not the idle ticks between them."""
    stats = TickStats()
    for second in range(3):
        for k in range(1000):
            heavy = k % 10 == 0
            devices = (300 + second) * US if heavy else 30 * US
            stats.record(0, 100 * US, False)
            stats.record_phases(7 * US, 20 * US, 20 * US, devices, 0, 0x10 if heavy else 0)
        assert stats.last_mix() == 0
        stats.roll()
    # the last two seconds rolled: 100 heavy ticks at 301 µs, 100 at 302 µs (the upper median)
    assert stats.mix_p50(0x10) == _us(7, 20, 20, 302, 0)
    assert stats.mix_p50(0) == _us(7, 20, 20, 30, 0)
    # a mix not seen in them: the medians of all the last second's ticks
    assert stats.mix_p50(0x30) == stats.last_phase_p50 == _us(7, 20, 20, 30, 0)

    # a heavy tick that ran at its mix's pace but woke late is a late start, not stretched
    # (it is 4.6x the idle ticks' medians); 4x its own mix's medians is stretched
    usual_heavy = stats.mix_p50(0x10)
    phases = _us(7, 20, 20, 300, 0)
    late = dict(lateness_ns=800 * US)
    assert classify_overrun(sum(phases), sum(phases), sum(phases), phases,
                            stats.mix_p50(0), PERIOD, **late) == "stretched"  # fmt: skip
    assert classify_overrun(sum(phases), sum(phases), sum(phases), phases,
                            usual_heavy, PERIOD, **late) == "late start"  # fmt: skip
    slow = tuple(4 * p for p in phases)
    assert classify_overrun(sum(slow), sum(slow), sum(slow), slow,
                            usual_heavy, PERIOD, **late) == "stretched"  # fmt: skip
    # a mix whose usual work itself exceeds the budget: own
    stats = TickStats()
    for k in range(1000):
        stats.record(0, 100 * US, False)
        stats.record_phases(7 * US, 20 * US, 20 * US, (1_200 if k == 0 else 30) * US, 0, k == 0)
    stats.roll()
    big = stats.mix_p50(1)
    assert classify_overrun(sum(big), sum(big), sum(big), big, big, PERIOD) == "own"
    assert classify_overrun(sum(big), sum(big), sum(big), big,
                            stats.mix_p50(0), PERIOD) == "stretched"  # fmt: skip


def test_the_emulator_records_each_ticks_jobs(tmp_path: Path) -> None:
    """A real tick's mix: the readings handed over, and a device's bit on the ticks it sent
    output of its own (Device.worked); the scheduler's overrun carries the mix's medians."""
    import time

    from hilbridge.devices.base import JOB_DEVICE_0, JOB_READINGS, Device, DeviceContext
    from hilbridge.devices.endpoints import SerialEndpoint
    from hilbridge.log.recorder import Recorder
    from hilbridge.model.plant import Plant
    from hilbridge.model.vehicle import load_vehicle
    from hilbridge.runtime.clock import FastClock
    from hilbridge.runtime.emulator import Emulator
    from hilbridge.runtime.step import PhysicsStep
    from hilbridge.sensors.suite import SensorSuite

    class Every(Device):
        sensors = ("compass",)

        def __init__(self, name: str, ctx: DeviceContext, n: int) -> None:
            super().__init__(name, ctx)
            self.n, self.k = n, 0

        def emit(self, t_ns: int) -> None:
            self.k += 1
            if self.k % self.n == 0:
                self.worked()

        def endpoint(self) -> SerialEndpoint:
            return SerialEndpoint(str(tmp_path / self.name), 9600, "test")

    ms = 1_000_000
    vehicle = load_vehicle("adelaide_auv")
    plant = Plant(vehicle, ms, 0)
    with Recorder(tmp_path / "emu.mcap") as rec:
        ctx = DeviceContext(rec, time.time_ns, plant.last_truth, lambda: plant.command)
        a, b = Every("a", ctx, 10), Every("b", ctx, 25)
        step = PhysicsStep(plant, SensorSuite.from_profile(vehicle, 0), rec, truth_every=100)
        emu = Emulator(step, [a, b], rec, FastClock())
        try:
            for k in range(200):
                emu.tick(k * ms)
        finally:
            emu.close()
    mixes = emu.scheduler.stats.mixes
    assert (a.job_bit, b.job_bit) == (JOB_DEVICE_0, JOB_DEVICE_0 << 1)
    assert [k for k, m in enumerate(mixes) if m & a.job_bit] == list(range(9, 200, 10))
    assert [k for k, m in enumerate(mixes) if m & b.job_bit] == list(range(24, 200, 25))
    # the compass reads at its own rate: its readings' ticks carry JOB_READINGS, others not
    readings = [k for k, m in enumerate(mixes) if m & JOB_READINGS]
    assert 0 < len(readings) < 200
