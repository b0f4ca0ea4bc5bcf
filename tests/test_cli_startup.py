"""`hilbridge --version` and `--help` import no subcommand's module (lazy: they start fast;
benchmarks/bench_sweep.py times them), and the command table's help is each command's own."""

from __future__ import annotations

import argparse
import os
import subprocess
import sys

from hilbridge.cli import COMMANDS, build_parser

HEAVY = ("numpy", "can", "mcap", "scipy", "hilbridge.analysis", "hilbridge.sweep.spec")


def _imported_after(*args: str) -> set[str]:
    code = (
        "import sys\n"
        "from hilbridge.cli import main\n"
        "try:\n"
        f"    main({list(args)!r})\n"
        "except SystemExit:\n"
        "    pass\n"
        "print(' '.join(sorted(sys.modules)))\n"
    )
    out = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, timeout=60, check=True
    ).stdout
    return set(out.split())


def test_version_and_help_import_no_subcommand_module() -> None:
    for args in (["--version"], ["--help"], []):
        mods = _imported_after(*args)
        loaded = [m for m in mods if m.split(".")[0] in HEAVY or m in HEAVY]
        assert not loaded, f"{args}: imported {loaded[:5]}"


def test_a_command_loads_only_its_module() -> None:
    mods = _imported_after("sweep", "--help")
    assert "hilbridge.sweep.cli" in mods
    assert "hilbridge.analysis.cli" not in mods and "can" not in mods


def test_the_table_help_is_each_command_s_own() -> None:
    def helps(parser: argparse.ArgumentParser) -> dict[str, str]:
        sub = next(a for a in parser._actions if isinstance(a, argparse._SubParsersAction))
        return {a.dest: str(a.help) for a in sub._choices_actions}

    full = helps(build_parser())
    assert full == {name: h for name, _, _, h in COMMANDS}
    assert helps(build_parser("sim", lazy=True)) == full


def test_the_entry_point_compiles_only_the_table_and_the_boundary() -> None:
    """The installed `hilbridge` starts from hilbridge.cli_main: --version and --help load
    neither hilbridge.cli (the sim/run/replay/inspect commands, the largest module to compile
    where no bytecode is cached) nor the standard modules argparse's own path does not need."""
    from importlib.metadata import entry_points

    [ep] = [e for e in entry_points(group="console_scripts") if e.name == "hilbridge"]
    assert ep.value == "hilbridge.cli_main:main"
    for args in (["--version"], ["--help"]):
        code = (
            "import sys\n"
            "from hilbridge.cli_main import main\n"
            "try:\n"
            f"    main({args!r})\n"
            "except SystemExit:\n"
            "    pass\n"
            "print(' '.join(sorted(sys.modules)), file=sys.stderr)\n"
        )
        out = subprocess.run(
            [sys.executable, "-c", code], capture_output=True, text=True, timeout=60, check=True
        )
        mods = set(out.stderr.split())
        for m in ("hilbridge.cli", "pathlib", "typing", "shutil"):
            assert m not in mods, f"{args}: imported {m}"
        if args == ["--version"]:
            assert out.stdout.startswith("hilbridge ")
        else:
            assert out.stdout.startswith("usage: hilbridge [-h] [--version] [--debug] COMMAND")


def test_python_m_hilbridge_is_the_command() -> None:
    out = subprocess.run(
        [sys.executable, "-m", "hilbridge", "--version"],
        capture_output=True,
        text=True,
        timeout=60,
        check=True,
    )
    from hilbridge import __version__

    assert out.stdout == f"hilbridge {__version__}\n"


def test_the_help_is_as_wide_as_the_terminal_says() -> None:
    """The top-level help's width is taken as shutil would take it ($COLUMNS here)."""
    for columns in (60, 200):
        out = subprocess.run(
            [sys.executable, "-m", "hilbridge", "--help"],
            capture_output=True,
            text=True,
            timeout=60,
            check=True,
            env={**os.environ, "COLUMNS": str(columns)},
        ).stdout
        widest = max(len(line) for line in out.splitlines())
        assert widest <= columns - 2
        # the identify line wraps at 60 columns and does not at 200
        assert (widest > 100) == (columns == 200)
