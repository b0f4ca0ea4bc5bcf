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
    """The second's roll runs between ticks: a slow step of it (here its hook sleeps 3 ms)
    makes the next tick late, and that tick's overrun says so, with how long the step took."""
    import time

    got: list[Overrun] = []
    seconds: list[int] = []

    def on_second(t_ns: int, summary: TickSummary) -> None:
        seconds.append(t_ns)
        time.sleep(0.003)

    s = Scheduler(RealtimeClock(), MS, lambda t: None, on_second=on_second, on_overrun=got.append)
    s.run(end_ns=1_100 * MS)
    assert seconds == [1_000 * MS]  # the second's end, whenever its summary was ready
    after_roll = [o for o in got if o.after == "roll" and o.after_ns >= 3 * MS]
    assert len(after_roll) == 1 and after_roll[0].lateness_ns >= 2 * MS
    # the hook runs in the roll's last step, a few gaps after the second's end
    assert 1_001 <= after_roll[0].tick <= 1_020
    # the other steps are short: no overrun of theirs says it came after a long roll
    assert all(o.after_ns < 3 * MS for o in got if o is not after_roll[0])


def test_the_roll_runs_a_piece_per_gap_and_gives_what_it_gave_at_once() -> None:
    """The real-time loop's roll, spread over the gaps between ticks, gives the summary the
    whole roll gives for the same ticks; the ticks after the second's end count in the next."""
    from hilbridge.runtime.stats import SecondRoll, TickStats

    def filled(n: int) -> TickStats:
        st = TickStats()
        for i in range(n):
            st.record((i * 7919) % 1_300_000, 50_000 + (i * 104_729) % 40_000, i % 97 == 0)
            st.append_phases((*((i * p) % 9_000 for p in (3, 5, 7, 11, 13)), i % 4))
        return st

    whole = filled(1_000).roll()
    got: list[tuple[int, TickSummary]] = []
    st = filled(1_000)
    roll = SecondRoll(st, lambda t, summ: got.append((t, summ)))
    assert roll.start(1_000 * MS) and roll.pending
    st.record(5, 6, False)  # a tick after the second's end: the next second's
    steps = 1
    while roll.pending:
        roll.step()
        steps += 1
    assert got == [(1_000 * MS, whole)]
    assert steps >= 7  # a sort per step: the lateness, the work and each phase
    assert st.roll().ticks == 1 and st.run_summary().ticks == 1_001
