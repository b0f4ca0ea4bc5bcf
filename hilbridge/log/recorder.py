"""Write hilbridge runs to MCAP files (chunked; JSON messages with jsonschema schemas, and
binary ones of a registered encoding, the camera's protobuf images).

A :class:`Recorder` owns one file, written by :class:`hilbridge.log.mcap_writer.McapWriter`
(message indexes after every chunk, a full summary, memory flat however many chunks a run
ends). Messages accumulate in an in-memory chunk; a chunk reaches the disk when it grows past
``chunk_size`` or on :meth:`Recorder.flush`. A process killed mid-run therefore leaves a file
without footer whose complete chunks :func:`hilbridge.log.open_log` still recovers.
"""

from __future__ import annotations

import json
import operator
import os
from collections.abc import Callable, Mapping, Sequence
from types import TracebackType
from typing import IO, Any, Final, Self

from hilbridge.errors import LogError, RecorderError, UnknownSchemaError
from hilbridge.log.mcap_writer import COMPRESSIONS, McapWriter
from hilbridge.log.schemas import (
    LOG_SCHEMA_NAME,
    POSE_SCHEMA_NAME,
    SCHEMAS,
    LogLevel,
    encoded_schema,
    foxglove_log,
    foxglove_time,
)
from hilbridge.log.topics import EVENTS_TOPIC, POSE_TOPIC
from hilbridge.log.truth_format import FORMATTERS

__all__ = ["LogError", "Recorder", "RecorderError", "UnknownSchemaError"]

_U64: Final = 1 << 64
_BYTES_LIKE: Final = (bytes, bytearray, memoryview)


def _json_default(obj: Any) -> Any:
    # numpy arrays and scalars are not JSON-serialisable but all offer tolist().
    tolist = getattr(obj, "tolist", None)
    if callable(tolist):
        return tolist()
    raise TypeError(f"{type(obj).__name__} is not JSON serializable")


class Recorder:
    """Writes one MCAP file; use as a context manager or call :meth:`close`.

    :param path: file to create (truncated if it exists; parent directory must exist).
    :param chunk_size: uncompressed bytes per chunk before it is written out.
    :param compression: ``"zstd"``, ``"lz4"`` or ``"none"``.
    :param metadata: metadata records to write first, ``{record name: {key: value}}``.
    :param library: writer identification stored in the MCAP header.

    The chunk, attachment and metadata indexes wait for the summary in a temporary file in
    the log's directory (unlinked at once: nothing is left behind, even by a kill).
    """

    def __init__(
        self,
        path: str | os.PathLike[str],
        *,
        chunk_size: int = 1 << 20,
        compression: str = "zstd",
        metadata: Mapping[str, Mapping[str, str]] | None = None,
        library: str = "hilbridge",
    ) -> None:
        if compression not in COMPRESSIONS:
            raise ValueError(
                f"compression must be one of {sorted(COMPRESSIONS)}, got {compression!r}"
            )
        if chunk_size <= 0:
            raise ValueError(f"chunk_size must be > 0, got {chunk_size}")
        self._path = os.fspath(path)
        self._closed = True  # until the writer exists, close() has nothing to do
        self._schema_ids: dict[str, int] = {}
        self._channels: dict[str, tuple[int, str]] = {}  # topic -> (channel id, schema)
        self._topics: dict[int, str] = {}  # channel id -> topic
        #: channel id -> its McapWriter.appender (which numbers the messages); emptied by
        #: close(), so that a write after it finds no channel and says the recorder is closed
        self._appenders: dict[int, Callable[[int, bytes, int], None]] = {}
        self._written = 0  # messages_written once closed
        try:
            self._file: IO[bytes] = open(self._path, "wb")  # noqa: SIM115 - owned until close()
        except OSError as exc:
            raise RecorderError(f"{self._path}: cannot open for writing: {exc}") from exc
        try:
            self._writer = McapWriter(
                self._file,
                chunk_size=chunk_size,
                compression=compression,
                library=library,
                spool_dir=os.path.dirname(os.path.abspath(self._path)),
                name=self._path,
            )
            self._closed = False
            for name, values in (metadata or {}).items():
                self.add_metadata(name, values)
            # Header and metadata reach the OS now so even an early kill leaves an MCAP file.
            self._writer.flush()
        except OSError as exc:
            self._abandon()
            raise RecorderError(f"{self._path}: cannot start the log: {exc}") from exc
        except BaseException:
            self._abandon()
            raise

    # -- properties -------------------------------------------------------------------------

    @property
    def path(self) -> str:
        """Path of the file being written."""
        return self._path

    @property
    def messages_written(self) -> int:
        """Total number of messages written on all channels."""
        return self._written if self._closed else self._writer.message_count

    @property
    def closed(self) -> bool:
        """True once :meth:`close` has run."""
        return self._closed

    # -- registration -----------------------------------------------------------------------

    def channel(self, topic: str, schema_name: str) -> int:
        """Return the channel id for ``topic``, registering schema and channel on first use.

        Raises :class:`UnknownSchemaError` if ``schema_name`` is not registered, and
        :class:`LogError` if ``topic`` already exists with another schema.
        """
        self._check_open()
        known = self._channels.get(topic)
        if known is not None:
            channel_id, known_schema = known
            if known_schema != schema_name:
                raise LogError(
                    f"{self._path}: topic {topic!r} already uses schema {known_schema!r}, "
                    f"not {schema_name!r}"
                )
            return channel_id
        schema = SCHEMAS.get(schema_name)
        encoded = encoded_schema(schema_name) if schema is None else None
        if schema is None and encoded is None:
            raise UnknownSchemaError(
                f"unknown schema {schema_name!r} for topic {topic!r}; "
                "register it with hilbridge.log.register_schema()"
            )
        schema_id = self._schema_ids.get(schema_name)
        if schema_id is None:
            if encoded is not None:  # e.g. protobuf: its FileDescriptorSet as it is
                schema_id = self._writer.register_schema(
                    name=schema_name, encoding=encoded.encoding, data=encoded.data
                )
            else:
                data = json.dumps(schema, separators=(",", ":"), allow_nan=False).encode()
                schema_id = self._writer.register_schema(
                    name=schema_name, encoding="jsonschema", data=data
                )
            self._schema_ids[schema_name] = schema_id
        channel_id = self._writer.register_channel(
            topic=topic,
            message_encoding="json" if encoded is None else encoded.message_encoding,
            schema_id=schema_id,
        )
        self._channels[topic] = (channel_id, schema_name)
        self._topics[channel_id] = topic
        self._appenders[channel_id] = self._writer.appender(channel_id)
        return channel_id

    def add_metadata(self, name: str, values: Mapping[str, str]) -> None:
        """Write a metadata record ``name`` holding the string map ``values``."""
        self._check_open()
        data = dict(values)
        for key, value in data.items():
            if not isinstance(key, str) or not isinstance(value, str):
                raise TypeError(
                    f"metadata {name!r}: keys and values must be str, got "
                    f"{type(key).__name__}: {type(value).__name__}"
                )
        try:
            self._writer.add_metadata(name, data)
        except OSError as exc:
            raise RecorderError(f"{self._path}: cannot write metadata {name!r}: {exc}") from exc

    def attach(
        self,
        name: str,
        data: bytes,
        *,
        media_type: str = "application/octet-stream",
        log_time_ns: int = 0,
        create_time_ns: int = 0,
    ) -> None:
        """Store a file (a profile, a calibration sheet) as an MCAP attachment ``name``."""
        self._check_open()
        log_time = self._check_time(log_time_ns, f"attachment {name}")
        create_time = self._check_time(create_time_ns, f"attachment {name}")
        try:
            self._writer.add_attachment(
                name, data, media_type=media_type, log_time=log_time, create_time=create_time
            )
        except OSError as exc:
            raise RecorderError(f"{self._path}: cannot write attachment {name!r}: {exc}") from exc

    # -- writing ----------------------------------------------------------------------------

    def write(
        self,
        channel_id: int,
        log_time_ns: int,
        message: Mapping[str, Any] | bytes | str,
        publish_time_ns: int | None = None,
    ) -> None:
        """Write one message on ``channel_id``.

        A mapping is JSON-encoded compactly; ``bytes``/``str`` must already be JSON (the
        fast path for callers that format their own), or, on a channel of an encoded schema
        (:data:`~hilbridge.log.schemas.ENCODED_SCHEMAS`), the message in that encoding.
        Non-finite floats raise :class:`LogError` naming the topic: they are not JSON and
        indicate a model bug.
        """
        # this runs for every message of a batch run (2 a physics step): exact types first,
        # and the times' checks left to the writer's struct.pack (a bad one raises there and
        # is checked again below, for an error that names the topic)
        append = self._appenders.get(channel_id)
        if append is None:
            self._check_open()
            raise LogError(f"{self._path}: unknown channel id {channel_id}")
        kind = type(message)
        if kind is bytes:
            data = message
        elif kind is str:
            data = message.encode()  # type: ignore[union-attr]
        else:
            data = self._encode(channel_id, message)
        try:
            append(
                log_time_ns,
                data,  # type: ignore[arg-type]
                log_time_ns if publish_time_ns is None else publish_time_ns,
            )
        except LogError:
            self._check_times(channel_id, log_time_ns, publish_time_ns)
            raise

    def write_format(
        self,
        channel_id: int,
        log_time_ns: int,
        fmt: str,
        values: tuple[Any, ...],
        publish_time_ns: int | None = None,
    ) -> None:
        """:meth:`write` of the JSON ``fmt % values`` (what
        :func:`hilbridge.log.deferred.writer` hands a producer of formatted messages, the
        truth and the pose at every physics step: one call instead of three)."""
        append = self._appenders.get(channel_id)
        if append is None or publish_time_ns is not None:
            # a closed recorder, an unknown channel, a publish time: the general path
            self.write(channel_id, log_time_ns, fmt % values, publish_time_ns)
            return
        memo = FORMATTERS.get(fmt)
        data = (fmt % values if memo is None else memo(values)).encode()
        try:
            append(log_time_ns, data, log_time_ns)
        except LogError:
            self._check_times(channel_id, log_time_ns, None)
            raise

    def _encode(self, channel_id: int, message: Any) -> bytes:
        """The bytes of a message that is not plain ``bytes`` or ``str`` (see :meth:`write`)."""
        if isinstance(message, _BYTES_LIKE):
            return bytes(message)
        if isinstance(message, str):
            return message.encode()
        try:
            return json.dumps(
                message if isinstance(message, dict) else dict(message),
                separators=(",", ":"),
                allow_nan=False,
                default=_json_default,
            ).encode()
        except (TypeError, ValueError) as exc:
            topic = self._topics[channel_id]
            raise LogError(f"{self._path}: message on {topic!r} is not JSON: {exc}") from exc

    def write_trusted(self, channel_id: int, log_time_ns: int, data: bytes | str) -> None:
        """:meth:`write` of JSON ``data`` with publish_time = log_time (kept for callers that
        format their own JSON; :meth:`write` is as fast now)."""
        self.write(channel_id, log_time_ns, data)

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
        """Write a ``foxglove.Log`` message on ``/events`` (publish time defaults to log time)."""
        cid = self.channel(EVENTS_TOPIC, LOG_SCHEMA_NAME)
        self.write(
            cid,
            log_time_ns,
            foxglove_log(log_time_ns, level, message, name, file, line),
            publish_time_ns,
        )

    def pose(
        self,
        log_time_ns: int,
        frame_id: str,
        position: Sequence[float],
        orientation: Sequence[float],
    ) -> None:
        """Write a ``foxglove.PoseInFrame`` on ``/truth/pose``.

        ``position`` is ``(x, y, z)`` in metres, ``orientation`` a quaternion ``(x, y, z, w)``.
        """
        if len(position) != 3 or len(orientation) != 4:
            raise ValueError(
                f"pose needs 3 position and 4 quaternion components, "
                f"got {len(position)} and {len(orientation)}"
            )
        channel_id = self.channel(POSE_TOPIC, POSE_SCHEMA_NAME)
        px, py, pz = (float(v) for v in position)
        qx, qy, qz, qw = (float(v) for v in orientation)
        self.write(
            channel_id,
            log_time_ns,
            {
                "timestamp": foxglove_time(log_time_ns),
                "frame_id": frame_id,
                "pose": {
                    "position": {"x": px, "y": py, "z": pz},
                    "orientation": {"x": qx, "y": qy, "z": qz, "w": qw},
                },
            },
        )

    def pump(self) -> int:
        """Nothing to hand on: a Recorder writes in this process (the ``Sink`` interface a
        :class:`~hilbridge.log.sink.RecorderLink` shares, whose pump feeds its process)."""
        return 0

    @property
    def backlog(self) -> int:
        """Bytes written but not yet handed on: none (see :meth:`pump`)."""
        return 0

    def flush(self, *, fsync: bool = False) -> None:
        """End the current chunk and hand everything written so far to the OS.

        After this returns, a killed process leaves every message written so far readable.
        ``fsync=True`` also forces the data to the storage device (survives power loss, slow).
        """
        self._check_open()
        try:
            self._writer.flush()
            if fsync:
                os.fsync(self._file.fileno())
        except OSError as exc:
            raise RecorderError(f"{self._path}: flush failed: {exc}") from exc

    def close(self) -> None:
        """Write the summary section and footer, then close the file. Idempotent."""
        if self._closed:
            return
        self._written = self._writer.message_count
        self._closed = True
        self._appenders = {}
        try:
            self._writer.finish()
        except OSError as exc:
            raise RecorderError(f"{self._path}: cannot finish the file: {exc}") from exc
        finally:
            try:
                self._file.close()
            except OSError as exc:  # what the file still buffered (the writer failed first)
                raise RecorderError(f"{self._path}: cannot close the file: {exc}") from exc

    def __enter__(self) -> Self:
        return self

    def __exit__(
        self,
        exc_type: type[BaseException] | None,
        exc: BaseException | None,
        tb: TracebackType | None,
    ) -> None:
        # Finish the file even when the run failed: its log is what explains the failure.
        self.close()

    # -- helpers ----------------------------------------------------------------------------

    def _abandon(self) -> None:
        self._closed = True
        writer = getattr(self, "_writer", None)
        if writer is not None:
            writer.close()
        self._file.close()

    def _check_times(self, channel_id: int, log_time_ns: Any, publish_time_ns: Any) -> None:
        """Raise the LogError that names the topic if either time is not a uint64."""
        topic = self._topics[channel_id]
        self._check_time(log_time_ns, topic)
        if publish_time_ns is not None:
            self._check_time(publish_time_ns, topic)

    def _check_open(self) -> None:
        if self._closed:
            raise RecorderError(f"{self._path}: recorder is closed")

    def _check_time(self, t_ns: int, topic: str) -> int:
        try:
            t = operator.index(t_ns)  # accepts numpy integers, rejects floats
        except TypeError:
            raise LogError(
                f"{self._path}: time on {topic!r} must be integer ns, got {t_ns!r}"
            ) from None
        if not 0 <= t < _U64:
            raise LogError(f"{self._path}: time on {topic!r} out of uint64 range: {t}")
        return t
