"""The machine's own floor for a real-time loop: how often the processor the emulator runs on
is taken away, with no hilbridge code involved. Compare bench_realtime's overruns with these.

    python benchmarks/bench_platform.py [--seconds 30] [--rt-priority N]
    python benchmarks/bench_platform.py --gaps-json [--seconds 10]
    python benchmarks/bench_platform.py --ticks-json [--seconds 10]

``--gaps-json``: the gap probe alone, its gaps (ns) as one JSON line (bench_realtime.py
``--against-platform`` runs it in windows between the bridge's).

``--ticks-json``: a probe that *waits as the bridge does*: hilbridge's own fixed-rate loop
(:class:`hilbridge.runtime.scheduler.Scheduler` on the real-time clock's hybrid wait, a sleep
then a 0.5 ms spin, its gc policy, its per-second roll) at 1 kHz with an empty tick; its run
summary (stalls over 0.5, 1, 3 ms as runs of late ticks, max lateness, missed ticks) as one
JSON line. The gap probe spins all the time, so its processor never goes idle; a loop that
sleeps lets it idle between ticks, and on a virtual machine an idle processor is given back to
the host, whose wake-up can be late: this probe pays that as the bridge does, the gap probe not.

On the last processor (where ``hilbridge run`` pins its loop), with gc off:

* gaps: a loop that only reads the clock; a gap is time the thread did not run;
* fixed work: the same ~60 µs of Python arithmetic timed again and again; a run many times
  longer than the median is the processor slowed or taken away while the work ran (a virtual
  machine's host can take it without the guest seeing a context switch).
"""

from __future__ import annotations

import argparse
import gc
import json
import os
import sys
import time


def gaps(seconds: float) -> list[int]:
    now = time.perf_counter_ns
    t0 = last = now()
    out = []
    while last - t0 < seconds * 1e9:
        t = now()
        if t - last > 200_000:
            out.append(t - last)
        last = t
    return out


def hybrid_ticks(seconds: float, spin_ns: int | None = None) -> dict[str, int]:
    """hilbridge's loop with nothing to do (module docstring, ``--ticks-json``); ``spin_ns``:
    its wait's spin instead of the clock's default (a whole period or more: it never sleeps)."""
    import sys
    from pathlib import Path

    sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
    from hilbridge.runtime.clock import RealtimeClock
    from hilbridge.runtime.scheduler import Scheduler

    gc.enable()  # the Scheduler's own policy (frozen_gc) takes it from here
    clock = RealtimeClock() if spin_ns is None else RealtimeClock(spin_ns=spin_ns)
    loop = Scheduler(clock, 1_000_000, lambda t: None)
    summary = loop.run(round(seconds * 1e9))
    return summary.as_dict() | {"missed": loop.missed}


def fixed_work(seconds: float) -> list[int]:
    now = time.perf_counter_ns

    def work() -> float:
        s = 0.0
        for i in range(1500):
            s += i * 1.0001
        return s

    end = now() + seconds * 1e9
    out = []
    while now() < end:
        t = now()
        work()
        out.append(now() - t)
    return sorted(out)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seconds", type=float, default=30.0, help="per probe (default 30)")
    ap.add_argument("--gaps-json", action="store_true", help="the gap probe alone, as JSON")
    ap.add_argument(
        "--ticks-json", action="store_true", help="the bridge's loop with an empty tick, as JSON"
    )
    ap.add_argument("--spin-us", type=float, help="--ticks-json: the wait's spin (µs)")
    ap.add_argument(
        "--rt-priority",
        type=int,
        default=0,
        help="SCHED_FIFO at this priority (0: off). The gap probe never sleeps: at FIFO it "
        "shows the kernel's real-time throttling (sched_rt_runtime_us, by default 0.95 s of "
        "each second: a 50 ms gap a second), which a FIFO loop that spins all the time (hilbridge "
        "run --rt-priority with --wait spin) meets too",
    )
    args = ap.parse_args()
    cpu = sorted(os.sched_getaffinity(0))[-1]
    os.sched_setaffinity(0, {cpu})
    if args.rt_priority > 0:
        try:
            os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(args.rt_priority))
        except PermissionError as exc:
            sys.exit(
                f"bench_platform: --rt-priority {args.rt_priority}: {exc} (needs root or "
                "CAP_SYS_NICE)"
            )
    gc.disable()
    if args.ticks_json:
        spin = None if args.spin_us is None else round(args.spin_us * 1e3)
        got = hybrid_ticks(args.seconds, spin)
        print(json.dumps({"cpu": cpu, "seconds": args.seconds, **got}))
        return
    if args.gaps_json:
        print(json.dumps({"cpu": cpu, "seconds": args.seconds, "gaps_ns": gaps(args.seconds)}))
        return
    g = gaps(args.seconds)
    print(f"processor {cpu}, {args.seconds:.0f} s per probe")
    print(
        f"gaps (thread not running): 0.2-1 ms {sum(x < 1e6 for x in g)}, 1-3 ms "
        f"{sum(1e6 <= x < 3e6 for x in g)}, > 3 ms {sum(x >= 3e6 for x in g)}; "
        f"max {max(g, default=0) / 1e3:.0f} µs"
    )
    d = fixed_work(args.seconds)
    n, med = len(d), d[len(d) // 2]
    print(
        f"fixed work, {n} runs: p50 {med / 1e3:.0f} µs, p99 {d[int(n * 0.99)] / 1e3:.0f}, "
        f"p99.9 {d[int(n * 0.999)] / 1e3:.0f}, max {d[-1] / 1e3:.0f} µs; over 5x the median "
        f"{sum(x > 5 * med for x in d)}, over 1 ms {sum(x > 1e6 for x in d)}"
    )


if __name__ == "__main__":
    main()
