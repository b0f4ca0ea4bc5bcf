"""Progress of a long command on stderr: one tqdm bar, on a terminal only, off with ``--quiet``.

One way for every command: :func:`command_progress` wraps a command's handler (in
:func:`hilbridge.cli_errors.run_command`) and shows how far each log being read has got
(:func:`hilbridge.log.reader.reading_progress`); a command that computes rather than reads
(``sim``, resim, ``plan``, ``identify --model full``'s output-error fit, ``sweep``) passes
:meth:`Progress.simulated`, :meth:`Progress.fraction` or :meth:`Progress.counted` to its library
function as that function's progress callback. tqdm rather than our own line: it rate-limits
redraws, sizes the bar to the terminal and estimates the time left.
"""

from __future__ import annotations

import argparse
import os
import sys
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import TextIO

from tqdm import tqdm

from hilbridge.log.reader import reading_progress

_FORMAT = "{desc}: {percentage:3.0f}% |{bar}| {elapsed}<{remaining}{postfix}"
#: items of a known total (a sweep's runs): the count beside the bar
_COUNT_FORMAT = (
    "{desc}: {percentage:3.0f}% |{bar}| {n_fmt}/{total_fmt} {elapsed}<{remaining}{postfix}"
)
#: items of a total not known beforehand (an iterative fit's simulations): a count, no bar
_OPEN_FORMAT = "{desc}: {n_fmt} {unit} | {elapsed}{postfix}"


def _size(stream: TextIO) -> tuple[int, int]:
    """The terminal's (columns, rows); 80 × 24 where it reports none (a new pty says 0 × 0,
    and tqdm then draws no bar: no columns to draw in, and from 4.67 no row to draw on)."""
    try:
        size = os.get_terminal_size(stream.fileno())
    except (OSError, ValueError):
        return 80, 24
    return size.columns or 80, size.lines or 24


class Progress:
    """A bar from 0 to 1 that the command's phases restart (each log read, the simulation)."""

    def __init__(self, command: str, *, enabled: bool, stream: TextIO | None = None) -> None:
        self.command = command
        self.enabled = enabled
        self._phase: str | None = None
        self._bar: tqdm[None] | None = None
        #: the phase has just started: its first count is where it starts from
        self._fresh = False
        self._stream = stream or sys.stderr

    def _start(
        self, phase: str, total: float | None = 1.0, fmt: str = _FORMAT, unit: str = "it"
    ) -> tqdm[None]:
        if self._bar is not None and phase != self._phase:
            # a new phase gets a bar of its own (the old one's line is cleared: leave=False):
            # tqdm's reset(total=None) keeps the old total, and before 4.67 a total of inf
            # fails in its time-left estimate (OverflowError in format_interval)
            self._bar.close()
            self._bar = None
        if self._bar is None:
            self._bar = tqdm(
                total=total,
                desc=f"{self.command}: {phase}",
                file=self._stream,
                bar_format=fmt,
                unit=unit,
                leave=False,
                mininterval=0.2,
                ncols=_size(self._stream)[0],
                nrows=_size(self._stream)[1],
            )
        else:
            return self._bar
        self._phase = phase
        self._fresh = True
        return self._bar

    def fraction(self, done: float, phase: str = "working") -> None:
        """``done`` of 1 of ``phase``; a fraction below the last one starts the phase again."""
        if not self.enabled:
            return
        bar = self._start(phase)
        self._fresh = False
        if done < bar.n:
            bar.reset(total=1.0)
        bar.update(done - bar.n)

    def counted(
        self, done: int, total: int | None, phase: str, unit: str = "", postfix: str = ""
    ) -> None:
        """``done`` ``unit`` of ``total`` (None: a total not known beforehand, as an iterative
        fit's simulations: a count and the time, no bar) of ``phase``; ``postfix`` follows.
        The phase's first count is where it starts (a resumed sweep's kept runs), not work
        done in its time: the estimate of the time left counts from there."""
        if not self.enabled:
            return
        fmt = _COUNT_FORMAT if total is not None else _OPEN_FORMAT
        bar = self._start(phase, total, fmt, unit or "it")
        if postfix:
            bar.set_postfix_str(postfix, refresh=False)
        if self._fresh:
            self._fresh = False
            bar.initial = bar.n = done
            bar.refresh()
            return
        bar.update(done - bar.n)
        if total is not None and done >= total:
            bar.refresh()  # the end is shown, however soon after the last redraw it came

    def read(self, path: str, done: float) -> None:
        """How far the read of the log ``path`` has got (the reader's callback)."""
        self.fraction(done, f"reading {Path(path).name}")

    def simulated(self, done: float, t_s: float, steps_per_s: float) -> None:
        """The simulation's callback (:data:`hilbridge.sim.Progress`)."""
        if not self.enabled:
            return
        bar = self._start("simulating")
        bar.set_postfix_str(f"t = {t_s:.1f} s, {steps_per_s:,.0f} steps/s", refresh=False)
        self.fraction(done, "simulating")

    def close(self) -> None:
        if self._bar is not None:
            self._bar.close()  # leave=False: the line is cleared for what comes next
            self._bar = None


def progress_of(args: argparse.Namespace) -> Progress:
    """The command's progress; a silent one for a handler called without the boundary (a
    test, a script)."""
    progress = getattr(args, "progress", None)
    return progress if isinstance(progress, Progress) else Progress("", enabled=False)


def enabled(args: argparse.Namespace, stream: TextIO | None = None) -> bool:
    """Progress is shown on a terminal, unless the command was given ``--quiet``."""
    stream = stream or sys.stderr
    return not getattr(args, "quiet", False) and stream.isatty()


@contextmanager
def command_progress(args: argparse.Namespace) -> Iterator[Progress]:
    """The progress of one command (``args.progress`` while it runs); closed when it ends,
    before its last words or its error line."""
    progress = Progress(args.command, enabled=enabled(args))
    args.progress = progress
    with reading_progress(progress.read if progress.enabled else None):
        try:
            yield progress
        finally:
            progress.close()
