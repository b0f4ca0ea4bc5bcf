"""The ``hilbridge`` command's entry point: the command table, the top-level parser, ``main``.

Apart from :mod:`hilbridge.cli` (the ``sim``, ``run``, ``replay`` and ``inspect`` commands) so
that ``hilbridge --version`` and ``--help`` import and compile no more than this module,
argparse and the error boundary (:mod:`hilbridge.cli_errors`). Where no bytecode is cached
(``PYTHONDONTWRITEBYTECODE``, or the first start) each of our modules is compiled from source
at every start, and cli.py cost more than the rest of the start-up above argparse;
benchmarks/bench_sweep.py times the start-up, tests/test_cli_startup.py checks what it loads.
"""

from __future__ import annotations

import argparse
import os
import sys

from hilbridge import __version__
from hilbridge.cli_errors import TYPE_CHECKING, Parser, run_command

if TYPE_CHECKING:
    from collections.abc import Sequence

__all__ = ["COMMANDS", "build_parser", "main"]


def _columns() -> int:
    """The terminal's width as :func:`shutil.get_terminal_size` finds it ($COLUMNS, else the
    terminal on stdout, else 80), without importing shutil: argparse's own formatter does, and
    shutil loads bz2, lzma and zlib, about 3 ms of a ~40 ms ``hilbridge --help``."""
    try:
        columns = int(os.environ["COLUMNS"])
    except (KeyError, ValueError):
        columns = 0
    if columns <= 0:
        try:
            columns = os.get_terminal_size(sys.__stdout__.fileno()).columns  # type: ignore[union-attr]
        except (AttributeError, ValueError, OSError):
            columns = 0
    return columns or 80


class _Formatter(argparse.HelpFormatter):
    """argparse's help formatter, as wide as it would be (its width less 2), for the top-level
    parser (a command's own parser keeps argparse's: that command imports far more)."""

    def __init__(self, prog: str, **kwargs: int | None) -> None:
        if kwargs.get("width") is None:
            kwargs["width"] = _columns() - 2
        super().__init__(prog, **kwargs)  # type: ignore[arg-type]


#: every subcommand, in --help order: (name, module, the function that adds its parser, its
#: one-line help). A command's module is imported only when that command runs, so that
#: `hilbridge --version` and `--help` start fast (no numpy, no python-can); the help here is
#: the one its function registers (tests/test_cli_startup.py checks that they agree).
COMMANDS: tuple[tuple[str, str, str, str], ...] = (
    ("sim", "hilbridge.cli", "_add_sim", "run a mission as fast as possible and log it to MCAP"),
    (
        "run",
        "hilbridge.cli",
        "_add_run",
        "present the vehicle as real devices on virtual buses, in real time",
    ),
    (
        "replay",
        "hilbridge.cli",
        "_add_replay",
        "play a recorded run back onto virtual devices, or re-simulate it",
    ),
    (
        "identify",
        "hilbridge.analysis.cli",
        "add_identify",
        "identify the surge drag k_L, k_Q (paper eq. 6, Table V), or with --model full every "
        "term of the six-DOF model",
    ),
    (
        "compare",
        "hilbridge.analysis.cli",
        "add_compare",
        "compare two runs: acceleration, velocity, displacement, force (Figs 12-15)",
    ),
    (
        "timing",
        "hilbridge.timing.cli",
        "add_timing",
        "PASS/FAIL timing report of an MCAP log against a spec",
    ),
    (
        "export",
        "hilbridge.export",
        "add_export",
        "CAN traffic to .asc/.blf/.log/.csv, other streams to CSV",
    ),
    (
        "plan",
        "hilbridge.planning.cli",
        "add_plan",
        "turn a required trajectory into a feed-forward thrust mission (inverse dynamics)",
    ),
    (
        "excite",
        "hilbridge.planning.excite_cli",
        "add_excite",
        "design a mission that excites every actuated DOF, for `identify --model full`",
    ),
    (
        "sweep",
        "hilbridge.sweep.cli",
        "add_sweep",
        "run a batch study (many simulations) on Dask and tabulate the results",
    ),
    (
        "inspect",
        "hilbridge.cli",
        "_add_inspect",
        "topics, counts, rates and time span of an MCAP log",
    ),
)


def build_parser(command: str | None = None, *, lazy: bool = False) -> argparse.ArgumentParser:
    """The ``hilbridge`` parser. ``lazy``: only ``command``'s subparser is built in full (its
    module imported); the others are listed with their help."""
    import importlib

    parser = Parser(
        prog="hilbridge",
        description="Hardware-in-the-loop bridge and vehicle emulator for small AUVs.",
        formatter_class=_Formatter,
    )
    parser.add_argument("--version", action="version", version=f"hilbridge {__version__}")
    parser.add_argument(
        "--debug",
        action="store_true",
        help="show the traceback of an error (default: one line saying what and why)",
    )
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    for name, module, func, help_ in COMMANDS:
        if lazy and name != command:
            sub.add_parser(name, help=help_, add_help=False)
        else:
            getattr(importlib.import_module(module), func)(sub)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    # the command is the first word that is not an option (the top level has no option
    # that takes a value)
    words = sys.argv[1:] if argv is None else list(argv)
    command = next((w for w in words if not w.startswith("-")), None)
    parser = build_parser(command, lazy=True)
    args = parser.parse_args(words)
    if args.command is None:
        parser.print_help()
        return 2
    return run_command(args.func, args, debug=args.debug)


if __name__ == "__main__":
    sys.exit(main())
