"""Keep the real-time loop and the work around it on different processors.

On a 2-core machine, waking the recorder process (or a client) can preempt the tick on its own
core for a millisecond or more. The emulator therefore runs on one processor of its own (the
last one it may use) and starts its helpers on the others, at a lower priority. Optionally it
asks for SCHED_FIFO (needs CAP_SYS_NICE / root); the loop sleeps part of every tick, so RT
throttling does not bite as it would with a pure spin (shared/reference/realtime-limits.md).
"""

from __future__ import annotations

import os
from dataclasses import dataclass
from pathlib import Path


@dataclass(frozen=True)
class Placement:
    loop_cpus: frozenset[int]
    helper_cpus: frozenset[int]


def plan_placement() -> Placement | None:
    """The loop on the last allowed CPU, helpers on the rest; None with a single CPU."""
    if not hasattr(os, "sched_getaffinity"):
        return None
    allowed = sorted(os.sched_getaffinity(0))
    if len(allowed) < 2:
        return None
    return Placement(frozenset(allowed[-1:]), frozenset(allowed[:-1]))


def pin_self(cpus: frozenset[int]) -> None:
    os.sched_setaffinity(0, cpus)


def helper_preexec(cpus: frozenset[int] | None, nice: int = 10):  # type: ignore[no-untyped-def]
    """A ``preexec_fn`` for helper processes: other CPUs, lower priority."""

    def apply() -> None:
        if cpus:
            os.sched_setaffinity(0, cpus)
        os.nice(nice)

    return apply


def set_timer_slack(ns: int = 1) -> bool:
    """Linux: let sleeps end as close to their deadline as the timer allows (the default slack
    of 50 µs is paid on every tick's sleep). True if it was set."""
    try:
        import ctypes

        libc = ctypes.CDLL(None, use_errno=True)
        return bool(libc.prctl(29, ctypes.c_ulong(ns), 0, 0, 0) == 0)  # PR_SET_TIMERSLACK
    except (OSError, AttributeError):
        return False


def set_fifo(priority: int) -> None:
    """SCHED_FIFO at ``priority`` for this process; raises PermissionError without the right."""
    os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(priority))


def check_fifo(priority: int) -> None:
    """Refuse a SCHED_FIFO ``priority`` this process cannot take, before the run opens anything:
    it is taken and at once given back (the run takes it for good in :func:`set_fifo`)."""
    from hilbridge.errors import RealtimeError

    lo, hi = os.sched_get_priority_min(os.SCHED_FIFO), os.sched_get_priority_max(os.SCHED_FIFO)
    if not lo <= priority <= hi:
        raise RealtimeError(f"--rt-priority {priority}: SCHED_FIFO takes {lo}..{hi}")
    policy, param = os.sched_getscheduler(0), os.sched_getparam(0)
    try:
        os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(priority))
    except OSError as exc:
        raise RealtimeError(
            f"--rt-priority {priority}: SCHED_FIFO refused ({exc.strerror}); it needs root or "
            "CAP_SYS_NICE (e.g. sudo setcap cap_sys_nice+ep on the python binary), or run "
            "without --rt-priority"
        ) from exc
    os.sched_setscheduler(0, policy, param)


def rt_throttle_warning(priority: int, wait: str, proc: Path = Path("/proc/sys/kernel")) -> str:
    """Why ``--rt-priority`` with ``--wait spin`` stalls the loop, if it does here ('' if not):
    a SCHED_FIFO thread that never sleeps meets the kernel's real-time throttling, which stops
    it for ``sched_rt_period_us - sched_rt_runtime_us`` of each period (by default 50 ms of
    every second; measured here: ``benchmarks/bench_platform.py --rt-priority 50``). The
    hybrid wait sleeps part of every tick and stays under the budget."""
    if priority <= 0 or wait != "spin":
        return ""
    try:
        runtime = int((proc / "sched_rt_runtime_us").read_text())
        period = int((proc / "sched_rt_period_us").read_text())
    except (OSError, ValueError):
        return ""
    if runtime < 0 or runtime >= period:  # -1: throttling off
        return ""
    stop_ms = (period - runtime) / 1e3
    return (
        f"warning: --rt-priority {priority} with --wait spin: a SCHED_FIFO loop that never "
        f"sleeps is throttled by the kernel, stopped for {stop_ms:.0f} ms of every "
        f"{period / 1e6:g} s (sched_rt_runtime_us = {runtime} of sched_rt_period_us = "
        f"{period}); use --wait hybrid with --rt-priority, or turn the throttling off "
        "(sysctl kernel.sched_rt_runtime_us=-1) on a machine where the loop may not hang it"
    )
