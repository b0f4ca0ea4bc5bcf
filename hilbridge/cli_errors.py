"""The command line's one error boundary, its argument ranges and its overwrite rule.

Every ``hilbridge`` command runs through :func:`run_command`: what it raises becomes one line
``hilbridge <command>: error: <what>: <why>`` on stderr (with a hint where there is an obvious
next step) and an exit code — 2 for bad input (a usage error, a bad profile), 1 for a failure
while running, 130 for Ctrl-C. A traceback only with ``hilbridge --debug``. Bad arguments are
refused by argparse itself (:class:`Parser`, the range types below), before any file is opened.
"""

from __future__ import annotations

import argparse
import contextlib
import os
import sys

from hilbridge.errors import HilbridgeError, ProfileError

# typing's own TYPE_CHECKING would import typing: `hilbridge --version` imports this module,
# and its start-up is timed (benchmarks/bench_sweep.py); type checkers take the name as True
TYPE_CHECKING = False
if TYPE_CHECKING:
    from collections.abc import Callable, Iterable
    from typing import NoReturn, TextIO

EXIT_FAILURE, EXIT_USAGE, EXIT_INTERRUPTED = 1, 2, 130


class UsageError(HilbridgeError):
    """The command was asked for something it refuses (exit code 2): an existing output
    without ``--force``, options that do not go together."""


class Parser(argparse.ArgumentParser):
    """argparse's parser, whose usage errors are one line like every other error (argparse
    prints the whole usage first), naming ``--help``. Subparsers inherit the class."""

    def error(self, message: str) -> NoReturn:
        self.exit(EXIT_USAGE, f"{self.prog}: error: {message} (see {self.prog} --help)\n")


# -- argument ranges (argparse types: a bad value is a usage error naming the option) -------


def _number(text: str, kind: type[float] | type[int]) -> float:
    try:
        return kind(text)
    except ValueError:
        raise argparse.ArgumentTypeError(
            f"not {'an integer' if kind is int else 'a number'}: {text!r}"
        ) from None


def positive(text: str) -> float:
    """A finite number > 0 (a duration, a step, a rate)."""
    value = _number(text, float)
    if not 0 < value < float("inf"):
        raise argparse.ArgumentTypeError(f"must be > 0, got {text}")
    return value


def non_negative(text: str) -> float:
    """A finite number >= 0 (0 usually means off)."""
    value = _number(text, float)
    if not 0 <= value < float("inf"):
        raise argparse.ArgumentTypeError(f"must be >= 0, got {text}")
    return value


def int_range(lo: int, hi: int | None = None, note: str = "") -> Callable[[str], int]:
    """An integer in ``lo..hi`` (``hi`` None: no upper bound); ``note`` follows the range in
    the message (e.g. what 0 means)."""

    def parse(text: str) -> int:
        value = int(_number(text, int))
        if value < lo or (hi is not None and value > hi):
            span = f"{lo}..{hi}" if hi is not None else f">= {lo}"
            raise argparse.ArgumentTypeError(f"must be {span}{note}, got {text}")
        return value

    parse.__name__ = "integer"  # argparse names the type in "invalid <name> value"
    return parse


#: a seed of every random stream: numpy's generators take none below 0
seed = int_range(0)


# -- outputs --------------------------------------------------------------------------------


def add_force(
    p: argparse.ArgumentParser, what: str = "the output", *, plural: bool = False
) -> None:
    """The ``--force`` flag of a command that writes a log, an export or a result file."""
    exists = "those that exist" if plural else "if it exists"
    p.add_argument("--force", action="store_true", help=f"overwrite {what} {exists}")


def refuse_overwrite(
    path: str | os.PathLike[str] | None, force: bool, option: str = "--out"
) -> None:
    """An existing ``path`` (given by ``option``) is not overwritten without ``--force`` (a
    folder never is: that is the OS's error to give). Called before the work starts."""
    if path is None or force:
        return
    from pathlib import Path

    p = Path(path)
    if p.is_file() or p.is_symlink():
        raise UsageError(f"{p}: exists; give another {option}, or --force to overwrite it")


def refuse_overwrite_in(
    folder: str | os.PathLike[str] | None,
    patterns: Iterable[str],
    force: bool,
    option: str,
) -> None:
    """A folder (given by ``option``) into which the command writes files named by
    ``patterns`` (names, or globs where the names depend on the results): refused without
    ``--force`` only if one of those files is there already (other files are not ours to
    keep or to refuse for). Called before the work starts."""
    from pathlib import Path

    if folder is None or force or not Path(folder).is_dir():
        return
    found = sorted({p.name for pattern in patterns for p in Path(folder).glob(pattern)})
    if found:
        more = f" and {len(found) - 1} more" if len(found) > 1 else ""
        raise UsageError(
            f"{folder}: holds {found[0]}{more} already; give another {option}, or --force to "
            "overwrite"
        )


def remove_partial(path: str | os.PathLike[str]) -> None:
    """Remove a file a failed command left behind (nothing if there is none)."""
    # an error here is not the one to show: the one that brought us here is
    with contextlib.suppress(OSError):
        os.unlink(path)


# -- the boundary ---------------------------------------------------------------------------


def _describe(exc: BaseException) -> tuple[str, int]:
    """The message and the exit code of an error."""
    if isinstance(exc, ProfileError | UsageError):
        return str(exc), EXIT_USAGE
    if isinstance(exc, HilbridgeError):
        return str(exc), EXIT_FAILURE
    if isinstance(exc, OSError):
        why = exc.strerror or str(exc)
        if isinstance(exc, PermissionError):
            why += " (check the folder's permissions, or write somewhere else)"
        if exc.filename is not None:
            other = f" -> {exc.filename2}" if exc.filename2 is not None else ""
            return f"{exc.filename}{other}: {why}", EXIT_FAILURE
        return why, EXIT_FAILURE
    # a bug of ours: still one line, and how to get the whole story
    text = str(exc) or "(no message)"
    return (
        f"unexpected {type(exc).__name__}: {text} (a bug: `hilbridge --debug ...` shows the "
        "traceback to report)",
        EXIT_FAILURE,
    )


def run_command(
    func: Callable[[argparse.Namespace], int],
    args: argparse.Namespace,
    *,
    debug: bool = False,
    err: TextIO | None = None,
) -> int:
    """Run one command's handler; every error it raises becomes one line and an exit code
    (with ``debug``, the traceback instead)."""
    from hilbridge.cli_progress import command_progress  # tqdm and mcap: only for a command

    err = err or sys.stderr
    name = f"hilbridge {args.command}"
    try:
        with command_progress(args):
            return int(func(args))
    except KeyboardInterrupt:
        print(f"{name}: interrupted", file=err)
        return EXIT_INTERRUPTED
    except BrokenPipeError:
        # the reader of our output went away (`hilbridge inspect x | head`): not an error
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return 0
    except Exception as exc:
        if debug:
            raise
        message, code = _describe(exc)
        print(f"{name}: error: {message}", file=err, flush=True)
        return code
