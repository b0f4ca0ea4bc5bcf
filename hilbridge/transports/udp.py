"""A UDP socket bound on one address, that never blocks the tick: datagrams in, datagrams out.

Bound at ``host:port`` (port 0: the system picks a free one, see :attr:`UdpPort.port`). Every
datagram read comes with its sender. What it sends goes to a fixed peer, to the peers learned so
far, or to one given address (an answer to one sender). Peers are learned either from every
sender (``learn="last"``: the last sender is the peer, so a client needs only to send first, as
with a pymavlink ``udpout`` connection) or only when the owner says so (``learn="explicit"``:
:meth:`UdpPort.learn`, e.g. a MAVLink link that learns a peer only from a valid message).
Linux gives an unconnected UDP socket no ECONNREFUSED, so sending while nobody listens costs
nothing; an ICMP error queued by an earlier send is skipped on the next read.
"""

from __future__ import annotations

import errno
import socket
import struct
from typing import Literal

from hilbridge.errors import TransportError
from hilbridge.transports.poller import Poller, ready

#: the largest UDP payload
MAX_DATAGRAM = 65507
#: at most this many datagrams per read (by default), so that a flood cannot stall a tick
MAX_DATAGRAMS_PER_READ = 8

Address = tuple[str, int]
#: struct timeval (Linux, 64-bit: two longs), SO_RCVTIMEO's value
_TIMEVAL = struct.Struct("@ll")


class UdpPort:
    def __init__(
        self,
        host: str,
        port: int,
        peer: Address | None = None,
        *,
        learn: Literal["last", "explicit"] = "last",
        poller: Poller | None = None,
        max_reads: int = MAX_DATAGRAMS_PER_READ,
    ) -> None:
        self.host = host
        self.fixed_peer = peer is not None
        self.learn_from = learn
        self.max_reads = max_reads
        #: where datagrams go (a fixed peer, the last sender, or every learned peer)
        self.peers: list[Address] = [peer] if peer is not None else []
        self._sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        try:
            self._sock.bind((host, port))
        except OSError as exc:
            self._sock.close()
            raise TransportError(f"udp:{host}:{port}: cannot bind: {exc.strerror}") from None
        self._sock.setblocking(False)
        #: the receive timeout :meth:`wait_receive` set (None: the socket never blocks)
        self._rcvtimeo_s: float | None = None
        self.port: int = self._sock.getsockname()[1]
        self.poller = poller
        if poller is not None:
            poller.register(self._sock.fileno())
        self.datagrams_in = 0
        self.datagrams_out = 0
        self.bytes_in = 0
        self.bytes_out = 0
        self.dropped_no_peer = 0
        self.send_errors = 0
        self.read_errors = 0
        self.closed = False

    @property
    def peer(self) -> Address | None:
        """The first peer (the one a single-peer port sends to), or None."""
        return self.peers[0] if self.peers else None

    @property
    def url(self) -> str:
        return f"udp:{self.host}:{self.port}"

    def fileno(self) -> int:
        return self._sock.fileno()

    def local_address(self) -> Address:
        host, port = self._sock.getsockname()[:2]
        return str(host), int(port)

    def read(self) -> list[tuple[bytes, Address]]:
        """The datagrams waiting (at most ``max_reads``), each with its sender."""
        if self.closed or not ready(self.poller, self._sock.fileno()):
            return []
        out = []
        for _ in range(self.max_reads):
            got = self.receive()
            if got is None:
                break
            out.append(got)
        return out

    def receive(self) -> tuple[bytes, Address] | None:
        """One datagram waiting, with its sender, or None: a single non-blocking read, no
        poll first (for a caller that has just polled, or that polls in a spin)."""
        while not self.closed:
            try:
                data, addr = self._sock.recvfrom(MAX_DATAGRAM, socket.MSG_DONTWAIT)
            except (BlockingIOError, InterruptedError):
                return None
            except OSError as exc:  # e.g. an ICMP error queued on the socket
                if exc.errno in (errno.ECONNREFUSED, errno.EHOSTUNREACH):
                    continue
                # anything else: counted, and the tick goes on (the socket may recover)
                self.read_errors += 1
                return None
            return self._received(data, addr)
        return None

    def wait_receive(self, timeout_s: float) -> tuple[bytes, Address] | None:
        """One datagram, waited for in the read itself for up to about ``timeout_s`` (None if
        none came): one system call where a poll and then a read are two. The socket's own
        receive timeout (SO_RCVTIMEO, socket(7)) does the waiting, so the socket is put in
        blocking mode at the first call; every other read and send of the port stays
        non-blocking (MSG_DONTWAIT). The timeout is set again only when ``timeout_s`` differs
        from the last one set by more than a millisecond (a system call of its own)."""
        if self.closed:
            return None
        if self._rcvtimeo_s is None or abs(timeout_s - self._rcvtimeo_s) > 1e-3:
            sec, usec = divmod(max(1, round(timeout_s * 1e6)), 1_000_000)
            self._sock.setblocking(True)
            self._sock.setsockopt(socket.SOL_SOCKET, socket.SO_RCVTIMEO, _TIMEVAL.pack(sec, usec))
            self._rcvtimeo_s = timeout_s
        while not self.closed:
            try:
                data, addr = self._sock.recvfrom(MAX_DATAGRAM)
            except (BlockingIOError, InterruptedError):  # the timeout passed
                return None
            except OSError as exc:
                if exc.errno in (errno.ECONNREFUSED, errno.EHOSTUNREACH):
                    continue
                self.read_errors += 1
                return None
            return self._received(data, addr)
        return None

    def _received(self, data: bytes, addr: Address) -> tuple[bytes, Address]:
        if self.learn_from == "last" and not self.fixed_peer:
            self.peers = [addr]
        self.datagrams_in += 1
        self.bytes_in += len(data)
        return data, addr

    def learn(self, addr: Address) -> None:
        """Send to ``addr`` too from now on (``learn="explicit"``)."""
        if not self.fixed_peer and addr not in self.peers:
            self.peers.append(addr)

    def send(self, data: bytes, to: Address | None = None) -> bool:
        """One datagram to ``to``, or to every peer; False (and counted) if there is none or
        sending failed."""
        targets = [to] if to is not None else self.peers
        if not targets:
            self.dropped_no_peer += len(data)
            return False
        ok = True
        for addr in targets:
            try:
                self._sock.sendto(data, socket.MSG_DONTWAIT, addr)
            except OSError:  # a full socket buffer, an unreachable peer: the datagram is lost
                self.send_errors += 1
                ok = False
                continue
            self.datagrams_out += 1
            self.bytes_out += len(data)
        return ok

    def service(self, t_ns: int) -> None:
        """Datagrams leave at once: nothing to move."""

    def counters(self) -> dict[str, int]:
        return {
            "datagrams_in": self.datagrams_in,
            "datagrams_out": self.datagrams_out,
            "bytes_in": self.bytes_in,
            "bytes_out": self.bytes_out,
            "dropped_no_peer": self.dropped_no_peer,
            "send_errors": self.send_errors,
            "read_errors": self.read_errors,
        }

    def close(self) -> None:
        if not self.closed:
            self.closed = True
            if self.poller is not None:
                self.poller.unregister(self._sock.fileno())
            self._sock.close()


__all__ = ["MAX_DATAGRAM", "Address", "UdpPort"]
