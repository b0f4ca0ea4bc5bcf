"""The signals that end a run cleanly, handled for the span of a ``with`` block.

SIGINT (Ctrl-C), SIGTERM (a kill, a supervisor) and SIGHUP (the terminal the run was started in
was closed) all mean "stop after this tick and finish the log": the handler only records which
came and calls ``on_stop``; the loop ends at its next check. The previous handlers come back
when the block ends, whatever happens in it.
"""

from __future__ import annotations

import contextlib
import signal
from collections.abc import Callable, Iterator

#: signals that end a run cleanly (SIGHUP: the terminal it runs in was closed)
STOP_SIGNALS = (signal.SIGINT, signal.SIGTERM, signal.SIGHUP)


@contextlib.contextmanager
def stop_signals(on_stop: Callable[[], None] = lambda: None) -> Iterator[list[int]]:
    """Handle :data:`STOP_SIGNALS` in the block: yields the list of the signals received (in
    order; empty while none has come), calling ``on_stop`` at each."""
    received: list[int] = []

    def handler(signum: int, frame: object) -> None:
        received.append(signum)
        on_stop()

    previous = {sig: signal.signal(sig, handler) for sig in STOP_SIGNALS}
    try:
        yield received
    finally:
        for sig, old in previous.items():
            signal.signal(sig, old)


def ignore_stop_signals() -> None:
    """Ignore :data:`STOP_SIGNALS` in this process: a helper process of a run (the recorder,
    the camera worker) that a Ctrl-C, a supervisor's SIGTERM or a closed terminal's SIGHUP
    reaches through the process group, and that the emulator ends itself (EOF on its input)
    after finishing the run."""
    for sig in STOP_SIGNALS:
        signal.signal(sig, signal.SIG_IGN)


def ignoring_stop_signals(then: Callable[[], None] | None = None) -> Callable[[], None]:
    """A ``preexec_fn`` that calls :func:`ignore_stop_signals` before the exec, then ``then``:
    a stop signal that reaches the group while the helper still imports would otherwise kill
    it before its own ``signal`` call; an ignored signal stays ignored across exec, and Python
    then installs no KeyboardInterrupt handler."""

    def setup() -> None:
        ignore_stop_signals()
        if then is not None:
            then()

    return setup


def signal_name(signum: int) -> str:
    """``SIGTERM`` for 15."""
    return signal.Signals(signum).name
