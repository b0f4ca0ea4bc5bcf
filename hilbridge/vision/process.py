"""The emulator's handle on the camera worker (:mod:`hilbridge.vision.worker`): start it, hand
it a pose at each frame deadline without ever waiting, say where it serves, count, stop.

A device wrapper needs only this::

    camera = StereoCamera(spec, log_fd=link.side_input_fd("camera"), preexec_fn=...)
    camera.start()                           # the worker listens when this returns
    link.release_side_input("camera")
    endpoints["camera"] = camera.endpoint()  # kind "camera", its URLs
    ...                                      # each tick (cheap when no frame is due):
    if t_ns >= camera.next_due_ns:
        camera.offer_pose(t_ns, truth)
    ...
    camera.counters()                        # e.g. once a second, for /runtime or /events
    camera.close()                           # its last counters

Frames are due at ``k·period`` of model time from ``start_ns`` (k = 0, 1, …; the period from
``rate_hz``). :meth:`StereoCamera.offer_pose` given a time past several deadlines (the tick
was late) sends the latest frame and counts the others as missed; a pose the worker has not
taken (the pipe full: the worker stuck) is dropped and counted; a worker found dead is
noted in :attr:`StereoCamera.failed` and never restarted. None of this raises on the tick.
"""

from __future__ import annotations

import contextlib
import fcntl
import json
import os
import select
import subprocess
import sys
import time
from collections.abc import Callable
from typing import Any, Final

from hilbridge.errors import CameraError
from hilbridge.log.live import is_loopback
from hilbridge.model.truth import Truth
from hilbridge.runtime.signals import ignoring_stop_signals
from hilbridge.vision import poses
from hilbridge.vision.camera import StereoRig
from hilbridge.vision.mjpeg import MODEL_TIME_HEADER, SEQUENCE_HEADER
from hilbridge.vision.spec import CameraSpec

#: Linux: the pose pipe's size; 4 KiB holds 56 poses, far more than a worker ever lags
_F_SETPIPE_SZ: Final = 1031
_POSE_PIPE_BYTES: Final = 4096


class StereoCamera:
    """The camera worker process, as the emulator sees it (module docstring)."""

    def __init__(
        self,
        spec: CameraSpec,
        *,
        host: str = "127.0.0.1",
        port: int = 0,
        log_fd: int | None = None,
        start_ns: int = 0,
        preexec_fn: Callable[[], None] | None = None,
    ) -> None:
        if not isinstance(spec, CameraSpec):
            raise TypeError(f"spec must be a CameraSpec, got {type(spec).__name__}")
        self.spec = spec
        self.host, self.port = host, port
        self._log_fd = log_fd
        self._preexec_fn = preexec_fn
        self.period_ns = spec.period_ns
        self.start_ns = start_ns
        #: the model time at which the next frame is due
        self.next_due_ns = start_ns
        self._next_seq = 0
        self._proc: subprocess.Popen[bytes] | None = None
        self._fd = -1
        self._status = b""
        #: the worker's latest counters (from its status lines)
        self._worker: dict[str, Any] = {}
        self.offered = 0
        self.dropped_busy = 0
        self.missed = 0
        #: why the camera stopped ("" while it works)
        self.failed = ""
        self.closed = False
        self._endpoint: dict[str, Any] | None = None

    # --- life cycle ------------------------------------------------------------------------

    def start(self, timeout_s: float = 60.0) -> None:
        """Start the worker and wait until it serves (it builds its textures first, ~1 s).
        Raises :class:`CameraError` with the worker's own words if it cannot."""
        if self._proc is not None:
            raise CameraError("the camera is already started")
        cmd = [
            sys.executable,
            "-m",
            "hilbridge.vision.worker",
            "--spec",
            self.spec.to_json(),
            "--host",
            self.host,
            "--port",
            str(self.port),
        ]
        pass_fds: tuple[int, ...] = ()
        if self._log_fd is not None:
            cmd += ["--log-fd", str(self._log_fd)]
            pass_fds = (self._log_fd,)
        self._proc = subprocess.Popen(
            cmd,
            stdin=subprocess.PIPE,
            stdout=subprocess.PIPE,
            stderr=subprocess.PIPE,
            pass_fds=pass_fds,
            preexec_fn=ignoring_stop_signals(self._preexec_fn),
        )
        assert self._proc.stdin is not None and self._proc.stdout is not None
        self._fd = self._proc.stdin.fileno()
        with contextlib.suppress(OSError):  # not Linux: the default pipe is bounded too
            fcntl.fcntl(self._fd, _F_SETPIPE_SZ, _POSE_PIPE_BYTES)
        os.set_blocking(self._fd, False)
        os.set_blocking(self._proc.stdout.fileno(), False)
        deadline = time.monotonic() + timeout_s
        while True:
            doc = self._read_line(deadline)
            if doc is None:
                why = self._stderr_tail()
                self._kill()
                raise CameraError(why or f"the camera worker did not start in {timeout_s} s")
            if "error" in doc:
                self._kill()
                raise CameraError(str(doc["error"]))
            if "ready" in doc:
                self.port = int(doc["ready"]["port"])
                return

    def _read_line(self, deadline: float) -> dict[str, Any] | None:
        """The next JSON line of the worker, waiting until ``deadline``; None if it exited
        or the time is up."""
        assert self._proc is not None and self._proc.stdout is not None
        fd = self._proc.stdout.fileno()
        while b"\n" not in self._status:
            left = deadline - time.monotonic()
            if left <= 0:
                return None
            ready, _, _ = select.select([fd], [], [], left)
            if ready:
                try:
                    chunk = os.read(fd, 1 << 16)
                except BlockingIOError:
                    continue
                if not chunk:
                    return None
                self._status += chunk
        line, _, self._status = self._status.partition(b"\n")
        return dict(json.loads(line))

    def _drain_status(self) -> None:
        """Take the worker's status lines (never waits); keep the latest counters."""
        if self._proc is None or self._proc.stdout is None or self._proc.stdout.closed:
            return
        fd = self._proc.stdout.fileno()
        with contextlib.suppress(BlockingIOError, OSError, ValueError):
            while True:
                chunk = os.read(fd, 1 << 16)
                if not chunk:
                    break
                self._status += chunk
        *lines, self._status = self._status.split(b"\n")
        for line in lines:
            with contextlib.suppress(ValueError):
                doc = json.loads(line)
                counters = doc.get("status") or doc.get("closed")
                if counters:
                    self._worker = counters

    # --- the tick's side: never waits, never raises ----------------------------------------

    def offer_pose(self, t_ns: int, truth: Truth) -> bool:
        """Hand over the pose for the frame due at or before ``t_ns`` (``truth`` is the state
        at that time; the frame is stamped with ``truth.t_ns``). Cheap when no frame is due
        (one comparison); True if a pose went out."""
        if t_ns < self.next_due_ns:
            return False
        seq = (t_ns - self.start_ns) // self.period_ns
        self.missed += seq - self._next_seq
        self._next_seq = seq + 1
        self.next_due_ns = self.start_ns + self._next_seq * self.period_ns
        if self.failed or self._proc is None:
            self.dropped_busy += 1
            return False
        try:
            os.write(self._fd, poses.pack(seq, truth.t_ns, time.monotonic_ns(), truth.eta))
        except BlockingIOError:  # the worker has not taken the last 56 poses: it is stuck
            self.dropped_busy += 1
            return False
        except OSError:
            self._died()
            self.dropped_busy += 1
            return False
        self.offered += 1
        return True

    def check(self) -> bool:
        """Whether the worker is still there (one ``waitpid`` without waiting)."""
        if (
            not self.failed
            and not self.closed
            and self._proc is not None
            and self._proc.poll() is not None
        ):
            self._died()
        return not self.failed

    def _died(self) -> None:
        if self.failed or self._proc is None:
            return
        rc = self._proc.poll()  # never waits: this may be the tick (a broken pose pipe)
        why = self._stderr_tail() if rc is not None else "(its pose pipe broke)"
        status = "still running" if rc is None else f"exit status {rc}"
        self.failed = f"the camera worker died ({status}; {why or 'nothing on its stderr'})"

    def _stderr_tail(self) -> str:
        if self._proc is None or self._proc.stderr is None or self._proc.poll() is None:
            return ""
        return self._proc.stderr.read().decode(errors="replace").strip()[-500:]

    # --- what the run reports --------------------------------------------------------------

    def endpoint(self) -> dict[str, Any]:
        """The endpoints.json entry: kind ``camera``, the streams' and the calibration's URLs,
        the image size, the rate and the headers that carry each frame's time."""
        if self._endpoint is None:
            rig = StereoRig(self.spec.profile)
            k = rig.intrinsics
            host = f"[{self.host}]" if ":" in self.host else self.host
            base = f"http://{host}:{self.port}"
            self._endpoint = {
                "kind": "camera",
                "format": "mjpeg",
                "host": self.host,
                "port": self.port,
                "loopback_only": is_loopback(self.host),
                "index": f"{base}/",
                "streams": {
                    "left": f"{base}/left.mjpg",
                    "right": f"{base}/right.mjpg",
                    "pair": f"{base}/pair.mjpg",
                },
                "snapshots": {
                    "left": f"{base}/left.jpg",
                    "right": f"{base}/right.jpg",
                    "pair": f"{base}/pair.jpg",
                },
                "calibration": f"{base}/calibration.json",
                "image_size": [k.width, k.height],
                "pair_layout": "left|right",
                "rate_hz": self.spec.profile.rate_hz,
                "color": self.spec.profile.color,
                "headers": {"sequence": SEQUENCE_HEADER, "model_time_ns": MODEL_TIME_HEADER},
            }
        return dict(self._endpoint)

    def counters(self) -> dict[str, Any]:
        """The tick's side (poses offered, dropped because the worker did not take them,
        deadlines missed by the caller) and the worker's latest (see
        :meth:`hilbridge.vision.worker.Worker.counters`), in one dict."""
        self._drain_status()
        return {
            "offered": self.offered,
            "dropped_busy": self.dropped_busy,
            "missed": self.missed,
            "failed": self.failed,
            **self._worker,
        }

    def close(self, timeout_s: float = 10.0) -> dict[str, Any]:
        """End the worker (EOF on its poses; it finishes its log records) and return the final
        counters. Idempotent."""
        if self.closed or self._proc is None:
            self.closed = True
            return self.counters()
        self.closed = True
        proc = self._proc
        with contextlib.suppress(OSError):
            proc.stdin.close()  # type: ignore[union-attr]
        deadline = time.monotonic() + timeout_s
        while (doc := self._read_line(deadline)) is not None:
            if "closed" in doc:
                self._worker = doc["closed"]
                break
            if "status" in doc:
                self._worker = doc["status"]
        try:
            rc = proc.wait(max(0.1, deadline - time.monotonic()))
        except subprocess.TimeoutExpired:
            proc.kill()
            rc = proc.wait()
            self.failed = self.failed or f"the camera worker did not end in {timeout_s} s"
        if rc != 0 and not self.failed:
            self.failed = f"the camera worker ended with exit status {rc}: {self._stderr_tail()}"
        for f in (proc.stdout, proc.stderr):
            if f is not None:
                f.close()
        return self.counters()

    def _kill(self) -> None:
        if self._proc is None:
            return
        self._proc.kill()
        self._proc.wait()
        for f in (self._proc.stdin, self._proc.stdout, self._proc.stderr):
            if f is not None:
                with contextlib.suppress(OSError):
                    f.close()
        self.closed = True

    def __enter__(self) -> StereoCamera:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()
