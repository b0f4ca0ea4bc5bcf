"""A MAVLink link from a pymavlink connection string, that never blocks the tick.

``udpout:host:port`` (the default: we send to a ground station listening there), ``udpin:host:port``
(we listen; a client's first packet tells us where to send), ``tcpin:host:port`` (we listen for
one TCP client at a time), a serial path (``/dev/ttyUSB0`` or ``/dev/ttyUSB0,57600``), or
``pty:<path>``: the emulator makes a pseudo-terminal with a link at ``<path>`` that the client
opens as a serial port (a telemetry radio on a UART, without the radio).

pymavlink opens the socket or the port; reading and writing are done here so that none of it
can block. What pymavlink 2.4.50's ``mavutil`` does, read from its code (and checked for UDP):

* ``mavudp``: the socket is non-blocking, ``recv`` returns ``""`` on EAGAIN, ``write`` swallows
  socket errors — a udpout with nobody listening costs nothing (an unconnected UDP socket gets
  no ECONNREFUSED on Linux) and a udpin sends only to the peers it has heard from. But a udpout
  resolves its host name at the first write, a DNS lookup on the tick: resolved here at open.
* ``mavtcpin``: accepts without blocking, but never notices a client that closed (``recv``
  returns ``b""`` for ever), loses the rest of a packet that the socket takes only in part, and
  keeps a dead socket on errors other than EPIPE. So TCP I/O is done here on its listening
  socket, with an output queue.
* ``mavserial``: pyserial's ``write`` with ``write_timeout=0`` spins while the line is full
  (it retries EAGAIN in a loop), so its non-blocking fd is read and written directly.

Each link has its own MAVLink 2 codec (the v20 ``ardupilotmega`` dialect, a superset of
``common``), so frames go out as MAVLink 2 whatever dialect ``mavutil`` picked; parsing is robust
(garbage and bad CRCs come back as ``BAD_DATA`` messages, never as exceptions).

Exposure and authentication (docs/security.md):

* a ``udpout`` socket is bound before its first send — to 127.0.0.1 when the ground station is
  on this machine — instead of letting the kernel bind it to 0.0.0.0 (reachable from the
  network); :meth:`MavlinkLink.exposure` says in words when a socket is not on loopback;
* every datagram keeps its sender, so a command is answered to whoever sent it
  (:meth:`MavlinkLink.send` ``to=``), not to the configured ground station; a ``udpin`` link
  learns a peer only from a datagram that held a valid message;
* with a key, MAVLink 2 signing (the MAVLink 2 message signing specification: SHA-256 of key,
  header, payload, CRC, link id and a 48-bit timestamp in 10 µs since 2015-01-01): outgoing
  messages are signed and incoming unsigned or wrongly signed ones come back as ``BAD_DATA``
  ("Invalid signature"). pymavlink 2.4.50's ``check_signature`` records a packet's timestamp
  before it checks the signature, so one forged packet with a far-future timestamp would make
  every later genuine one "old": :class:`_Codec` undoes that for packets that fail.
"""

from __future__ import annotations

import contextlib
import errno
import ipaddress
import os
import socket
import stat
import time
from collections import deque
from collections.abc import Callable
from pathlib import Path
from typing import Any

# mavutil chooses MAVLink 1 or 2 once, when it is first imported, from this variable (its
# presence, not its value): set it before that import so that pymavlink clients in this process
# (tools, tests) speak MAVLink 2 too. Our own codec below does not depend on it.
os.environ.setdefault("MAVLINK20", "1")

from pymavlink import mavutil
from pymavlink.dialects.v20 import ardupilotmega as mavlink2

from hilbridge.errors import TransportError
from hilbridge.transports.poller import Poller
from hilbridge.transports.pty import open_linked_pty
from hilbridge.transports.udp import UdpPort
from hilbridge.units import NS_PER_S

__all__ = [
    "MavlinkLink",
    "TransportError",
    "client_url",
    "load_signing_key",
    "mavlink2",
    "mavutil",
]

#: the largest UDP datagram
MAX_DATAGRAM = 65535
#: at most this many datagrams or reads per poll, so that a flood cannot stall a tick
MAX_READS_PER_POLL = 64
#: stream transports (TCP, serial): bytes queued for a slow peer before packets are dropped
MAX_PENDING = 64 * 1024
#: … and how long a packet may wait for it (model time) before it is dropped as stale
MAX_DELAY_NS = NS_PER_S

Message = Any  # a pymavlink MAVLink_message (the dialect is untyped for mypy)
Address = tuple[str, int]

#: MAVLink 2 signing's timestamp counts 10 µs units from 2015-01-01 00:00:00 UTC
SIGNING_EPOCH_S = 1_420_070_400
#: the length of a MAVLink 2 signing key
SIGNING_KEY_BYTES = 32


def is_loopback(host: str) -> bool:
    """Whether ``host`` (a name or an IPv4 address) is this machine's loopback."""
    try:
        return ipaddress.ip_address(socket.gethostbyname(host)).is_loopback
    except (OSError, ValueError):
        return False


def load_signing_key(path: str | os.PathLike[str]) -> bytes:
    """A MAVLink 2 signing key from a file of 64 hexadecimal digits (or of the 32 raw bytes).

    Refused (ValueError, saying why and how to fix it) if the file is not a regular file or is
    readable or writable by group or others: the key is what stands between the vehicle and
    anyone who can reach its port.
    """
    p = os.fspath(path)
    try:
        fd = os.open(p, os.O_RDONLY | os.O_NOFOLLOW | os.O_CLOEXEC)
    except OSError as exc:
        hint = " (a symlink: give the file itself)" if exc.errno == errno.ELOOP else ""
        raise ValueError(f"{p}: cannot read the key: {exc.strerror}{hint}") from None
    try:
        st = os.fstat(fd)
        if not stat.S_ISREG(st.st_mode):
            raise ValueError(f"{p}: not a regular file")
        if st.st_mode & 0o077:
            raise ValueError(
                f"{p}: mode {stat.S_IMODE(st.st_mode):04o} lets group or others read or change "
                f"the key; make it yours alone: chmod 600 {p}"
            )
        raw = os.read(fd, 4096)
    finally:
        os.close(fd)
    text = raw.strip()
    if len(text) == 2 * SIGNING_KEY_BYTES:
        try:
            return bytes.fromhex(text.decode("ascii"))
        except (UnicodeDecodeError, ValueError):
            pass
    if len(raw) == SIGNING_KEY_BYTES:
        return raw
    raise ValueError(
        f"{p}: must hold the {SIGNING_KEY_BYTES}-byte key as {2 * SIGNING_KEY_BYTES} "
        "hexadecimal digits (e.g. python -c 'import secrets; print(secrets.token_hex(32))'), "
        f"got {len(raw)} bytes"
    )


def signing_timestamp(unix_ns: int) -> int:
    """MAVLink 2 signing time: 10 µs units since 2015-01-01 (never negative)."""
    return max(0, unix_ns // 10_000 - SIGNING_EPOCH_S * 100_000)


class _Codec(mavlink2.MAVLink):  # type: ignore[misc]
    """The dialect's codec, with pymavlink's signature check made safe against forgeries."""

    def check_signature(self, msgbuf: bytearray, srcSystem: int, srcComponent: int) -> bool:
        key = (msgbuf[-13], srcSystem, srcComponent)
        streams = self.signing.stream_timestamps
        before = streams.get(key)
        ok = bool(super().check_signature(msgbuf, srcSystem, srcComponent))
        if not ok:  # pymavlink stored the forged packet's timestamp: undo it
            if before is None:
                streams.pop(key, None)
            else:
                streams[key] = before
        return ok


def _host_port(url: str, scheme: str) -> tuple[str, int]:
    rest = url[len(scheme) + 1 :]
    host, sep, port = rest.rpartition(":")
    if not sep or not host or not port.isdigit():
        raise TransportError(f"MAVLink {url!r}: expected {scheme}:host:port")
    return host, int(port)


def _reachable(host: str) -> str:
    """A listening address as a client reaches it (0.0.0.0 means this machine)."""
    return "127.0.0.1" if host in ("0.0.0.0", "") else host


def client_url(url: str, bound_port: int | None = None) -> str | None:
    """What a client passes to ``mavutil.mavlink_connection`` to talk to a link on ``url``
    (None for a serial line: the client is whatever is on its other end)."""
    for ours, theirs in (("udpout", "udpin"), ("udpin", "udpout"), ("tcpin", "tcp")):
        if url.startswith(ours + ":"):
            host, port = _host_port(url, ours)
            if ours != "udpout":
                host, port = _reachable(host), bound_port or port
            return f"{theirs}:{host}:{port}"
    return None


class _DatagramIO:
    """udpin / udpout on a :class:`~hilbridge.transports.udp.UdpPort` of our own (pymavlink's
    codec only: its sockets are not used)."""

    stream = False

    def __init__(
        self, kind: str, url: str, count: Callable[[str], None], poller: Poller | None
    ) -> None:
        self._count = count
        host, port = _host_port(url, kind)
        try:
            if kind == "udpout":
                # resolved now, not with a DNS lookup at the first write; bound now, to
                # loopback when the ground station is on this machine: left to the kernel,
                # the first sendto binds it to 0.0.0.0, where any machine can send to it
                ip = socket.gethostbyname(host)
                local = "127.0.0.1" if ipaddress.ip_address(ip).is_loopback else "0.0.0.0"
                self.udp = UdpPort(
                    local, 0, (ip, port), max_reads=MAX_READS_PER_POLL, poller=poller
                )
            else:
                self.udp = UdpPort(
                    host, port, learn="explicit", max_reads=MAX_READS_PER_POLL, poller=poller
                )
        except OSError as exc:
            raise TransportError(f"MAVLink {url}: cannot resolve {host!r}: {exc}") from exc
        except TransportError as exc:
            raise TransportError(f"MAVLink {url}: {exc}") from None
        #: where the next write goes instead of the usual peers (an answer to one sender)
        self.reply_to: Address | None = None

    def read(self) -> list[tuple[bytes, Address | None]]:
        errors = self.udp.read_errors
        out: list[tuple[bytes, Address | None]] = [(d, a) for d, a in self.udp.read()]
        if self.udp.read_errors != errors:
            self._count("rx_socket_errors")
        return out

    def learn_peer(self, addr: Address) -> None:
        """udpin: a sender of a valid message gets the telemetry from now on."""
        self.udp.learn(addr)

    def write(self, buf: bytes) -> None:
        if self.reply_to is None and not self.udp.peers:
            self._count("tx_no_peer")
            return
        if not self.udp.send(bytes(buf), self.reply_to):
            self._count("tx_errors")

    def local_address(self) -> Address | None:
        return self.udp.local_address()

    def flush(self) -> None:
        """Datagrams leave at once."""

    def bound_port(self) -> int | None:
        return self.udp.port

    def fileno(self) -> int:
        return self.udp.fileno()

    def close(self) -> None:
        self.udp.close()


class _StreamIO:
    """The output queue shared by TCP and serial: write what the peer takes, keep the rest —
    whole packets, each for at most ``max_delay_ns`` of model time (``now_ns``, set by the
    link): a packet not begun by then is dropped and counted, so a peer that stops reading
    for a while gets fresh telemetry when it reads again, not a backlog of stale packets."""

    stream = True

    def __init__(
        self, count: Callable[[str], None], max_pending: int, max_delay_ns: int = MAX_DELAY_NS
    ) -> None:
        self._count = count
        self.max_pending = max_pending
        self.max_delay_ns = max_delay_ns
        self.out: deque[tuple[bytes, int]] = deque()  # (packet, model time it was written)
        self._pending = 0
        self._head_sent = 0  # bytes of the first packet already on the stream
        #: model time now (the link sets it before each send and service)
        self.now_ns = 0
        #: called when a new peer connects (the parser must forget a half packet)
        self.on_connect: Callable[[], None] = lambda: None

    def _send(self, data: bytes) -> int:
        raise NotImplementedError

    def _peer_gone(self) -> None:
        self.out.clear()
        self._pending = self._head_sent = 0

    def connected(self) -> bool:
        return True

    def learn_peer(self, addr: Address) -> None:
        """A stream has its one peer already."""

    @property
    def pending(self) -> int:
        return self._pending

    def write(self, buf: bytes) -> None:
        if not self.connected():
            self._count("tx_no_peer")
            return
        if self._pending + len(buf) > self.max_pending:
            self._count("tx_dropped_backlog")  # whole packets only: the stream stays framed
            return
        self.out.append((bytes(buf), self.now_ns))
        self._pending += len(buf)
        self.flush()

    def flush(self) -> None:
        out = self.out
        if not out or not self.connected():
            return
        while out:
            data, t_ns = out[0]
            if self._head_sent == 0 and self.now_ns - t_ns > self.max_delay_ns:
                out.popleft()  # never begun, and stale now: dropped whole
                self._pending -= len(data)
                self._count("tx_dropped_late")
                continue
            try:
                n = self._send(data[self._head_sent :] if self._head_sent else data)
            except BlockingIOError:
                return
            except OSError:
                self._count("tx_errors")
                self._peer_gone()
                return
            self._head_sent += n
            if self._head_sent < len(data):
                return  # the peer takes no more now
            out.popleft()
            self._pending -= len(data)
            self._head_sent = 0


class _TcpServerIO(_StreamIO):
    """tcpin: pymavlink's listening socket; one client at a time, accepted without blocking."""

    def __init__(self, conn: Any, count: Callable[[str], None], max_pending: int) -> None:
        super().__init__(count, max_pending)
        self.conn = conn
        self.listen: socket.socket = conn.listen
        self.sock: socket.socket | None = None

    def connected(self) -> bool:
        if self.sock is None:
            try:
                sock, _ = self.listen.accept()
            except OSError:  # BlockingIOError: nobody is waiting
                return False
            sock.setblocking(False)
            sock.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
            self.sock = sock
            self._count("connects")
            self.on_connect()
        return True

    def _peer_gone(self) -> None:
        super()._peer_gone()
        if self.sock is not None:
            self.sock.close()
            self.sock = None

    def _send(self, data: bytes) -> int:
        assert self.sock is not None
        return self.sock.send(data)

    def read(self) -> list[tuple[bytes, Address | None]]:
        out: list[tuple[bytes, Address | None]] = []
        for _ in range(MAX_READS_PER_POLL):
            if not self.connected() or self.sock is None:
                break
            try:
                data = self.sock.recv(MAX_DATAGRAM)
            except BlockingIOError:
                break
            except OSError:
                self._count("rx_socket_errors")
                self._peer_gone()
                break
            if not data:  # the client closed: free the slot for the next one
                self._peer_gone()
                break
            out.append((data, None))
        return out

    def bound_port(self) -> int | None:
        return int(self.listen.getsockname()[1])

    def local_address(self) -> Address | None:
        host, port = self.listen.getsockname()[:2]
        return str(host), int(port)

    def fileno(self) -> int:
        return (self.sock or self.listen).fileno()

    def close(self) -> None:
        self._peer_gone()
        self.conn.close()


class _SerialIO(_StreamIO):
    """A serial line opened by pymavlink (pyserial, O_NONBLOCK), used through its fd."""

    def __init__(self, conn: Any, count: Callable[[str], None], max_pending: int) -> None:
        super().__init__(count, max_pending)
        self.conn = conn
        self.fd: int = conn.port.fd

    def _send(self, data: bytes) -> int:
        return os.write(self.fd, data)

    def read(self) -> list[tuple[bytes, Address | None]]:
        out: list[tuple[bytes, Address | None]] = []
        for _ in range(MAX_READS_PER_POLL):
            try:
                data = os.read(self.fd, 4096)
            except BlockingIOError:
                break
            except OSError:  # EIO: the other end of a pty is closed; it may come back
                self._count("rx_line_errors")
                break
            if not data:
                break
            out.append((data, None))
        return out

    def bound_port(self) -> int | None:
        return None

    def local_address(self) -> Address | None:
        return None

    def fileno(self) -> int:
        return self.fd

    def close(self) -> None:
        with contextlib.suppress(Exception):  # a vanished device must not stop the shutdown
            self.conn.close()


class _PtyIO(_SerialIO):
    """A pty the emulator makes (``pty:<path>``): it holds the master, the client opens the
    link ``<path>`` to the slave as it would a telemetry radio's serial port."""

    def __init__(
        self,
        link: str,
        count: Callable[[str], None],
        max_pending: int,
        group: int | None = None,
    ) -> None:
        _StreamIO.__init__(self, count, max_pending)
        self.link = Path(link)
        self.fd, self.slave_name = open_linked_pty(self.link, group)

    def close(self) -> None:
        with contextlib.suppress(OSError):
            if self.link.is_symlink() and os.readlink(self.link) == self.slave_name:
                self.link.unlink()
        with contextlib.suppress(OSError):
            os.close(self.fd)


class MavlinkLink:
    """One MAVLink link: :meth:`receive` and :meth:`send` never block; call :meth:`service`
    each tick to move queued output of stream transports."""

    def __init__(
        self,
        url: str,
        *,
        system_id: int = 1,
        component_id: int = 1,
        baud: int = 115_200,
        max_pending: int = MAX_PENDING,
        pty_group: int | None = None,
        signing_key: bytes | None = None,
        wall_ns: Callable[[], int] = time.time_ns,
        poller: Poller | None = None,
    ) -> None:
        """``signing_key``: sign what goes out and accept only what is signed with it;
        ``wall_ns`` starts the signing timestamp; ``pty_group``: see ``open_pty``; ``poller``:
        a UDP link reads only when the tick's poll says it has input."""
        self.url = url
        self.counts: dict[str, int] = {}
        self.signed = signing_key is not None
        self.io: _DatagramIO | _TcpServerIO | _SerialIO
        kind = url.partition(":")[0]
        if kind == "pty":
            self.kind = "pty"
            self.io = _PtyIO(url[4:], self._count, max_pending, pty_group)
            self.io.on_connect = self._reset_parser
            self._make_codec(system_id, component_id, signing_key, wall_ns)
            self.closed = False
            return
        if kind in ("udpout", "udpin"):
            self.kind = kind
            self.io = _DatagramIO(kind, url, self._count, poller)
            self._make_codec(system_id, component_id, signing_key, wall_ns)
            self.closed = False
            return
        if kind == "tcpin":
            _host_port(url, kind)
        elif not url.startswith(("/", ".")):
            raise TransportError(
                f"MAVLink {url!r}: expected udpout:host:port, udpin:host:port, tcpin:host:port "
                "or a serial device path"
            )
        else:
            kind = "serial"
        self.kind = kind
        try:
            conn = mavutil.mavlink_connection(
                url, baud=baud, source_system=system_id, source_component=component_id
            )
        except Exception as exc:  # OSError, serial.SerialException, ValueError
            raise TransportError(f"MAVLink {url!r}: cannot open: {exc}") from exc
        if kind == "serial" and not isinstance(conn, mavutil.mavserial):
            conn.close()  # pymavlink opens a regular file as a log to replay
            raise TransportError(f"MAVLink {url!r}: not a serial device")
        if kind == "tcpin":
            self.io = _TcpServerIO(conn, self._count, max_pending)
        else:
            self.io = _SerialIO(conn, self._count, max_pending)
        if isinstance(self.io, _StreamIO):
            self.io.on_connect = self._reset_parser
        self._make_codec(system_id, component_id, signing_key, wall_ns)
        self.closed = False

    def _make_codec(
        self, system_id: int, component_id: int, key: bytes | None, wall_ns: Callable[[], int]
    ) -> None:
        self.mav = _Codec(self.io, srcSystem=system_id, srcComponent=component_id)
        self.mav.robust_parsing = True
        if key is not None:
            if len(key) != SIGNING_KEY_BYTES:
                raise TransportError(f"MAVLink signing key: {len(key)} bytes, must be 32")
            sig = self.mav.signing
            sig.secret_key = bytes(key)
            sig.sign_outgoing = True
            sig.link_id = 0
            sig.timestamp = signing_timestamp(wall_ns())
            sig.allow_unsigned_callback = None  # unsigned input: BAD_DATA "Invalid signature"

    def _count(self, key: str) -> None:
        self.counts[key] = self.counts.get(key, 0) + 1

    def _reset_parser(self) -> None:
        mav = self.mav
        mav.buf, mav.buf_index = bytearray(), 0
        mav.expected_length = mavlink2.HEADER_LEN_V1 + 2

    def receive(self) -> list[Message]:
        """Every message that arrived since the last call, in order, including ``BAD_DATA``
        (garbage, bad CRC, bad length) and ``UNKNOWN_<id>`` (an id the dialect lacks)."""
        out: list[Message] = []
        for data, sender in self.io.read():
            self._count("rx_reads")
            try:
                msgs = self.mav.parse_buffer(data) or []
            except Exception as exc:  # robust parsing reports errors as BAD_DATA; be sure
                self._reset_parser()
                msgs = [mavlink2.MAVLink_bad_data(data, f"parser error: {exc}")]
            if not self.io.stream and self.mav.buf_len() > 0:
                # a datagram carries whole packets: a tail is a truncated one, not the start
                # of the next datagram
                tail = bytes(self.mav.buf[self.mav.buf_index :])
                self._reset_parser()
                msgs.append(mavlink2.MAVLink_bad_data(tail, "truncated packet in a datagram"))
            for m in msgs:
                m.sender = sender  # who to answer (None: the one peer of a stream)
            if sender is not None and any(m.get_type() != "BAD_DATA" for m in msgs):
                self.io.learn_peer(sender)
            out.extend(msgs)
        return out

    def send(self, msg: Message, to: Address | None = None, t_ns: int | None = None) -> bytes:
        """Encode ``msg`` (our system and component ids, the next sequence number, signed if
        the link has a key) and send it — to ``to`` alone if given (an answer to one UDP
        sender), else to the link's peers; returns the packet as it went out (dropped
        silently, and counted, if nobody listens). ``t_ns``: model time now (a stream
        drops what waits longer than ``MAX_DELAY_NS`` for its peer)."""
        io = self.io
        if t_ns is not None and isinstance(io, _StreamIO):
            io.now_ns = t_ns
        if to is not None and isinstance(io, _DatagramIO):
            io.reply_to = to
            try:
                self.mav.send(msg)
            finally:
                io.reply_to = None
        else:
            self.mav.send(msg)
        return bytes(msg.get_msgbuf())

    def exposure(self) -> str | None:
        """In words, how this link can be reached beyond this machine's loopback; None if it
        cannot (a pty or serial line has no network side)."""
        local = self.io.local_address()
        if local is None or ipaddress.ip_address(local[0]).is_loopback:
            return None
        host, port = local
        where = "every network interface" if host == "0.0.0.0" else host
        return f"bound to {host}:{port}: reachable from other machines on {where}"

    @property
    def paced(self) -> bool:
        """Whether :meth:`service` moves anything: a stream's (pty, serial, TCP) paced output;
        a UDP link's datagrams leave at once. Fixed for the link's life."""
        return not isinstance(self.io, _DatagramIO)

    def service(self, t_ns: int | None = None) -> None:
        if t_ns is not None and isinstance(self.io, _StreamIO):
            self.io.now_ns = t_ns
        self.io.flush()

    def client_url(self) -> str | None:
        if isinstance(self.io, _PtyIO):
            return str(self.io.link)
        return client_url(self.url, self.io.bound_port())

    def fileno(self) -> int:
        """What to select() on for input (a waiting TCP client shows on the listening socket)."""
        return self.io.fileno()

    def input_fds(self) -> tuple[int, ...] | None:
        """The descriptor that carries all input, when the run's poller serves it: a UDP
        link's socket (None for a stream link, whose reads also keep its connection)."""
        io = self.io
        if isinstance(io, _DatagramIO) and io.udp.poller is not None:
            return (io.udp.fileno(),)
        return None

    def close(self) -> None:
        if not self.closed:
            self.closed = True
            self.io.close()
