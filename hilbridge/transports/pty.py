"""A serial port as a pseudo-terminal, with a stable symlink and output paced to the baud rate.

The emulator holds the master side; onboard software opens ``<run dir>/<device>`` (a symlink to
the slave, /dev/pts/N) with pyserial or any serial library, exactly as it would open the real
device. Facts this relies on (checked on Linux, shared/reference/devices.md §8):

* While no process has the slave open, reading the master raises ``EIO``: that is how the port
  knows a client is connected. Bytes written meanwhile are lost, as on a UART with nothing on
  the other end (they are counted).
* A pty has no baud rate; it moves bytes as fast as they are written. The port releases each
  byte only when its last bit would have left a real UART: 10 bits per byte at 8N1.
* The slave is put in raw mode once, before the emulator lets go of it, so a client that does
  not configure the line (``cat``) gets no echo and no newline translation.
* The slave is made owner-only (``fchmod`` 0600): glibc's ``openpty`` leaves it 0620, group
  ``tty``, where ``devpts`` is mounted that way. A port may grant one group read and write
  (0660) for onboard software that runs as another user (docs/security.md).
* Input is taken at the line's rate, in model time: a client writing faster is held back by
  the pty (its writes block or say EAGAIN), as behind a UART, and its commands are answered
  no sooner than a real line would have carried them.
* Output is bounded in time, not only in bytes: a write whose last byte would leave more than
  ``max_delay_ns`` after it was written is dropped whole (and counted), so nothing on the line
  is ever stale. Answers to the client's input (:meth:`PtyPort.reply`) wait for a gap the
  device's own output leaves and never delay it; answers to bad input are rate-limited and
  are the first to go when the gaps are too few.
"""

from __future__ import annotations

import contextlib
import errno
import os
import select
import stat
import tty
from collections import deque
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from hilbridge.errors import TransportError
from hilbridge.transports.poller import Poller
from hilbridge.units import NS_PER_S

#: bits on the wire per byte at 8N1: start + 8 data + stop
BITS_PER_BYTE = 10


def byte_time_ns(baud: int) -> int:
    """How long one byte occupies a serial line at 8N1."""
    return BITS_PER_BYTE * NS_PER_S // baud


#: a 16550 UART's receive FIFO: the input a port takes at once after the line was idle
RX_FIFO_BYTES = 16
#: … and its interrupt trigger level: a busy line's input is taken this many bytes at a time
#: (not byte by byte, one log record each), or all of it when less is there
RX_TRIGGER_BYTES = 8
#: the other way, the client's UART: a busy line's output reaches the client this many bytes
#: at a time (the 16550's receive trigger, Linux's default for it), or all that has left once
#: the line goes idle — not a byte per tick, each a pty write that costs the tick 10-20 µs
TX_TRIGGER_BYTES = 8
#: output written without a bound of its own may leave at most this late
DEFAULT_MAX_DELAY_NS = NS_PER_S
#: answers to bad input: at most this many per second of model time (the rest are counted)
ERROR_REPLIES_PER_S = 10
#: answers waiting for a gap on the line; one more drops an answer to bad input first
MAX_PENDING_REPLIES = 32
#: an answer ends at least this long before the device's next output is expected (the
#: output is written on the first tick after its sample: up to a tick or two of jitter)
REPLY_GUARD_NS = 2_000_000


def make_link(link: Path, target: str) -> None:
    """Point ``link`` at ``target``, replacing an old symlink but never anything else.

    The new link is made under a temporary name and renamed over the old one, so a client
    never finds the name missing, and nothing at ``link`` is followed: a symlink planted
    there is replaced, not written through.
    """
    try:
        st = os.lstat(link)
    except FileNotFoundError:
        pass
    else:
        if not stat.S_ISLNK(st.st_mode):
            raise TransportError(
                f"{link}: exists and is not a symlink ({_kind(st.st_mode)}); "
                "will not replace it (remove it, or use another run directory)"
            )
    link.parent.mkdir(mode=0o700, parents=True, exist_ok=True)
    tmp = link.with_name(f".{link.name}.{os.getpid()}.link")
    with contextlib.suppress(FileNotFoundError):
        os.unlink(tmp)
    os.symlink(target, tmp)
    try:
        os.replace(tmp, link)
    except OSError:
        with contextlib.suppress(OSError):
            os.unlink(tmp)
        raise


def _kind(mode: int) -> str:
    if stat.S_ISDIR(mode):
        return "a directory"
    if stat.S_ISREG(mode):
        return "a regular file"
    if stat.S_ISFIFO(mode):
        return "a FIFO"
    if stat.S_ISSOCK(mode):
        return "a socket"
    return "a device or special file"


def open_pty(group: int | None = None) -> tuple[int, str]:
    """A new pty: its master (non-blocking) and the slave's path. The slave is raw and
    owner-only (0600), or read-write for ``group`` too (0660) when one is given."""
    master, slave = os.openpty()
    try:
        tty.setraw(slave)
        if group is not None:
            os.fchown(slave, -1, group)
        os.fchmod(slave, 0o660 if group is not None else 0o600)
        name = os.ttyname(slave)
    except OSError as exc:
        os.close(master)
        raise TransportError(f"cannot set up a pty: {exc}") from exc
    finally:
        os.close(slave)
    os.set_blocking(master, False)
    return master, name


def open_linked_pty(link: Path, group: int | None = None) -> tuple[int, str]:
    """:func:`open_pty` with ``link`` pointing at its slave (:func:`make_link`); the master
    is closed again if the link cannot be made."""
    master, name = open_pty(group)
    try:
        make_link(link, name)
    except (OSError, TransportError):
        os.close(master)
        raise
    return master, name


@dataclass
class _Reply:
    data: bytes
    t_ns: int
    error: bool


class PtyPort:
    """One serial device as a pty. Non-blocking; call :meth:`read` and :meth:`service` each tick.

    ``max_delay_ns``: the output's bound in time (the device's period: a sentence leaves within
    one period of being written, or not at all); None = :data:`DEFAULT_MAX_DELAY_NS`.
    ``group``: a group id given read and write on the slave (else it is owner-only).
    """

    def __init__(
        self,
        link: Path | str,
        baud: int,
        *,
        max_read: int = 4096,
        max_queue: int = 65536,
        poller: Poller | None = None,
        max_delay_ns: int | None = None,
        group: int | None = None,
    ) -> None:
        if baud <= 0:
            raise TransportError(f"{link}: baud must be > 0, got {baud}")
        self.link = Path(link)
        self.baud = baud
        self.byte_ns = byte_time_ns(baud)
        self.max_read = max_read
        self.max_queue = max_queue
        self.max_delay_ns = DEFAULT_MAX_DELAY_NS if max_delay_ns is None else max_delay_ns
        if self.max_delay_ns <= 0:
            raise TransportError(f"{link}: max_delay_ns must be > 0, got {max_delay_ns}")
        self.group = group
        master, self.slave_name = open_linked_pty(self.link, group)
        self._fd = master
        self._poll = select.poll()
        self._poll.register(master, select.POLLIN)
        self.poller = poller
        #: injected faults (hilbridge.transports.bus_model.FaultModel) and who logs them
        self.faults: Any = None
        self.on_fault: Any = None
        self.dropped_by_fault_model = 0
        #: input is read at the line's rate in model time, with a UART FIFO's worth (or two
        #: milliseconds of line, if more) of slack after an idle line: a client writing faster
        #: is held back by the pty, and the tick never has a flood to parse
        self.max_bytes_per_read = max(RX_FIFO_BYTES, 2 * baud // 10_000)
        self._rx_line_ns: int | None = None  # when the last byte read would have arrived

        #: output on its way: (bytes, when their first bit starts). Public for reading only
        #: (a device's service tests ``tx_queue or reply_queue`` inline: both empty, this
        #: port's :meth:`service` would do nothing); only this class changes it
        self.tx_queue: deque[tuple[bytes, int]] = deque()
        self._queued = 0
        #: no byte of tx_queue can leave before this model time (ns): a :meth:`service` call
        #: before it releases nothing (it may still answer: ``reply_queue``). Set by a service
        #: that found too few bytes gone (a slow line: a FIFO trigger's worth every few ticks),
        #: when the first of them will be; bytes written since leave after those, so it stays
        #: a lower bound. Read-only outside this class (the emulator's service gate)
        self.release_ns = 0
        self._tail_ns = 0  # when the last queued byte will have left the line
        #: answers waiting for a gap (read-only outside this class, like tx_queue); when the
        #: device's next own output is expected
        self.reply_queue: deque[_Reply] = deque()
        self._last_write_ns: int | None = None
        self._error_window_s = -1
        self._errors_in_window = 0
        #: the same limit on the line: an answer queued late in one second that leaves in the
        #: next counts there (the requests' window alone let 11 go out in one second)
        self._sent_error_window_s = -1
        self._sent_errors_in_window = 0
        #: called with (bytes, t_ns, (first bit, last bit)) when an answer goes on the line
        self.on_reply: Callable[[bytes, int, tuple[int, int]], None] | None = None
        self.connected = False
        self.connects = 0
        self.bytes_in = 0
        self.bytes_out = 0
        self.dropped_no_client = 0
        self.dropped_overflow = 0
        #: bytes of output that would have left more than max_delay_ns after being written
        self.dropped_late = 0
        #: answers that found no gap in time, or no room; answers to bad input over the rate
        self.dropped_replies = 0
        self.dropped_error_replies = 0
        self.closed = False
        if poller is not None:
            poller.register(master)

    @property
    def path(self) -> str:
        return str(self.link)

    def fileno(self) -> int:
        return self._fd

    def _rx_budget(self, t_ns: int) -> int:
        """Bytes the line can have carried to us by ``t_ns`` since the last read."""
        burst = self.max_bytes_per_read
        if self._rx_line_ns is None:
            return burst
        return max(0, min(burst, (t_ns - self._rx_line_ns) // self.byte_ns))

    def idle_input(self) -> bool:
        """Whether :meth:`read` would find nothing and learn nothing now: this tick's poll
        saw no event on the port, and a client is connected (its coming and going are what
        a read without input notes). A device may then skip its whole input step."""
        poller = self.poller
        return (
            self.connected
            and poller is not None
            and poller.polled
            and self._fd >= 0
            and not poller.events.get(self._fd, 0)
        )

    def read(self, t_ns: int) -> bytes:
        """What the client has written, as much as the line carries by model time ``t_ns``
        (at most ``max_read`` bytes).

        With a poller that has polled this tick, no system call unless there is input.
        """
        if self._fd < 0:  # suspended: the port is not there
            return b""
        poller = self.poller
        if poller is not None and poller.polled:
            ev = poller.events.get(self._fd, 0)
            if not ev & select.POLLIN:
                if ev & select.POLLHUP:
                    self.connected = False
                elif not self.connected:
                    self.connected = True
                    self.connects += 1
                return b""
        budget = min(self.max_read, self._rx_budget(t_ns))
        if budget < min(RX_TRIGGER_BYTES, self.max_bytes_per_read):
            # the line has not carried a FIFO trigger's worth since the last read: the rest
            # waits in the pty (a lone short command after an idle line is taken at once)
            return b""
        try:
            data = os.read(self._fd, budget)
        except BlockingIOError:
            data = b""
        except OSError as exc:
            if exc.errno != errno.EIO:
                raise
            self.connected = False
            return b""
        if not self.connected:
            self.connected = True
            self.connects += 1
        if data:
            # the bytes arrived one byte time apart, the first no earlier than the FIFO allows
            floor = t_ns - self.max_bytes_per_read * self.byte_ns
            start = floor if self._rx_line_ns is None else max(self._rx_line_ns, floor)
            self._rx_line_ns = start + len(data) * self.byte_ns
        self.bytes_in += len(data)
        return data

    def write(self, data: bytes, t_ns: int) -> tuple[int, int] | None:
        """Queue ``data`` for the line at model time ``t_ns``. It goes on the wire after what
        is already queued, one byte per 10 bit times; returns (first bit, last bit) times in ns,
        or None if it is dropped: the queue is full, or its last bit would leave more than
        ``max_delay_ns`` late (the device's output is never stale)."""
        if not data:
            return None
        self._last_write_ns = t_ns
        n = len(data)
        if self.faults is not None or self._queued + n > self.max_queue:
            return self._schedule(data, t_ns, t_ns + self.max_delay_ns)
        # _schedule without injected faults, written in (a sentence every tick: the ADXL202)
        tail = self._tail_ns
        start = t_ns if t_ns > tail else tail
        end = start + n * self.byte_ns
        if end > t_ns + self.max_delay_ns:
            self.dropped_late += n
            return None
        self._tail_ns = end
        self.tx_queue.append((data, start))
        self._queued += n
        return start, end

    def _schedule(self, data: bytes, t_ns: int, deadline_ns: int) -> tuple[int, int] | None:
        if self._queued + len(data) > self.max_queue:
            self.dropped_overflow += len(data)
            return None
        delay = 0
        if self.faults is not None:  # the bridge profile's injected line faults
            d = self.faults.decide(t_ns)
            if d.is_fault and self.on_fault is not None:
                self.on_fault(d, data)
            if d.dropped:
                self.dropped_by_fault_model += len(data)
                return None
            delay = d.delay_ns
        start = max(t_ns + delay, self._tail_ns)
        end = start + len(data) * self.byte_ns
        if end > deadline_ns + delay:  # an injected latency moves the bound with it
            self.dropped_late += len(data)
            return None
        self._tail_ns = end
        self.tx_queue.append((data, start))
        self._queued += len(data)
        return start, end

    def reply(self, data: bytes, t_ns: int, *, error: bool = False) -> None:
        """An answer to the client's input, written at ``t_ns``: it waits for a gap in the
        device's own output that it fits in (:meth:`service` puts it on the line and calls
        :attr:`on_reply`), for at most ``max_delay_ns``. ``error``: an answer to bad input,
        rate-limited to :data:`ERROR_REPLIES_PER_S` and dropped first when answers pile up."""
        if not data:
            return
        if error:
            second = t_ns // NS_PER_S
            if second != self._error_window_s:
                self._error_window_s, self._errors_in_window = second, 0
            if self._errors_in_window >= ERROR_REPLIES_PER_S:
                self.dropped_error_replies += 1
                return
            self._errors_in_window += 1
        replies = self.reply_queue
        if len(replies) >= MAX_PENDING_REPLIES:
            victim = next((r for r in replies if r.error), None)
            if victim is None and error:
                self.dropped_error_replies += 1
                return
            if victim is None:
                victim = replies[0]
            replies.remove(victim)
            if victim.error:
                self.dropped_error_replies += 1
            else:
                self.dropped_replies += 1
        replies.append(_Reply(data, t_ns, error))

    @property
    def queued(self) -> int:
        return self._queued

    @property
    def pending_replies(self) -> int:
        return len(self.reply_queue)

    def service(self, t_ns: int) -> int:
        """Release the bytes whose last bit has left the line by ``t_ns``; returns how many.
        Then put waiting answers into the gap before the device's next output."""
        queue = self.tx_queue
        released = 0
        if queue:
            # _release's first case written in (a sentence all gone, alone or with the next
            # not yet on the line: the ADXL202's record at every tick), else _release
            data, start = queue[0]
            n = len(data)
            byte_ns = self.byte_ns
            if (t_ns - start) // byte_ns >= n and (
                len(queue) == 1 or (n >= TX_TRIGGER_BYTES and t_ns - queue[1][1] < byte_ns)
            ):
                queue.popleft()
                self._queued -= n
                self._emit(data)
                released = n
            else:
                released = self._release(t_ns)
        if self.reply_queue:
            self._answer(t_ns)
        return released

    def _release(self, t_ns: int) -> int:
        queue, byte_ns = self.tx_queue, self.byte_ns
        data, start = queue[0]
        n = len(data)
        if (t_ns - start) // byte_ns >= n and (
            len(queue) == 1  # the usual case: one sentence queued, all of it gone
            # or the next one queued this tick, not a bit of it on the line yet (the ADXL202's
            # record at 1 kHz: written before the tick's service): the head leaves alone
            or (n >= TX_TRIGGER_BYTES and t_ns - queue[1][1] < byte_ns)
        ):  # what the passes below do with it
            queue.popleft()
            self._queued -= n
            self._emit(data)
            return n
        done = 0  # bytes whose last bit has left by t_ns (a first pass: nothing changes)
        for data, start in queue:
            n = (t_ns - start) // byte_ns
            if n < len(data):
                done += max(0, n)
                break
            done += len(data)
        if done == 0 or (done < TX_TRIGGER_BYTES and done < self._queued):
            # fewer than a FIFO trigger's worth, and the line still busy: later, when the first
            # min(trigger, queued) bytes have left (bytes leave in order, one byte_ns apart)
            k = min(TX_TRIGGER_BYTES, self._queued)
            for data, start in queue:
                if k <= len(data):
                    self.release_ns = start + k * byte_ns
                    break
                k -= len(data)
            return 0
        chunks = []
        released = 0
        while queue:
            data, start = queue[0]
            done = (t_ns - start) // byte_ns
            if done <= 0:
                break
            if done >= len(data):
                queue.popleft()
                chunks.append(data)
                released += len(data)
                continue
            chunks.append(data[:done])
            queue[0] = (data[done:], start + done * byte_ns)
            released += done
            break
        if released:
            self._queued -= released
            self._emit(chunks[0] if len(chunks) == 1 else b"".join(chunks))
        return released

    def _answer(self, t_ns: int) -> None:
        replies = self.reply_queue
        while replies and t_ns - replies[0].t_ns > self.max_delay_ns:  # too late to matter
            if replies.popleft().error:
                self.dropped_error_replies += 1
            else:
                self.dropped_replies += 1
        if not replies or self._tail_ns > t_ns:
            return  # the line is busy: a gap comes later
        gap_end: int | None = None
        if self._last_write_ns is not None:
            expected = self._last_write_ns + self.max_delay_ns
            if expected + REPLY_GUARD_NS >= t_ns:  # the device's own output is still running
                gap_end = expected - REPLY_GUARD_NS
        # one answer at a time, on an idle line: output that comes meanwhile (before the
        # device's first, or after it was halted) waits for one answer at most
        r = replies[0]
        if r.error:
            second = t_ns // NS_PER_S
            if second != self._sent_error_window_s:
                self._sent_error_window_s, self._sent_errors_in_window = second, 0
            if self._sent_errors_in_window >= ERROR_REPLIES_PER_S:
                replies.popleft()  # this second's answers to bad input have all gone out
                self.dropped_error_replies += 1
                return
        end = t_ns + len(r.data) * self.byte_ns
        if gap_end is not None and end > gap_end:
            return  # it does not fit before the next sentence: wait for the next gap
        replies.popleft()
        if r.error:
            self._sent_errors_in_window += 1
        wire = self._schedule(r.data, t_ns, end)
        if wire is not None and self.on_reply is not None:
            self.on_reply(r.data, t_ns, wire)

    def _emit(self, data: bytes) -> None:
        if self._fd < 0:
            self.dropped_no_client += len(data)
            return

        if not self.connected and (self.poller is None or not self.poller.polled):
            self.read_probe()  # has a client come since the last read?
        if not self.connected:
            self.dropped_no_client += len(data)
            return
        try:
            n = os.write(self._fd, data)
        except BlockingIOError:
            n = 0
        except OSError as exc:
            if exc.errno != errno.EIO:
                raise
            self.connected = False
            n = 0
        self.bytes_out += n
        if n < len(data):
            # the client is not reading and the pty buffer is full: a UART would overrun
            self.dropped_overflow += len(data) - n

    def read_probe(self) -> None:
        """Update ``connected`` without consuming input: the master polls POLLHUP while no
        process has the slave open."""
        hup = any(ev & select.POLLHUP for _, ev in self._poll.poll(0))
        if hup:
            self.connected = False
        elif not self.connected:
            self.connected = True
            self.connects += 1

    def counters(self) -> dict[str, int]:
        """Every byte in, out and lost, by why it was lost."""
        return {
            "bytes_in": self.bytes_in,
            "bytes_out": self.bytes_out,
            "dropped_no_client": self.dropped_no_client,
            "dropped_overflow": self.dropped_overflow,
            "dropped_late": self.dropped_late,
            "dropped_replies": self.dropped_replies,
            "dropped_error_replies": self.dropped_error_replies,
            "client_connects": self.connects,
        }

    def swap_faults(self, model: Any) -> Any:
        """Put ``model`` (a FaultModel, or None) on the line; returns the one it replaces."""
        old, self.faults = self.faults, model
        return old

    def suspend(self) -> None:
        """The port goes away (a USB adapter pulled): the link is removed and the master closed;
        clients see their port vanish. :meth:`resume` brings it back at the same link."""
        if self.closed or self._fd < 0:
            return
        if self.poller is not None:
            self.poller.unregister(self._fd)
        with contextlib.suppress(OSError):
            if self.link.is_symlink():
                self.link.unlink()
        os.close(self._fd)
        self._fd = -1
        self.connected = False
        self.tx_queue.clear()
        self._queued = 0
        self.reply_queue.clear()

    def resume(self) -> None:
        if self.closed or self._fd >= 0:
            return
        master, self.slave_name = open_linked_pty(self.link, self.group)
        self._fd = master
        self._poll = select.poll()
        self._poll.register(master, select.POLLIN)
        if self.poller is not None:
            self.poller.register(master)

    def close(self) -> None:

        if self.closed:
            return
        self.closed = True
        if self._fd < 0:  # suspended: nothing is open
            return
        if self.poller is not None:
            self.poller.unregister(self._fd)
        try:
            if self.link.is_symlink() and os.readlink(self.link) == self.slave_name:
                self.link.unlink()
        finally:
            os.close(self._fd)
