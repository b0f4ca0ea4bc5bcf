"""The fixed-rate loop on the fast clock (no sleeping in unit tests) and its statistics."""

from __future__ import annotations

from hilbridge.runtime.clock import FastClock, RealtimeClock
from hilbridge.runtime.scheduler import Overrun, Scheduler
from hilbridge.runtime.stats import TickStats, TickSummary

MS = 1_000_000


def test_ticks_at_absolute_deadlines() -> None:
    seen: list[int] = []
    s = Scheduler(FastClock(), MS, seen.append)
    summary = s.run(end_ns=2_000 * MS)
    assert seen == [k * MS for k in range(2001)]
    assert summary.ticks == 2001 and summary.overruns == 0


def test_per_second_summaries_and_stop() -> None:
    seconds: list[tuple[int, TickSummary]] = []
    s = Scheduler(
        FastClock(),
        MS,
        lambda t: s.stop() if t == 3_500 * MS else None,
        on_second=lambda t, summ: seconds.append((t, summ)),
    )
    s.run()
    assert [t for t, _ in seconds] == [1_000 * MS, 2_000 * MS, 3_000 * MS]
    assert seconds[0][1].ticks == 1001 and seconds[1][1].ticks == 1000
    assert s.ticks == 3501


class StallingClock(FastClock):
    """Fast clock whose 10th tick wakes 2.5 periods late (as a preempted process would)."""

    def __init__(self) -> None:
        super().__init__()
        self.calls = 0
        self.late = 0

    def wait_until(self, deadline_ns: int) -> int:
        self.calls += 1
        super().wait_until(deadline_ns)
        self.late = 2_500_000 if self.calls == 10 else 0
        return self.late

    def now_ns(self) -> int:
        return super().now_ns() + self.late


def test_late_ticks_are_counted_as_missed_not_skipped() -> None:
    overruns: list[Overrun] = []
    seen: list[int] = []
    s = Scheduler(StallingClock(), MS, seen.append, on_overrun=overruns.append)
    s.run(end_ns=20 * MS)
    assert len(seen) == 21  # no tick skipped
    assert [(o.tick, o.missed) for o in overruns] == [(9, True)]
    assert s.missed == 1


def test_run_summary_quantiles() -> None:
    stats = TickStats()
    for i in range(1000):
        stats.record(i * 1000, 50_000, False)  # lateness 0 … 999 µs
    stats.roll()
    run = stats.run_summary()
    assert run.ticks == 1000
    assert abs(run.lateness_p50_ns - 500_000) <= 1_000
    assert abs(run.lateness_p99_ns - 990_000) <= 1_000
    assert run.lateness_max_ns == 999_000 and run.work_p50_ns == 50_000


def test_realtime_clock_waits_for_the_deadline() -> None:
    clock = RealtimeClock()
    late = clock.wait_until(2 * MS)
    assert late >= 0 and clock.now_ns() >= 2 * MS  # behaviour only: no timing bound


def test_overrun_tells_work_on_the_cpu_from_time_off_it() -> None:
    # tick 2 spins for 3 ms (busy: on the CPU), tick 4 sleeps 3 ms (off the CPU, as a
    # descheduled thread would be). Only CPU time is compared, and only as a ratio of the
    # wall time it was measured over (from before the wait's spin to the tick's end), so a
    # loaded machine cannot make it fail.
    import time

    def tick(t_ns: int) -> None:
        k = t_ns // (10 * MS)
        if k == 2:
            end = time.perf_counter_ns() + 3 * MS
            while time.perf_counter_ns() < end:
                pass
        elif k == 4:
            time.sleep(0.003)

    overruns: list[Overrun] = []
    s = Scheduler(RealtimeClock(), 2 * MS, lambda t: tick(t * 5), on_overrun=overruns.append)
    s.run(end_ns=10 * MS)
    by_tick = {o.tick: o for o in overruns}
    spun, slept = by_tick[2], by_tick[4]
    assert spun.cpu_ns > 0 and slept.cpu_ns >= 0
    assert slept.cpu_wall_ns >= slept.work_ns  # the span starts before the tick
    assert slept.cpu_ns < slept.cpu_wall_ns / 2  # asleep: not on the CPU
    assert spun.cpu_ns / spun.cpu_wall_ns > slept.cpu_ns / slept.cpu_wall_ns


def test_fast_clock_reports_no_cpu_time() -> None:
    overruns: list[Overrun] = []
    s = Scheduler(StallingClock(), MS, lambda t: None, on_overrun=overruns.append)
    s.run(end_ns=20 * MS)
    assert overruns and all(o.cpu_ns == -1 for o in overruns)


def test_an_overrun_says_what_the_loop_did_before_it() -> None:
    """The second's roll runs between two ticks: a slow one (here its hook sleeps 3 ms) makes
    the next tick late, and that tick's overrun says so, with how long the roll took."""
    import time

    got: list[Overrun] = []
    s = Scheduler(
        RealtimeClock(),
        MS,
        lambda t: None,
        on_second=lambda t, summ: time.sleep(0.003),
        on_overrun=got.append,
    )
    s.run(end_ns=1_100 * MS)
    after_roll = [o for o in got if o.tick == 1_001]
    assert after_roll and after_roll[0].after == "roll"
    assert after_roll[0].after_ns >= 3 * MS and after_roll[0].lateness_ns >= 2 * MS
    # the ticks behind it carry no roll of their own
    assert all(o.after != "roll" for o in got if o.tick != 1_001)
