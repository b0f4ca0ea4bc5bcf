"""The camera worker: a process of its own that renders, encodes and serves the stereo pair,
so that none of it runs on the real-time tick (``python -m hilbridge.vision.worker``; the
emulator's handle on it is :class:`hilbridge.vision.process.StereoCamera`).

**In.** Poses on stdin (:mod:`hilbridge.vision.poses`, one record per frame). The worker takes
what the pipe holds, renders the newest pose and drops the older ones (counted: a frame not
rendered before the next pose arrived was not ready in time); the emulator never waits.
EOF on stdin (the emulator closed it, or died) ends the worker. SIGINT, SIGTERM and SIGHUP
are ignored, as the recorder ignores them (:func:`hilbridge.runtime.signals.ignore_stop_signals`):
a Ctrl-C, a supervisor's SIGTERM or a closed terminal reaches the whole process group, and the
emulator decides when the run ends. A worker alone ends at EOF on stdin (or SIGKILL).

**Only what is taken is rendered.** A frame is rendered at once (and JPEG-encoded for the
streams that have clients) when a stream has a client or the log takes it; else it is
published deferred, its pixels made only if a snapshot or a client that has just connected
asks for it (:meth:`hilbridge.vision.mjpeg.Frame.deferred`). A camera nobody watches costs
the log's rate of renders, not the frame rate's; the pixels are the same either way.

**Out.** The MJPEG server (:mod:`hilbridge.vision.mjpeg`); with ``--log-fd FD`` (a side input
of the recorder process, :mod:`hilbridge.log.side`) a ``foxglove.CompressedImage`` and a
``foxglove.CameraCalibration`` per eye every ``1/log_rate_hz`` of model time
(:mod:`hilbridge.vision.log_messages`) and a start and an end note on ``/events``. On stdout,
one JSON line each: ``{"ready": {...}}`` once it serves (or ``{"error": "..."}`` and exit 3
if it cannot listen), then ``{"status": {...}}`` about twice a second and ``{"closed": {...}}``
at the end, with its counters (:func:`Worker.counters`). Stdout is written without blocking
(a status line nobody read is skipped: the next one says the same and more).
"""

from __future__ import annotations

import argparse
import contextlib
import json
import os
import select
import sys
import threading
import time
import warnings
from collections import deque
from typing import Any

import cv2
import numpy as np

from hilbridge.log.schemas import LogLevel
from hilbridge.log.side import SideLink
from hilbridge.log.topics import stereo_calibration_topic, stereo_image_topic
from hilbridge.runtime.signals import ignore_stop_signals
from hilbridge.vision import log_messages as lm
from hilbridge.vision.camera import EYES, FRAME_IDS, StereoRig
from hilbridge.vision.mjpeg import Frame, FrameHub, MjpegServer
from hilbridge.vision.poses import PoseRecord, PoseSplitter
from hilbridge.vision.render import U8, Renderer
from hilbridge.vision.spec import CameraSpec
from hilbridge.vision.texture import build_atlas

#: wall-clock interval of the status lines
STATUS_INTERVAL_S = 0.5
#: frames kept for the timing percentiles
WINDOW = 600


def _percentile(values: deque[float], q: float) -> float:
    return float(np.percentile(np.fromiter(values, float), q)) if values else 0.0


class Worker:
    """The render loop of one camera (module docstring)."""

    def __init__(
        self, spec: CameraSpec, host: str, port: int, log_fd: int | None, pose_fd: int
    ) -> None:
        self.spec = spec
        self.rig = StereoRig(spec.profile)
        self.calibration = self.rig.calibration()
        atlas = build_atlas(spec.boundaries, spec.optics.texture_seed)
        self.renderer = Renderer(self.rig, spec.boundaries, spec.optics, atlas, spec.seed)
        self.hub = FrameHub()
        self.server = MjpegServer(self.hub, self.calibration, host, port)
        self.pose_fd = pose_fd
        self.period_ns = spec.period_ns
        self.log_period_ns = spec.log_period_ns if log_fd is not None else None
        self.link = SideLink(log_fd) if log_fd is not None else None
        self._next_log_ns = 0
        self._channels: dict[str, int] = {}
        self.frames = 0
        self.rendered = 0
        self._render_lock = threading.Lock()
        self.dropped_stale = 0
        self.late = 0
        self.logged = 0
        self.last_seq = -1
        self.last_t_ns = 0
        self.errors = 0
        self._render_ms: deque[float] = deque(maxlen=WINDOW)
        self._latency_ms: deque[float] = deque(maxlen=WINDOW)
        self._stop = False

    # --- the log ---------------------------------------------------------------------------

    def _open_log(self) -> None:
        if self.link is None:
            return
        lm.register_schemas()
        for eye in EYES:
            self._channels[eye] = self.link.channel(stereo_image_topic(eye), lm.IMAGE_SCHEMA_NAME)
            self._channels[f"{eye}/calibration"] = self.link.channel(
                stereo_calibration_topic(eye), lm.CALIBRATION_SCHEMA_NAME
            )

    def _log_due(self, t_ns: int) -> bool:
        """Whether the log takes the frame of model time ``t_ns``."""
        return (
            self.link is not None and self.log_period_ns is not None and t_ns >= self._next_log_ns
        )

    def _log(self, frame: Frame) -> None:
        link, period = self.link, self.log_period_ns
        if link is None or period is None or not self._log_due(frame.t_ns):
            return
        self._next_log_ns = (frame.t_ns // period + 1) * period
        now = time.time_ns()
        for eye in EYES:
            link.write(
                self._channels[eye],
                frame.t_ns,
                lm.image_message(frame.t_ns, FRAME_IDS[eye], frame.jpeg(eye)),
                now,
            )
            link.write(
                self._channels[f"{eye}/calibration"],
                frame.t_ns,
                lm.calibration_message(frame.t_ns, self.calibration[eye]),
                now,
            )
        self.logged += 1

    # --- the loop --------------------------------------------------------------------------

    def _render_pair(self, eta: tuple[float, ...], seq: int) -> tuple[U8, U8]:
        """Both eyes, on whichever thread asks first (the renderer's work arrays are shared:
        one render at a time)."""
        with self._render_lock:
            pair = self.renderer.render_pair(eta, seq)
            self.rendered += 1
        return pair

    def render(self, pose: PoseRecord) -> Frame:
        """The frame of ``pose``: rendered, and encoded for the streams that have clients,
        if a client waits for it or the log takes it; else deferred (its pixels made if a
        snapshot or a client asks for it later; module docstring)."""
        t0 = time.perf_counter()
        eta, seq = pose.eta, pose.seq
        frame = Frame.deferred(
            seq, pose.t_ns, lambda: self._render_pair(eta, seq), self.spec.profile.jpeg_quality
        )
        wanted = self.hub.wanted()
        if not wanted and not self._log_due(pose.t_ns):
            return frame
        for kind in wanted:  # encode what clients wait for, here and once
            frame.jpeg(kind)
        frame.pixels()  # rendered here, not on a client's thread
        self._render_ms.append((time.perf_counter() - t0) * 1e3)
        return frame

    def step(self, pose: PoseRecord) -> None:
        frame = self.render(pose)
        self.hub.publish(frame)
        if frame.rendered:  # a deferred frame has no render time to be late by
            done_ns = time.monotonic_ns()
            self._latency_ms.append((done_ns - pose.offered_ns) / 1e6)
            if done_ns - pose.offered_ns > self.period_ns:
                self.late += 1
        self.frames += 1
        self.last_seq, self.last_t_ns = pose.seq, pose.t_ns
        self._log(frame)

    def counters(self) -> dict[str, Any]:
        """What the worker did: frames made (published, rendered or deferred), of them
        rendered (the others nobody watched or logged), poses dropped (superseded before
        their frame was made), frames ready later than one period after their pose was
        offered, frames logged, the log's drops, render + encode time and offer → published
        latency (ms, p50/p99 over the last frames rendered at once), and per stream its
        clients, parts sent and frames skipped by slow clients."""
        link = self.link
        return {
            "frames": self.frames,
            "rendered": self.rendered,
            "dropped_stale": self.dropped_stale,
            "late": self.late,
            "last_seq": self.last_seq,
            "last_t_ns": self.last_t_ns,
            "logged_frames": self.logged,
            "log_messages": link.messages if link else 0,
            "log_dropped": link.dropped if link else 0,
            "log_failed": link.failed if link else "",
            "render_ms_p50": _percentile(self._render_ms, 50),
            "render_ms_p99": _percentile(self._render_ms, 99),
            "latency_ms_p50": _percentile(self._latency_ms, 50),
            "latency_ms_p99": _percentile(self._latency_ms, 99),
            "errors": self.errors,
            "streams": {k: vars(s).copy() for k, s in self.hub.stats.items()},
        }

    def run(self, out: _Lines) -> int:
        self._open_log()
        self.server.start()
        out.write({"ready": {"host": self.server.host, "port": self.server.port}}, block=True)
        splitter = PoseSplitter()
        os.set_blocking(self.pose_fd, False)
        last_status = time.monotonic()
        noted = False
        link = self.link
        while not self._stop:
            # one wake per frame: the poses, and the recorder's pipe only while records wait
            # for it; the timeout only brings the status lines of a camera fed no poses
            wait_out = [link.fileno()] if link is not None and link.backlog else []
            try:
                ready, _, _ = select.select([self.pose_fd], wait_out, [], STATUS_INTERVAL_S)
                # (a writable pipe is pumped below)
            except InterruptedError:
                continue
            poses: list[PoseRecord] = []
            eof = False
            if ready:
                while True:
                    try:
                        data = os.read(self.pose_fd, 1 << 16)
                    except BlockingIOError:
                        break
                    if not data:
                        eof = True
                        break
                    poses += splitter.feed(data)
            if poses:
                self.dropped_stale += len(poses) - 1
                if not noted and self.link is not None:
                    noted = True
                    self.link.event(poses[-1].t_ns, LogLevel.INFO, self._start_note(), "camera")
                try:
                    self.step(poses[-1])
                except Exception as exc:  # a frame lost, the camera goes on
                    self.errors += 1
                    if self.errors <= 10:
                        print(f"hilbridge camera: frame {poses[-1].seq}: {exc!r}", file=sys.stderr)
            if link is not None:
                link.pump()
            if time.monotonic() - last_status >= STATUS_INTERVAL_S:
                out.write({"status": self.counters()})
                last_status = time.monotonic()
            if eof:
                break
        return 0

    def _start_note(self) -> str:
        k = self.rig.intrinsics
        p = self.spec.profile
        return (
            f"camera: serving {self.server.url('pair.mjpg')} (left|right), {k.width}x{k.height} "
            f"per eye at {p.rate_hz:g} Hz, f = {k.fx:.1f} px, baseline {p.baseline_m:g} m"
        )

    def stop(self) -> None:
        self._stop = True

    def close(self, out: _Lines) -> None:
        self.server.close()
        counters = self.counters()
        if self.link is not None:
            c = counters
            self.link.event(
                self.last_t_ns,
                LogLevel.INFO,
                f"camera: {c['frames']} frames made, {c['dropped_stale']} dropped (not ready "
                f"in time), {c['late']} late, {c['logged_frames']} logged, {c['rendered']} "
                f"rendered (the others nobody watched nor logged), render+encode p50 "
                f"{c['render_ms_p50']:.1f} ms p99 {c['render_ms_p99']:.1f} ms",
                "camera",
            )
            self.link.close()
            counters = self.counters()
        out.write({"closed": counters}, block=True)


class _Lines:
    """JSON lines on stdout, skipped when the pipe is full unless ``block``."""

    def __init__(self, fd: int) -> None:
        self.fd = fd
        self.skipped = 0

    def write(self, doc: dict[str, Any], block: bool = False) -> None:
        line = (json.dumps(doc, separators=(",", ":")) + "\n").encode()
        try:
            os.set_blocking(self.fd, block)
            os.write(self.fd, line)  # < PIPE_BUF: whole or not at all
        except BlockingIOError:
            self.skipped += 1
        except OSError:  # nobody listens any more
            pass


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description="hilbridge's stereo camera worker")
    parser.add_argument("--spec", required=True, help="the CameraSpec as JSON")
    parser.add_argument("--host", default="127.0.0.1")
    parser.add_argument("--port", type=int, default=0)
    parser.add_argument("--log-fd", type=int, default=None, help="a side input of the recorder")
    args = parser.parse_args(argv)
    ignore_stop_signals()
    warnings.simplefilter("once")
    np.seterr(all="ignore")  # rays along a plane of open water; never a stream of warnings
    cv2.setNumThreads(1)  # one core: the machine's others are the tick's and the recorder's
    out = _Lines(sys.stdout.fileno())
    try:
        spec = CameraSpec.from_json(args.spec)
        worker = Worker(spec, args.host, args.port, args.log_fd, sys.stdin.fileno())
    except OSError as exc:
        out.write({"error": f"camera: cannot listen on {args.host}:{args.port}: {exc}"}, True)
        return 3
    except Exception as exc:
        out.write({"error": f"camera: {exc}"}, True)
        return 2

    try:
        return worker.run(out)
    finally:
        with contextlib.suppress(Exception):
            worker.close(out)


if __name__ == "__main__":
    sys.exit(main())
