"""A helper process's way into the run's MCAP: records written on a side input of the recorder
process (:mod:`hilbridge.log.sink`, "Side inputs"), never through the tick.

:class:`SideLink` is the helper's end: the :class:`~hilbridge.log.recorder.Recorder`
interface (``channel``, ``write``, ``event``) over an inherited pipe, in the sink's record
format (``<u32 length><marshal of a tuple>``), with channel ids of its own. Like
:class:`~hilbridge.log.sink.RecorderLink` it never blocks while it runs: records wait in a
buffer bounded in bytes, :meth:`SideLink.pump` writes what the pipe takes, and a message that
does not fit is dropped and counted. Only :meth:`SideLink.close` waits, a bounded time, for the
rest to go. A recorder that has gone (the pipe broken) stops the link; the helper goes on.
"""

from __future__ import annotations

import json
import marshal
import os
import select
import struct
import time
from typing import Any

from hilbridge.errors import RecorderError
from hilbridge.log.schemas import (
    LOG_SCHEMA_NAME,
    SCHEMAS,
    LogLevel,
    encoded_schema,
    foxglove_log,
)
from hilbridge.log.topics import EVENTS_TOPIC

_LEN = struct.Struct("<I")  # the sink's framing (hilbridge.log.sink)


class SideLink:
    """The helper's end of a side input (module docstring). ``fd`` is the inherited write end;
    the link owns it and closes it in :meth:`close`."""

    def __init__(self, fd: int, *, max_backlog: int = 16 << 20) -> None:
        self._fd = fd
        os.set_blocking(fd, False)
        self.max_backlog = max_backlog
        self._buf = bytearray()
        self._channels: dict[tuple[str, str], int] = {}
        self._schemas_sent: set[str] = set()
        #: messages handed over, and dropped (backlog full, or the recorder gone)
        self.messages = 0
        self.dropped = 0
        #: bytes written to the pipe
        self.written = 0
        #: why the link stopped ("" while it works)
        self.failed = ""
        self.closed = False

    def channel(self, topic: str, schema_name: str) -> int:
        """The link's channel id for ``topic``; its schema (jsonschema or encoded) and the
        channel are sent first. Raises :class:`RecorderError` for an unknown schema."""
        key = (topic, schema_name)
        cid = self._channels.get(key)
        if cid is not None:
            return cid
        if schema_name not in self._schemas_sent:
            encoded = encoded_schema(schema_name)
            if encoded is not None:
                self._send(
                    ("schema_encoded", schema_name, encoded.encoding, encoded.data,
                     encoded.message_encoding)
                )  # fmt: skip
            elif schema_name in SCHEMAS:
                self._send(("schema", schema_name, json.dumps(SCHEMAS[schema_name])))
            else:
                raise RecorderError(f"unknown schema {schema_name!r} for topic {topic}")
            self._schemas_sent.add(schema_name)
        cid = len(self._channels) + 1
        self._channels[key] = cid
        self._send(("channel", cid, topic, schema_name))
        return cid

    def write(
        self, channel_id: int, log_time_ns: int, message: Any, publish_time_ns: int | None = None
    ) -> bool:
        """Queue one message (bytes in the channel's encoding, or a dict for a JSON channel);
        False if it was dropped."""
        if self.failed or self.closed or len(self._buf) > self.max_backlog:
            self.dropped += 1
            return False
        pub = log_time_ns if publish_time_ns is None else publish_time_ns
        self._send(("msg", channel_id, log_time_ns, pub, message))
        self.messages += 1
        return True

    def event(self, log_time_ns: int, level: LogLevel, message: str, name: str) -> bool:
        """A ``foxglove.Log`` on /events, at model time ``log_time_ns``."""
        cid = self.channel(EVENTS_TOPIC, LOG_SCHEMA_NAME)
        return self.write(
            cid, log_time_ns, foxglove_log(log_time_ns, level, message, name), time.time_ns()
        )

    def fileno(self) -> int:
        """The pipe's write end (to wait until it takes more, when :attr:`backlog` is not 0)."""
        return self._fd

    @property
    def backlog(self) -> int:
        """Bytes waiting for the pipe."""
        return len(self._buf)

    def _send(self, record: tuple[Any, ...]) -> None:
        body = marshal.dumps(record)
        self._buf += _LEN.pack(len(body))
        self._buf += body

    def pump(self) -> int:
        """Write what the pipe takes now, without blocking; the bytes written."""
        if not self._buf or self.failed or self.closed:
            return 0
        try:
            n = os.write(self._fd, self._buf)
        except BlockingIOError:
            return 0
        except (BrokenPipeError, OSError) as exc:
            self.failed = f"the recorder's side input is gone: {exc}"
            self._buf.clear()
            return 0
        del self._buf[:n]
        self.written += n
        return n

    def close(self, timeout_s: float = 5.0) -> None:
        """Send the rest (waiting up to ``timeout_s`` for the pipe) and close it. Idempotent."""
        if self.closed:
            return
        deadline = time.monotonic() + timeout_s
        while self._buf and not self.failed:
            left = deadline - time.monotonic()
            if left <= 0:
                self.failed = f"{len(self._buf)} bytes not taken by the recorder in {timeout_s} s"
                break
            select.select([], [self._fd], [], left)
            self.pump()
        self.closed = True
        os.close(self._fd)
