"""One run and the results file: a run that raises is a row with its error; --resume keeps the
finished rows of the same code and parameters and runs the rest; a run logs through a
TapRecorder exactly what it would write to MCAP, and keeping its log changes no metric."""

from __future__ import annotations

import json
import socket
from pathlib import Path

import pyarrow.parquet as pq
import pytest

from hilbridge.log.inputs import profile_of_log, stored_profiles
from hilbridge.log.reader import open_log
from hilbridge.log.recorder import Recorder
from hilbridge.log.tap import NullRecorder, TapRecorder
from hilbridge.log.topics import COMMAND_TOPIC, STATE_TOPIC, sensor_topic
from hilbridge.mission import build_plan
from hilbridge.model.vehicle import load_vehicle
from hilbridge.profiles import load_mission_profile
from hilbridge.profiles.vehicle import load_vehicle_profile
from hilbridge.sim import simulate
from hilbridge.sweep.overrides import parse_key
from hilbridge.sweep.run import run_row
from hilbridge.sweep.spec import load_spec
from tests.sweep.helpers import run_cli, sweep_here, write_spec
from tests.sweep.test_cluster import assert_bitwise_equal, serial_table

FAILING = """
[sweep]
name = "failing"
duration_s = 1.0
yields = ["metrics"]

[[grid]]
key = "environment.tank.enabled"
values = [false, true]

[[grid]]
# each value is a valid profile on its own; a tank whose floor is not the seabed is not
key = "environment.seabed.depth_m"
values = [6.0, 5.0]
"""


def test_a_run_that_raises_is_a_row_with_its_error(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    spec = write_spec(tmp_path / "failing.toml", FAILING)
    code, stdout, stderr = sweep_here(
        capsys, str(spec), "--workers", "0", "--out", str(tmp_path / "out")
    )
    assert code == 0, stderr
    assert "ran 4 runs (1 failed)" in stdout
    table = pq.read_table(tmp_path / "out" / "results.parquet")
    errors = table.column("error").to_pylist()
    assert errors[:3] == [None, None, None]
    assert errors[3].startswith("ProfileError: ")
    assert "seabed.depth_m: must equal tank.depth_m (6.0) when the tank is enabled" in errors[3]
    assert table.column("max_depth_m").to_pylist()[3] is None
    assert table.column("max_depth_m").to_pylist()[2] is not None
    assert "run 3 failed: ProfileError" in stdout

    # --resume runs the failed run again (an error is not a result) and keeps the others
    _, stdout, _ = sweep_here(
        capsys, str(spec), "--workers", "0", "--resume", "--out", str(tmp_path / "out")
    )
    assert "ran 1 runs (1 failed, 3 kept from the previous results)" in stdout


SPEC = """
[sweep]
name = "resume"
duration_s = 1.5
yields = ["metrics"]

[[grid]]
key = "environment.current.velocity_ned_m_s[0]"
values = [0.0, 0.1]

[[grid]]
key = "vehicle.damping.linear[0]"
values = [15.0, 25.0]
"""


def test_resume_skips_finished_runs_and_runs_new_ones(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    spec = write_spec(tmp_path / "resume.toml", SPEC)
    out = tmp_path / "out"
    code, _, stderr = sweep_here(capsys, str(spec), "--workers", "0", "--out", str(out))
    assert code == 0, stderr
    first = pq.read_table(out / "results.parquet")

    _, stdout, _ = sweep_here(capsys, str(spec), "--workers", "0", "--resume", "--out", str(out))
    assert "ran 0 runs (0 failed, 4 kept from the previous results)" in stdout
    again = pq.read_table(out / "results.parquet")
    assert again.equals(first)  # wall time and worker too: nothing ran

    # a third current: its runs are new, the others are found by key though their index moved
    spec.write_text(SPEC.replace("values = [0.0, 0.1]", "values = [0.05, 0.0, 0.1]"))
    _, stdout, _ = sweep_here(capsys, str(spec), "--workers", "0", "--resume", "--out", str(out))
    assert "ran 2 runs (0 failed, 4 kept from the previous results)" in stdout
    table = pq.read_table(out / "results.parquet")
    assert table.column("index").to_pylist() == list(range(6))
    assert_bitwise_equal(table, serial_table(spec))
    kept = table.slice(2, 4)
    assert kept.column("wall_s").to_pylist() == first.column("wall_s").to_pylist()

    # other code: nothing is kept (the key hashes the code version)
    s = load_spec(spec)
    assert s.run_key(s.params(0), "other code") != table.column("run_key")[0].as_py()


def test_the_tap_keeps_what_the_recorder_writes(tmp_path: Path) -> None:
    v = load_vehicle("adelaide_auv")
    plan = build_plan(load_mission_profile("step_thrust"), v.thrusters)
    topics = [STATE_TOPIC, sensor_topic("adxl202"), COMMAND_TOPIC]
    with Recorder(tmp_path / "a.mcap") as rec:
        simulate(v, plan, rec, duration_s=1.5)
    tap = TapRecorder(topics)
    with tap:
        simulate(v, plan, tap, duration_s=1.5)
    log = open_log(tmp_path / "a.mcap")
    for topic in topics:
        logged = [(m.log_time_ns, m.data) for m in log.iter_messages([topic])]
        tapped = [
            (t, json.loads(m) if isinstance(m, bytes | str) else m) for t, m in tap.taps[topic]
        ]
        assert tapped == logged, topic
    # with a recorder inside, the file is the plain recorder's
    with TapRecorder(topics, Recorder(tmp_path / "b.mcap")) as both:
        simulate(v, plan, both, duration_s=1.5)
    b = open_log(tmp_path / "b.mcap")
    assert b.summary().topics.keys() == log.summary().topics.keys()
    for topic in log.summary().topics:
        assert [m.data for m in b.iter_messages([topic])] == [
            m.data for m in log.iter_messages([topic])
        ]
    null = NullRecorder()
    with null:
        r = simulate(v, plan, null, duration_s=1.5)
    assert null.messages_written > r.steps and null.closed


def test_keeping_the_logs_changes_no_result(tmp_path: Path) -> None:
    spec = load_spec(
        write_spec(
            tmp_path / "s.toml",
            SPEC.replace('yields = ["metrics"]', 'yields = ["metrics", "identify"]')
            + '\n[identify]\nsource = "onboard"\nsettle_s = 0.2\n',
        )
    )
    logs = tmp_path / "logs"
    logs.mkdir()
    plain = run_row(spec, 3)
    kept = run_row(spec, 3, str(logs))
    assert plain["error"] is None
    for k in ("wall_s", "worker"):
        plain.pop(k)
        kept.pop(k)
    assert kept == plain
    log = open_log(logs / "run-00003.mcap")
    topics = log.summary().topics
    assert topics[STATE_TOPIC].message_count == 1501  # every step: as `hilbridge sim` logs
    assert log.metadata()["run"]["command"] == "sweep"


def test_an_unreachable_scheduler_is_an_error_and_leaves_the_results(tmp_path: Path) -> None:
    # in a process of its own: a Client that failed to connect leaves Dask's IO loop thread
    spec = write_spec(tmp_path / "resume.toml", SPEC)
    out = tmp_path / "out"
    out.mkdir()
    (out / "results.parquet").write_bytes(b"an earlier sweep's results")
    with socket.socket() as s:  # a port nobody listens on
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    r = run_cli(
        "sweep", str(spec), "--scheduler", f"tcp://127.0.0.1:{port}", "--connect-timeout", "1",
        "--out", str(out), "--force", cwd=tmp_path,
    )  # fmt: skip
    assert r.returncode == 1
    assert f"hilbridge sweep: error: cannot connect to tcp://127.0.0.1:{port}" in r.stderr
    assert (out / "results.parquet").read_bytes() == b"an earlier sweep's results"


def test_the_progress_is_told_runs_done_of_total_and_failures(tmp_path: Path) -> None:
    """The engine's progress callback (the command's bar: tests/test_cli_progress.py shows it
    on a terminal): the kept runs first, then each run as it ends, failures counted."""
    from hilbridge.sweep.engine import SweepOptions, run_sweep

    spec = load_spec(write_spec(tmp_path / "failing.toml", FAILING))
    told: list[tuple[int, int, int]] = []
    opts = SweepOptions(
        out_dir=str(tmp_path / "out"), workers=0, progress=lambda *a: told.append(a)
    )
    run_sweep(spec, opts)
    assert told == [(0, 4, 0), (1, 4, 0), (2, 4, 0), (3, 4, 0), (4, 4, 1)]  # run 3 fails
    told.clear()
    run_sweep(spec, SweepOptions(**{**opts.__dict__, "resume": True}))
    assert told == [(3, 4, 0), (4, 4, 1)]  # 3 kept; the failed run is run again, and fails


def test_a_kept_log_stores_the_profiles_its_run_flew(tmp_path: Path) -> None:
    spec = load_spec(write_spec(tmp_path / "s.toml", SPEC))
    logs = tmp_path / "logs"
    logs.mkdir()
    row = run_row(spec, 3, str(logs))
    assert row["error"] is None
    log = logs / "run-00003.mcap"
    stored = stored_profiles(log)
    assert set(stored) == {"vehicle", "environment", "mission"}
    # the run's own values, not the base file's: what resim, compare and identify load
    vehicle = profile_of_log(log, "vehicle")
    varied = [k for k in row if k.startswith("vehicle.")]
    assert varied
    for key in varied:
        assert _lookup(vehicle, key.removeprefix("vehicle.")) == pytest.approx(row[key], rel=1e-12)
    base = load_vehicle_profile(spec.base.sources["vehicle"])
    assert any(_lookup(base, k.removeprefix("vehicle.")) != row[k] for k in varied)
    # the spec itself, its exact bytes
    [sweep_spec] = [a for a in open_log(log).attachments() if a.name.startswith("sweep:")]
    assert sweep_spec.data == (tmp_path / "s.toml").read_bytes()


def _lookup(profile: object, dotted: str) -> float:
    """A profile's value by the sweep's dotted key (``damping.linear[0]``)."""
    node: object = profile
    for part in parse_key(dotted):
        node = node[part] if isinstance(part, int) else getattr(node, part)  # type: ignore[index]
    return float(node)  # type: ignore[arg-type]
