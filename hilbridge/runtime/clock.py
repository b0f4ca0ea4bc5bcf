"""Clocks: the scheduler's only source of time.

Model time is an integer count of nanoseconds since the run started (DESIGN.md). A clock turns a
model-time deadline into waiting:

* :class:`RealtimeClock` waits until the deadline on the monotonic clock. Its ``hybrid`` wait
  (the default) sleeps until ``spin_ns`` before the deadline and spins the rest: ``time.sleep``
  alone is late by 85 µs at the median and by milliseconds at p99.9 on this class of machine,
  the hybrid by under a microsecond at the median (shared/reference/realtime-limits.md). The
  spin costs about half a core at 1 kHz; the ``sleep`` wait (``hilbridge run --wait sleep``,
  or ``HILBRIDGE_WAIT=sleep`` in the environment) gives that back and takes the sleep's
  lateness: for a shared machine or a CI runner, where the spin only takes a core from others.
  The ``spin`` wait (``--wait spin``) never sleeps: a whole core, for a loop that has a
  processor to itself; it waits as the platform's own probe does (benchmarks/bench_platform.py),
  so no late wake-up from a sleep adds to what the platform takes.
* :class:`FastClock` does not wait at all: the identical loop runs as fast as it can
  (``--clock fast``: batch jobs, CI, re-simulation).

``wall_ns()`` is the wall clock (Unix epoch) that MCAP's publish_time records.
"""

from __future__ import annotations

import os
import time
from typing import Final, Literal, Protocol

#: spin this long before each deadline (the rest of the wait is a sleep)
DEFAULT_SPIN_NS = 500_000
#: read the thread CPU clock in a wait only with at least this long to spare
_CPU_READ_ROOM_NS = 50_000

Wait = Literal["hybrid", "sleep", "spin"]
#: how a real-time clock waits for a deadline: sleep, then spin (default); sleep only; or spin
#: only (never sleeps: a whole core)
WAITS: Final[tuple[Wait, ...]] = ("hybrid", "sleep", "spin")
#: the spin of the ``spin`` wait: longer than any wait, so it never sleeps
_SPIN_ALWAYS_NS = 1 << 62
#: the environment variable that chooses the wait when no option does (child processes
#: inherit it: a test suite or a CI job sets it once)
WAIT_ENV: Final = "HILBRIDGE_WAIT"


def resolve_wait(option: str | None = None) -> Wait:
    """The wait a real-time loop uses: ``option`` (``--wait``) if given, else
    ``$HILBRIDGE_WAIT`` if set and not empty, else ``hybrid``."""
    if option is not None:
        where, value = "--wait", option
    else:
        where, value = WAIT_ENV, os.environ.get(WAIT_ENV, "")
        if not value:
            return "hybrid"
    if value not in WAITS:
        raise ValueError(f"{where}: unknown wait {value!r} (hybrid, sleep or spin)")
    return value


class Clock(Protocol):
    #: whether model time is the wall's: then a tick's wall time can be compared with its
    #: thread's CPU time (a slow tick told from a descheduled one)
    realtime: bool

    def restart(self) -> None:
        """Model time 0 is now (the scheduler calls this when its loop starts)."""
        ...

    def now_ns(self) -> int:
        """Model time now (ns since start)."""
        ...

    def wait_until(self, deadline_ns: int) -> int:
        """Return when model time reaches ``deadline_ns``; the lateness (ns, ≥ 0)."""
        ...

    def wall_ns(self) -> int:
        """Wall-clock time (ns since the Unix epoch)."""
        ...


class RealtimeClock:
    """Model time runs with the monotonic clock from the moment of construction (or ``restart``).

    ``wait="sleep"`` sleeps the whole wait and spins not at all: no CPU between ticks, a later
    wake-up. It then reads no thread CPU clock either (that read costs a system call, which a
    sleep has no spare spin to hide in), so an overrun's report lacks its on-CPU share.
    ``wait="spin"`` spins the whole wait: never asleep, a whole core."""

    #: the wall clock: a tick's wall time can be compared with its thread's CPU time
    realtime = True

    def __init__(self, spin_ns: int = DEFAULT_SPIN_NS, wait: Wait = "hybrid") -> None:
        if wait not in WAITS:
            raise ValueError(f"unknown wait {wait!r} (hybrid, sleep or spin)")
        self.wait = wait
        #: the sleep wait is the hybrid one with nothing left to spin, the spin wait the one
        #: with nothing left to sleep
        self.spin_ns = {"hybrid": spin_ns, "sleep": 0, "spin": _SPIN_ALWAYS_NS}[wait]
        self._read_cpu = wait != "sleep"
        self._t0 = time.perf_counter_ns()
        #: the thread's CPU time and the model time, read in the wait before its spin (with
        #: time to spare: a thread_time_ns() call costs 4–11 µs here, a system call, so it
        #: stays off the tick's work); -1 until the first wait with room for it
        self.spin_cpu_ns = -1
        self.spin_at_ns = 0

    def restart(self) -> None:
        self._t0 = time.perf_counter_ns()

    def now_ns(self) -> int:
        return time.perf_counter_ns() - self._t0

    def wait_until(self, deadline_ns: int) -> int:
        perf = time.perf_counter_ns
        target = self._t0 + deadline_ns
        remaining = target - perf()
        if remaining > self.spin_ns:
            time.sleep((remaining - self.spin_ns) * 1e-9)
        # else keep the last reference: no time to spare (and never in a sleep wait)
        if self._read_cpu and remaining > _CPU_READ_ROOM_NS:
            self.spin_cpu_ns = time.thread_time_ns()
            self.spin_at_ns = perf() - self._t0
        now = perf()
        while now < target:
            now = perf()
        return now - target

    #: time.time_ns itself, no method around it (devices read it for every message they log)
    wall_ns = staticmethod(time.time_ns)


class FastClock:
    """Model time jumps to each deadline: no waiting, no lateness."""

    realtime = False

    def __init__(self) -> None:
        self._now = 0

    def restart(self) -> None:
        self._now = 0

    def now_ns(self) -> int:
        return self._now

    def wait_until(self, deadline_ns: int) -> int:
        if deadline_ns > self._now:
            self._now = deadline_ns
        return 0

    #: time.time_ns itself, no method around it (devices read it for every message they log)
    wall_ns = staticmethod(time.time_ns)


def make_clock(kind: str, wait: Wait = "hybrid") -> RealtimeClock | FastClock:
    """``realtime`` or ``fast`` (the ``--clock`` option); ``wait``: a real-time clock's."""
    if kind == "realtime":
        return RealtimeClock(wait=wait)
    if kind == "fast":
        return FastClock()
    raise ValueError(f"unknown clock {kind!r} (realtime or fast)")
