"""The command line's one error boundary (hilbridge.cli_errors), as a user meets it: real
`python -m hilbridge.cli` processes, their exit code, their one line on stderr, no traceback,
and no file left behind by a command that could not start."""

from __future__ import annotations

import argparse
import contextlib
import errno
import os
import shutil
import subprocess
from collections.abc import Iterator
from pathlib import Path

import pytest

from hilbridge.cli_errors import run_command
from hilbridge.errors import RealtimeError
from hilbridge.runtime.affinity import check_fifo
from tests.sweep.helpers import run_cli


def hilbridge(*args: str, cwd: Path, timeout: float = 120) -> subprocess.CompletedProcess[str]:
    return run_cli(*args, cwd=cwd, timeout=timeout)


def one_error_line(proc: subprocess.CompletedProcess[str], command: str) -> str:
    """The process's stderr is one line, ``hilbridge <command>: error: ...``; returns it."""
    assert "Traceback" not in proc.stderr, proc.stderr
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1, proc.stderr
    assert lines[0].startswith(f"hilbridge {command}: error: "), proc.stderr
    return lines[0]


@pytest.fixture(scope="module")
def sim_log(tmp_path_factory: pytest.TempPathFactory) -> Path:
    folder = tmp_path_factory.mktemp("log")
    proc = hilbridge("sim", "--quiet", "--duration", "2", "--out", "sim.mcap", cwd=folder)
    assert proc.returncode == 0, proc.stderr
    return folder / "sim.mcap"


# -- argument ranges: usage errors, exit 2, nothing written ---------------------------------

RANGES = [
    (("sim", "--duration", "-1"), "--duration", "must be > 0, got -1"),
    (("sim", "--dt", "0"), "--dt", "must be > 0, got 0"),
    (("sim", "--dt", "nan"), "--dt", "must be > 0, got nan"),
    (("sim", "--hold", "0"), "--hold", "must be > 0"),
    (("sim", "--seed", "-1"), "--seed", "must be >= 0, got -1"),
    (("sim", "--truth-every", "0"), "--truth-every", "must be >= 1, got 0"),
    (("sim", "--pose-rate", "-5"), "--pose-rate", "must be >= 0"),
    (("sim", "--dt", "fast"), "--dt", "not a number: 'fast'"),
    (("run", "--rt-priority", "200"), "--rt-priority", "must be 0..99 (0: off), got 200"),
    (("run", "--rt-priority", "-1"), "--rt-priority", "must be 0..99"),
    (("run", "--duration", "-1"), "--duration", "must be > 0, got -1"),
    (("run", "--duration", "0"), "--duration", "must be > 0, got 0"),
    (("replay", "x.mcap", "--mode", "playback", "--speed", "0"), "--speed", "must be > 0"),
    (("replay", "x.mcap", "--mode", "resim", "--seed", "-2"), "--seed", "must be >= 0"),
    (("identify", "x.mcap", "--settle", "-1"), "--settle", "must be >= 0"),
    (("compare", "a.mcap", "b.mcap", "--settle", "-1"), "--settle", "must be >= 0"),
    (("excite", "--time-scale", "0"), "--time-scale", "must be > 0"),
    (("sweep", "x", "--connect-timeout", "0"), "--connect-timeout", "must be > 0"),
]


@pytest.mark.parametrize(("args", "option", "why"), RANGES, ids=lambda v: " ".join(v))
def test_a_bad_number_is_a_one_line_usage_error_and_writes_nothing(
    tmp_path: Path, args: tuple[str, ...], option: str, why: str
) -> None:
    proc = hilbridge(*args, cwd=tmp_path)
    assert proc.returncode == 2, proc.stderr
    line = one_error_line(proc, args[0])
    assert f"argument {option}: {why}" in line
    assert line.endswith(f"(see hilbridge {args[0]} --help)")
    assert list(tmp_path.iterdir()) == []  # no sim.mcap, no run.mcap


def test_rt_priority_0_is_the_documented_default() -> None:
    from hilbridge.cli import build_parser

    parser = build_parser("run", lazy=True)
    assert parser.parse_args(["run"]).rt_priority == 0
    assert parser.parse_args(["run", "--rt-priority", "0"]).rt_priority == 0
    assert parser.parse_args(["run", "--rt-priority", "99"]).rt_priority == 99


# -- a run that cannot start: exit 1, one line, no log left ---------------------------------


def _run_args(run_dir: str) -> tuple[str, ...]:
    return ("run", "--run-dir", run_dir, "--clock", "fast", "--duration", "1", "--no-camera")


@pytest.fixture
def read_only_mount(tmp_path: Path) -> Iterator[Path]:
    """A read-only tmpfs (needs the right to mount: root with CAP_SYS_ADMIN)."""
    mnt = tmp_path / "ro"
    mnt.mkdir()
    mount = shutil.which("mount")
    if mount is None:
        pytest.skip("no mount command")
    made = subprocess.run(
        [mount, "-t", "tmpfs", "-o", "ro,size=1m", "hilbridge-test", str(mnt)],
        capture_output=True,
        text=True,
    )
    if made.returncode != 0:
        pytest.skip(f"cannot mount a read-only tmpfs here: {made.stderr.strip()}")
    try:
        yield mnt
    finally:
        subprocess.run(["umount", str(mnt)], check=True)


def test_run_dir_on_a_read_only_mount(tmp_path: Path, read_only_mount: Path) -> None:
    work = tmp_path / "work"
    work.mkdir()
    proc = hilbridge(*_run_args(str(read_only_mount / "run")), cwd=work)
    assert proc.returncode == 1, proc.stderr
    line = one_error_line(proc, "run")
    assert str(read_only_mount / "run") in line and "Read-only file system" in line
    assert list(work.iterdir()) == []  # no 804-byte run.mcap


def test_the_log_on_a_read_only_mount(tmp_path: Path, read_only_mount: Path) -> None:
    out = read_only_mount / "run.mcap"
    proc = hilbridge(*_run_args(str(tmp_path / "rd")), "--out", str(out), cwd=tmp_path, timeout=180)
    assert proc.returncode == 1, proc.stderr
    line = one_error_line(proc, "run")
    assert f"{out}: cannot write the log" in line and "Read-only file system" in line


@pytest.mark.parametrize("where", ["/proc/x", "a_file"])
def test_run_dir_that_cannot_be_a_folder(tmp_path: Path, where: str) -> None:
    (tmp_path / "a_file").write_text("not a folder\n")
    proc = hilbridge(*_run_args(where), cwd=tmp_path)
    assert proc.returncode == 1, proc.stderr
    line = one_error_line(proc, "run")
    assert where in line
    assert sorted(p.name for p in tmp_path.iterdir()) == ["a_file"]  # no run.mcap


def test_rt_priority_refused_before_anything_starts(tmp_path: Path) -> None:
    """Without the right to SCHED_FIFO (a process that gave up root), the probe refuses with
    what to do; with it, the probe leaves the scheduler as it was."""
    if os.geteuid() != 0:
        with pytest.raises(RealtimeError, match="needs root or CAP_SYS_NICE"):
            check_fifo(10)
        return
    read, write = os.pipe()
    pid = os.fork()
    if pid == 0:  # the child: drop root, then ask
        code = 3
        try:
            os.setuid(65534)
            check_fifo(10)
            code = 0
        except RealtimeError as exc:
            os.write(write, str(exc).encode())
            code = 1
        finally:
            os._exit(code)
    os.close(write)
    _, status = os.waitpid(pid, 0)
    message = os.read(read, 4096).decode()
    os.close(read)
    assert os.waitstatus_to_exitcode(status) == 1, message
    assert message.startswith("--rt-priority 10: SCHED_FIFO refused")
    assert "without --rt-priority" in message
    before = os.sched_getscheduler(0)
    # (a container without CAP_SYS_NICE: refused, and nothing changed either)
    with contextlib.suppress(RealtimeError):
        check_fifo(10)
    assert os.sched_getscheduler(0) == before


# -- existing outputs: not overwritten without --force --------------------------------------


def test_sim_twice_needs_force(tmp_path: Path) -> None:
    first = hilbridge("sim", "--quiet", "--duration", "0.5", cwd=tmp_path)
    assert first.returncode == 0, first.stderr
    log = tmp_path / "sim.mcap"
    before = log.read_bytes()
    again = hilbridge("sim", "--quiet", "--duration", "1", cwd=tmp_path)
    assert again.returncode == 2
    line = one_error_line(again, "sim")
    assert f"{log.name}: exists" in line and "--force" in line
    assert log.read_bytes() == before
    forced = hilbridge("sim", "--quiet", "--duration", "1", "--force", cwd=tmp_path)
    assert forced.returncode == 0, forced.stderr
    assert log.read_bytes() != before


def test_run_refuses_an_existing_log_before_it_starts(tmp_path: Path) -> None:
    (tmp_path / "run.mcap").write_bytes(b"an earlier run")
    proc = hilbridge(*_run_args(str(tmp_path / "rd")), cwd=tmp_path)
    assert proc.returncode == 2
    assert "run.mcap: exists; give another --out, or --force" in one_error_line(proc, "run")
    assert (tmp_path / "run.mcap").read_bytes() == b"an earlier run"
    assert not (tmp_path / "rd").exists()  # refused before the run directory was claimed


def test_resim_and_export_refuse_existing_outputs(tmp_path: Path, sim_log: Path) -> None:
    (tmp_path / "resim.mcap").write_bytes(b"kept")
    proc = hilbridge("replay", str(sim_log), "--mode", "resim", cwd=tmp_path)
    assert proc.returncode == 2
    assert "resim.mcap: exists" in one_error_line(proc, "replay")
    assert (tmp_path / "resim.mcap").read_bytes() == b"kept"

    (tmp_path / "can.asc").write_text("kept")
    proc = hilbridge("export", str(sim_log), "--can", "can.asc", cwd=tmp_path)
    assert proc.returncode == 2
    assert "can.asc: exists; give another --can, or --force" in one_error_line(proc, "export")
    assert (tmp_path / "can.asc").read_text() == "kept"

    csv = tmp_path / "csv"
    csv.mkdir()
    (csv / "old.csv").write_text("kept")
    proc = hilbridge("export", str(sim_log), "--csv", "csv", cwd=tmp_path)
    assert proc.returncode == 2
    assert "csv: holds CSV files already" in one_error_line(proc, "export")
    proc = hilbridge("export", str(sim_log), "--csv", "csv", "--force", "--quiet", cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr
    assert (csv / "truth_state.csv").is_file()


def test_plan_twice_needs_force(tmp_path: Path) -> None:
    args = ("plan", "tank_square", "--environment", "dsto_tank", "--quiet", "--out", "m.toml")
    first = hilbridge(*args, cwd=tmp_path)
    assert first.returncode == 0, first.stderr
    mission = tmp_path / "m.toml"
    mission.write_text("# edited by hand\n" + mission.read_text())
    before = mission.read_bytes()
    again = hilbridge(*args, cwd=tmp_path)
    assert again.returncode == 2
    assert "m.toml: exists; give another --out, or --force" in one_error_line(again, "plan")
    assert again.stdout == ""  # refused before the plan was computed (its report)
    assert mission.read_bytes() == before
    forced = hilbridge(*args, "--force", cwd=tmp_path)
    assert forced.returncode == 0, forced.stderr
    assert not mission.read_text().startswith("# edited by hand")


def test_excite_refuses_an_existing_mission(tmp_path: Path) -> None:
    (tmp_path / "excite.toml").write_text("kept\n")
    proc = hilbridge("excite", cwd=tmp_path)
    assert proc.returncode == 2
    assert "excite.toml: exists; give another --out, or --force" in one_error_line(proc, "excite")
    assert proc.stdout == ""  # before the design and its check flight
    assert (tmp_path / "excite.toml").read_text() == "kept\n"


@pytest.mark.parametrize(
    ("args", "written", "option"),
    [
        (("identify", "LOG", "--json", "id.json"), "id.json", "--json"),
        (("identify", "LOG", "--model", "full", "--json", "id.json"), "id.json", "--json"),
        (("identify", "LOG", "--model", "full", "--write-profile", "p.toml"), "p.toml",
         "--write-profile"),
        (("compare", "LOG", "LOG", "--json", "c.json"), "c.json", "--json"),
    ],
    ids=lambda v: " ".join(v) if isinstance(v, tuple) else v,
)  # fmt: skip
def test_analysis_results_are_not_overwritten(
    tmp_path: Path, sim_log: Path, args: tuple[str, ...], written: str, option: str
) -> None:
    (tmp_path / written).write_text("kept")
    proc = hilbridge(*(str(sim_log) if a == "LOG" else a for a in args), cwd=tmp_path)
    assert proc.returncode == 2
    line = one_error_line(proc, args[0])
    assert f"{written}: exists; give another {option}, or --force to overwrite it" in line
    assert proc.stdout == ""  # before the logs were read (no "source: ..." line)
    assert (tmp_path / written).read_text() == "kept"


def test_compare_plot_folder_refused_only_for_the_figures_it_writes(
    tmp_path: Path, sim_log: Path
) -> None:
    plots = tmp_path / "plots"
    plots.mkdir()
    (plots / "notes.txt").write_text("mine")  # not a file compare writes: no reason to refuse
    proc = hilbridge("compare", str(sim_log), str(sim_log), "--plot", "plots", "--quiet",
                     cwd=tmp_path)  # fmt: skip
    assert proc.returncode == 0, proc.stderr
    figures = sorted(p.name for p in plots.glob("fig*.png"))
    assert len(figures) == 3
    stamp = {name: (plots / name).stat().st_mtime_ns for name in figures}
    again = hilbridge("compare", str(sim_log), str(sim_log), "--plot", "plots", cwd=tmp_path)
    assert again.returncode == 2
    line = one_error_line(again, "compare")
    assert f"plots: holds {figures[0]} and 2 more already; give another --plot, or --force" in line
    assert {name: (plots / name).stat().st_mtime_ns for name in figures} == stamp
    forced = hilbridge("compare", str(sim_log), str(sim_log), "--plot", "plots", "--force",
                       "--quiet", cwd=tmp_path)  # fmt: skip
    assert forced.returncode == 0, forced.stderr
    assert (plots / "notes.txt").read_text() == "mine"


def test_sweep_keeps_earlier_results_and_plots(tmp_path: Path) -> None:
    out = tmp_path / "out"
    out.mkdir()
    (out / "results.parquet").write_bytes(b"an earlier sweep")
    proc = hilbridge("sweep", "identification_noise", "--workers", "0", "--out", "out",
                     cwd=tmp_path)  # fmt: skip
    assert proc.returncode == 2
    line = one_error_line(proc, "sweep")
    assert "results.parquet: exists; give another --out, --resume to run only the runs it " in line
    assert "or --force to overwrite it" in line
    assert proc.stdout == ""  # refused before the sweep started
    plots = tmp_path / "plots"
    plots.mkdir()
    (plots / "hist_k_L.png").write_bytes(b"an earlier plot")
    proc = hilbridge("sweep", "identification_noise", "--workers", "0", "--out", "new",
                     "--plot", "plots", cwd=tmp_path)  # fmt: skip
    assert proc.returncode == 2
    assert "plots: holds hist_k_L.png already; give another --plot" in one_error_line(proc, "sweep")
    assert (out / "results.parquet").read_bytes() == b"an earlier sweep"
    assert (plots / "hist_k_L.png").read_bytes() == b"an earlier plot"
    assert not (tmp_path / "new").exists()


# -- messages ---------------------------------------------------------------------------------


def test_profile_kinds_are_named_in_the_singular(tmp_path: Path, sim_log: Path) -> None:
    proc = hilbridge("plan", "nowhere", cwd=tmp_path)
    assert proc.returncode == 2
    assert "nowhere: no such file, and not a shipped trajectory profile (" in one_error_line(
        proc, "plan"
    )
    proc = hilbridge("timing", str(sim_log), "--spec", "nowhere", cwd=tmp_path)
    assert proc.returncode == 2
    line = one_error_line(proc, "timing")
    assert "hilbridge timing: error: nowhere: no such file, and not a shipped timing profile (" in (
        line
    )


def test_set_is_taken_as_set1_and_as_1(tmp_path: Path) -> None:
    for spelling in ("set2", "2"):
        proc = hilbridge(
            "sim", "--quiet", "--set", spelling, "--duration", "0.2", "--force", cwd=tmp_path
        )
        assert proc.returncode == 0, proc.stderr
        assert proc.stdout.startswith("step_thrust set2 on "), proc.stdout
    proc = hilbridge("sim", "--quiet", "--set", "3", "--duration", "0.2", cwd=tmp_path)
    assert proc.returncode == 2
    assert "no set '3' (sets: set1, set2)" in one_error_line(proc, "sim")

    from firmware_stubs.step_experiment import build_parser

    parser = build_parser()
    for spelling, number in (("set1", 1), ("1", 1), ("set2", 2)):
        assert parser.parse_args(["--endpoints", "e.json", "--set", spelling]).set_ == number
    with pytest.raises(SystemExit):
        parser.parse_args(["--endpoints", "e.json", "--set", "set3"])


# -- the boundary itself ----------------------------------------------------------------------


def _raise(exc: BaseException) -> int:
    raise exc


@pytest.mark.parametrize(
    ("exc", "code", "text"),
    [
        (
            FileNotFoundError(errno.ENOENT, "No such file or directory", "/no/such"),
            1,
            "hilbridge sim: error: /no/such: No such file or directory",
        ),
        (
            PermissionError(errno.EACCES, "Permission denied", "/root/x"),
            1,
            "hilbridge sim: error: /root/x: Permission denied (check the folder's permissions",
        ),
        (
            ValueError("dt must be > 0 s, got 0.0"),
            1,
            "hilbridge sim: error: unexpected ValueError: dt must be > 0 s, got 0.0 (a bug: "
            "`hilbridge --debug ...`",
        ),
        (RealtimeError("--rt-priority 5: refused"), 1, "hilbridge sim: error: --rt-priority 5"),
    ],
)
def test_every_error_is_one_line(tmp_path: Path, exc: BaseException, code: int, text: str) -> None:
    log = tmp_path / "stderr"
    args = argparse.Namespace(command="sim", quiet=True)
    with log.open("w") as err:
        assert run_command(lambda _: _raise(exc), args, err=err) == code
    written = log.read_text()
    assert written.count("\n") == 1 and written.startswith(text), written


def test_debug_shows_the_traceback(tmp_path: Path) -> None:
    args = argparse.Namespace(command="sim", quiet=True)
    with pytest.raises(ValueError, match="boom"):
        run_command(lambda _: _raise(ValueError("boom")), args, debug=True)
    quiet = hilbridge("sim", "--vehicle", "nowhere", cwd=tmp_path)
    assert quiet.returncode == 2 and "Traceback" not in quiet.stderr
    loud = hilbridge("--debug", "sim", "--vehicle", "nowhere", cwd=tmp_path)
    assert loud.returncode == 1
    assert "Traceback (most recent call last)" in loud.stderr
    assert "ProfileError: nowhere: no such file" in loud.stderr


def test_a_run_whose_devices_cannot_open_leaves_no_log(tmp_path: Path) -> None:
    """The recorder has started (it made the log) when a device fails to open — here the
    camera's port is taken: the run ends with one line and removes the empty log."""
    import socket

    from hilbridge.profiles.paths import shipped_profiles_dir

    with socket.socket() as taken:
        taken.bind(("127.0.0.1", 0))
        taken.listen()
        port = taken.getsockname()[1]
        default = (shipped_profiles_dir() / "bridges" / "default.toml").read_text()
        fixed = default.replace("port = 0               # 0 = any free port", f"port = {port} #")
        assert fixed != default
        (tmp_path / "bridge.toml").write_text(fixed)
        proc = hilbridge(
            "run", "--bridge", "bridge.toml", "--clock", "fast", "--duration", "1",
            "--run-dir", str(tmp_path / "rd"), cwd=tmp_path,
        )  # fmt: skip
    assert proc.returncode == 1, proc.stderr
    line = one_error_line(proc, "run")
    assert f"camera: cannot listen on 127.0.0.1:{port}" in line
    assert not (tmp_path / "run.mcap").exists()
