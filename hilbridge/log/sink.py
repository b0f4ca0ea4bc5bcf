"""The recorder in a process of its own, so that no MCAP work is done on the real-time tick.

Compressing a chunk stalls a thread for 10 ms and more, and a Python writer thread would hold
the GIL the tick needs (shared/reference/realtime-limits.md). So the emulator only appends
``marshal``-ed records to a buffer and, once per tick, writes what the pipe takes without
blocking (:class:`RecorderLink`). A child process (``python -m hilbridge.log.sink``) turns them
into JSON and MCAP with the ordinary :class:`~hilbridge.log.recorder.Recorder`, ending a chunk
at least every ``flush_interval_s`` so that a killed run loses at most that much.

A batch simulation (:func:`hilbridge.sim.open_log`), whose clock outruns any writer, asks for
a ``lossless`` link instead: :meth:`RecorderLink.pump` then waits for the pipe while more than
``max_backlog`` bytes wait, and nothing is dropped; with ``flush_interval_s=math.inf`` chunks
end by size alone, as the inline Recorder ends them, so that both write the same file.

If the emulator dies, even by SIGKILL, the pipe closes and the sink finishes the MCAP file
(summary and footer) with everything it was sent. The sink ignores SIGINT, SIGTERM and SIGHUP
(:data:`hilbridge.runtime.signals.STOP_SIGNALS`): Ctrl-C, a supervisor's SIGTERM to the process
group and a closed terminal's SIGHUP reach the whole group, and the emulator, which handles
them, must be the one to decide when the log ends (its pipe's end ends the sink).

With ``--foxglove HOST:PORT`` the sink also serves every record to Foxglove
(:mod:`hilbridge.log.live`, a thread of its own fed without blocking); it then says on its
stdout, in one JSON line, where the server listens, before it reads the pipe.

If the sink dies (a full disk, the OOM killer, a kill), :class:`RecorderLink` notices at its
next write or :meth:`RecorderLink.check`, records why — the real exit status and the sink's
stderr — in :attr:`RecorderLink.failed`, calls ``on_failure`` (the runner stops the run, or
goes on unlogged if told to), and at :meth:`RecorderLink.close` repairs the partial file
(:mod:`hilbridge.log.repair`) so that every reader opens it.

Wire format on the pipe: records of ``<u32 length><marshal of a tuple>``:
``("schema", name, schema_json)``, ``("schema_encoded", name, encoding, data,
message_encoding)`` (a schema of :data:`~hilbridge.log.schemas.ENCODED_SCHEMAS`, e.g. protobuf),
``("channel", id, topic, schema_name)``, ``("msg", channel_id, log_time_ns, publish_time_ns,
payload)`` with payload bytes (JSON already, or a message of the channel's encoding) or a
dict/list (the sink encodes it), ``("meta", name, {key: value})``. Two message records leave
the encoding to the sink, off the tick, with the same code the tick would have run:
``("msgf", channel_id, log_time_ns, publish_time_ns, format, values)`` is ``format % values``
(:meth:`RecorderLink.write_format`: the truth's and the pose's JSON), and ``("bytes",
channel_id, log_time_ns, publish_time_ns, data, wire)`` a ``hilbridge.SerialBytes`` message
(:meth:`RecorderLink.write_serial_bytes`). The emulator's link sends its records batched:
one ``("batch", [record, …])`` per pump, one ``marshal`` call for a few ticks' records.

**Side inputs.** A helper process that makes messages of its own (the stereo camera's worker,
:mod:`hilbridge.vision.worker`) writes them into the recorder itself, not through the tick:
``RecorderLink(..., side_inputs=("camera",))`` opens one more pipe per name before it starts
the sink, whose read end the sink inherits (``--side-input camera=FD``);
:meth:`RecorderLink.side_input_fd` is the write end, for the helper to inherit
(``pass_fds``), and :meth:`RecorderLink.release_side_input` closes the emulator's own copy
once the helper has it. The helper writes the same records (:class:`hilbridge.log.side.SideLink`)
with channel ids of its own: the sink keeps a channel map per input. The main pipe owns the
log's life: when it closes, the sink takes what the side inputs hold at that moment (without
waiting for a helper that is still running) and finishes the file; a side input that closes
early is only dropped from the loop.
"""

from __future__ import annotations

import argparse
import contextlib
import fcntl
import json
import marshal
import math
import os
import select
import signal
import struct
import subprocess
import sys
import time
from collections.abc import Callable, Mapping, Sequence
from typing import Any, ClassVar

from hilbridge.errors import LogError, RecorderError
from hilbridge.log.deferred import serial_bytes_message
from hilbridge.log.live import LiveView, close_live, start_live, write_notes
from hilbridge.log.recorder import Recorder
from hilbridge.log.schemas import (
    LOG_SCHEMA_NAME,
    SCHEMAS,
    LogLevel,
    foxglove_log,
    register_encoded_schema,
    register_schema,
)
from hilbridge.log.topics import EVENTS_TOPIC
from hilbridge.runtime.signals import ignore_stop_signals, ignoring_stop_signals

_LEN = struct.Struct("<I")
#: records a lossless link holds before it packs them (one marshal call) without waiting for
#: the pump: a batch simulation's records of 1024 steps between two pumps (some 4,000 tuples
#: alive) set off the cyclic GC a dozen times in 10 s simulated, 0.75 us a step of the loop's
#: CPU, and were cold in the cache when marshalled; packed every 256, no GC and 2.7 us (9 %)
#: less CPU a step (hilbridge sim --log-process)
_PACK_AT = 256
#: Linux: ask for a 1 MiB pipe so that a slow disk does not fill it in a few ticks
_F_SETPIPE_SZ = 1031
_PIPE_SIZE = 1 << 20


class RecorderLink:
    """The emulator's end: the :class:`Recorder` interface, without blocking.

    ``pump()`` must be called once per tick; ``close()`` sends the rest, waits for the sink to
    finish the file and reports whether it succeeded.
    """

    #: :meth:`write_format` formats in the recorder process, off the loop: the hot sensors
    #: hand it (format, values) instead of their JSON (hilbridge.runtime.step.PhysicsStep)
    formats_off_loop: ClassVar[bool] = True

    def __init__(
        self,
        path: str | os.PathLike[str],
        *,
        metadata: Mapping[str, Mapping[str, str]] | None = None,
        flush_interval_s: float = 0.5,
        max_backlog: int = 64 << 20,
        compression: str = "zstd",
        chunk_size: int = 256 << 10,
        preexec_fn: Any = None,
        foxglove: str | None = None,
        on_failure: Callable[[str], None] | None = None,
        side_inputs: Sequence[str] = (),
        lossless: bool = False,
    ) -> None:
        self.path = os.fspath(path)
        #: wait in :meth:`pump` while more than ``max_backlog`` bytes wait, never drop (a
        #: batch simulation, whose clock runs faster than any writer); else drop, never wait
        self.lossless = lossless
        #: called once, with :attr:`failed`, when the recorder process is found dead
        self.on_failure = on_failure
        #: what the repair of the partial file did (hilbridge.log.repair.RepairResult), or
        #: why it could not be done, after close() of a link whose recorder died
        self.repair: Any = None
        self.repair_error = ""
        try:  # fail here, naming the file, rather than in the recorder process later
            with open(self.path, "ab"):
                pass
        except OSError as exc:
            raise RecorderError(f"{self.path}: cannot write the log: {exc.strerror}") from None
        # the recorder truncates it anyway; gone now, the file's presence says that the
        # recorder has started (wait_started), and no reader finds an empty non-MCAP file
        os.unlink(self.path)

        self.max_backlog = max_backlog
        #: bytes waiting above which a message is dropped: never for a lossless link, whose
        #: pump waits instead (and which packs records between pumps: _PACK_AT)
        self._drop_above = math.inf if lossless else max_backlog
        self._pack_at = _PACK_AT if lossless else sys.maxsize
        self._buf = bytearray()
        #: records since the last pump, marshalled together by _pack (the tick appends only)
        self._pending: list[tuple[Any, ...]] = []
        self._channels: dict[tuple[str, str], int] = {}
        self._schemas_sent: set[str] = set()
        self.messages = 0
        self.dropped = 0
        self._dropped_reported = 0
        self.closed = False
        #: why the log stopped (the recorder process died), or "" while it records
        self.failed = ""
        cmd = [
            sys.executable,
            "-m",
            "hilbridge.log.sink",
            self.path,
            "--flush-interval",
            repr(flush_interval_s),
            "--compression",
            compression,
            "--chunk-size",
            str(chunk_size),
        ]
        if foxglove is not None:
            cmd += ["--foxglove", foxglove]
        #: side input name → the write end this process holds until release_side_input()
        self._side_w: dict[str, int] = {}
        side_r: list[int] = []
        if len(set(side_inputs)) != len(side_inputs) or any(
            not name or "=" in name for name in side_inputs
        ):
            raise ValueError(f"side input names must be unique, without '=': {side_inputs!r}")
        for name in side_inputs:
            r, w = os.pipe()
            with contextlib.suppress(OSError):
                fcntl.fcntl(w, _F_SETPIPE_SZ, _PIPE_SIZE)
            side_r.append(r)
            self._side_w[name] = w
            cmd += ["--side-input", f"{name}={r}"]
        # preexec_fn: the emulator keeps the recorder off its real-time core (runtime.affinity)
        try:
            self._proc = subprocess.Popen(
                cmd,
                stdin=subprocess.PIPE,
                stderr=subprocess.PIPE,
                stdout=subprocess.PIPE if foxglove is not None else None,
                preexec_fn=ignoring_stop_signals(preexec_fn),
                pass_fds=side_r,
            )
        except BaseException:
            for fd in (*side_r, *self._side_w.values()):
                os.close(fd)
            raise
        finally:
            for fd in side_r:  # the sink has its copies now
                with contextlib.suppress(OSError):
                    os.close(fd)
        #: the live view's endpoint (hilbridge.log.live), or None without --foxglove
        self.live: dict[str, Any] | None = None
        if foxglove is not None:
            from hilbridge.log.live import await_ready

            self.live = await_ready(self._proc, foxglove)
        assert self._proc.stdin is not None
        self._pipe = self._proc.stdin
        self._fd = self._pipe.fileno()
        with contextlib.suppress(OSError):  # not Linux, or over the limit: the default pipe works
            fcntl.fcntl(self._fd, _F_SETPIPE_SZ, _PIPE_SIZE)
        os.set_blocking(self._fd, False)
        for name, values in (metadata or {}).items():
            self.add_metadata(name, values)

    @property
    def pid(self) -> int:
        """The recorder process's id (to read its CPU time: benchmarks/bench_sweep.py)."""
        return self._proc.pid

    # --- side inputs (module docstring) ----------------------------------------------------

    def side_input_fd(self, name: str) -> int:
        """The write end of side input ``name``, for a helper process to inherit
        (``subprocess.Popen(..., pass_fds=[fd])``). Raises KeyError for a name not given to
        the constructor, or one already released."""
        return self._side_w[name]

    def release_side_input(self, name: str) -> None:
        """Close this process's copy of side input ``name`` (the helper keeps its own)."""
        fd = self._side_w.pop(name, None)
        if fd is not None:
            os.close(fd)

    # --- the Recorder interface -------------------------------------------------------------

    def channel(self, topic: str, schema_name: str) -> int:
        key = (topic, schema_name)
        cid = self._channels.get(key)
        if cid is None:
            if schema_name not in SCHEMAS:
                raise RecorderError(f"unknown schema {schema_name!r} for topic {topic}")
            if schema_name not in self._schemas_sent:
                self._send(("schema", schema_name, json.dumps(SCHEMAS[schema_name])))
                self._schemas_sent.add(schema_name)
            cid = len(self._channels) + 1
            self._channels[key] = cid
            self._send(("channel", cid, topic, schema_name))
        return cid

    def write(
        self, channel_id: int, log_time_ns: int, message: Any, publish_time_ns: int | None = None
    ) -> None:
        # the sink cannot keep up (or is gone): lose messages, not ticks
        if len(self._buf) > self._drop_above or self.failed:
            self.dropped += 1
            return
        pub = log_time_ns if publish_time_ns is None else publish_time_ns
        self._pending.append(("msg", channel_id, log_time_ns, pub, message))
        self.messages += 1

    def write_format(
        self,
        channel_id: int,
        log_time_ns: int,
        fmt: str,
        values: tuple[Any, ...],
        publish_time_ns: int | None = None,
    ) -> None:
        """``write(channel_id, log_time_ns, fmt % values, publish_time_ns)``, the formatting
        done by the sink (:func:`hilbridge.log.deferred.write_format`)."""
        # the sink cannot keep up (or is gone): lose messages, not ticks
        if len(self._buf) > self._drop_above or self.failed:
            self.dropped += 1
            return
        pub = log_time_ns if publish_time_ns is None else publish_time_ns
        pending = self._pending
        pending.append(("msgf", channel_id, log_time_ns, pub, fmt, values))
        self.messages += 1
        if len(pending) >= self._pack_at:  # a batch sim's thousand steps between pumps
            self._pack()

    def write_serial_bytes(
        self,
        channel_id: int,
        log_time_ns: int,
        data: bytes,
        wire: tuple[int, int] | None = None,
        publish_time_ns: int | None = None,
    ) -> None:
        """A ``hilbridge.SerialBytes`` message of ``data``, made by the sink
        (:func:`hilbridge.log.deferred.serial_bytes_message`)."""
        # the sink cannot keep up (or is gone): lose messages, not ticks
        if len(self._buf) > self._drop_above or self.failed:
            self.dropped += 1
            return
        pub = log_time_ns if publish_time_ns is None else publish_time_ns
        self._pending.append(("bytes", channel_id, log_time_ns, pub, data, wire))
        self.messages += 1

    def event(
        self,
        log_time_ns: int,
        level: LogLevel,
        message: str,
        name: str = "hilbridge",
        file: str = "",
        line: int = 0,
        publish_time_ns: int | None = None,
    ) -> None:
        cid = self.channel(EVENTS_TOPIC, LOG_SCHEMA_NAME)
        self.write(
            cid,
            log_time_ns,
            foxglove_log(log_time_ns, level, message, name, file, line),
            publish_time_ns,
        )

    def add_metadata(self, name: str, values: Mapping[str, str]) -> None:
        """A metadata record (written by the sink in the order it arrives)."""
        self._send(("meta", name, dict(values)))

    def attach(
        self, name: str, data: bytes, *, media_type: str = "application/octet-stream"
    ) -> None:
        """An attachment (a profile the run was started with: hilbridge.log.inputs), written
        by the sink outside any chunk, at once."""
        self._send(("attach", name, media_type, bytes(data)))

    def flush(self) -> None:
        """Nothing to do here: the sink ends chunks on its own schedule."""

    # --- plumbing ---------------------------------------------------------------------------

    def _send(self, record: tuple[Any, ...]) -> None:
        self._pending.append(record)

    def _pack(self) -> None:
        """The records since the last pump, as one batch record in the buffer."""
        if self._pending:
            body = marshal.dumps(("batch", self._pending))
            self._pending = []
            self._buf += _LEN.pack(len(body))
            self._buf += body

    @property
    def backlog(self) -> int:
        """Bytes waiting for the pipe (the records since the last pump packed first)."""
        self._pack()
        return len(self._buf)

    def pump(self) -> int:
        """Write what the pipe takes now, without blocking; returns the bytes written."""
        self._pack()
        if not self._buf or self.failed:
            return 0
        try:
            n = os.write(self._fd, self._buf)
        except BlockingIOError:
            n = 0
        except BrokenPipeError:
            # the recorder died (a full disk, a kill): the log keeps what it wrote before
            self._died()
            return 0
        del self._buf[:n]
        if self.lossless and len(self._buf) > self.max_backlog:
            n += self._drain_to(self.max_backlog)
        return n

    def _drain_to(self, limit: int) -> int:
        """Write, waiting for the pipe, until at most ``limit`` bytes wait (lossless mode's
        backpressure); a recorder that dies meanwhile is noticed within a quarter second."""
        written = 0
        while len(self._buf) > limit and not self.failed:
            _, ready, _ = select.select([], [self._fd], [], 0.25)
            if not ready:
                if self._proc.poll() is not None:
                    self._died()
                continue
            try:
                n = os.write(self._fd, self._buf)
            except BlockingIOError:
                continue
            except BrokenPipeError:
                self._died()
                break
            del self._buf[:n]
            written += n
        return written

    def wait_started(self, timeout_s: float = 60.0) -> None:
        """Wait until the recorder process has written the file's header (so a run killed
        from now on leaves a log), or has died (then :attr:`failed` says why)."""
        deadline = time.monotonic() + timeout_s
        while not self.failed:
            with contextlib.suppress(OSError):
                if os.stat(self.path).st_size >= 8:  # the MCAP magic, header and metadata
                    return
            if self._proc.poll() is not None:
                self._died()
                return
            if time.monotonic() > deadline:
                raise RecorderError(f"{self.path}: the recorder did not start in {timeout_s} s")
            time.sleep(0.005)

    def check(self) -> bool:
        """Whether the recorder process is still there (a death between writes is noticed
        here: one ``waitpid`` without waiting, cheap enough for once a second)."""
        if not self.failed and not self.closed and self._proc.poll() is not None:
            self._died()
        return not self.failed

    def _died(self) -> None:
        if self.failed:
            return
        try:
            rc = self._proc.wait(5.0)
        except subprocess.TimeoutExpired:  # the pipe broke, yet it lives: finish it
            self._proc.kill()
            rc = self._proc.wait()
        err = self._stderr_tail()
        self.failed = (
            f"the recorder process died ({exit_status(rc)}; "
            + (f"its stderr: {err}" if err else "nothing on its stderr")
            + ")"
        )
        self._buf.clear()
        self._pending = []
        if self.on_failure is not None:
            self.on_failure(self.failed)

    def _stderr_tail(self) -> str:
        if self._proc.poll() is None or self._proc.stderr is None:
            return "(still running)"
        return self._proc.stderr.read().decode(errors="replace").strip()[-500:]

    def close(self, timeout_s: float = 30.0) -> None:
        """Send everything, end the stream and wait for the sink to finish the MCAP file."""
        if self.closed:
            return
        self.closed = True
        for name in list(self._side_w):
            self.release_side_input(name)
        os.set_blocking(self._fd, True)
        if not self.failed:
            self._pack()
        try:
            if self._buf:
                self._pipe.write(self._buf)
            self._pipe.close()
        except BrokenPipeError:
            pass
        try:
            rc = self._proc.wait(timeout_s)
        except subprocess.TimeoutExpired:
            self._proc.kill()
            raise RecorderError(
                f"{self.path}: the recorder did not finish in {timeout_s} s"
            ) from None
        if rc != 0 and not self.failed:
            self._died()
        if self.failed:
            self._repair()
            if self.on_failure is None:  # nobody was told: never a silent loss
                raise RecorderError(f"{self.path}: {self.failed}; {self.repair_summary()}")

    def _repair(self) -> None:
        from hilbridge.log.repair import repair_log

        if not os.path.exists(self.path):
            self.repair_error = "the recorder died before it created the file"
            return
        try:
            self.repair = repair_log(self.path, note=f"hilbridge: {self.failed}")
        except (OSError, LogError) as exc:
            self.repair_error = str(exc)

    def repair_summary(self) -> str:
        """What became of the partial file, in words (after close())."""
        if self.repair is not None:
            if not self.repair.repaired:
                return "the log file is complete"
            return str(self.repair.describe()).removeprefix(f"{self.path}: ")
        if self.repair_error and not os.path.exists(self.path):
            return f"no log: {self.repair_error}"
        if self.repair_error:
            return (
                f"the log could not be repaired ({self.repair_error}); what it holds is "
                f"readable by hilbridge, and `hilbridge inspect --repair {self.path}` "
                "finishes it later"
            )
        return "the log was not repaired"

    def __enter__(self) -> RecorderLink:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


def exit_status(rc: int) -> str:
    """A child's return code in words (``subprocess``: −N = killed by signal N)."""
    if rc < 0:
        try:
            return f"killed by signal {signal.Signals(-rc).name}"
        except ValueError:
            return f"killed by signal {-rc}"
    return f"exit status {rc}"


#: side input k's channel ids reach the live view as k·SIDE_CHANNEL_STRIDE + id (one namespace)
SIDE_CHANNEL_STRIDE = 1 << 32


def _handle_records(
    buf: bytearray,
    recorder: Recorder,
    channel_map: dict[int, int],
    live: LiveView | None = None,
    live_offset: int = 0,
) -> bool:
    """Write every complete record at the front of ``buf`` (and remove it); True if any.

    With a ``live`` view, its messages and channels are handed to it too (never blocking),
    their channel ids shifted by ``live_offset`` (a side input's, so that they do not clash
    with the main pipe's)."""
    done = 0
    pos = 0
    batch: list[tuple[Any, ...]] | None = [] if live is not None else None
    while len(buf) - pos >= _LEN.size:
        (n,) = _LEN.unpack_from(buf, pos)
        if len(buf) - pos - _LEN.size < n:
            break
        record = marshal.loads(bytes(buf[pos + _LEN.size : pos + _LEN.size + n]))
        pos += _LEN.size + n
        done += 1
        if record[0] == "batch":
            for r in record[1]:
                _handle_record(r, recorder, channel_map, live, live_offset, batch)
        else:
            _handle_record(record, recorder, channel_map, live, live_offset, batch)
    del buf[:pos]
    if live is not None:
        if batch:
            live.offer(batch, pos)
        if live.has_notes:
            write_notes(live, recorder)
    return done > 0


def _handle_record(
    record: tuple[Any, ...],
    recorder: Recorder,
    channel_map: dict[int, int],
    live: LiveView | None,
    live_offset: int,
    batch: list[tuple[Any, ...]] | None,
) -> None:
    kind = record[0]
    if kind == "msgf":  # (module docstring) the formatting the tick left to the sink
        _, cid, log_ns, pub_ns, fmt, values = record
        record = ("msg", cid, log_ns, pub_ns, fmt % values)
        kind = "msg"
    elif kind == "bytes":
        _, cid, log_ns, pub_ns, data, wire = record
        record = ("msg", cid, log_ns, pub_ns, serial_bytes_message(log_ns, data, wire))
        kind = "msg"
    if kind == "msg":
        _, cid, log_ns, pub_ns, payload = record
        recorder.write(channel_map[cid], log_ns, payload, pub_ns)
        if batch is not None:
            batch.append(record if not live_offset else ("msg", cid + live_offset, *record[2:]))
    elif kind == "channel":
        _, cid, topic, schema_name = record
        channel_map[cid] = recorder.channel(topic, schema_name)
        if live is not None:
            live.add_channel(cid + live_offset, topic, schema_name)
    elif kind == "schema":
        register_schema(record[1], json.loads(record[2]))
    elif kind == "schema_encoded":
        register_encoded_schema(record[1], record[2], record[3], record[4])
    elif kind == "meta":
        recorder.add_metadata(record[1], record[2])
        recorder.flush()  # rare and needed to replay the run: on disk at once
    elif kind == "attach":
        recorder.attach(record[1], record[3], media_type=record[2])
        recorder.flush()  # once, at the start: what resim needs, on disk at once


class _SideInput:
    """One side input of the sink: its pipe, its unread bytes and its own channel ids."""

    def __init__(self, index: int, name: str, fd: int) -> None:
        self.name = name
        self.fd = fd
        self.buf = bytearray()
        self.channel_map: dict[int, int] = {}
        self.live_offset = (index + 1) * SIDE_CHANNEL_STRIDE
        os.set_blocking(fd, False)

    def read(self, recorder: Recorder, live: LiveView | None) -> tuple[bool, bool]:
        """Take what the pipe holds now: (any records written, the pipe is at its end)."""
        wrote = False
        while True:
            try:
                chunk = os.read(self.fd, 1 << 20)
            except BlockingIOError:
                return wrote, False
            if not chunk:
                return wrote, True
            self.buf += chunk
            wrote = (
                _handle_records(self.buf, recorder, self.channel_map, live, self.live_offset)
                or wrote
            )


def run_sink(
    path: str,
    flush_interval_s: float,
    compression: str,
    chunk_size: int,
    foxglove: str | None = None,
    side_inputs: Mapping[str, int] | None = None,
) -> int:
    """Read records from stdin (and the side inputs, name → fd) into an MCAP file until EOF
    of stdin (the emulator closed it, or died). The stop signals are ignored (module
    docstring): the emulator decides when the log ends."""
    ignore_stop_signals()
    fd = sys.stdin.fileno()
    sides = {
        sfd: _SideInput(i, name, sfd) for i, (name, sfd) in enumerate((side_inputs or {}).items())
    }
    buf = bytearray()
    recorder: Recorder | None = None
    channel_map: dict[int, int] = {}
    last_flush = time.monotonic()
    dirty = False  # messages since the last chunk flush
    live: LiveView | None = None
    try:  # before the file, so that a busy port leaves no empty log
        live = start_live(foxglove) if foxglove else None
    except (RecorderError, ValueError) as exc:
        print(exc, file=sys.stderr)
        return 3
    try:
        recorder = Recorder(path, compression=compression, chunk_size=chunk_size)
        while True:
            # wait for input, but never longer than the flush interval while messages wait:
            # an idle emulator's last messages reach the disk too
            timeout = (
                max(0.0, flush_interval_s - (time.monotonic() - last_flush))
                if dirty and flush_interval_s != math.inf
                else None
            )
            try:
                ready, _, _ = select.select([fd, *sides], [], [], timeout)
            except InterruptedError:
                continue
            for sfd in ready:
                if sfd in sides:
                    wrote, ended = sides[sfd].read(recorder, live)
                    dirty = wrote or dirty
                    if ended:
                        os.close(sfd)
                        del sides[sfd]
            if fd in ready:
                chunk = os.read(fd, 1 << 20)
                if not chunk:
                    # EOF: the emulator closed the pipe or died; what the side inputs hold
                    # now is kept, a helper still running is not waited for
                    for side in sides.values():
                        side.read(recorder, live)
                    break
                buf += chunk
                dirty = _handle_records(buf, recorder, channel_map, live) or dirty
            if dirty and time.monotonic() - last_flush >= flush_interval_s:
                recorder.flush()
                last_flush, dirty = time.monotonic(), False
    except Exception as exc:  # report, then still finish what was written
        print(f"hilbridge recorder: {path}: {exc}", file=sys.stderr)
        close_live(live, recorder)
        if recorder is not None:
            recorder.close()
        return 1
    close_live(live, recorder)
    if recorder is not None:
        recorder.close()
    return 0


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description="hilbridge's MCAP recorder process")
    parser.add_argument("path")
    parser.add_argument("--flush-interval", type=float, default=0.5)
    parser.add_argument("--compression", default="zstd")
    parser.add_argument("--chunk-size", type=int, default=256 << 10)
    parser.add_argument("--foxglove", default=None, metavar="HOST:PORT")
    parser.add_argument(
        "--side-input", action="append", default=[], metavar="NAME=FD",
        help="a pipe inherited from the emulator, written by a helper process (repeatable)",
    )  # fmt: skip
    args = parser.parse_args(argv)
    sides: dict[str, int] = {}
    for spec in args.side_input:
        name, sep, fd_text = spec.partition("=")
        if not sep or not name or not fd_text.isdigit():
            parser.error(f"--side-input {spec!r}: expected NAME=FD")
        sides[name] = int(fd_text)
    return run_sink(
        args.path, args.flush_interval, args.compression, args.chunk_size, args.foxglove, sides
    )


if __name__ == "__main__":
    sys.exit(main())
