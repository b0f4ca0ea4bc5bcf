"""The stereo camera of Table I as a device of the bridge: its worker process
(:mod:`hilbridge.vision`) renders, encodes, serves and logs the pair; the tick only hands it
a pose.

Per tick the device costs one comparison: :meth:`CameraDevice.emit` offers the tick's truth
only at a frame deadline (k·period of model time, ``rate_hz`` of ``[sensors.stereo_camera]``),
as one 72-byte write to a non-blocking pipe (:meth:`StereoCamera.offer_pose`); a pose the
worker has not taken is dropped and counted, never waited for. The worker writes its images
into the recorder process itself through a side input of the recorder
(:class:`~hilbridge.log.sink.RecorderLink`, ``side_inputs=("camera",)``), not through the
tick. Closing the device ends the worker and waits for it to hand over its last records, so
closing the camera before the recorder (the emulator closes its devices first) leaves them in
the MCAP. A worker that dies is noted on ``/events`` at the next frame deadline and the run
goes on without frames.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Final

from hilbridge.devices.base import Device, DeviceContext
from hilbridge.devices.endpoints import CameraEndpoint
from hilbridge.log.schemas import LogLevel
from hilbridge.profiles.bridge import Camera
from hilbridge.vision.process import StereoCamera
from hilbridge.vision.spec import CameraSpec

#: the name of the recorder's side input the camera's worker writes (hilbridge.log.sink)
SIDE_INPUT: Final = "camera"

#: counters of the emulator's side of the camera (the rest are the worker's)
_OWN: Final = ("offered", "dropped_busy", "missed")


class CameraDevice(Device):
    """The stereo camera (module docstring). Starting it starts its worker, which builds its
    textures and listens before this returns (about a second); a worker that cannot (its
    port in use) is a :class:`~hilbridge.errors.CameraError` with the worker's own words."""

    def __init__(
        self,
        name: str,
        ctx: DeviceContext,
        spec: CameraSpec,
        section: Camera,
        *,
        preexec_fn: Callable[[], None] | None = None,
        log_fd: int | None = None,
    ) -> None:
        camera = StereoCamera(
            spec, host=section.host, port=section.port, log_fd=log_fd, preexec_fn=preexec_fn
        )
        camera.start()  # first: a worker that cannot start leaves no half-made device
        super().__init__(name, ctx)
        # the handle is no port (nothing to service each tick): the device closes it
        self.on_close(self._close_camera)
        self.camera = camera
        self._endpoint = CameraEndpoint.from_json(camera.endpoint())
        self._last_offer_ns = 0
        self._failure_noted = False

    def service(self, t_ns: int) -> None:
        # Device.service (it owns no port: its emit alone), without the emit call on the
        # ticks when no pose is due: 99 in 100
        if t_ns >= self.camera.next_due_ns and not self.closed:
            self.emit(t_ns)

    def emit(self, t_ns: int) -> None:
        camera = self.camera
        if t_ns < camera.next_due_ns:  # every tick but one in a hundred at 10 Hz and 1 kHz
            return
        self._last_offer_ns = t_ns
        offered = camera.offer_pose(t_ns, self.ctx.truth())
        if not offered and camera.failed and not self._failure_noted:
            self._failure_noted = True
            self.note(t_ns, f"{camera.failed}; the run goes on without frames", LogLevel.ERROR)

    def endpoint(self) -> CameraEndpoint:
        return self._endpoint

    def input_fds(self) -> tuple[int, ...]:
        return ()  # the camera takes no input on the tick (its clients talk to its worker)

    def counters(self) -> dict[str, int]:
        """Poses offered, not taken by a busy worker, frame deadlines the loop missed, and the
        worker's latest whole-number counters (frames made and of them rendered, dropped as not
        ready in time, late, logged, …: :meth:`hilbridge.vision.worker.Worker.counters`)."""
        got = self.camera.counters()
        out = {k: v for k, v in got.items() if type(v) is int}
        return {**self.counts, **out}

    def _close_camera(self) -> None:
        camera = self.camera
        camera.close()
        c = camera.counters()
        level = LogLevel.WARNING if camera.failed or c["dropped_busy"] else LogLevel.INFO
        what = ", ".join(f"{k} {c[k]}" for k in _OWN)
        if camera.failed and not self._failure_noted:
            what += f"; {camera.failed}"
        self.note(self._last_offer_ns, f"closed: poses {what}", level)
