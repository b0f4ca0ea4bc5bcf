"""The tick's work per phase, in-process, this checkout against another commit's, interleaved.

    python benchmarks/bench_tick.py [--baseline DIR [--baseline-without fastcrc]] [--seconds 20]
                                    [--rounds 3] [--on-cpu]
    python benchmarks/bench_tick.py --profile | --devices [--on-cpu]

Each round runs, in a child process per side (``PYTHONPATH`` = that side's work tree), a
fast-clock ``hilbridge run`` of the default bridge (every device on) for ``--seconds`` of model
time with a client process on every port: it opens every sensor's and every modem's pty (and
a pty topside) and drains them, speaks slcan to the thruster controller (arms it, then
setpoints at 20 Hz), and receives the MAVLink stream and each UDP modem topside's (it says
hello first: its peer is who speaks first). (Until the tick2 branch the client left the modems
alone: their ptys had no client.) The child times, with ``perf_counter_ns``, each tick and
each of its phases by wrapping the emulator's parts from outside (the same wrappers on both
sides, so both pay the same for them):

* input: the poll of every descriptor and every device's ``poll`` (what came in), the thrust
  command;
* plant: the plant's integration step;
* sensors: the rest of the physics step: truth, pose and the sensors' readings, made and logged;
* devices: the readings handed to their devices and every device's ``service`` (its output);
* logging: the recorder link's pipe hand-off (``pump``).

Also counted: the ``os.write`` calls per tick (pty and pipe writes, a system call each that
costs the tick 10-20 µs on this VM): a figure the machine's load does not move.

``total`` is timed in a separate pass with only the tick wrapped (the phases' wrappers cost
some 10 µs). Printed: per side, the median over rounds of each phase's median and p99 (µs),
and this checkout's over the baseline's as ratios. A fast clock's ticks run back to back, so
the figures are the tick's own work without the wait; a busy second core still moves them
(compare the ratios, and rerun on a quiet machine for the absolute figures).

``--profile``: one cProfile'd child of this checkout instead, its top functions printed.
``--devices``: one child of this checkout with each device's hooks (``poll``, ``on_reading``,
``service``) timed apart, and each ``os.write`` by the kind of its descriptor: per hook its
median, p99, max and how many ticks it took over 100 µs, and which hook was the largest part of
the ticks whose devices phase was over its own p99 (where the tail comes from).
``--on-cpu``: each child also reads its thread's CPU time around each tick and leaves out the
ticks whose thread was off the processor for part of them (a loaded machine's preemption is
not the tick's work); the count left out is printed as ``descheduled``.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile
import textwrap
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]

PHASES = ("input", "plant", "sensors", "devices", "logging")

#: drains every port of the run until its endpoints file is gone (the run ended)
CLIENT = textwrap.dedent("""
    import json, os, selectors, socket, sys, time
    import can, cantools
    path = sys.argv[1]
    ep = json.load(open(path))["devices"]
    th = ep["thrusters"]
    db = cantools.database.load_file(th["dbc"])
    bus = can.Bus(interface=th["interface"], channel=th["channel"], bitrate=th["bitrate"],
                  sleep_after_open=0)
    sel = selectors.DefaultSelector()
    ptys = [d["path"] for d in ep.values() if d.get("kind") in ("serial", "modem")]
    ptys += [d["topside"]["path"] for d in ep.values()
             if d.get("kind") == "modem" and d["topside"]["kind"] == "serial"]
    for p in ptys:  # every sensor's pty, and each modem's (and a pty topside's)
        sel.register(os.open(p, os.O_RDWR | os.O_NONBLOCK | os.O_NOCTTY), selectors.EVENT_READ)
    socks = []
    mav = ep["mavlink"]["url"]
    host, port = mav.split(":")[-2:]
    s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    s.bind((host, int(port)))
    s.setblocking(False)
    sel.register(s.fileno(), selectors.EVENT_READ)
    socks.append(s)
    for d in ep.values():
        top = d.get("topside") if d.get("kind") == "modem" else None
        if top and top["kind"] == "udp":
            u = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
            u.setblocking(False)
            u.sendto(b"hello", (top["host"], int(top["port"])))  # its peer: who speaks first
            sel.register(u.fileno(), selectors.EVENT_READ)
            socks.append(u)
    arm = db.get_message_by_name("THRUSTER_ARM")
    bus.send(can.Message(arbitration_id=arm.frame_id,
             data=arm.encode({"Command": 1, "Magic": 0xA55A}), is_extended_id=False))
    sp = [db.get_message_by_name(f"THRUSTER_{n}_SETPOINT") for n in (1, 2)]
    print("ready", flush=True)
    k, next_send, n = 0, time.monotonic(), 0
    while os.path.exists(path):
        if time.monotonic() >= next_send and os.path.exists(path):
            level = (5.0, 9.0, 0.0, -5.0)[(k // 40) % 4]
            for m in sp:
                data = m.encode({"Mode": 0, "Counter": k % 16, "Thrust": level, "SpeedLevel": 0})
                bus.send(can.Message(arbitration_id=m.frame_id, data=data, is_extended_id=False))
            k += 1
            next_send += 0.05
        for key, _ in sel.select(timeout=0.002):
            try:
                n += len(os.read(key.fd, 65536))
            except OSError:
                pass
        try:
            while bus.recv(timeout=0) is not None:
                pass
        except can.CanError:
            break  # the run ended: its ptys are gone
    print(json.dumps({"bytes": n}), flush=True)
""")


def _quantile(values: list[int], q: float) -> int:
    s = sorted(values)
    return s[min(len(s) - 1, int(q * (len(s) - 1) + 0.5))] if s else 0


def _free_udp_port() -> int:
    import socket

    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def child(
    seconds: float, phases: bool, profile: bool, devices: bool = False, on_cpu: bool = False
) -> dict[str, object]:
    """One fast-clock run in this process (whatever hilbridge PYTHONPATH gives): the figures."""
    from hilbridge import runner
    from hilbridge.runtime import emulator as emu_mod

    tmp = Path(tempfile.mkdtemp(prefix="hilbridge-bench-tick-"))
    # as `hilbridge run` places a real-time run: the loop on the last processor, the client
    # (and the recorder, which inherits the set from before the pinning) on the others
    cpus = sorted(os.sched_getaffinity(0))
    others = set(cpus[:-1]) or set(cpus)
    os.sched_setaffinity(0, others)  # the recorder process inherits this
    bridge = tmp / "bridge.toml"
    # the side's own default bridge: a baseline may not know this checkout's newer keys
    code = Path(runner.__file__).resolve().parents[1]
    bridge.write_text(
        (code / "profiles" / "bridges" / "default.toml")
        .read_text()
        .replace("udpout:127.0.0.1:14550", f"udpout:127.0.0.1:{_free_udp_port()}")
    )
    ep_file = tmp / "endpoints.json"
    made: list[object] = []
    init = emu_mod.Emulator.__init__

    def capture(self: object, *a: object, **kw: object) -> None:
        init(self, *a, **kw)  # type: ignore[arg-type]
        made.append(self)

    emu_mod.Emulator.__init__ = capture  # type: ignore[method-assign]
    perf = time.perf_counter_ns
    spans: dict[str, list[int]] = {p: [] for p in (*PHASES, "total", "writes")}
    writes = [0]
    descheduled = [0]
    acc = dict.fromkeys(PHASES, 0)
    #: --devices: per tick, each device hook's time (ns), and each os.write's by descriptor
    hook_acc: dict[str, int] = {}
    hook_spans: dict[str, list[int]] = {}
    write_ns: dict[str, list[int]] = {}
    fd_kind: dict[int, str] = {}
    client: list[subprocess.Popen[str]] = []

    def timed(phase: str, fn):  # type: ignore[no-untyped-def]
        def wrapper(*a, **kw):  # type: ignore[no-untyped-def]
            t = perf()
            try:
                return fn(*a, **kw)
            finally:
                acc[phase] += perf() - t

        return wrapper

    def on_ready(endpoints: dict[str, object]) -> None:
        ep_file.write_text(json.dumps(endpoints))
        p = subprocess.Popen(
            [sys.executable, "-c", CLIENT, str(ep_file)],
            stdout=subprocess.PIPE,
            text=True,
            preexec_fn=lambda: os.sched_setaffinity(0, others),
        )
        client.append(p)
        assert p.stdout is not None
        if p.stdout.readline().strip() != "ready":
            sys.exit("the client did not start")
        time.sleep(0.5)  # its first frames are in the pty before the first tick
        os.sched_setaffinity(0, {cpus[-1]})
        emu = made[-1]
        sched = emu.scheduler  # type: ignore[attr-defined]
        tick = sched.tick
        if devices:

            def hook_timed(key: str, fn):  # type: ignore[no-untyped-def]
                hook_acc[key] = 0
                hook_spans[key] = []

                def wrapper(*a, **kw):  # type: ignore[no-untyped-def]
                    t = perf()
                    try:
                        return fn(*a, **kw)
                    finally:
                        hook_acc[key] += perf() - t

                return wrapper

            for dev in emu.devices:  # type: ignore[attr-defined]
                for hook in ("poll", "on_reading", "service"):
                    setattr(dev, hook, hook_timed(f"{dev.name}.{hook}", getattr(dev, hook)))
        if phases or devices:
            if emu._poller is not None:  # type: ignore[attr-defined]
                emu._poller.poll = timed("input", emu._poller.poll)  # type: ignore[attr-defined]
            for dev in emu.devices:  # type: ignore[attr-defined]
                dev.poll = timed("input", dev.poll)
                dev.on_reading = timed("devices", dev.on_reading)
                dev.service = timed("devices", dev.service)
            if emu.thrust_source is not None:  # type: ignore[attr-defined]
                src = emu.thrust_source  # type: ignore[attr-defined]
                src.command = timed("input", src.command)
            step = emu.step  # type: ignore[attr-defined]
            step.plant.step = timed("plant", step.plant.step)
            rec = emu.recorder  # type: ignore[attr-defined]
            rec.pump = timed("logging", rec.pump)
            if hasattr(step, "observe"):  # a tick that calls the step's halves itself
                step.observe = timed("sensors", step.observe)
            else:
                call = type(step).__call__

                def step_call(*a, **kw):  # type: ignore[no-untyped-def]
                    t = perf()
                    p0 = acc["plant"]
                    try:
                        return call(step, *a, **kw)
                    finally:
                        acc["sensors"] += perf() - t - (acc["plant"] - p0)

                class Step:  # the emulator calls emu.step(...) and emu.step.command(...)
                    def __getattr__(self, name: str) -> object:
                        return getattr(step, name)

                    __call__ = staticmethod(step_call)

                emu.step = Step()  # type: ignore[attr-defined]

        write = os.write

        def counted_write(fd: int, data: object) -> int:
            writes[0] += 1
            if not devices:
                return write(fd, data)  # type: ignore[arg-type]
            kind = fd_kind.get(fd)
            if kind is None:
                import stat

                mode = os.fstat(fd).st_mode
                kind = fd_kind[fd] = "pipe" if stat.S_ISFIFO(mode) else "pty/other"
                write_ns.setdefault(kind, [])
            t = perf()
            try:
                return write(fd, data)  # type: ignore[arg-type]
            finally:
                write_ns[kind].append(perf() - t)

        os.write = counted_write  # pty, pipe writes: the system calls a tick makes

        cpu = time.thread_time_ns

        def timed_tick(*a: object) -> None:
            for p in PHASES:
                acc[p] = 0
            writes[0] = 0
            for key in hook_acc:
                hook_acc[key] = 0
            if on_cpu:
                c = cpu()
            t = perf()
            tick(*a)
            wall = perf() - t
            if on_cpu and wall - (cpu() - c) > 10_000 + wall // 50:
                descheduled[0] += 1  # the thread lost the processor: not the tick's work
                return
            spans["total"].append(wall)
            spans["writes"].append(writes[0])
            if phases or devices:
                for p in PHASES:
                    spans[p].append(acc[p])
            for key, v in hook_acc.items():
                hook_spans[key].append(v)

        sched.tick = timed_tick

    opts = runner.RunOptions(
        bridge=str(bridge),
        out=str(tmp / "run.mcap"),
        duration_s=seconds,
        clock="fast",
        run_dir=str(tmp / "run"),
        endpoints=str(tmp / "ep-run.json"),
    )
    out = open(os.devnull, "w")  # noqa: SIM115
    if profile:
        import cProfile
        import pstats

        prof = cProfile.Profile()
        prof.runcall(runner.run, opts, out, on_ready, out)
        pstats.Stats(prof, stream=sys.stderr).sort_stats(
            os.environ.get("BENCH_SORT", "tottime")
        ).print_stats(int(os.environ.get("BENCH_TOP", "35")))
    else:
        runner.run(opts, out, on_ready, out)
    ep_file.unlink()
    got = json.loads(client[0].communicate(timeout=30)[0].splitlines()[-1])
    skip = 200  # start-up
    res: dict[str, object] = {"client_bytes": got["bytes"], "ticks": len(spans["total"])}
    if on_cpu:
        res["descheduled"] = descheduled[0]
    for p, v in spans.items():
        if v and p != "writes":
            res[p] = (_quantile(v[skip:], 0.5), _quantile(v[skip:], 0.99))
    res["writes_per_tick"] = statistics.fmean(spans["writes"][skip:])
    if devices:
        res["hooks"] = _hook_report(spans["devices"][skip:], hook_spans, skip)
        # the ticks over the total's p99: what their work was made of, on average
        total = spans["total"][skip:]
        tail = [i for i, v in enumerate(total) if v >= _quantile(total, 0.99)]
        parts = {p: spans[p][skip:] for p in PHASES} | {k: v[skip:] for k, v in hook_spans.items()}
        res["tail"] = {k: statistics.fmean(v[i] for i in tail) for k, v in parts.items()}
        res["os_write"] = {
            k: (len(v), _quantile(v, 0.5), _quantile(v, 0.99), max(v)) for k, v in write_ns.items()
        }
    return res


def _hook_report(
    dev_phase: list[int], hook_spans: dict[str, list[int]], skip: int
) -> dict[str, object]:
    """Per hook: p50, p99, max (ns), ticks over 100 µs, and how many of the ticks whose
    devices phase was over that phase's p99 it was the largest part of."""
    tail = _quantile(dev_phase, 0.99)
    spans = {k: v[skip:] for k, v in hook_spans.items()}
    blame = dict.fromkeys(spans, 0)
    for i, total in enumerate(dev_phase):
        if total >= tail:
            blame[max(spans, key=lambda k: spans[k][i])] += 1
    return {
        k: (_quantile(v, 0.5), _quantile(v, 0.99), max(v), sum(x > 100_000 for x in v), blame[k])
        for k, v in spans.items()
    }


def _hiding(modules: tuple[str, ...]) -> str:
    """A directory of stand-ins that fail to import for ``modules`` (a baseline's environment
    that did not have a dependency this checkout added: pymavlink falls back without fastcrc)."""
    d = Path(tempfile.mkdtemp(prefix="hilbridge-bench-hide-"))
    for m in modules:
        (d / f"{m}.py").write_text(f"raise ImportError('{m}: hidden from the baseline')\n")
    return str(d)


def run_side(
    code: Path, seconds: float, phases: bool, on_cpu: bool, hide: tuple[str, ...] = ()
) -> dict[str, object]:
    path = f"{_hiding(hide)}{os.pathsep}{code}" if hide else str(code)
    env = {**os.environ, "PYTHONPATH": path}
    cmd = [sys.executable, __file__, "--child", "--seconds", str(seconds)]
    if phases:
        cmd.append("--phases")
    if on_cpu:
        cmd.append("--on-cpu")
    out = subprocess.run(cmd, env=env, cwd=code, capture_output=True, text=True)
    if out.returncode != 0:
        sys.exit(f"child failed ({code}):\n{out.stderr[-3000:]}")
    return json.loads(out.stdout.splitlines()[-1])


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--baseline", type=Path, help="another commit's work tree")
    ap.add_argument("--seconds", type=float, default=20.0, help="model time per run")
    ap.add_argument("--rounds", type=int, default=3)
    ap.add_argument("--profile", action="store_true")
    ap.add_argument("--devices", action="store_true", help="each device hook timed apart")
    ap.add_argument(
        "--on-cpu",
        action="store_true",
        help="drop the ticks whose thread lost the processor (thread CPU time well under the "
        "wall time: a loaded machine); two more system calls a tick, on both sides",
    )
    ap.add_argument(
        "--baseline-without",
        action="append",
        default=[],
        metavar="MODULE",
        help="a module the baseline's environment did not have (this venv's copy hidden from "
        "its children), e.g. fastcrc for a commit before it was a dependency",
    )
    ap.add_argument("--child", action="store_true", help=argparse.SUPPRESS)
    ap.add_argument("--phases", action="store_true", help=argparse.SUPPRESS)
    args = ap.parse_args()
    if args.child or args.profile:
        print(json.dumps(child(args.seconds, args.phases, args.profile, on_cpu=args.on_cpu)))
        return
    if args.devices:
        got = child(args.seconds, False, False, devices=True, on_cpu=args.on_cpu)
        print(f"{got['ticks']} ticks, {got.get('descheduled', 0)} descheduled left out")
        print("per hook, µs: p50, p99, max, ticks over 100 µs, tail ticks it led")
        for k, (p50, p99, mx, n, blamed) in got["hooks"].items():  # type: ignore[attr-defined]
            print(f"  {k:28s}{p50 / 1e3:8.1f}{p99 / 1e3:8.1f}{mx / 1e3:9.1f}{n:7d}{blamed:6d}")
        for k, (n, p50, p99, mx) in got["os_write"].items():  # type: ignore[attr-defined]
            q = f"{p50 / 1e3:.1f} / {p99 / 1e3:.1f} / {mx / 1e3:.1f}"
            print(f"  os.write {k:10s} {n} calls, p50 / p99 / max µs: {q}")
        for p in (*PHASES, "total"):
            print(f"  {p:10s}{got[p][0] / 1e3:8.1f}{got[p][1] / 1e3:8.1f}")  # type: ignore[index]
        tail = got["tail"]  # type: ignore[index]
        print("the ticks over the total's p99, on average, µs:")
        print("  " + ", ".join(f"{p} {tail[p] / 1e3:.0f}" for p in PHASES))  # type: ignore[index]
        hooks = sorted((v, k) for k, v in tail.items() if k not in PHASES)  # type: ignore[attr-defined]
        print("  " + ", ".join(f"{k} {v / 1e3:.0f}" for v, k in hooks[::-1][:8]))
        return
    sides = {"this": REPO}
    if args.baseline:
        sides = {"baseline": args.baseline.resolve(), "this": REPO}
    results: dict[str, list[dict[str, object]]] = {s: [] for s in sides}
    for r in range(args.rounds):
        for side, code in sides.items():
            hide = tuple(args.baseline_without) if side == "baseline" else ()
            got = run_side(code, args.seconds, False, args.on_cpu, hide)
            phased = run_side(code, args.seconds, True, args.on_cpu, hide)
            got.update({k: v for k, v in phased.items() if k in PHASES})
            results[side].append(got)
            print(f"round {r + 1} {side:8s}: {got}", flush=True)
    for side in sides:
        w = statistics.median(r["writes_per_tick"] for r in results[side])
        print(f"{side}: os.write calls per tick (pty and pipe writes) {w:.2f}")
    print(f"\nmedian over {args.rounds} rounds of {args.seconds:g} s of model time, µs:")
    head = "".join(f"{s + ' p50':>14s}{s + ' p99':>14s}" for s in sides)
    print(f"{'phase':10s}{head}" + ("   ratio p50  ratio p99" if len(sides) == 2 else ""))
    for p in (*PHASES, "total"):
        row, meds = f"{p:10s}", []
        for side in sides:
            m = [statistics.median(r[p][i] for r in results[side]) / 1e3 for i in (0, 1)]
            meds.append(m)
            row += f"{m[0]:14.1f}{m[1]:14.1f}"
        if len(sides) == 2:
            (a50, a99), (b50, b99) = meds
            row += f"{b50 / a50 if a50 else 0:12.2f}{b99 / a99 if a99 else 0:11.2f}"
        print(row)


if __name__ == "__main__":
    main()
