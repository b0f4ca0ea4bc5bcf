"""Recorders that write no file: one that discards every message, and one that keeps a few
topics in memory (what a batch run measures) and can pass everything on to a real recorder.

Both are a :class:`hilbridge.devices.base.Sink` (``channel``, ``write``, ``event``,
``add_metadata``, ``pump``, ``backlog``) and have the rest of what a run calls of a
:class:`hilbridge.log.recorder.Recorder` (``write_trusted``, ``pose``, ``flush``, ``close``, the
context manager), so :func:`hilbridge.sim.simulate` takes either in place of one: a sweep that
keeps no logs (``hilbridge sweep`` without ``--keep-logs``) pays for neither the MCAP writer
nor the file.
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping, Sequence
from types import TracebackType
from typing import Any, Self

from hilbridge.errors import RecorderError
from hilbridge.log.recorder import Recorder

__all__ = ["NullRecorder", "TapRecorder"]


class NullRecorder:
    """A recorder that writes nothing: channels are numbered, messages dropped and counted."""

    def __init__(self) -> None:
        self._channels: dict[str, int] = {}
        self._count = 0
        self._closed = False

    @property
    def path(self) -> str:
        return ""

    @property
    def messages_written(self) -> int:
        return self._count

    @property
    def closed(self) -> bool:
        return self._closed

    def _check_open(self) -> None:
        if self._closed:
            raise RecorderError("the recorder is closed")

    def channel(self, topic: str, schema_name: str) -> int:
        self._check_open()
        return self._channels.setdefault(topic, len(self._channels) + 1)

    def add_metadata(self, name: str, values: Mapping[str, str]) -> None:
        self._check_open()

    def write(
        self,
        channel_id: int,
        log_time_ns: int,
        message: Mapping[str, Any] | bytes | str,
        publish_time_ns: int | None = None,
    ) -> None:
        self._count += 1

    def write_trusted(self, channel_id: int, log_time_ns: int, data: bytes | str) -> None:
        self._count += 1

    def write_format(
        self,
        channel_id: int,
        log_time_ns: int,
        fmt: str,
        values: tuple[Any, ...],
        publish_time_ns: int | None = None,
    ) -> None:
        """A formatted message (:func:`hilbridge.log.deferred.writer`), dropped unformatted."""
        self._count += 1

    def event(self, log_time_ns: int, level: Any, message: str, *args: Any, **kw: Any) -> None:
        self._count += 1

    def pose(
        self,
        log_time_ns: int,
        frame_id: str,
        position: Sequence[float],
        orientation: Sequence[float],
    ) -> None:
        self._count += 1

    def flush(self, *, fsync: bool = False) -> None:
        self._check_open()

    def pump(self) -> int:
        return 0

    @property
    def backlog(self) -> int:
        return 0

    def close(self) -> None:
        self._closed = True

    def __enter__(self) -> Self:
        return self

    def __exit__(
        self,
        exc_type: type[BaseException] | None,
        exc: BaseException | None,
        tb: TracebackType | None,
    ) -> None:
        self.close()


class TapRecorder(NullRecorder):
    """Keeps the messages of ``topics`` in memory, in the order written: ``taps[topic]`` is a
    list of (log time ns, message) with the message as given (a JSON ``bytes``/``str`` or a
    mapping). With ``inner``, every call is also passed on to that recorder (``--keep-logs``),
    and closing this one closes it."""

    def __init__(self, topics: Iterable[str], inner: Recorder | None = None) -> None:
        super().__init__()
        self.inner = inner
        self.taps: dict[str, list[tuple[int, Any]]] = {t: [] for t in topics}
        # channel id → that topic's list, for the channels tapped
        self._tapped: dict[int, list[tuple[int, Any]]] = {}

    @property
    def path(self) -> str:
        return self.inner.path if self.inner is not None else ""

    def channel(self, topic: str, schema_name: str) -> int:
        self._check_open()
        cid = (
            self.inner.channel(topic, schema_name)
            if self.inner is not None
            else self._channels.setdefault(topic, len(self._channels) + 1)
        )
        tap = self.taps.get(topic)
        if tap is not None:
            self._tapped[cid] = tap
        return cid

    def add_metadata(self, name: str, values: Mapping[str, str]) -> None:
        if self.inner is not None:
            self.inner.add_metadata(name, values)

    def write(
        self,
        channel_id: int,
        log_time_ns: int,
        message: Mapping[str, Any] | bytes | str,
        publish_time_ns: int | None = None,
    ) -> None:
        if self.inner is not None:
            self.inner.write(channel_id, log_time_ns, message, publish_time_ns)
        tap = self._tapped.get(channel_id)
        if tap is not None:
            tap.append((log_time_ns, message))
        self._count += 1

    def write_trusted(self, channel_id: int, log_time_ns: int, data: bytes | str) -> None:
        if self.inner is not None:
            self.inner.write_trusted(channel_id, log_time_ns, data)
        tap = self._tapped.get(channel_id)
        if tap is not None:
            tap.append((log_time_ns, data))
        self._count += 1

    def write_format(
        self,
        channel_id: int,
        log_time_ns: int,
        fmt: str,
        values: tuple[Any, ...],
        publish_time_ns: int | None = None,
    ) -> None:
        """``fmt % values``, formatted only if it is tapped or passed on: a sweep's run does not
        pay for the JSON of the poses and truths it drops."""
        tap = self._tapped.get(channel_id)
        if tap is not None or self.inner is not None:
            message = fmt % values
            if self.inner is not None:
                self.inner.write(channel_id, log_time_ns, message, publish_time_ns)
            if tap is not None:
                tap.append((log_time_ns, message))
        self._count += 1

    def event(self, log_time_ns: int, level: Any, message: str, *args: Any, **kw: Any) -> None:
        if self.inner is not None:
            self.inner.event(log_time_ns, level, message, *args, **kw)
        self._count += 1

    def pose(
        self,
        log_time_ns: int,
        frame_id: str,
        position: Sequence[float],
        orientation: Sequence[float],
    ) -> None:
        if self.inner is not None:
            self.inner.pose(log_time_ns, frame_id, position, orientation)
        self._count += 1

    def flush(self, *, fsync: bool = False) -> None:
        if self.inner is not None:
            self.inner.flush(fsync=fsync)

    def pump(self) -> int:
        return self.inner.pump() if self.inner is not None else 0

    @property
    def backlog(self) -> int:
        return self.inner.backlog if self.inner is not None else 0

    def close(self) -> None:
        if self._closed:
            return
        self._closed = True
        if self.inner is not None:
            self.inner.close()
