"""UdpPort on real sockets of 127.0.0.1: datagrams in with their sender, out to a peer, and
``wait_receive`` (the read that waits itself: one system call) next to the reads and sends
that never block."""

from __future__ import annotations

import socket
import threading
import time
from collections.abc import Iterator

import pytest

from hilbridge.transports.udp import UdpPort


@pytest.fixture
def port() -> Iterator[UdpPort]:
    p = UdpPort("127.0.0.1", 0, learn="explicit")
    yield p
    p.close()


@pytest.fixture
def peer() -> Iterator[socket.socket]:
    s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    s.bind(("127.0.0.1", 0))
    s.settimeout(5.0)
    yield s
    s.close()


def test_receive_and_send(port: UdpPort, peer: socket.socket) -> None:
    assert port.receive() is None
    peer.sendto(b"servo", port.local_address())
    got = None
    deadline = time.monotonic() + 5.0
    while got is None and time.monotonic() < deadline:
        got = port.receive()
    assert got == (b"servo", peer.getsockname())
    assert port.send(b"state", got[1])
    assert peer.recvfrom(100) == (b"state", port.local_address())
    assert (port.datagrams_in, port.datagrams_out) == (1, 1)


def test_wait_receive_takes_what_is_there_and_what_comes(
    port: UdpPort, peer: socket.socket
) -> None:
    peer.sendto(b"first", port.local_address())
    assert port.wait_receive(5.0) == (b"first", peer.getsockname())
    later = threading.Timer(0.05, peer.sendto, (b"second", port.local_address()))
    later.start()
    try:
        assert port.wait_receive(5.0) == (b"second", peer.getsockname())
    finally:
        later.join()
    assert port.datagrams_in == 2


def test_wait_receive_gives_none_when_nothing_comes(port: UdpPort) -> None:
    assert port.wait_receive(0.02) is None  # the timeout set again (20 ms, not 5 s)
    assert port.wait_receive(0.02) is None


def test_after_a_wait_reads_and_sends_still_never_block(port: UdpPort, peer: socket.socket) -> None:
    """The socket is in blocking mode for wait_receive's timeout (5 s here): receive and send
    must not wait for it."""
    peer.sendto(b"x", port.local_address())
    assert port.wait_receive(5.0) is not None
    t0 = time.monotonic()
    assert port.receive() is None  # nothing there: at once, not after 5 s
    assert port.read() == []
    assert time.monotonic() - t0 < 2.5
    assert port.send(b"y" * 1000, peer.getsockname())
    assert peer.recvfrom(2000)[0] == b"y" * 1000


def test_a_closed_port_waits_for_nothing(port: UdpPort) -> None:
    port.close()
    assert port.wait_receive(5.0) is None
    assert port.receive() is None
