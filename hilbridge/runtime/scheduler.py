"""The fixed-rate loop: absolute deadlines in integer nanoseconds, lateness measured every tick.

Tick k is due at k·period (never "last wake-up + period"), so the rate never drifts. A tick
that starts after the next one is already due is *missed*: the loop does not skip physics to
catch up with the wall clock, it runs the late ticks back to back, and counts them. A tick
whose work ends after the next deadline is an *overrun*.
"""

from __future__ import annotations

import contextlib
import gc
import time
from collections.abc import Callable
from dataclasses import dataclass

from hilbridge.runtime.clock import Clock
from hilbridge.runtime.stats import SecondRoll, TickStats, TickSummary, frozen_gc

#: young objects allowed to pile up before a spare moment collects them (CPython's default)
_GC_YOUNG_THRESHOLD = 700


@dataclass(frozen=True)
class Overrun:
    tick: int
    deadline_ns: int
    lateness_ns: int
    work_ns: int
    missed: bool
    #: CPU time the loop's thread had over ``cpu_wall_ns`` of wall time, from before the
    #: wait's spin (or an earlier tick's, when the loop had no time to spare) to the end of
    #: this tick; far below it, the thread was not running (preempted, or the hypervisor took
    #: the processor), not slow. -1: not measured (a fast clock)
    cpu_ns: int = -1
    cpu_wall_ns: int = 0
    #: the tick's work per phase (hilbridge.runtime.stats.PHASES), if the tick records them
    phase_ns: tuple[int, ...] = ()
    #: the phases' medians over the ticks of its phase mix (TickStats.mix_p50: the
    #: classification's reference), and that mix (hilbridge.devices.base.TickJobs' bits)
    phase_p50_ns: tuple[int, ...] = ()
    mix: int = 0
    #: what the loop did between the tick before and this one, if anything but wait: the
    #: second's statistics rolled ("roll") or a young-generation gc pass ("gc"), and how long
    #: it took (ns): time that shows as this tick's lateness
    after: str = ""
    after_ns: int = 0


class Scheduler:
    """Runs ``tick(t_ns)`` every ``period_ns`` of model time on ``clock``.

    ``on_second(t_ns, summary)`` receives each second's tick statistics (``t_ns`` the
    second's end), a few ticks later: the roll is done a sort at a time in the gaps after
    ticks with time to spare (:meth:`SecondRoll.step`). ``on_overrun`` receives each overrun.
    Both run on the tick's thread, after a tick's work, so keep them light.
    """

    def __init__(
        self,
        clock: Clock,
        period_ns: int,
        tick: Callable[[int], None],
        *,
        on_second: Callable[[int, TickSummary], None] | None = None,
        on_overrun: Callable[[Overrun], None] | None = None,
        gc_in_loop: bool = False,
    ) -> None:
        if period_ns <= 0:
            raise ValueError(f"tick period must be > 0 ns, got {period_ns}")
        self.clock = clock
        self.period_ns = period_ns
        self.tick = tick
        self.on_second = on_second
        self.on_overrun = on_overrun
        self.gc_in_loop = gc_in_loop
        self.stats = TickStats()
        self.ticks = 0
        self.missed = 0
        self.overruns = 0
        self._stop = False
        #: the tick that followed the last roll / gc pass, and what that took (Overrun.after)
        self._after_k = -1
        self._after = ""
        self._after_ns = 0

    def stop(self) -> None:
        """Ask the loop to end after the current tick (safe from a signal handler)."""
        self._stop = True

    @property
    def stopping(self) -> bool:
        return self._stop

    def run(self, end_ns: int | None = None) -> TickSummary:
        """Run until ``end_ns`` of model time (inclusive), or until :meth:`stop`."""
        clock, period, tick = self.clock, self.period_ns, self.tick
        stats = self.stats
        record = stats.record
        now = clock.now_ns
        # the thread CPU clock costs a system call (4-11 µs here): it is read in the wait,
        # before the spin (RealtimeClock.spin_cpu_ns), and again only at the end of an overrun
        cpu = time.thread_time_ns if getattr(clock, "realtime", False) else None
        roll = SecondRoll(stats, self.on_second)
        k = self.ticks
        # A gc pass inside a tick stalls it for milliseconds (realtime-limits.md): collect the
        # young generation only between ticks that have time to spare (frozen_gc).
        with frozen_gc() if not self.gc_in_loop else contextlib.nullcontext():
            if k == 0:
                clock.restart()  # model time 0 is now, after the set-up above
            while not self._stop:
                deadline = k * period
                if end_ns is not None and deadline > end_ns:
                    break
                lateness = clock.wait_until(deadline)
                tick(deadline)
                work = now() - deadline - lateness
                missed = lateness >= period
                overrun = lateness + work > period
                record(lateness, work, overrun)
                k += 1
                self.ticks = k
                if overrun:
                    self.overruns += 1
                    if missed:
                        self.missed += 1
                    if self.on_overrun is not None:
                        self.on_overrun(self._overrun(k - 1, deadline, lateness, work, cpu))
                if deadline >= roll.next_ns:  # a second's end: its ticks taken for the roll
                    t_roll = now()
                    roll.start(deadline)
                    self._mark(k, "roll", now() - t_roll)
                elif roll.pending and lateness + work < period // 2:
                    # the rest of the roll, a sort at a time, between ticks with time to spare
                    t_roll = now()
                    roll.step()
                    self._mark(k, "roll", now() - t_roll)
                elif (
                    not self.gc_in_loop
                    and lateness + work < period // 2
                    and gc.get_count()[0] > _GC_YOUNG_THRESHOLD
                ):
                    t_gc = now()
                    gc.collect(0)
                    self._mark(k, "gc", now() - t_gc)
        roll.finish()
        stats.roll()
        return stats.run_summary()

    def _mark(self, k: int, what: str, took_ns: int) -> None:
        self._after_k, self._after, self._after_ns = k, what, took_ns

    def _overrun(
        self,
        k: int,
        deadline: int,
        lateness: int,
        work: int,
        cpu: Callable[[], int] | None,
    ) -> Overrun:
        clock, stats = self.clock, self.stats
        used, over = -1, 0
        ref = getattr(clock, "spin_cpu_ns", -1)
        if cpu is not None and ref >= 0:
            used = cpu() - ref
            over = clock.now_ns() - clock.spin_at_ns  # type: ignore[attr-defined]
        return Overrun(
            k,
            deadline,
            lateness,
            work,
            lateness >= self.period_ns,
            used,
            over,
            stats.last_phases(),
            stats.mix_p50(mix := stats.last_mix()),
            mix,
            *((self._after, self._after_ns) if self._after_k == k else ()),
        )
