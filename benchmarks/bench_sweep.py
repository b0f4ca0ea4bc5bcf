"""Sweep benchmark (issue 17, items 7 and 8), every figure a ratio within this one run.

    python benchmarks/bench_sweep.py [--runs 32] [--rows 10000] [--overhead-runs 6]
                                     [--seconds 3] [--skip scaling,overhead,memory,...]

Prints:
  * one run's loop, as ratios to the model's fast path alone (hilbridge.model.fast, steps/s):
    `simulate` with full logging (MCAP: truth every step, pose at 50 Hz, every sensor, as
    `hilbridge sim` and a sweep's kept logs write it, inline; and through a recorder process,
    as `hilbridge sim --log-process` does, timed until that has finished the file), and
    a run as a sweep without --keep-logs flies it (hilbridge.sweep.run.simulate_tapped: no
    MCAP, only the sensors its yields read, the truth every 10th step, no pose) yielding
    metrics only (no sensor) and identify from the onboard path (the ADXL202 alone); targets
    ≥ 0.35× (full) and ≥ 0.7× (metrics only); the CPU per step of the full-logging runs (the
    loop's thread and process inline; the loop's thread and the recorder process with
    --log-process: which of the two sets the pace); and a profile of the full-logging (inline)
    and metrics-only loops by part (model, sensors, JSON, MCAP writer);
  * start-up: `hilbridge --version` and `--help` against `python -c pass` (target ≤ 3×);
  * a sweep of --runs runs (the paper's 41 s experiment, metrics only) on a LocalCluster of 1
    and of 2 workers: runs per second and the speed-up (target ≥ 1.8× on 2 cores);
  * the overhead per task: --overhead-runs 40 s missions run by `run_row` in a plain loop in
    this process against the same runs on a 1-worker LocalCluster (target ≤ 5 %);
  * the client's memory while it collects --rows rows of very short runs (flat).
Timing figures need a quiet machine.
"""

from __future__ import annotations

import argparse
import cProfile
import os
import pstats
import resource
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from hilbridge.log.recorder import Recorder
from hilbridge.mission import build_plan
from hilbridge.model.fast import FastModel
from hilbridge.model.vehicle import load_vehicle
from hilbridge.profiles import load_mission_profile
from hilbridge.sim import CHUNK_SIZE, open_log, simulate
from hilbridge.sweep.engine import SweepOptions, _cluster, _dask_rows
from hilbridge.sweep.run import run_row, setup_run, simulate_tapped
from hilbridge.sweep.spec import SweepSpec, load_spec
from hilbridge.sweep.version import code_version

DT = 1e-3

SPEC = """
[sweep]
name = "bench"
duration_s = {duration}
samples = {samples}
yields = ["{yields}"]
"""


def fast_rate(seconds: float) -> float:
    v = load_vehicle("adelaide_auv")
    fast = FastModel(v)
    lag = fast.lag_factors(DT)
    tau_cmd = fast.wrench([9.43, 9.43, 0.0, 0.0, 0.0, 0.0])
    state, tau, cur = (0.0,) * 12, (0.0,) * 6, (0.0, 0.0, 0.0)
    step = fast.step
    n = 0
    t0 = time.perf_counter()
    while time.perf_counter() - t0 < seconds:
        for _ in range(1000):
            state, _, tau = step(state, tau, tau_cmd, cur, DT, lag)
        n += 1000
    return n / (time.perf_counter() - t0)


#: µs per step of each inline full-logging run: CPU of the loop's thread, of the whole process
#: (its MCAP chunk thread's compression too)
INLINE_CPU: list[tuple[float, float]] = []
#: µs per step of each --log-process run, by kind ("full", "full-pinned"): CPU of the loop's
#: thread, its wall time, CPU of the recorder process (from its start-up's end to its exit)
PROCESS_CPU: dict[str, list[tuple[float, float, float]]] = {"full": [], "full-pinned": []}


def children_cpu_s() -> float:
    """CPU seconds of this process's waited-for children (the recorder processes)."""
    r = resource.getrusage(resource.RUSAGE_CHILDREN)
    return r.ru_utime + r.ru_stime


def sim_rate(kind: str, seconds: float, tmp: Path) -> float:
    """steps/s of simulate's loop (SimResult.steps_per_s), over runs of `seconds` simulated:
    "full-inline" as `hilbridge sim` logs, "full" as `hilbridge sim --log-process` does,
    "full-pinned" the same with the loop on the last CPU and the recorder on the others (the
    placement of `hilbridge run`: hilbridge.runtime.affinity), else a sweep's run yielding
    ``kind``. The full ones note their CPU per step (INLINE_CPU, PROCESS_CPU)."""
    if kind in PROCESS_CPU:  # --log-process: the recorder process
        import psutil

        from hilbridge.runtime.affinity import plan_placement

        v = load_vehicle("adelaide_auv")
        plan = build_plan(load_mission_profile("step_thrust"), v.thrusters)
        allowed = os.sched_getaffinity(0)
        placement = plan_placement() if kind == "full-pinned" else None
        children0 = children_cpu_s()
        try:
            with open_log(str(tmp / "full.mcap"), {}, process=True) as link:
                link.wait_started()  # its imports are not the loop's
                if placement is not None:  # its chunk thread, started later, inherits this
                    os.sched_setaffinity(link.pid, placement.helper_cpus)
                    os.sched_setaffinity(0, placement.loop_cpus)
                started = psutil.Process(link.pid).cpu_times()
                t0, cpu0 = time.perf_counter(), time.thread_time()
                steps = simulate(v, plan, link, duration_s=seconds).steps
                loop_wall, loop_cpu = time.perf_counter() - t0, time.thread_time() - cpu0
            # until the recorder has finished the file: its backlog is part of the run
            wall = time.perf_counter() - t0
        finally:
            os.sched_setaffinity(0, allowed)
        recorder = children_cpu_s() - children0 - (started.user + started.system)
        us = 1e6 / steps
        PROCESS_CPU[kind].append((loop_cpu * us, loop_wall * us, recorder * us))
        return steps / wall
    if kind == "full-inline":
        v = load_vehicle("adelaide_auv")
        plan = build_plan(load_mission_profile("step_thrust"), v.thrusters)
        with Recorder(tmp / "full.mcap", chunk_size=CHUNK_SIZE) as rec:
            cpu0, process0 = time.thread_time(), time.process_time()
            result = simulate(v, plan, rec, duration_s=seconds)
            loop_cpu = time.thread_time() - cpu0
        us = 1e6 / result.steps
        INLINE_CPU.append((loop_cpu * us, (time.process_time() - process0) * us))
        return result.steps_per_s
    spec = write_spec(tmp, seconds, 1, kind)
    return float(simulate_tapped(spec, setup_run(spec, spec.params(0)), None, 0).result.steps_per_s)


def loop_ratios(seconds: float, repeats: int) -> None:
    with tempfile.TemporaryDirectory() as d:
        tmp = Path(d)
        kinds = {
            "full logging": "full-inline",
            "full, --log-process": "full",
            "  the same, pinned": "full-pinned",
            "sweep: metrics": "metrics",
            "sweep: identify": "identify",
        }
        rates: dict[str, list[float]] = {"fast path": [], **{k: [] for k in kinds}}
        for _ in range(repeats):  # interleaved, so that drift of the machine cancels
            rates["fast path"].append(fast_rate(seconds / 4))
            for name, kind in kinds.items():
                rates[name].append(sim_rate(kind, seconds, tmp))
        base = statistics.median(rates["fast path"])
        print("one run's loop (median of", repeats, "interleaved runs):")
        targets = {"full logging": 0.35, "sweep: metrics": 0.7}
        for name in rates:
            r = statistics.median(rates[name])
            goal = f"   (target >= {targets[name]}x)" if name in targets else ""
            print(f"  {name:<20} {r:9,.0f} steps/s  {r / base:5.2f}x the fast path{goal}")
        fast_us = 1e6 / base
        loop, proc = (statistics.median(c) for c in zip(*INLINE_CPU, strict=True))
        print(f"  CPU per step (medians; the fast path {fast_us:.1f} us of wall):")
        print(f"    inline:        the loop's thread {loop:5.1f} us, its process {proc:5.1f} us "
              "(the chunk thread's compression too)")  # fmt: skip
        for kind, runs in PROCESS_CPU.items():
            loop, wall, rec = (statistics.median(c) for c in zip(*runs, strict=True))
            what = "--log-process:" if kind == "full" else "  pinned:     "
            print(f"    {what} the loop's thread {loop:5.1f} us ({wall - loop:4.1f} us of its "
                  f"{wall:.1f} us off the CPU: waiting for the pipe, or preempted), the "
                  f"recorder process {rec:5.1f} us")  # fmt: skip
        profile(seconds, tmp, "full")
        profile(seconds, tmp, "metrics")


def profile(seconds: float, tmp: Path, kind: str) -> None:
    v = load_vehicle("adelaide_auv")
    plan = build_plan(load_mission_profile("step_thrust"), v.thrusters)
    prof = cProfile.Profile()
    if kind == "full":  # inline, as `hilbridge sim` logs (not the chunk thread: cProfile sees one)
        with open_log(str(tmp / "prof.mcap"), {}) as rec:
            prof.enable()
            simulate(v, plan, rec, duration_s=seconds)
            prof.disable()
    else:
        spec = write_spec(tmp, seconds, 1, "metrics")
        run = setup_run(spec, spec.params(0))
        prof.enable()
        simulate_tapped(spec, run, None, 0)
        prof.disable()
    stats = pstats.Stats(prof)
    total = sum(s[2] for s in stats.stats.values())  # type: ignore[attr-defined]
    parts = {"model (plant, fast path)": 0.0, "sensors": 0.0, "MCAP writer": 0.0,
             "recorder + JSON": 0.0, "sim loop, other": 0.0}  # fmt: skip
    for (file, _, func), (_, _, tottime, _, _) in stats.stats.items():  # type: ignore[attr-defined]
        if "model/" in file or "hilbridge.fast" in file:
            parts["model (plant, fast path)"] += tottime
        elif "sensors/" in file:
            parts["sensors"] += tottime
        elif "mcap" in file or func in ("compress", "write"):
            parts["MCAP writer"] += tottime
        elif "log/" in file or "json" in file or func == "dumps":
            parts["recorder + JSON"] += tottime
        else:
            parts["sim loop, other"] += tottime
    name = "full-logging" if kind == "full" else "metrics-only"
    print(f"  where the {name} loop spends its time (cProfile, tottime):")
    for name, t in sorted(parts.items(), key=lambda p: -p[1]):
        print(f"    {name:<26} {100 * t / total:5.1f} %")
    print("    top functions:")
    rows = sorted(stats.stats.items(), key=lambda kv: -kv[1][2])[:8]  # type: ignore[attr-defined]
    for (file, line, func), (_, _, tottime, _, _) in rows:
        print(f"      {100 * tottime / total:5.1f} %  {func}  ({Path(file).name}:{line})")


def startup(repeats: int) -> None:
    def t(cmd: list[str]) -> float:
        times = []
        for _ in range(repeats):
            t0 = time.perf_counter()
            subprocess.run(cmd, check=True, capture_output=True)
            times.append(time.perf_counter() - t0)
        return statistics.median(times)

    exe = Path(sys.executable).parent / "hilbridge"
    hb = [str(exe)] if exe.exists() else [sys.executable, "-m", "hilbridge.cli"]
    bare = t([sys.executable, "-c", "pass"])
    print(f"start-up (median of {repeats}): python -c pass {bare * 1e3:.0f} ms")
    for args in (["--version"], ["--help"]):
        x = t([*hb, *args])
        print(f"  hilbridge {args[0]:<10} {x * 1e3:5.0f} ms  {x / bare:4.1f}x   (target <= 3x)")


def write_spec(tmp: Path, duration: float, samples: int, yields: str = "metrics") -> SweepSpec:
    path = tmp / "bench.toml"
    path.write_text(SPEC.format(duration=duration, samples=samples, yields=yields))
    return load_spec(path)


def dask_time(spec: SweepSpec, workers: int, memory_every: int = 0) -> tuple[float, list]:
    """Seconds from the first submission to the last row, on a fresh LocalCluster."""
    import psutil

    keys = [spec.run_key(spec.params(i), code_version()) for i in range(spec.runs)]
    me = psutil.Process()
    rss = []
    with _cluster(SweepOptions(workers=workers)) as client:
        client.wait_for_workers(workers)
        t0 = time.perf_counter()
        for n, row in enumerate(_dask_rows(client, spec, list(range(spec.runs)), keys, None), 1):
            assert row["error"] is None, row["error"]
            if memory_every and n % memory_every == 0:
                rss.append((n, me.memory_info().rss))
        return time.perf_counter() - t0, rss


def scaling(runs: int, tmp: Path) -> None:
    spec = write_spec(tmp, 41.0, runs)
    t1, _ = dask_time(spec, 1)
    t2, _ = dask_time(spec, 2)
    print(f"sweep of {runs} runs (41 s experiment, metrics only) on a LocalCluster:")
    print(f"  1 worker  {t1:7.1f} s  {runs / t1:5.2f} runs/s")
    print(f"  2 workers {t2:7.1f} s  {runs / t2:5.2f} runs/s  speed-up {t1 / t2:.2f}x "
          "(target >= 1.8x)")  # fmt: skip


def overhead(runs: int, tmp: Path) -> None:
    spec = write_spec(tmp, 40.0, runs)
    t0 = time.perf_counter()
    for i in range(runs):
        run_row(spec, i)
    loop = time.perf_counter() - t0
    on_dask, _ = dask_time(spec, 1)
    per = (on_dask - loop) / runs
    print(f"overhead per task ({runs} runs of a 40 s mission, one worker against a plain loop):")
    print(
        f"  loop {loop:.2f} s, Dask {on_dask:.2f} s: {per * 1e3:+.0f} ms per task, "
        f"{100 * (on_dask - loop) / loop:+.1f} % (target <= 5 %)"
    )


def memory(rows: int, tmp: Path) -> None:
    spec = write_spec(tmp, 0.01, rows)
    every = max(1, rows // 10)
    wall, rss = dask_time(spec, 2, every)
    print(f"client memory while collecting {rows} rows ({wall:.0f} s, {rows / wall:.0f} rows/s):")
    print("  " + "  ".join(f"{n}: {r / 2**20:.0f} MiB" for n, r in rss))
    if len(rss) >= 2:
        growth = (rss[-1][1] - rss[0][1]) / 2**20
        print(f"  from row {rss[0][0]} to {rss[-1][0]}: {growth:+.1f} MiB")


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawTextHelpFormatter)
    p.add_argument("--runs", type=int, default=32)
    p.add_argument("--overhead-runs", type=int, default=6)
    p.add_argument("--rows", type=int, default=10000)
    p.add_argument("--seconds", type=float, default=10.0, help="simulated s per loop run")
    p.add_argument("--repeats", type=int, default=3)
    p.add_argument("--skip", default="", help="comma list: loop,startup,scaling,overhead,memory")
    args = p.parse_args()
    skip = set(filter(None, args.skip.split(",")))
    print(f"{os.cpu_count()} CPUs; load average {os.getloadavg()[0]:.2f} at start")
    with tempfile.TemporaryDirectory() as d:
        tmp = Path(d)
        if "loop" not in skip:
            loop_ratios(args.seconds, args.repeats)
        if "startup" not in skip:
            startup(max(5, args.repeats))
        if "scaling" not in skip:
            scaling(args.runs, tmp)
        if "overhead" not in skip:
            overhead(args.overhead_runs, tmp)
        if "memory" not in skip:
            memory(args.rows, tmp)
    print(f"load average {os.getloadavg()[0]:.2f} at the end")
    return 0


if __name__ == "__main__":
    sys.exit(main())
