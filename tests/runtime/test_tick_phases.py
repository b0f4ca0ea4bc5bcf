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
