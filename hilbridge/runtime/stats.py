"""Tick statistics: lateness, work time and the work of each phase per tick, summarised per
second and for the run; the gc policy of the loops; the rule that classifies an overrun tick."""

from __future__ import annotations

import contextlib
import gc
from collections.abc import Callable, Iterable, Iterator, Sequence
from dataclasses import dataclass, field

from hilbridge.units import NS_PER_S

#: the phases of a tick, in the order they run (hilbridge.runtime.emulator.Emulator.tick):
#: input (every descriptor polled, every device's input handled, the thrust command), plant
#: (the integration step), sensors (truth, pose and the readings due, made and logged),
#: devices (readings handed over, every device's output), logging (the recorder link's pipe)
PHASES = ("input", "plant", "sensors", "devices", "logging")

#: the seconds of ticks a phase mix's medians are taken over (TickStats.mix_p50): two, so that
#: a mix that runs once a second (the 1 Hz messages' tick) has two ticks to compare with
MIX_SECONDS = 2

#: the run histograms have 100 ns bins up to 50 ms (the last bin holds everything beyond)
_BIN_NS = 100
_BINS = 500_000


def _count(bins: dict[int, int], value_ns: int) -> None:
    """One more value in ``bins`` (counts per :data:`_BIN_NS` bin, the last bin open)."""
    b = min(value_ns // _BIN_NS, _BINS)
    bins[b] = bins.get(b, 0) + 1


def _bin_quantile(counts: Iterable[tuple[int, int]], n: int, frac: float) -> int:
    """The ``frac`` quantile of the ``n`` values counted as (bin, count) pairs in bin order, at
    the bins' resolution: the lower edge of the bin that holds it (0 when ``n`` is 0). The
    run's lateness and work histograms (dense: ``enumerate``) and its phases' medians of the
    seconds (sparse: ``sorted(bins.items())``)."""
    if n <= 0:
        return 0
    target, seen = frac * (n - 1), 0
    for b, count in counts:
        seen += count
        if seen > target:
            return b * _BIN_NS
    return _BINS * _BIN_NS


def _quantile(sorted_values: list[int], q: float) -> int:
    if not sorted_values:
        return 0
    i = min(len(sorted_values) - 1, int(q * (len(sorted_values) - 1) + 0.5))
    return sorted_values[i]


@dataclass(frozen=True)
class TickSummary:
    """Lateness = wake-up time − deadline; work = time from wake-up to the end of the tick."""

    ticks: int
    overruns: int
    lateness_p50_ns: int
    lateness_p99_ns: int
    lateness_p999_ns: int
    lateness_max_ns: int
    work_p50_ns: int
    work_p99_ns: int
    work_max_ns: int
    #: stalls: runs of consecutive ticks late by more than 0.5, 1 and 3 ms, each run counted
    #: once (one stall of the platform makes a run of late ticks as the loop catches up; a
    #: run across a second's end counts in both seconds)
    stalls_over_0_5ms: int = 0
    stalls_over_1ms: int = 0
    stalls_over_3ms: int = 0
    #: per phase (:data:`PHASES`): its work's median and 99th percentile (ns); a run's
    #: summary gives the median over its seconds of each (at 100 ns resolution); empty when
    #: no phases were recorded
    phase_p50_ns: dict[str, int] = field(default_factory=dict)
    phase_p99_ns: dict[str, int] = field(default_factory=dict)

    def as_dict(self) -> dict[str, int]:
        """The flat form ``/runtime/ticks`` records: ``phase_<name>_p50_ns``, ``…_p99_ns``."""
        d = {k: v for k, v in self.__dict__.items() if not k.startswith("phase_")}
        for name, v in self.phase_p50_ns.items():
            d[f"phase_{name}_p50_ns"] = v
        for name, v in self.phase_p99_ns.items():
            d[f"phase_{name}_p99_ns"] = v
        return d


#: the lateness thresholds of TickSummary's stall counts
STALL_NS = (500_000, 1_000_000, 3_000_000)


def _stalls(late: list[int]) -> tuple[int, int, int]:
    """Runs of consecutive ticks later than each of :data:`STALL_NS` (in tick order)."""
    low = STALL_NS[0]
    over = [i for i, x in enumerate(late) if x > low]  # few: the rest is one C-speed pass
    out = [0, 0, 0]
    for j, threshold in enumerate(STALL_NS):
        prev = -2
        for i in over:
            if late[i] > threshold:
                if prev != i - 1:
                    out[j] += 1
                prev = i
    return out[0], out[1], out[2]


class TickStats:
    """Collects one (lateness, work) pair per tick, and the phases' work if the tick reports it
    (:meth:`record_phases`). Cheap on the tick path: a few appends."""

    def __init__(self) -> None:
        self._late: list[int] = []
        self._work: list[int] = []
        #: this second's ticks, one row each: the phases' work (:data:`PHASES` order, ns) then
        #: the tick's phase mix (the jobs that ran in it: hilbridge.devices.base.TickJobs). One
        #: list for the run (cleared at each roll), so :attr:`append_phases` stays valid
        self._rows: list[tuple[int, ...]] = []
        #: the tick's cheap record: ``append_phases((a, b, c, d, e, mix))``, a list append
        #: with no Python frame (the emulator's, every tick); :meth:`record_phases` is the same
        self.append_phases = self._rows.append
        #: the phase medians of the last second rolled, over all its ticks
        self.last_phase_p50: tuple[int, ...] = ()
        #: the last MIX_SECONDS seconds rolled, their rows each, newest first: the
        #: reference of :meth:`mix_p50`, whose answers are cached until the next roll
        self._ref: list[list[tuple[int, ...]]] = []
        self._mix_p50: dict[int, tuple[int, ...]] = {}
        #: per phase, the seconds' medians and 99th percentiles as counts per 100 ns bin
        #: (sparse): the run summary's median over the seconds of each, in memory that does
        #: not grow with the run's length (a list of each second's two dicts grew 0.8 KB a
        #: second: 2.8 MiB an hour, bench_soak.py)
        self._second_p50: dict[str, dict[int, int]] = {n: {} for n in PHASES}
        self._second_p99: dict[str, dict[int, int]] = {n: {} for n in PHASES}
        self._seconds_with_phases = 0
        self._overruns = 0
        self._run_hist = [0] * (_BINS + 1)
        self._run_work_hist = [0] * (_BINS + 1)
        self._run_ticks = 0
        self._run_overruns = 0
        self._run_max_late = 0
        self._run_max_work = 0
        self._run_stalls = [0, 0, 0]

    def record(self, lateness_ns: int, work_ns: int, overrun: bool) -> None:
        self._late.append(lateness_ns)
        self._work.append(work_ns)
        # the run histograms are updated here, a tick at a time, not in roll(): folding a
        # second's worth at once would itself stall one tick every second
        self._run_hist[min(lateness_ns // _BIN_NS, _BINS)] += 1
        self._run_work_hist[min(work_ns // _BIN_NS, _BINS)] += 1
        if overrun:
            self._overruns += 1

    def record_phases(self, a: int, b: int, c: int, d: int, e: int, mix: int = 0) -> None:
        """The work of each phase of the tick just run (ns, in :data:`PHASES` order), and its
        phase mix (the ``JOB_*`` bits of the jobs that ran in it)."""
        self._rows.append((a, b, c, d, e, mix))

    @property
    def phases(self) -> tuple[list[int], ...]:
        """This second's ticks' work, one list per phase (:data:`PHASES`)."""
        return tuple([r[i] for r in self._rows] for i in range(len(PHASES)))

    @property
    def mixes(self) -> list[int]:
        """This second's ticks' phase mixes, in tick order."""
        return [r[-1] for r in self._rows]

    def last_phases(self) -> tuple[int, ...]:
        """The phases' work of the last tick recorded (empty if none)."""
        rows = self._rows
        return rows[-1][:-1] if rows else ()

    def last_mix(self) -> int:
        """The phase mix of the last tick recorded (0 if none)."""
        rows = self._rows
        return rows[-1][-1] if rows else 0

    def mix_p50(self, mix: int) -> tuple[int, ...]:
        """The phases' medians over the ticks of phase mix ``mix`` in the last
        :data:`MIX_SECONDS` seconds rolled (the overrun rule's reference: a tick is compared
        with ticks that ran the same jobs); the medians of all the last second's ticks if
        none of them had that mix; empty before the first roll. Computed on the first call
        for a mix after a roll (an overrun's, on the tick's thread: rare), then cached."""
        got = self._mix_p50.get(mix)
        if got is not None:
            return got
        rows = [r for second in self._ref for r in second if r[-1] == mix]
        if rows:
            got = tuple(_quantile(sorted(r[i] for r in rows), 0.5) for i in range(len(PHASES)))
        else:
            got = self.last_phase_p50
        self._mix_p50[mix] = got
        return got

    def roll(self) -> TickSummary:
        """Summary of the ticks since the last roll (one second's worth), folded into the run:
        :meth:`roll_steps` all at once."""
        steps = self.roll_steps()
        for got in steps:
            if got is not None:
                return got
        raise AssertionError("roll_steps ended without its summary")  # pragma: no cover

    def roll_steps(self) -> Iterator[TickSummary | None]:
        """:meth:`roll` in pieces of one sort each, for the real-time loop to run between
        ticks with time to spare (all at once it takes 0.5–1.5 ms here: a late tick every
        second). The first step takes the second's ticks (those recorded after it count in
        the next second) and costs a list copy; each later step yields None, the last the
        summary, with the run's figures and the phase mixes' reference updated."""
        late, work, overruns = self._late, self._work, self._overruns
        self._late, self._work, self._overruns = [], [], 0
        rows = self._rows.copy()
        self._rows.clear()  # the same list: append_phases stays bound to it
        yield None
        stalls = _stalls(late)
        late.sort()
        yield None
        work.sort()
        p50: dict[str, int] = {}
        p99: dict[str, int] = {}
        for i, name in enumerate(PHASES if rows else ()):
            yield None
            ordered = sorted([r[i] for r in rows])
            p50[name], p99[name] = _quantile(ordered, 0.5), _quantile(ordered, 0.99)
        if late:
            self._run_max_late = max(self._run_max_late, late[-1])
            self._run_max_work = max(self._run_max_work, work[-1])
        self._run_ticks += len(late)
        self._run_overruns += overruns
        self._run_stalls = [a + b for a, b in zip(self._run_stalls, stalls, strict=True)]
        if rows:
            self.last_phase_p50 = tuple(p50.values())
            for name in PHASES:
                _count(self._second_p50[name], p50[name])
                _count(self._second_p99[name], p99[name])
            self._seconds_with_phases += 1
            self._ref.insert(0, rows)
            del self._ref[MIX_SECONDS:]
            self._mix_p50 = {}
        yield TickSummary(
            ticks=len(late),
            overruns=overruns,
            lateness_p50_ns=_quantile(late, 0.5),
            lateness_p99_ns=_quantile(late, 0.99),
            lateness_p999_ns=_quantile(late, 0.999),
            lateness_max_ns=late[-1] if late else 0,
            work_p50_ns=_quantile(work, 0.5),
            work_p99_ns=_quantile(work, 0.99),
            work_max_ns=work[-1] if work else 0,
            stalls_over_0_5ms=stalls[0],
            stalls_over_1ms=stalls[1],
            stalls_over_3ms=stalls[2],
            phase_p50_ns=p50,
            phase_p99_ns=p99,
        )

    def run_summary(self) -> TickSummary:
        """The whole run so far (from the per-second rolls), quantiles at 100 ns resolution."""

        def q(hist: list[int], frac: float) -> int:
            return _bin_quantile(enumerate(hist), self._run_ticks, frac)

        h, w = self._run_hist, self._run_work_hist
        n = self._seconds_with_phases

        def median(bins: dict[str, dict[int, int]]) -> dict[str, int]:
            return {k: _bin_quantile(sorted(bins[k].items()), n, 0.5) for k in PHASES} if n else {}

        p50, p99 = median(self._second_p50), median(self._second_p99)
        return TickSummary(
            ticks=self._run_ticks,
            overruns=self._run_overruns,
            lateness_p50_ns=q(h, 0.5),
            lateness_p99_ns=q(h, 0.99),
            lateness_p999_ns=q(h, 0.999),
            lateness_max_ns=self._run_max_late,
            work_p50_ns=q(w, 0.5),
            work_p99_ns=q(w, 0.99),
            work_max_ns=self._run_max_work,
            stalls_over_0_5ms=self._run_stalls[0],
            stalls_over_1ms=self._run_stalls[1],
            stalls_over_3ms=self._run_stalls[2],
            phase_p50_ns=p50,
            phase_p99_ns=p99,
        )


class SecondRoll:
    """The per-second roll both loops share: when model time passes the next whole second,
    the statistics are rolled and handed to ``on_second(t_ns, summary)``."""

    def __init__(
        self,
        stats: TickStats,
        on_second: Callable[[int, TickSummary], None] | None,
        t_ns: int = 0,
    ) -> None:
        self.stats = stats
        self.on_second = on_second
        self.next_ns = (t_ns // NS_PER_S + 1) * NS_PER_S
        self._steps: Iterator[TickSummary | None] | None = None
        self._t_ns = 0

    def __call__(self, t_ns: int) -> bool:
        """Roll if ``t_ns`` has reached the next second, all at once; whether it did."""
        if not self.start(t_ns):
            return False
        self.finish()
        return True

    def start(self, t_ns: int) -> bool:
        """If ``t_ns`` has reached the next second, take its ticks (the roll's first step:
        cheap) and leave the rest :attr:`pending` for :meth:`step`; whether it did. A roll
        still pending from the second before is finished first."""
        if t_ns < self.next_ns:
            return False
        self.finish()
        self.next_ns += NS_PER_S
        self._t_ns = t_ns
        self._steps = self.stats.roll_steps()
        next(self._steps)
        return True

    @property
    def pending(self) -> bool:
        """A roll started and not yet handed to ``on_second``."""
        return self._steps is not None

    def step(self) -> None:
        """One more piece of the pending roll (one sort); the last hands the summary to
        ``on_second``, with the model time of the second's end."""
        steps = self._steps
        if steps is None:
            return
        summary = next(steps)
        if summary is not None:
            self._steps = None
            if self.on_second is not None:
                self.on_second(self._t_ns, summary)

    def finish(self) -> None:
        """The pending roll's remaining steps, at once."""
        while self._steps is not None:
            self.step()


@contextlib.contextmanager
def frozen_gc(*, disable: bool = True) -> Iterator[None]:
    """The loops' gc policy: what the set-up allocated is collected and frozen (the old
    generations stay small), and with ``disable`` the automatic collector is off — the
    fixed-rate loop then collects the young generation itself between ticks with time to
    spare, since a pass inside a tick stalls it for milliseconds (realtime-limits.md). The
    collector's state before is restored after."""
    was_enabled = gc.isenabled()
    gc.collect()
    gc.freeze()
    if disable:
        gc.disable()
    try:
        yield
    finally:
        if was_enabled:
            gc.enable()
        gc.unfreeze()


#: an overrun tick is *descheduled* when its thread ran for less than this share of its wall
#: time (what the thread CPU clock says from before the spin to the tick's end)
DESCHEDULED_BELOW = 0.5
#: … *stretched* when, on the CPU, its work is at least this many times the medians of its
#: phase mix's phases (the whole tick), or one phase's work this many times its own median
STRETCHED_AT = 3.0
#: a phase's median below this counts as this much in the one-phase test (a phase that is
#: usually empty, 0 µs, is not "stretched" by a few µs of work)
PHASE_FLOOR_NS = 20_000


def classify_overrun(
    work_ns: int,
    cpu_ns: int,
    wall_ns: int,
    phase_ns: Sequence[int],
    phase_p50_ns: Sequence[int],
    period_ns: int,
    lateness_ns: int = 0,
) -> str:
    """Why a tick overran (its lateness at start plus its work over the period), by this rule,
    in this order. ``phase_p50_ns`` are the medians of its *phase mix*: each phase's median
    over the ticks of the last two seconds that ran the same jobs (the same devices sent
    output, readings were handed over or not, input handled or not, the recorder pumped or
    not: :meth:`TickStats.mix_p50`, ``JOB_*`` in hilbridge.devices.base), so a tick that
    sends a status report and two MAVLink messages is compared with the ticks that do that,
    not with the idle ticks between them:

    * ``descheduled``: its thread was on the CPU for less than :data:`DESCHEDULED_BELOW` of
      the wall time ``wall_ns`` over which ``cpu_ns`` was measured (from before the wait's
      spin to the end of the tick: a late wake-up counts) — the platform took the processor
      (first: a processor shared with other work inflates the medians below as well);
    * ``own``: on the CPU, and its mix's medians add up to more than the period — the usual
      work of ticks like it does not fit;
    * ``stretched``: on the CPU, but its work (the phases' sum, else ``work_ns``) is at least
      :data:`STRETCHED_AT` times its mix's medians — the same work ran slower (a slowed
      processor, cache misses, a hypervisor's steal the guest does not see); or the phases
      that ran at least :data:`STRETCHED_AT` times their own medians (a median under
      :data:`PHASE_FLOOR_NS` counted as that) hold its overrun: at their usual pace, the
      tick's work would have fit the period (a 250 µs tick whose devices phase took 900 µs
      instead of 200 was slowed in that phase, though it is not 3x its whole medians);
    * ``late start``: on the CPU, at its mix's usual pace, its own work within the period,
      but it started ``lateness_ns`` late — a late wake-up, or the ticks before it ran over
      and this one carries their lateness (the run of ticks that catches up after a stall:
      the stall is classed on the tick that had it, not again on each tick behind it);
    * ``own`` otherwise: on the CPU, at its mix's usual pace, its work alone over the period.

    ``cpu_ns`` < 0 (no CPU time measured: a fast clock) skips the descheduled test; an
    on-CPU tick before any phase medians exist (the first second) is ``unclassified``.
    """
    if cpu_ns >= 0 and wall_ns > 0 and cpu_ns < DESCHEDULED_BELOW * wall_ns:
        return "descheduled"
    usual = sum(phase_p50_ns)
    if phase_p50_ns and usual > period_ns:
        return "own"
    if not phase_p50_ns:
        return "unclassified"
    done = sum(phase_ns) if phase_ns else work_ns
    if done >= STRETCHED_AT * usual:
        return "stretched"
    # one phase stretched (its work many times its own median) and, at its usual pace, the
    # tick would have fit: the same work of that phase ran slower, not hilbridge's own
    excess = sum(
        p - m
        for p, m in zip(phase_ns, phase_p50_ns, strict=False)
        if p >= STRETCHED_AT * max(m, PHASE_FLOOR_NS)
    )
    if excess and work_ns - excess <= period_ns:
        return "stretched"
    if lateness_ns > 0 and work_ns <= period_ns:
        return "late start"
    return "own"
