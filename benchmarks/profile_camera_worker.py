"""Where the camera worker's CPU goes: the worker process fed at 10 Hz as ``hilbridge run``
feeds it (its frames logged through a recorder's side input, a ``cv2.VideoCapture`` client on
the side-by-side stream), optionally under cProfile, every thread profiled.

    python benchmarks/profile_camera_worker.py [--seconds 30] [--no-cprofile] [--top 25]
                                               [--stream pair] [--clients 1] [--out FILE]

``--code DIR`` runs another checkout's worker (``git archive <commit> | tar -x -C DIR``),
for a before/after. Prints the worker's CPU per second of run (% of a core; all its threads,
and the main thread, the render loop, apart), its CPU per frame, then (with cProfile) the
functions by their own time, the threads' profiles merged, in each thread's CPU time.
cProfile's overhead inflates the CPU figures: take them from a ``--no-cprofile`` run. The
figures mean something only on a quiet machine.
"""

from __future__ import annotations

import argparse
import io
import json
import os
import pstats
import subprocess
import sys
import tempfile
import textwrap
import time
from pathlib import Path
from typing import Any

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

from bench_camera import pose  # noqa: E402  (the same poses as bench_camera's renders)

from hilbridge.log.sink import RecorderLink  # noqa: E402
from hilbridge.model.boundaries import Boundaries  # noqa: E402
from hilbridge.profiles import load_environment_profile, load_vehicle_profile  # noqa: E402
from hilbridge.runtime.affinity import helper_preexec, plan_placement  # noqa: E402
from hilbridge.vision import poses  # noqa: E402
from hilbridge.vision.spec import CameraSpec  # noqa: E402

#: the worker's main() under cProfile, each thread with a profile of its own, merged at exit
PROFILED_WORKER = textwrap.dedent("""
    import cProfile, pstats, sys, threading, time
    from hilbridge.vision import worker
    out, argv = sys.argv[1], sys.argv[2:]
    profiles = []
    run = threading.Thread.run
    def profiled_run(self):
        p = cProfile.Profile(time.thread_time)
        profiles.append(p)
        p.enable()
        try:
            run(self)
        finally:
            p.disable()
    threading.Thread.run = profiled_run
    main = cProfile.Profile(time.thread_time)
    main.enable()
    try:
        rc = worker.main(argv)
    finally:
        main.disable()
        stats = pstats.Stats(main)
        for p in profiles:
            try:
                stats.add(p)
            except TypeError:  # a thread still running: no stats yet
                pass
        stats.dump_stats(out)
    sys.exit(rc)
""")

CLIENT = textwrap.dedent("""
    import sys, time
    import cv2
    cap = cv2.VideoCapture(sys.argv[1])
    t0 = time.monotonic()
    while time.monotonic() - t0 < float(sys.argv[2]):
        ok, _ = cap.read()
        if not ok:
            break
""")


def thread_cpu(pid: int) -> dict[int, float]:
    """CPU seconds (utime + stime) of each thread of ``pid``."""
    out = {}
    tick = os.sysconf("SC_CLK_TCK")
    for tid in os.listdir(f"/proc/{pid}/task"):
        try:
            fields = Path(f"/proc/{pid}/task/{tid}/stat").read_text().rsplit(")", 1)[1].split()
        except OSError:
            continue
        out[int(tid)] = (int(fields[11]) + int(fields[12])) / tick
    return out


def wakeups(pid: int) -> int:
    """Voluntary context switches of every thread of ``pid`` so far (each a sleep ended by a
    wake-up: a timer, a pipe, a socket), threads that ended included (/proc/PID/status sums
    the live ones; /proc/PID/task/*/status each)."""
    total = 0
    for tid in os.listdir(f"/proc/{pid}/task"):
        try:
            text = Path(f"/proc/{pid}/task/{tid}/status").read_text()
        except OSError:
            continue
        for line in text.splitlines():
            if line.startswith("voluntary_ctxt_switches"):
                total += int(line.split()[1])
    return total


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seconds", type=float, default=30.0)
    ap.add_argument("--no-cprofile", dest="cprofile", action="store_false")
    ap.add_argument("--top", type=int, default=25)
    ap.add_argument("--stream", default="pair", choices=("left", "right", "pair"))
    ap.add_argument("--clients", type=int, default=1)
    ap.add_argument("--out", default=None, help="keep the pstats file here")
    ap.add_argument(
        "--code",
        type=Path,
        default=REPO,
        help="run the worker of this checkout (e.g. another commit's `git archive`), for a "
        "before/after",
    )
    args = ap.parse_args()

    env = load_environment_profile("dsto_tank")
    shipped = load_vehicle_profile("adelaide_auv").sensors.stereo_camera
    assert shipped is not None
    spec = CameraSpec(shipped, Boundaries.of(env), env.optics, seed=0)
    placement = plan_placement()
    helpers = helper_preexec(placement.helper_cpus if placement else None)
    with tempfile.TemporaryDirectory(prefix="hilbridge-camera-profile-") as tmp:
        prof = args.out or str(Path(tmp) / "worker.prof")
        link = RecorderLink(Path(tmp) / "camera.mcap", side_inputs=("camera",), preexec_fn=helpers)
        link.wait_started()
        log_fd = link.side_input_fd("camera")
        worker_args = ["--spec", spec.to_json(), "--log-fd", str(log_fd)]
        if args.cprofile:
            cmd = [sys.executable, "-c", PROFILED_WORKER, prof, *worker_args]
        else:
            cmd = [sys.executable, "-m", "hilbridge.vision.worker", *worker_args]
        proc = subprocess.Popen(
            cmd,
            stdin=subprocess.PIPE,
            stdout=subprocess.PIPE,
            pass_fds=(log_fd,),
            preexec_fn=helpers,
            cwd=args.code,
            env={**os.environ, "PYTHONPATH": str(args.code)},
        )
        link.release_side_input("camera")
        assert proc.stdin is not None and proc.stdout is not None
        ready = proc.stdout.readline().decode()
        if '"ready"' not in ready:
            sys.exit(f"the worker did not start: {ready!r}")
        port = int(ready.split('"port":')[1].split("}")[0])
        url = f"http://127.0.0.1:{port}/{args.stream}.mjpg"
        client = [sys.executable, "-c", CLIENT, url, str(args.seconds + 30)]
        clients = [subprocess.Popen(client, preexec_fn=helpers) for _ in range(args.clients)]
        time.sleep(2.0)  # the clients connect
        period_s = spec.period_ns / 1e9
        before, woke, t0 = thread_cpu(proc.pid), wakeups(proc.pid), time.monotonic()
        k = 0
        while (now := time.monotonic()) - t0 < args.seconds:
            due = t0 + k * period_s
            if now < due:
                time.sleep(due - now)
                continue
            t_ns = k * spec.period_ns
            proc.stdin.write(poses.pack(k, t_ns, time.monotonic_ns(), pose(t_ns / 1e9)))
            proc.stdin.flush()
            k += 1
        after, wall = thread_cpu(proc.pid), time.monotonic() - t0
        woke = wakeups(proc.pid) - woke
        proc.stdin.close()
        closed: dict[str, Any] = {}
        for line in proc.stdout:  # status lines, then the closing counters
            doc = json.loads(line)
            closed = doc.get("closed", closed)
        proc.wait(30)
        for c in clients:
            c.kill()
            c.wait()
        link.close()
        used = {tid: after[tid] - before.get(tid, 0.0) for tid in after}
        total, main_thread = sum(used.values()), used.get(proc.pid, 0.0)
        print(
            f"worker{' (under cProfile)' if args.cprofile else ''}: {k} frames in {wall:.1f} s, "
            f"{args.clients} client(s) on /{args.stream}.mjpg; CPU {100 * total / wall:.1f} % "
            f"of a core (main thread {100 * main_thread / wall:.1f} %, other threads "
            f"{100 * (total - main_thread) / wall:.1f} %), {1e3 * total / max(k, 1):.2f} ms "
            f"per frame; {woke / max(k, 1):.1f} wake-ups per frame (voluntary context switches, "
            "all threads)"
        )
        parts = closed.get("streams", {}).get(args.stream, {}).get("parts", 0)
        print(
            f"  rendered {closed.get('rendered', 0)} of {closed.get('frames', 0)} frames, "
            f"{parts} parts sent on /{args.stream}.mjpg, {closed.get('logged_frames', 0)} "
            f"logged, render+encode p50 {closed.get('render_ms_p50', 0.0):.2f} ms"
        )
        if args.cprofile:
            buf = io.StringIO()
            stats = pstats.Stats(prof, stream=buf)
            stats.sort_stats("tottime").print_stats(args.top)
            print(buf.getvalue())


if __name__ == "__main__":
    main()
