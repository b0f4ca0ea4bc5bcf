"""One readiness check per tick for every descriptor, instead of a read per port per tick.

The emulator calls :meth:`Poller.poll` at the start of each tick; a port registered with the
poller asks :meth:`Poller.ready` before it reads (no system call unless there is input), and a
pty learns from ``POLLHUP`` that no client has the slave open.

On Linux the check is an ``epoll_wait`` (level-triggered, ``EPOLLIN``): the kernel keeps the
ready list, so a tick where nothing is ready costs about 0.6 µs of system call, where
``poll(2)`` asks each of the run's ~20 ptys and sockets in turn (3.4 µs here). The events are
the same bits (``EPOLLIN``/``EPOLLHUP``/``EPOLLERR`` are ``POLLIN``/``POLLHUP``/``POLLERR``),
so the ports read them as before. Elsewhere, ``poll(2)``.
"""

from __future__ import annotations

import contextlib
import select

_NONE: dict[int, int] = {}

#: epoll where the platform has it (Linux), else poll
_EPOLL = hasattr(select, "epoll")


class Poller:
    def __init__(self) -> None:
        self._epoll = select.epoll() if _EPOLL else None
        self._poll = select.poll() if self._epoll is None else None
        self._fds: set[int] = set()
        #: epoll_wait's maxevents: one slot per registered descriptor (CPython's default, -1,
        #: allocates FD_SETSIZE slots at every call)
        self._max = 1
        self.events: dict[int, int] = {}
        self.polled = False

    def register(self, fd: int) -> None:
        if self._epoll is not None:
            try:
                self._epoll.register(fd, select.EPOLLIN)
            except FileExistsError:  # registered again: poll.register's "modify"
                self._epoll.modify(fd, select.EPOLLIN)
        else:
            assert self._poll is not None
            self._poll.register(fd, select.POLLIN)
        self._fds.add(fd)
        self._max = max(1, len(self._fds))

    def unregister(self, fd: int) -> None:
        # never registered, unregistered already, or (epoll) closed before: nothing to do
        with contextlib.suppress(KeyError, OSError, ValueError):
            if self._epoll is not None:
                self._epoll.unregister(fd)
            else:
                assert self._poll is not None
                self._poll.unregister(fd)
        self._fds.discard(fd)
        self._max = max(1, len(self._fds))
        self.events.pop(fd, None)

    def poll(self) -> None:
        """What every registered descriptor is ready for now (never waits)."""
        ep = self._epoll
        ready = ep.poll(0, self._max) if ep is not None else self._poll.poll(0)  # type: ignore[union-attr]
        # most ticks nothing is ready: the one empty dict again, no allocation
        self.events = dict(ready) if ready else _NONE
        self.polled = True

    def ready(self, fd: int) -> bool:
        """Whether a read of ``fd`` may find something: it had events at this tick's poll, or
        nothing has polled yet (a port used without the emulator's loop reads every time)."""
        return not self.polled or bool(self.events.get(fd, 0))


def ready(poller: Poller | None, fd: int) -> bool:
    """:meth:`Poller.ready`, for a port that may have no poller."""
    return poller is None or poller.ready(fd)
