"""Progress of the long commands (hilbridge.cli_progress): a bar on stderr when it is a
terminal (a real pty here), nothing on a pipe, nothing with --quiet."""

from __future__ import annotations

import os
import pty
import re
import subprocess
import sys
import threading
from pathlib import Path

import pytest


def on_terminal(args: list[str], cwd: Path) -> tuple[int, str, str]:
    """Run ``hilbridge ARGS`` with stderr on a pty; (exit code, stdout, what the terminal
    showed)."""
    master, slave = pty.openpty()
    proc = subprocess.Popen(
        [sys.executable, "-m", "hilbridge.cli", *args],
        cwd=cwd,
        stdout=subprocess.PIPE,
        stderr=slave,
        text=True,
    )
    os.close(slave)
    shown: list[bytes] = []

    def read() -> None:
        while True:
            try:
                data = os.read(master, 4096)
            except OSError:  # EIO: the process has closed the terminal
                return
            if not data:
                return
            shown.append(data)

    reader = threading.Thread(target=read)
    reader.start()
    try:
        stdout = proc.communicate(timeout=300)[0]
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.communicate()
        reader.join(10)
        os.close(master)
    return proc.returncode, stdout, b"".join(shown).decode(errors="replace")


@pytest.fixture(scope="module")
def logs(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """The README's first log (the stepped-thrust experiment) and its re-simulation; its
    first 6 s (for an output-error fit of seconds); a sweep of 4 short runs, the last failing."""
    from tests.sweep.helpers import write_spec
    from tests.sweep.test_runs import FAILING

    folder = tmp_path_factory.mktemp("logs")
    write_spec(folder / "failing.toml", FAILING)
    for args in (
        ["sim", "--quiet", "--pose-rate", "0"],
        ["replay", "sim.mcap", "--mode", "resim", "--quiet"],
        ["sim", "--quiet", "--duration", "6", "--out", "short.mcap"],
    ):
        proc = subprocess.run(
            [sys.executable, "-m", "hilbridge.cli", *args],
            cwd=folder,
            capture_output=True,
            text=True,
            timeout=300,
        )
        assert proc.returncode == 0, proc.stderr
    return folder


def _bar(command: str, phase: str) -> re.Pattern[str]:
    # tqdm's line: "<command>: <phase>:  42% |████    | 00:01<00:02"
    return re.compile(rf"{command}: {re.escape(phase)}: +\d+% \|.*\| \d\d:\d\d<")


COMMANDS = [
    (["export", "sim.mcap", "--csv", "csv", "--force"], "reading sim.mcap"),
    (["timing", "sim.mcap"], "reading sim.mcap"),
    (["identify", "sim.mcap"], "reading sim.mcap"),
    (["compare", "sim.mcap", "resim.mcap"], "reading resim.mcap"),
    (["replay", "sim.mcap", "--mode", "resim", "--out", "again.mcap", "--force"], "simulating"),
    (["sim", "--out", "bar.mcap", "--duration", "2", "--force"], "simulating"),
    (["plan", "tank_square", "--out", "plan.toml"], "planning"),
]


@pytest.mark.parametrize(("args", "phase"), COMMANDS, ids=lambda v: " ".join(v)[:40])
def test_a_bar_on_a_terminal(logs: Path, args: list[str], phase: str) -> None:
    code, stdout, shown = on_terminal(args, logs)
    assert code in (0, 1), shown  # timing: 1 is a FAIL of the sim's log, still a report
    assert _bar(args[0], phase).search(shown), shown[-2000:]
    assert "Traceback" not in shown
    assert stdout.strip(), "the result still goes to stdout"


#: the output-error fit of identify --model full: no total known beforehand, a count
FIT = ["identify", "--model", "full", "short.mcap", "--source", "sensor", "--estimator",
       "output-error"]  # fmt: skip
#: a sweep of 4 runs, serially, the last one failing
SWEEP = ["sweep", "failing.toml", "--workers", "0", "--force"]


def test_the_output_error_fit_counts_its_simulations(logs: Path) -> None:
    code, stdout, shown = on_terminal(FIT, logs)
    assert code == 0, shown
    found = re.findall(
        r"identify: output-error fit: (\d+) simulations \| \d\d:\d\d, (\d+) least-squares "
        r"evaluations",
        shown,
    )
    assert found, shown[-2000:]
    sims = [int(n) for n, _ in found]
    assert sims == sorted(sims) and sims[-1] > sims[0] > 0  # it advanced as the fit went
    assert int(found[-1][1]) >= 1
    assert _bar("identify", "reading short.mcap").search(shown), shown[-2000:]
    assert "output error" in stdout  # the table, on stdout


def test_the_sweep_bar_counts_runs_and_failures(logs: Path) -> None:
    code, stdout, shown = on_terminal([*SWEEP, "--out", "swept"], logs)
    assert code == 0, shown
    # tqdm's line (hilbridge.cli_progress), as every command's: runs done of total, failures
    assert re.search(r"sweep: runs: +0% \|.*\| 0/4 ", shown), shown[-2000:]
    assert re.search(r"sweep: runs: +100% \|.*\| 4/4 \d\d:\d\d<\d\d:\d\d, 1 failed", shown), shown[
        -2000:
    ]
    assert "ran 4 runs (1 failed)" in stdout


def test_no_bar_with_quiet(logs: Path) -> None:
    for args in (
        ["timing", "sim.mcap", "--quiet"],
        ["sim", "--quiet", "--out", "q.mcap", "--force"],
        [*FIT, "--quiet"],
        [*SWEEP, "--out", "swept_quiet", "--quiet"],
    ):
        code, _, shown = on_terminal(args, logs)
        assert code in (0, 1), shown
        assert "%" not in shown and "|" not in shown, shown


def test_no_bar_on_a_pipe(logs: Path) -> None:
    for args in (
        ["timing", "sim.mcap"],
        ["sim", "--out", "p.mcap", "--force"],
        [*SWEEP, "--out", "swept_pipe"],
    ):
        proc = subprocess.run(
            [sys.executable, "-m", "hilbridge.cli", *args],
            cwd=logs,
            capture_output=True,
            text=True,
            timeout=300,
        )
        assert proc.returncode in (0, 1), proc.stderr
        assert proc.stderr == "", proc.stderr  # not a line of progress


def test_playback_shows_reading_then_playing(tmp_path: Path) -> None:
    from tests.integration.bridge_process import fast_run

    rec = tmp_path / "rec.mcap"
    made = fast_run(tmp_path, rec, 3)
    assert made.returncode == 0, made.stderr
    code, stdout, shown = on_terminal(
        ["replay", str(rec), "--mode", "playback", "--clock", "fast", "--devices", "compass",
         "--start-delay", "0", "--run-dir", str(tmp_path / "play"), "--out", "replay.mcap"],
        tmp_path,
    )  # fmt: skip
    assert code == 0, shown
    assert _bar("replay", "reading rec.mcap").search(shown), shown[-2000:]
    assert _bar("replay", "playing").search(shown), shown[-2000:]
    assert "played back" in stdout
