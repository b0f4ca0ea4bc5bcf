"""A log is enough: the profiles a run used travel inside it (MCAP attachments), and resim,
compare and identify use them on a machine where the profile files do not exist. Real logs
from the real commands (`hilbridge sim`, `hilbridge run --clock fast`), real files; the
profile files are deleted after the run and the log is moved to another folder."""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

from hilbridge.log.inputs import MEDIA_TYPE, stored_profiles
from hilbridge.log.reader import open_log
from tests.analysis.helpers import drag_variant
from tests.integration.bridge_process import DEFAULT_BRIDGE, REPO, free_udp_port

SHIPPED_WATER = REPO / "profiles" / "environments" / "dsto_tank_water.toml"


def hb(cwd: Path, *args: str) -> subprocess.CompletedProcess[str]:
    """``hilbridge ARGS…`` as a real process in ``cwd`` (this checkout on its path)."""
    return subprocess.run(
        [sys.executable, "-m", "hilbridge.cli", *args],
        cwd=cwd,
        env={**os.environ, "PYTHONPATH": str(REPO)},
        capture_output=True,
        text=True,
        timeout=300,
    )


def ok(proc: subprocess.CompletedProcess[str]) -> str:
    assert proc.returncode == 0, proc.stderr + proc.stdout
    return proc.stdout


def moved(log: Path, to: Path) -> Path:
    to.mkdir(exist_ok=True)
    return Path(shutil.move(str(log), to / log.name))


@pytest.fixture(scope="module")
def sim_elsewhere(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, dict[str, bytes]]:
    """`hilbridge sim` of set 1 on my_auv.toml (the surge drag changed: 25 kg/s, 60 kg/m) in
    my_water.toml (a copy of the tank), both relative paths; then the profiles are deleted and
    the log moved to another folder."""
    here = tmp_path_factory.mktemp("trial")
    vehicle = drag_variant(here / "my_auv.toml", 25.0, 60.0)
    water = here / "my_water.toml"
    water.write_bytes(SHIPPED_WATER.read_bytes())
    read = {"vehicle": vehicle.read_bytes(), "environment": water.read_bytes()}
    ok(hb(here, "sim", "--vehicle", "my_auv.toml", "--environment", "my_water.toml",
          "--duration", "20", "--quiet", "--out", "sim.mcap"))  # fmt: skip
    vehicle.unlink()
    water.unlink()
    return moved(here / "sim.mcap", tmp_path_factory.mktemp("elsewhere")), read


def test_a_sim_log_stores_the_exact_bytes_of_each_profile_it_ran_with(
    sim_elsewhere: tuple[Path, dict[str, bytes]],
) -> None:
    log, read = sim_elsewhere
    found = {a.name: a for a in open_log(log).attachments()}
    stored = stored_profiles(log)
    assert set(stored) == {"vehicle", "environment", "mission"}
    for kind in ("vehicle", "environment"):
        s = stored[kind]
        assert s.data == read[kind]  # the bytes read, not a re-serialisation
        assert os.path.isabs(s.path)
        assert Path(s.path).name == {"vehicle": "my_auv.toml", "environment": "my_water.toml"}[kind]
        assert found[f"{kind}:{s.path}"].media_type == MEDIA_TYPE == "application/toml"
    mission = stored["mission"]
    assert mission.data == (REPO / "profiles/missions/step_thrust.toml").read_bytes()


def test_resim_compare_and_identify_use_the_stored_profiles_where_the_files_are_gone(
    sim_elsewhere: tuple[Path, dict[str, bytes]], tmp_path: Path
) -> None:
    log, read = sim_elsewhere
    # resim from yet another folder, the log by a relative path
    rel = os.path.relpath(log, tmp_path)
    ok(hb(tmp_path, "replay", rel, "--mode", "resim", "--out", "resim.mcap"))
    resim = tmp_path / "resim.mcap"
    again = stored_profiles(resim)
    assert again["vehicle"].data == read["vehicle"]  # and the resim log carries them on
    assert again["environment"].data == read["environment"]
    run = open_log(resim).metadata()["run"]
    assert run["vehicle"] == stored_profiles(log)["vehicle"].path  # absolute, as read

    # compare from a third folder: the model with the stored drag reproduces the log exactly
    third = tmp_path / "third"
    third.mkdir()
    out = ok(hb(third, "compare", str(log), "../resim.mcap", "--json", "dofs.json"))
    assert "source: A truth, B truth" in out
    mse = float(out.split("acceleration: MSE ")[1].split()[0])
    assert mse < 1e-12
    dofs = json.loads((third / "dofs.json").read_text())
    assert dofs

    # identify: M and the thruster lag from the stored my_auv.toml → its drag back
    out = ok(hb(third, "identify", str(log), "--json", "id.json"))
    row = json.loads((third / "id.json").read_text())["sets"][0]
    assert row["k_L"] == pytest.approx(25.0, rel=0.02)
    assert row["k_Q"] == pytest.approx(60.0, rel=0.02)
    assert out.startswith("source: truth (/truth/state")


def test_an_option_still_overrides_the_stored_profile(
    sim_elsewhere: tuple[Path, dict[str, bytes]], tmp_path: Path
) -> None:
    log, read = sim_elsewhere
    ok(hb(tmp_path, "replay", str(log), "--mode", "resim", "--vehicle", "adelaide_auv",
          "--out", "shipped.mcap"))  # fmt: skip
    stored = stored_profiles(tmp_path / "shipped.mcap")
    assert stored["vehicle"].data == (REPO / "profiles/vehicles/adelaide_auv.toml").read_bytes()
    assert stored["environment"].data == read["environment"]  # not overridden: the log's
    out = ok(hb(tmp_path, "compare", str(log), "shipped.mcap"))
    # the shipped drag (18.99, 72.94) is not my_auv's: the runs differ
    assert float(out.split("acceleration: MSE ")[1].split()[0]) > 1e-8


def test_a_log_from_before_stored_profiles_still_uses_its_metadata_paths(
    tmp_path: Path,
) -> None:
    from tests.analysis.helpers import sim_log

    vehicle = drag_variant(tmp_path / "old_auv.toml", 25.0, 60.0)
    log = sim_log(tmp_path / "old.mcap", vehicle)  # metadata only, no attachments
    assert open_log(log).attachments() == []
    ok(hb(tmp_path, "replay", "old.mcap", "--mode", "resim", "--out", "resim.mcap"))
    out = ok(hb(tmp_path, "compare", "old.mcap", "resim.mcap"))
    assert float(out.split("acceleration: MSE ")[1].split()[0]) < 1e-12


@pytest.fixture(scope="module")
def run_elsewhere(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, Path]:
    """`hilbridge run --clock fast` (5 s, nobody connects: no thrust commands) on a relative
    my_auv.toml, the default timing spec and a scenario; the profiles deleted, the log moved."""
    here = tmp_path_factory.mktemp("run")
    drag_variant(here / "my_auv.toml", 25.0, 60.0)
    (here / "my_bridge.toml").write_text(
        DEFAULT_BRIDGE.read_text().replace(
            'url = "udpout:127.0.0.1:14550"', f'url = "udpout:127.0.0.1:{free_udp_port()}"'
        )
    )
    ok(hb(here, "run", "--clock", "fast", "--duration", "5", "--vehicle", "my_auv.toml",
          "--bridge", "my_bridge.toml", "--run-dir", str(here / "rd"), "--timing-spec",
          "default", "--out", "run.mcap"))  # fmt: skip
    for name in ("my_auv.toml", "my_bridge.toml"):
        (here / name).unlink()
    return moved(here / "run.mcap", tmp_path_factory.mktemp("run_elsewhere")), here


def test_a_run_log_stores_vehicle_environment_bridge_and_timing_spec(
    run_elsewhere: tuple[Path, Path],
) -> None:
    log, _ = run_elsewhere
    stored = stored_profiles(log)
    assert set(stored) == {"vehicle", "environment", "bridge", "timing"}
    assert Path(stored["bridge"].path).name == "my_bridge.toml"
    assert stored["timing"].data == (REPO / "profiles/timing/default.toml").read_bytes()
    assert stored["bridge"].load().source == stored["bridge"].path


def test_a_run_without_thrust_commands_compares_as_zero_force(
    run_elsewhere: tuple[Path, Path], tmp_path: Path
) -> None:
    log, _ = run_elsewhere
    ok(hb(tmp_path, "replay", str(log), "--mode", "resim", "--out", "resim.mcap"))
    out = ok(hb(tmp_path, "compare", str(log), "resim.mcap"))
    assert "no thrust commands" not in out
    force = out.split("force:")[1].split("\n")[0]
    assert "mean error +0 N" in force  # zero against zero
    assert "per-DOF velocity" in out


def test_a_playback_log_carries_the_played_logs_profiles(
    run_elsewhere: tuple[Path, Path], tmp_path: Path
) -> None:
    """`replay --mode playback` re-emits a run's device output: its log stores the profiles
    that run ran with (the played log's attachments, copied: path and bytes as stored)."""
    log, _ = run_elsewhere
    ok(hb(tmp_path, "replay", str(log), "--mode", "playback", "--clock", "fast",
          "--devices", "compass", "--start-delay", "0", "--run-dir", str(tmp_path / "play"),
          "--out", "replay.mcap", "--quiet"))  # fmt: skip
    played = tmp_path / "replay.mcap"
    assert open_log(played).metadata()["run"]["command"] == "replay --mode playback"
    source = {k: (s.path, s.data) for k, s in stored_profiles(log).items()}
    carried = {k: (s.path, s.data) for k, s in stored_profiles(played).items()}
    assert set(carried) == {"vehicle", "environment", "bridge", "timing"}
    assert carried == source
    assert all(a.media_type == MEDIA_TYPE for a in open_log(played).attachments())
    assert stored_profiles(played)["vehicle"].load().source == source["vehicle"][0]


def test_a_run_log_stores_its_mission_and_scenario(tmp_path: Path) -> None:
    from tests.integration.bridge_process import fast_run

    log = tmp_path / "run.mcap"
    made = fast_run(tmp_path, log, 1.0, "--mission", "step_thrust",
                    "--scenario", "sensor_and_thruster_faults")  # fmt: skip
    assert made.returncode == 0, made.stderr
    stored = stored_profiles(log)
    assert set(stored) == {"vehicle", "environment", "bridge", "mission", "scenario"}
    assert stored["mission"].data == (REPO / "profiles/missions/step_thrust.toml").read_bytes()
    scenario = REPO / "profiles/scenarios/sensor_and_thruster_faults.toml"
    assert stored["scenario"].data == scenario.read_bytes()
