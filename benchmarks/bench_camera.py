"""Stereo camera benchmark: what a frame costs, how late it is, what is dropped, what it logs.

    python benchmarks/bench_camera.py [--seconds 60] [--frames 200] [--accuracy]
                                      [--tick [--pairs 3]] [--skip-live]

1. **Render + encode** per stereo pair, in this process on one core (``cv2.setNumThreads(1)``),
   at 320×240 and 640×480, the tank seen from a moving pose: the renderer (both eyes), the two
   eyes' JPEGs and the side-by-side JPEG; p50 and p99 of wall time, and the mean CPU time
   (target: a 320×240 pair in ≤ 20 ms on one core, under a quarter of a core at 10 Hz).
2. **A live run** of ``--seconds`` at 10 Hz: the worker process (``StereoCamera``) fed as a
   1 kHz emulator would, its frames logged through a recorder's side input into a real MCAP,
   clients reading the left and the side-by-side streams. Latency from the pose's model time
   (the driver offers each pose when the wall clock reaches it) to the last byte of the frame
   on the HTTP stream, p50/p99 (target p99 ≤ one period); frames dropped (target 0) and late;
   the log's size per hour.
3. ``--accuracy``: the onboard reader's StereoSGBM distance to the tank's north wall at 1–6 m
   in 0.25 m steps, both resolutions, and 320×240 matched 2× across as the reader does by
   default (worst and rms error, and the share of the central pixels within 3 %).

4. ``--tick``: the tick's own figures with and without the camera, ``--pairs`` pairs of whole
   ``hilbridge run``s interleaved (``bench_realtime.py --camera``: its docstring); target: the
   tick's work p50 and p99 within 5 %, no more missed ticks.

Timing figures mean something only on a quiet machine (``taskset -c 1`` for a fixed core).
"""

from __future__ import annotations

import argparse
import subprocess
import sys
import tempfile
import threading
import time
from dataclasses import replace
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

import cv2  # noqa: E402
import numpy as np  # noqa: E402

from hilbridge.log.sink import RecorderLink  # noqa: E402
from hilbridge.model.boundaries import Boundaries  # noqa: E402
from hilbridge.model.truth import Truth  # noqa: E402
from hilbridge.profiles import load_environment_profile, load_vehicle_profile  # noqa: E402
from hilbridge.runtime.affinity import helper_preexec, pin_self, plan_placement  # noqa: E402
from hilbridge.vision.camera import StereoRig  # noqa: E402
from hilbridge.vision.mjpeg import Frame  # noqa: E402
from hilbridge.vision.process import StereoCamera  # noqa: E402
from hilbridge.vision.render import Renderer  # noqa: E402
from hilbridge.vision.spec import CameraSpec  # noqa: E402
from hilbridge.vision.texture import build_atlas  # noqa: E402

ENV = load_environment_profile("dsto_tank")
BOUNDS = Boundaries.of(ENV)
SHIPPED = load_vehicle_profile("adelaide_auv").sensors.stereo_camera
assert SHIPPED is not None


#: a stream client: per part, the CLOCK_MONOTONIC ns when its last byte was in, and its model time
READER = """
import sys, time
from firmware_stubs.stereo_reader import multipart_parts
for part in multipart_parts(sys.argv[1], timeout_s=30):
    print(time.monotonic_ns(), part.headers["x-model-time-ns"], flush=True)
"""


def pose(t_s: float) -> tuple[float, float, float, float, float, float]:
    """Mid-tank, turning and bobbing: every frame sees another part of the tank."""
    return (
        2.0 + 0.5 * np.sin(0.3 * t_s),
        0.3 * np.cos(0.2 * t_s),
        3.0 + 0.5 * np.sin(0.5 * t_s),
        0.05 * np.sin(t_s),
        0.1 * np.sin(0.7 * t_s),
        0.4 * t_s,
    )


def pct(values: list[float], q: float) -> float:
    return float(np.percentile(values, q)) if values else float("nan")


def bench_render(frames: int) -> None:
    cv2.setNumThreads(1)
    atlas = build_atlas(BOUNDS, ENV.optics.texture_seed)
    print("render + encode per stereo pair, one core (wall ms p50/p99; CPU ms mean)")
    print(f"{'':10s} {'render':>13s} {'JPEG L+R':>13s} {'JPEG pair':>13s} {'total':>13s} "
          f"{'CPU':>6s} {'JPEG B/eye':>10s}")  # fmt: skip
    for binning in (2, 1):
        profile = replace(SHIPPED, binning=binning)
        r = Renderer(StereoRig(profile), BOUNDS, ENV.optics, atlas, seed=0)
        render, eyes, pair, total, sizes = [], [], [], [], []
        for i in range(5):
            r.render_pair(pose(i * 0.1), i)
        cpu0 = time.process_time()
        for i in range(frames):
            t0 = time.perf_counter()
            left, right = r.render_pair(pose(i * 0.1), i)
            t1 = time.perf_counter()
            frame = Frame(i, i, left, right, profile.jpeg_quality)
            jl, jr = frame.jpeg("left"), frame.jpeg("right")
            t2 = time.perf_counter()
            frame.jpeg("pair")
            t3 = time.perf_counter()
            render.append((t1 - t0) * 1e3)
            eyes.append((t2 - t1) * 1e3)
            pair.append((t3 - t2) * 1e3)
            total.append((t3 - t0) * 1e3)
            sizes.append((len(jl) + len(jr)) / 2)
        cpu = (time.process_time() - cpu0) / frames * 1e3
        w, h = profile.image_size_px

        def fmt(v: list[float]) -> str:
            return f"{pct(v, 50):6.2f}/{pct(v, 99):6.2f}"

        print(f"{w}x{h:<6d} {fmt(render)} {fmt(eyes)} {fmt(pair)} {fmt(total)} {cpu:6.2f} "
              f"{np.mean(sizes):10.0f}")  # fmt: skip


def bench_live(seconds: float) -> None:
    spec = CameraSpec(SHIPPED, BOUNDS, ENV.optics, seed=0)
    period_ns = spec.period_ns
    # placed as hilbridge run places its processes: this one (the tick) on the last CPU, the
    # recorder, the camera worker and the clients on the others at nice 10; on one core a
    # woken worker would preempt the tick for a frame's render (milliseconds)
    placement = plan_placement()
    helpers = helper_preexec(placement.helper_cpus if placement else None)
    if placement is not None:
        pin_self(placement.loop_cpus)
    with tempfile.TemporaryDirectory(prefix="hilbridge-camera-bench-") as tmp:
        path = Path(tmp) / "camera.mcap"
        link = RecorderLink(path, side_inputs=("camera",), preexec_fn=helpers)
        link.wait_started()
        cam = StereoCamera(spec, log_fd=link.side_input_fd("camera"), preexec_fn=helpers)
        cam.start()
        link.release_side_input("camera")
        start = time.monotonic_ns()
        stop = threading.Event()

        offer_us: list[float] = []

        def drive() -> None:
            t_ns = 0
            while not stop.is_set() and t_ns <= seconds * 1e9:
                if t_ns >= cam.next_due_ns:
                    eta = pose(t_ns / 1e9)
                    truth = Truth(t_ns, eta, (0.0,) * 6, (0.0,) * 6, (), (), (0.0, 0.0, 0.0))
                    t0 = time.perf_counter_ns()
                    cam.offer_pose(t_ns, truth)  # what the tick pays
                    offer_us.append((time.perf_counter_ns() - t0) / 1e3)
                t_ns += 1_000_000
                delay = (start + t_ns) / 1e9 - time.monotonic()
                if delay > 0:
                    stop.wait(delay)

        # the stream clients are processes of their own (as onboard software is): threads
        # here would take the GIL from the driver whenever its os.write releases it
        readers = {
            kind: subprocess.Popen(
                [sys.executable, "-c", READER, cam.endpoint()["streams"][kind]],
                stdout=subprocess.PIPE,
                text=True,
                cwd=REPO,
                preexec_fn=helpers,
            )
            for kind in ("left", "pair")
        }
        driver = threading.Thread(target=drive)
        driver.start()
        driver.join()
        stop.set()
        counters = cam.close()  # the streams end: the readers see EOF
        link.close()
        size = path.stat().st_size
        arrivals: dict[str, list[float]] = {}
        for kind, proc in readers.items():
            out, _ = proc.communicate(timeout=60)
            arrivals[kind] = [
                (int(recv) - (start + int(t_ns))) / 1e6
                for recv, t_ns in (line.split() for line in out.splitlines())
            ]
    frames = counters["frames"]
    expected = int(seconds * 1e9 // period_ns) + 1
    print(f"\nlive run: {seconds:g} s at {SHIPPED.rate_hz:g} Hz, 320x240, 2 stream clients, "
          f"{SHIPPED.log_rate_hz:g} Hz logged")  # fmt: skip
    print(f"  frames due {expected}, offered {counters['offered']}, rendered {frames}")
    print(f"  the tick's cost of offer_pose: p50 {pct(offer_us, 50):.1f} µs, p99 "
          f"{pct(offer_us, 99):.1f} µs, max {max(offer_us):.1f} µs (once per frame)")  # fmt: skip
    print(f"  dropped: worker busy {counters['dropped_busy']}, not ready in time "
          f"{counters['dropped_stale']}, deadlines missed by the driver {counters['missed']}; "
          f"late (> 1 period) {counters['late']}")  # fmt: skip
    print(f"  worker render+encode ms p50 {counters['render_ms_p50']:.2f} p99 "
          f"{counters['render_ms_p99']:.2f}; offer→published ms p50 "
          f"{counters['latency_ms_p50']:.2f} p99 {counters['latency_ms_p99']:.2f}")  # fmt: skip
    for kind, lat in arrivals.items():
        print(f"  pose model time → last byte on /{kind}.mjpg: p50 {pct(lat, 50):.1f} ms, "
              f"p99 {pct(lat, 99):.1f} ms, max {max(lat, default=float('nan')):.1f} ms "
              f"({len(lat)} frames; one period = {period_ns / 1e6:g} ms)")  # fmt: skip
    print(f"  log: {counters['logged_frames']} frames, {size / 1e6:.2f} MB in {seconds:g} s "
          f"= {size / seconds * 3600 / 1e9:.3f} GB per hour")  # fmt: skip


def bench_accuracy() -> None:
    """The onboard reader's own matcher (firmware_stubs.stereo_reader.Matcher) on the north
    wall, square on, 1-6 m in 0.25 m steps (whole metres alone would flatter 320 x 240: there
    the disparity 30.1/Z px is close to whole pixels, where SGBM's sub-pixel estimate locks)."""
    from firmware_stubs.stereo_reader import Calibration, Matcher, StereoPair, distance_ahead

    atlas = build_atlas(BOUNDS, ENV.optics.texture_seed)
    distances = np.arange(1.0, 6.001, 0.25)
    print("\nStereoSGBM on the north wall, 1-6 m in 0.25 m steps, 3 noise seeds each: the error "
          "of the reader's distance ahead (median of the central 20 %), and the share of the "
          "central half's pixels within 3 %")  # fmt: skip
    for binning, upsample in ((2, 1), (2, 2), (1, 1)):
        profile = replace(SHIPPED, binning=binning, position_m=(0.0, 0.0, 0.0))
        rig = StereoRig(profile)
        r = Renderer(rig, BOUNDS, ENV.optics, atlas, seed=0)
        calibration = Calibration.from_json(rig.calibration())
        matcher = Matcher(calibration, upsample)
        w, h = profile.image_size_px
        errs, within = [], []
        for z in distances:
            for seed in range(3):
                pair = StereoPair(*r.render_pair((6.0 - z, 0.0, 3.0, 0.0, 0.0, 0.0), seed))
                d = matcher.disparity(pair)
                ahead = distance_ahead(d, calibration)
                assert ahead.distance_m is not None
                errs.append((abs(ahead.distance_m - z) / z, z))
                hd, wd = d.shape
                centre = d[hd // 4 : 3 * hd // 4, wd // 4 : 3 * wd // 4]
                depth = calibration.f_px * calibration.baseline_m / centre[centre > 0]
                within.append(float(np.mean(np.abs(depth - z) < 0.03 * z)))
        worst, at = max(errs)
        rms = float(np.sqrt(np.mean([e * e for e, _ in errs])))
        print(f"  {w}x{h}, matched {upsample}x across: distance ahead worst {100 * worst:.1f} % "
              f"(at {at:g} m), rms {100 * rms:.1f} %; pixels within 3 %: least "
              f"{100 * min(within):.0f} %, mean {100 * float(np.mean(within)):.0f} %")  # fmt: skip


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seconds", type=float, default=60.0)
    ap.add_argument("--frames", type=int, default=200)
    ap.add_argument("--accuracy", action="store_true")
    ap.add_argument("--skip-live", action="store_true")
    ap.add_argument("--tick", action="store_true", help="the tick with and without the camera")
    ap.add_argument("--pairs", type=int, default=3, help="--tick: pairs of runs")
    args = ap.parse_args()
    bench_render(args.frames)
    if not args.skip_live:
        bench_live(args.seconds)
    if args.accuracy:
        bench_accuracy()
    if args.tick:
        sys.path.insert(0, str(REPO / "benchmarks"))
        import bench_realtime

        print("\nthe tick with and without the camera (bench_realtime.py --camera)")
        bench_realtime.compare(
            argparse.Namespace(seconds=args.seconds, pairs=args.pairs, rt_priority=0, out=None),
            "camera",
            0.05,
        )


if __name__ == "__main__":
    main()
