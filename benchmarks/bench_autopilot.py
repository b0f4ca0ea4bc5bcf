"""The autopilot link in lockstep: how fast it runs, and what it adds to a tick.

    python benchmarks/bench_autopilot.py [--frames 20000] [--vehicle bluerov2_heavy]
        [--phases] [--wait spin] [--baseline DIR [--pairs 3]]
    ARDUSUB_SITL_BIN=... python benchmarks/bench_autopilot.py --ardusub [--speedup 20]
        [--plot depth_hold.png]

**Stand-in** (default): the shipped ``ardusub`` bridge with every device it has on (its GPS
pty, the JSON link, the recorder in its own process as in ``hilbridge run``), driven by a
scripted SITL in another process that sends servo packets (hover PWM, 1 kHz frames) from the
documented layout and waits for each answer, as SITL does. Measured in the same run
(benchmarks/autopilot_bench.py):

* frames per wall second, at the stand-in (the lockstep rate), and the speed-up over real time;
* the emulator tick's own work (the plant and every device, timed around the tick alone):
  median and p99, and 1/median — what the loop could do with a link that cost nothing;
* the platform's floor for the two processes' round trip: a no-op UDP echo between two
  processes, both blocking in recvfrom and both busy-polling, and the rate against
  1/(median tick + that floor) — what is left is what the link and the stand-in add;
* the answer's work per frame (lockstep's frame work, from the packet taken to the state line
  sent, minus the tick), the frame work's p50/p99, and with ``--phases`` each phase of a frame
  (the wait, the read, the packet taken, the tick, the truth, the IMU, the send, the log);
* where a frame's wall time goes: the loop's CPU time per whole cycle (the wait, the read,
  the packet taken, the tick, the answer), the stand-in's own CPU time per frame, and the
  rest, when neither is on a CPU (wake-ups, waiting for one); and the recorder process's CPU
  per frame (on another CPU, shared with the stand-in's on a two-CPU machine);
* ``--wait spin``: the link busy-polls its socket (``[autopilot] wait = "spin"``).

Targets (issue 15): the rate ≥ 0.9 × 1/median tick work (the link adds ≤ 10 %); the frame's
p99 ≤ the tick's p99 + 100 µs. ``--baseline DIR``: the same measurement of another commit's
work tree (``git worktree add DIR <commit>``), runs alternating with this checkout's.

**Real ArduSub** (``--ardusub``): ``hilbridge run --bridge ardusub`` and ArduSub SITL by the
command line the run prints, with ``--speedup`` as given; a ground station arms, ALT_HOLD,
commands a descent, then holds. Reports the achieved speed-up (model seconds per wall second)
and the depth hold's error, and plots the truth's depth against ArduSub's own target
(``--plot``, matplotlib). The figures mean something only on a quiet machine (report
``benchmarks/bench_platform.py`` beside them).
"""

from __future__ import annotations

import argparse
import json
import sys
import tempfile
import textwrap
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
import autopilot_bench as ab  # beside this file

ab.use_code(sys.argv)

STAND_IN = textwrap.dedent(
    """
    import sys, time
    from tests.autopilot.sitl_client import SitlClient
    port, frames, pwm = int(sys.argv[1]), int(sys.argv[2]), int(sys.argv[3])
    c = SitlClient(port, timeout_s=30.0)
    c.frames(200, [pwm] * 16)  # warm-up: the first frame's note, the caches
    t0, c0 = time.perf_counter_ns(), time.thread_time_ns()
    for _ in range(frames):
        c.frame([pwm] * 16)
    print(time.perf_counter_ns() - t0, time.thread_time_ns() - c0)  # wall, its own CPU
    """
)
WARM = 200


def stand_in_run(args: argparse.Namespace) -> None:
    wait = {"wait": args.wait} if args.wait else {}
    ab.pin(args.pin)
    with ab.timed_bridge(
        "ardusub", args.vehicle, phases=args.phase_clock if args.phases else "", **wait
    ) as timed:
        client = ab.stand_in(["-c", STAND_IN, str(timed.port), str(args.frames), str(args.pwm)])
        if not args.json:
            names = ", ".join(d.name for d in timed.parts.devices)
            print(
                f"{args.vehicle}, ardusub bridge: {names}; {args.frames} frames of 1 ms from "
                "a stand-in SITL ...",
                flush=True,
            )
        timed.parts.emulator.run((WARM + args.frames) / 1000.0)
        out, _ = client.communicate(timeout=60)
        recorder_s = ab.process_cpu_s(timed.recorder._proc.pid)
    wall_ns, cpu_ns = (int(v) for v in out.split())
    figures = ab.summary(
        timed,
        WARM,
        args.frames,
        wall_ns / 1e9,
        0.001,
        args.echo,
        cpu_ns / 1e9,
        recorder_s,
        WARM + args.frames,
    )
    if args.json:
        print(json.dumps(figures))
    else:
        ab.report(figures, "the packet taken, the state line built, sent and logged")


def ardusub(args: argparse.Namespace) -> None:
    import numpy as np

    from hilbridge.log.reader import open_log
    from tests.autopilot.ardusub_sitl import ALT_HOLD, ardusub_run, sitl_binary

    if sitl_binary() is None:
        sys.exit("--ardusub needs ARDUSUB_SITL_BIN: an ardusub SITL binary (docs/autopilots.md)")
    neutral = (0, 0, 500, 0)
    with tempfile.TemporaryDirectory() as tmp:
        with ardusub_run(Path(tmp), speedup=args.speedup) as run:
            gcs = run.gcs
            gcs.keep = frozenset({"GLOBAL_POSITION_INT", "NAV_CONTROLLER_OUTPUT", "GPS_RAW_INT"})
            gcs.wait("GPS_RAW_INT", lambda m: m.fix_type >= 3, 120, neutral)
            gcs.pump(5, neutral)
            gcs.arm()
            gcs.mode(ALT_HOLD)
            gcs.pump(8, neutral)
            start_ns, wall0 = run.phase_ns(), time.monotonic()
            gcs.pump(6, (0, 0, 250, 0))  # descend
            hold_ns = run.phase_ns()
            gcs.pump(args.hold, neutral)
            end_ns, wall = run.phase_ns(), time.monotonic() - wall0
        truth_t, truth_z = [], []
        with open_log(run.mcap) as log:  # hilbridge stopped by SIGINT: its log is finished
            for m in log.iter_messages(["/truth/state"]):
                if start_ns - 3e9 <= m.log_time_ns <= end_ns:
                    truth_t.append(m.log_time_ns / 1e9)
                    truth_z.append(m.data["eta"][2])
    # ArduSub's own depth (EKF, relative to home, mm up) and its target (+ alt_error, m up),
    # on its clock, which is the model's (its boot = the first frame)
    est = {t: -m.relative_alt / 1000.0 for t, m in gcs.history.get("GLOBAL_POSITION_INT", [])}
    err = dict(gcs.history.get("NAV_CONTROLLER_OUTPUT", []))
    ms = sorted(t for t in est if t in err and start_ns / 1e6 - 3e3 <= t)
    ap_t = np.asarray(ms) / 1e3
    ap_est = np.asarray([est[t] for t in ms])
    ap_target = ap_est - np.asarray([err[t].alt_error for t in ms])
    speedup = (end_ns - start_ns) / 1e9 / wall
    t_arr, z_arr = np.asarray(truth_t), np.asarray(truth_z)
    settled = hold_ns / 1e9 + 5.0
    held = z_arr[t_arr >= settled]
    target = float(np.median(ap_target[ap_t >= settled])) if len(ap_t) else float("nan")
    truth_at = np.interp(ap_t, t_arr, z_arr)
    est_err = (ap_est - truth_at)[ap_t >= settled]
    track = (ap_est - ap_target)[ap_t >= settled]
    fixes = [(t / 1e3, m.fix_type >= 3) for t, m in gcs.history.get("GPS_RAW_INT", [])]
    first_fix = next((t for t, ok in fixes if ok), None)
    lost = [t for t, ok in fixes if not ok and first_fix is not None and t > first_fix]
    print(f"ArduSub SITL --speedup {args.speedup:g}: {speedup:.1f}x real time achieved")
    print(
        f"depth hold over {args.hold - 5:.0f} s (from 5 s after the stick's release): the truth "
        f"within {np.max(np.abs(held - np.median(held))) * 1000:.1f} mm of its median "
        f"{np.median(held):.3f} m (std {np.std(held) * 1000:.1f} mm); ArduSub's estimate within "
        f"{np.max(np.abs(track)) * 1000:.1f} mm of its target {target:.3f} m"
    )
    print(
        f"ArduSub's depth minus the truth over the hold: mean {np.mean(est_err) * 1000:+.1f} mm, "
        f"std {np.std(est_err) * 1000:.1f} mm"
        + (f"; the GPS fix went (antenna under water) at {lost[0]:.1f} s" if lost else "")
    )
    if args.plot:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt

        t0 = t_arr[0]
        fig, ax = plt.subplots(figsize=(8, 3.5))
        ax.plot(t_arr - t0, z_arr, lw=1.2, label="depth, hilbridge's truth")
        ax.plot(ap_t - t0, ap_est, lw=0.8, ls=":", label="depth, ArduSub's estimate")
        ax.plot(ap_t - t0, ap_target, lw=0.8, ls="--", label="ArduSub's target")
        ax.axvline(hold_ns / 1e9 - t0, color="grey", lw=0.5)
        ax.invert_yaxis()
        ax.set_xlabel("model time (s)")
        ax.set_ylabel("depth (m)")
        ax.set_title(
            f"ArduSub ALT_HOLD on hilbridge's BlueROV2 Heavy: descent, then hold "
            f"({speedup:.1f}x real time)",
            fontsize=10,
        )
        ax.legend(loc="upper right", fontsize=8)
        fig.tight_layout()
        fig.savefig(args.plot, dpi=120)
        print(f"plot: {Path(args.plot).resolve()}")


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--frames", type=int, default=20000, help="stand-in: frames to time")
    p.add_argument("--pwm", type=int, default=1500, help="stand-in: every channel's pulse (us)")
    p.add_argument("--wait", choices=["block", "spin"], default=None, help="the link's wait")
    ab.add_options(p)
    p.add_argument("--ardusub", action="store_true", help="fly real ArduSub SITL instead")
    p.add_argument("--speedup", type=float, default=20.0, help="--ardusub: SITL's --speedup")
    p.add_argument("--hold", type=float, default=30.0, help="--ardusub: hold seconds (model)")
    p.add_argument("--plot", default=None, metavar="PNG", help="--ardusub: the depth trace")
    args = p.parse_args()
    if args.baseline is not None:
        passthrough = [
            "--frames",
            str(args.frames),
            "--pwm",
            str(args.pwm),
            "--echo",
            str(args.echo),
        ]
        passthrough += ["--vehicle", args.vehicle] + (
            ["--phases", "--phase-clock", args.phase_clock] if args.phases else []
        )
        passthrough += ["--wait", args.wait] if args.wait else []
        ab.compare(args, Path(__file__).resolve(), passthrough)
        return
    (ardusub if args.ardusub else stand_in_run)(args)


if __name__ == "__main__":
    main()
