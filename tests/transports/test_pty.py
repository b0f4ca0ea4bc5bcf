"""PtyPort on real pseudo-terminals: pacing at the baud rate, clients that come and go."""

from __future__ import annotations

import time
from pathlib import Path

import pytest
import serial

from hilbridge.errors import TransportError
from hilbridge.transports.pty import PtyPort, byte_time_ns

MS = 1_000_000


def read_all(client: serial.Serial, expect: int, timeout_s: float = 5.0) -> bytes:
    out = b""
    deadline = time.monotonic() + timeout_s
    while len(out) < expect and time.monotonic() < deadline:
        out += client.read(expect - len(out))
    return out


@pytest.fixture
def port(tmp_path: Path):  # type: ignore[no-untyped-def]
    p = PtyPort(tmp_path / "dev", 9600)
    yield p
    p.close()


def test_link_points_at_the_slave_and_is_removed_on_close(tmp_path: Path) -> None:
    p = PtyPort(tmp_path / "compass", 9600)
    link = tmp_path / "compass"
    assert link.is_symlink() and str(link.resolve()).startswith("/dev/pts/")
    p.close()
    p.close()  # idempotent
    assert not link.exists() and not link.is_symlink()


def test_refuses_to_replace_a_real_file(tmp_path: Path) -> None:
    (tmp_path / "gps").write_text("not a link")
    with pytest.raises(TransportError, match="not a symlink"):
        PtyPort(tmp_path / "gps", 4800)


def test_output_leaves_at_the_baud_rate(port: PtyPort) -> None:
    assert byte_time_ns(9600) == 1_041_666  # 10 bits at 8N1
    client = serial.Serial(port.path, 9600, timeout=0.2)
    port.read(0)  # learns the client is there
    wire = port.write(b"$HCHDT,86.2,T*15\r\n", 0)
    assert wire == (0, 18 * 1_041_666)
    # model time, not wall time, decides: after 5 byte times 5 bytes have left, held in the
    # client's UART until its FIFO trigger (8 bytes); at 9 byte times 9 have left, 9 go
    assert port.service(5 * 1_041_666) == 0
    assert port.service(9 * 1_041_666) == 9
    assert port.service(9 * 1_041_666 + 1) == 0
    assert read_all(client, 9) == b"$HCHDT,86"
    # the rest once it has all left, fewer than a trigger's worth: the line is idle
    assert port.service(16 * 1_041_666) == 0
    assert port.service(100 * MS) == 9
    assert read_all(client, 9) == b".2,T*15\r\n"
    # a second sentence queued behind a busy line starts when the line is free
    port.write(b"AB", 200 * MS)
    assert port.write(b"CD", 200 * MS) == (200 * MS + 2 * 1_041_666, 200 * MS + 4 * 1_041_666)
    client.close()


@pytest.mark.parametrize("head", [b"$ADXL,1,2,3,4*00\r\n", b"$AB\r\n"])
def test_a_record_queued_behind_one_that_has_left_waits_its_turn(
    tmp_path: Path, head: bytes
) -> None:
    """The ADXL202's case at every tick: the last tick's record has all left and this tick's
    was queued before the port's service, not a bit of it on the line. The head goes alone
    (a FIFO trigger's worth, or more); a head under a trigger's worth waits for more, as it
    did; and the next record leaves once it has all left, one byte time later not before."""
    p = PtyPort(tmp_path / "adxl", 460800)
    try:
        client = serial.Serial(p.path, 460800, timeout=0.2)
        p.read(0)
        bt = byte_time_ns(460800)
        p.write(head, 0)
        nxt = b"$ADXL,2,5,6,7*00\r\n"
        p.write(nxt, MS)  # the line idle since len(head) byte times: it starts at once
        if len(head) >= 8:
            assert p.service(MS) == len(head)
            assert read_all(client, len(head)) == head
            assert p.queued == len(nxt)
        else:  # under a trigger's worth, the line busy: both wait (the general passes)
            assert p.service(MS) == 0
            assert p.queued == len(head) + len(nxt)
            assert p.service(MS + 2 * bt) == 0  # 5 + 2 bytes left: still under a trigger
        # the next record has all left: it goes (with the short head, both at once)
        expect = nxt if len(head) >= 8 else head + nxt
        assert p.service(MS + len(nxt) * bt) == len(expect)
        assert read_all(client, len(expect)) == expect
        assert p.queued == 0 and p.bytes_out == len(head) + len(nxt)
        client.close()
    finally:
        p.close()


def test_client_input_is_read_without_blocking(port: PtyPort) -> None:
    assert port.read(0) == b""
    client = serial.Serial(port.path, 9600, timeout=0.2)
    client.write(b"s?\r")
    client.flush()
    got = b""
    deadline = time.monotonic() + 5
    t = 0
    while got != b"s?\r" and time.monotonic() < deadline:
        t += MS
        got += port.read(t)
    assert got == b"s?\r"
    assert port.connected and port.bytes_in == 3
    client.close()


def test_a_client_that_closes_and_reopens_keeps_working(port: PtyPort) -> None:
    client = serial.Serial(port.path, 9600, timeout=0.2)
    port.read(0)
    port.write(b"one\r\n", 0)
    port.service(100 * MS)
    assert read_all(client, 5) == b"one\r\n"
    client.close()
    port.read(150 * MS)
    assert not port.connected
    port.write(b"lost\r\n", 200 * MS)  # nobody listening: dropped like a UART's output
    port.service(300 * MS)
    assert port.dropped_no_client == 6
    client = serial.Serial(port.path, 9600, timeout=0.2)
    port.write(b"two\r\n", 400 * MS)
    port.service(500 * MS)  # the port notices the new client by itself (POLLHUP is gone)
    assert read_all(client, 5) == b"two\r\n"
    assert port.connects == 2
    client.close()


def test_output_queue_is_bounded(tmp_path: Path) -> None:
    p = PtyPort(tmp_path / "dev", 9600, max_queue=100)
    assert p.write(b"x" * 80, 0) is not None
    assert p.write(b"y" * 40, 0) is None
    assert p.dropped_overflow == 40 and p.queued == 80
    p.close()


# --- who may open it, and what is planted ------------------------------------------------------


def test_the_slave_is_owner_only_or_one_groups(tmp_path: Path) -> None:
    import os
    import stat

    p = PtyPort(tmp_path / "compass", 9600)
    st = os.stat(p.slave_name)
    assert stat.S_IMODE(st.st_mode) == 0o600 and st.st_uid == os.geteuid()
    p.close()
    if os.geteuid() == 0:  # any group needs root (or membership)
        p = PtyPort(tmp_path / "compass", 9600, group=65534)
        st = os.stat(p.slave_name)
        assert stat.S_IMODE(st.st_mode) == 0o660 and st.st_gid == 65534
        p.close()


def test_a_planted_symlink_is_replaced_not_followed(tmp_path: Path) -> None:
    victim = tmp_path / "victim"
    victim.write_text("untouched")
    (tmp_path / "compass").symlink_to(victim)
    p = PtyPort(tmp_path / "compass", 9600)
    assert victim.read_text() == "untouched"
    assert str((tmp_path / "compass").readlink()).startswith("/dev/pts/")
    assert sorted(x.name for x in tmp_path.iterdir()) == ["compass", "victim"]  # no temp left
    p.close()


# --- input at the line's rate, output never stale ----------------------------------------------


def test_input_is_taken_at_the_lines_rate(port: PtyPort) -> None:
    """A client writing 4 kB at once into a 9600-baud port: the port takes ~1 byte per byte
    time of model time (plus one FIFO's worth), the rest waits in the pty."""
    client = serial.Serial(port.path, 9600, timeout=0.2, write_timeout=5)
    client.write(b"x\r" * 2048)
    got = b""
    t = 0
    deadline = time.monotonic() + 10
    while len(got) < 1000 and time.monotonic() < deadline:
        t += MS
        chunk = port.read(t)
        got += chunk
        assert len(got) <= t // port.byte_ns + port.max_bytes_per_read
    assert len(got) >= 1000  # it does arrive, at the line's pace
    assert 1000 * port.byte_ns - port.max_bytes_per_read * port.byte_ns <= t
    client.close()


def test_output_later_than_its_bound_is_dropped_whole(tmp_path: Path) -> None:
    p = PtyPort(tmp_path / "dev", 9600, max_delay_ns=100 * MS)
    sentence = b"x" * 60  # 62.5 ms on the line
    assert p.write(sentence, 0) == (0, 60 * byte_time_ns(9600))
    # written at 10 ms, it could only end at 125 ms: more than 100 ms late, dropped
    assert p.write(sentence, 10 * MS) is None
    assert p.dropped_late == 60 and p.queued == 60
    assert p.write(sentence, 100 * MS) is not None  # the line is free again
    p.close()


def test_answers_wait_for_a_gap_and_never_delay_a_sentence(tmp_path: Path) -> None:
    p = PtyPort(tmp_path / "dev", 9600, max_delay_ns=100 * MS)
    sent: list[tuple[bytes, int, tuple[int, int]]] = []
    p.on_reply = lambda data, t, wire: sent.append((data, t, wire))
    b = byte_time_ns(9600)
    sentence = b"$C1.0P0.0R0.0X20.10Y0.00Z-53.20T22.0*4A\r\n"
    n = len(sentence)  # 41 bytes, 42.7 ms
    p.write(sentence, 0)
    p.reply(b":E010\r\n", 1 * MS, error=True)
    for t in range(0, 100 * MS, MS):
        p.service(t)
    # the answer went out when the sentence had left, not before it
    assert len(sent) == 1 and sent[0][2][0] >= n * b
    # a long answer does not fit before the next sentence (due at 100 ms): it waits
    p.reply(b"s" * 50, 50 * MS)  # 52 ms: would end after 98 ms
    for t in range(50 * MS, 100 * MS, MS):
        p.service(t)
    assert len(sent) == 1 and p.pending_replies == 1
    assert p.write(sentence, 100 * MS) == (100 * MS, 100 * MS + n * b)  # on time
    for t in range(100 * MS, 200 * MS, MS):
        p.service(t)
    assert len(sent) == 2 and sent[1][2][0] >= 100 * MS + n * b
    p.close()


def test_answers_to_bad_input_are_rate_limited_and_counted(tmp_path: Path) -> None:
    from hilbridge.transports.pty import ERROR_REPLIES_PER_S

    p = PtyPort(tmp_path / "dev", 9600, max_delay_ns=100 * MS)
    sent: list[bytes] = []
    p.on_reply = lambda data, t, wire: sent.append(data)
    for k in range(500):  # 500 bad commands in one second
        p.reply(b":E010\r\n", k * 2 * MS, error=True)
        p.service(k * 2 * MS)
    for t in range(1000 * MS, 1100 * MS, MS):
        p.service(t)
    assert len(sent) == ERROR_REPLIES_PER_S
    assert p.dropped_error_replies == 500 - ERROR_REPLIES_PER_S
    assert p.counters()["dropped_error_replies"] == 500 - ERROR_REPLIES_PER_S
    p.close()


def test_release_ns_says_when_queued_bytes_can_leave(tmp_path: Path) -> None:
    """The emulator services a gated port only once t >= release_ns (with no answer waiting):
    a port serviced so releases the same bytes at the same ticks as one serviced every tick
    (a slow line: a FIFO trigger's worth every 8 ms at 9600 baud, sentences queued behind
    others), and every call it skips would have released nothing."""
    every, gated = PtyPort(tmp_path / "every", 9600), PtyPort(tmp_path / "gated", 9600)
    writes = {
        0: b"$HCHDT,86.2,T*15\r\n",
        5 * MS: b"$PRES,101325,0.00*00\r\n",
        40 * MS: b"AB",
        41 * MS: b"$X*00\r\n",
        120 * MS: b"0123456789",
        121 * MS: b"C",
    }
    try:
        released: tuple[list[int], list[int]] = ([], [])
        skipped = 0
        for k in range(220):
            t = k * MS
            if t in writes:
                assert every.write(writes[t], t) == gated.write(writes[t], t)
            released[0].append(every.service(t))
            if gated.tx_queue and t < gated.release_ns:
                skipped += 1
                released[1].append(0)
            else:
                released[1].append(gated.service(t))
        assert released[0] == released[1] and sum(released[0]) == sum(map(len, writes.values()))
        assert skipped > 40  # 61 bytes, 64 ms of line: most of its ticks skipped
        # the bound itself: a call before it releases nothing, one at it releases
        every.write(b"$HCHDT,86.2,T*15\r\n", 300 * MS)
        assert every.service(300 * MS) == 0 and every.release_ns == 300 * MS + 8 * 1_041_666
        assert every.service(every.release_ns - 1) == 0
        assert every.service(every.release_ns) == 8
    finally:
        every.close()
        gated.close()
