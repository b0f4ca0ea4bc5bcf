"""The system calls of an ArduPilot link frame: how many the loop makes per frame, and what each
costs on this machine.

    python benchmarks/bench_link_syscalls.py [--frames 5000] [--calls 20000]

1. **Count**: ``benchmarks/bench_autopilot.py`` (the stand-in SITL, the shipped ``ardusub``
   bridge, the recorder in its own process) run twice under ``strace -c`` (the loop's process
   only: not the stand-in's, not the recorder's), for ``F`` and ``F + frames`` frames; the
   difference of the two counts per frame is what a frame costs in calls, set-up and
   teardown cancelled. Clock reads through the vDSO (``time.monotonic``,
   ``time.perf_counter_ns``) make no system call and do not show; ``time.thread_time_ns``
   does (the phases' clock: ``--phases`` only).
2. **Cost**: each of those calls in a tight loop in this process, on this thread's CPU time
   (the median, less the clock's own read): what the call itself costs with nothing to wake.
   In the lockstep run a send also wakes the stand-in blocked in its receive, and the wait
   puts this process to sleep and wakes it: those cost more than here (``bench_autopilot.py
   --phases`` times them in place).

Needs ``strace`` (Debian: ``apt-get install strace``) for the count; the cost runs without it.
"""

from __future__ import annotations

import argparse
import contextlib
import os
import re
import select
import shutil
import socket
import statistics
import subprocess
import sys
import tempfile
import time
from collections.abc import Callable
from pathlib import Path

HERE = Path(__file__).resolve().parent
#: the calls the loop makes per frame, and whose they are
OWNER = {
    "pselect6": "link (before): the wait for the next servo packet (select)",
    "select": "link (before): the wait for the next servo packet (select)",
    "recvfrom": "link: the wait for the servo packet and its read (one blocking recvfrom)",
    "sendto": "link: the state line sent",
    "poll": "tick: the devices' descriptors polled",
    "write": "tick: the recorder's pipe (records batched, a write per pump)",
    "clock_gettime": "the benchmark's own: the loop's CPU time read once a frame (no vDSO)",
}
#: what strace -c prints per call: % time, seconds, usecs/call, calls, [errors,] name
_ROW = re.compile(r"^\s*[\d.]+\s+[\d.]+\s+\d+\s+(\d+)\s+(?:\d+\s+)?(\w+)\s*$")


def strace_counts(frames: int) -> dict[str, int]:
    """The loop process's system calls over a stand-in run of ``frames`` frames."""
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp) / "strace.txt"
        cmd = ["strace", "-c", "-o", str(out), sys.executable, str(HERE / "bench_autopilot.py")]
        cmd += ["--frames", str(frames), "--echo", "0"]
        subprocess.run(cmd, check=True, capture_output=True, text=True)
        counts = {}
        for line in out.read_text().splitlines():
            m = _ROW.match(line)
            if m:
                counts[m.group(2)] = int(m.group(1))
        return counts


def per_frame(frames: int) -> dict[str, float]:
    """Calls per frame: the difference of a short and a longer run."""
    short, long = strace_counts(1000), strace_counts(1000 + frames)
    diff = {k: (long.get(k, 0) - short.get(k, 0)) / frames for k in set(short) | set(long)}
    diff.pop("total", None)
    return {k: v for k, v in sorted(diff.items(), key=lambda kv: -kv[1]) if v >= 0.01}


def cost_us(f: Callable[[], object], n: int, then: Callable[[], object] | None = None) -> float:
    """The median CPU time (µs, this thread) of ``f()``, less a clock read; ``then`` runs
    after each call, untimed."""
    cpu = time.thread_time_ns
    clock = []
    for _ in range(n):
        a = cpu()
        clock.append(cpu() - a)
    out = []
    for _ in range(n):
        a = cpu()
        f()
        b = cpu()
        out.append(b - a)
        if then is not None:
            then()
    return (statistics.median(out) - statistics.median(clock)) / 1e3


def costs(n: int) -> dict[str, float]:
    a = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    b = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    for s in (a, b):
        s.bind(("127.0.0.1", 0))
        s.setblocking(False)
    line, packet = b"x" * 330, b"p" * 40  # a state line, a 16-channel servo packet
    to_b, to_a = b.getsockname(), a.getsockname()

    def drain() -> None:
        try:
            while True:
                b.recv(2048)
        except BlockingIOError:
            pass

    def eagain() -> None:
        with contextlib.suppress(BlockingIOError):
            a.recvfrom(65507)

    r, w = os.pipe()
    os.set_blocking(w, False)
    batch = b"r" * 2048
    out = {
        "sendto (a 330-byte state line)": cost_us(lambda: a.sendto(line, to_b), n, drain),
    }
    b.sendto(packet, to_a)
    out["select (the socket readable)"] = cost_us(lambda: select.select([a], [], [], 0.1), n)
    out["recvfrom (a 40-byte packet waiting)"] = cost_us(
        lambda: a.recvfrom(65507), n, lambda: b.sendto(packet, to_a)
    )
    eagain()
    out["recvfrom (nothing there: EAGAIN)"] = cost_us(eagain, n)
    out["write (2 kB to the recorder's pipe)"] = cost_us(lambda: os.write(w, batch), n,
                                                        lambda: os.read(r, 4096))  # fmt: skip
    out["time.monotonic (vDSO)"] = cost_us(time.monotonic, n)
    out["time.thread_time_ns (a system call)"] = cost_us(time.thread_time_ns, n)
    for s in (a, b):
        s.close()
    os.close(r)
    os.close(w)
    return out


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--frames", type=int, default=5000, help="frames between the two counts")
    p.add_argument("--calls", type=int, default=20000, help="calls timed per system call")
    args = p.parse_args()
    if shutil.which("strace") is None:
        print("strace is not installed: no count (apt-get install strace)")
    else:
        print(f"system calls per frame of the loop's process (strace -c, {args.frames} frames):")
        for name, n in per_frame(args.frames).items():
            print(f"  {name:16} {n:6.2f}   {OWNER.get(name, '')}")
    print(f"each call's own CPU time, this thread, median of {args.calls} (us):")
    for name, us in costs(args.calls).items():
        print(f"  {name:40} {us:6.2f}")


if __name__ == "__main__":
    main()
