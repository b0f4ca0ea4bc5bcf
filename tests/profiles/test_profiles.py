"""Profiles: the shipped ones load, every kind of bad profile gives a ProfileError naming file
and key, and shipped profiles are found from any directory."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest

from hilbridge.errors import ProfileError
from hilbridge.profiles import (
    load_environment_profile,
    load_mission_profile,
    load_vehicle_profile,
    shipped,
)
from tests.conftest import MISSION_TOML, VEHICLE_TOML


def test_shipped_profiles_load() -> None:
    for name in shipped("vehicles"):
        assert load_vehicle_profile(name).thrusters
    for name in shipped("missions"):
        load_mission_profile(name)
    for name in shipped("environments"):
        load_environment_profile(name)


def test_paper_values_in_the_vehicle_profile() -> None:
    p = load_vehicle_profile("adelaide_auv")
    assert p.damping.linear[0] == 18.99 and p.damping.quadratic[0] == 72.94  # Table V average
    assert p.thruster_model.max_thrust_n == pytest.approx(4.5 * 9.80665, abs=0.01)  # 4.5 kgf
    assert p.thruster_model.max_rpm == 4500
    assert [t.name for t in p.thrusters] == ["HT1", "HT2", "VT1", "VT2", "VT3", "VT4"]
    # Table VI is the pair's surge force: one thruster at +3 gives half of 18.86 N
    assert 2 * p.thruster_model.thrust_at_level(3) == pytest.approx(18.86)
    assert 2 * p.thruster_model.thrust_at_level(-2) == pytest.approx(-12.24)


def test_mission_sets_are_table_v() -> None:
    m = load_mission_profile("step_thrust")
    assert m.stepped_surge is not None
    assert m.stepped_surge.set_named("set1").surge_force_n == (5.61, 12.24, 18.86)
    assert m.stepped_surge.set_named("set2").surge_force_n == (5.61, 18.86, 31.43)


BAD_VEHICLES = [
    # (what is wrong, edit, key that must be named, words in the message)
    (
        "unknown key",
        ("mass_kg = 20.956", "mass_kg = 20.956\nmas_kg = 1.0"),
        "rigid_body.mas_kg",
        "unknown key",
    ),
    ("missing key", ("mass_kg = 20.956\n", ""), "rigid_body.mass_kg", "missing"),
    (
        "wrong type",
        ("mass_kg = 20.956", 'mass_kg = "heavy"'),
        "rigid_body.mass_kg",
        "must be a number",
    ),
    (
        "negative mass",
        ("mass_kg = 20.956", "mass_kg = -20.956"),
        "rigid_body.mass_kg",
        "must be > 0",
    ),
    (
        "inertia not positive definite",
        ("[0.908, 0.0, -0.030],", "[-0.908, 0.0, -0.030],"),
        "rigid_body.inertia_kg_m2",
        "positive definite",
    ),
    (
        "inertia not symmetric",
        ("[0.0, 2.026, 0.0],", "[0.5, 2.026, 0.0],"),
        "rigid_body.inertia_kg_m2",
        "symmetric",
    ),
    (
        "thruster direction not unit",
        (
            "position_m = [-0.30, 0.20, 0.0]\ndirection = [1.0, 0.0, 0.0]",
            "position_m = [-0.30, 0.20, 0.0]\ndirection = [1.0, 0.1, 0.0]",
        ),
        "thrusters[1].direction",
        "unit vector",
    ),
    (
        "inertia too small for the CG offset",
        ("center_of_gravity_m = [0.0, 0.0, 0.0]", "center_of_gravity_m = [0.0, 0.0, 0.3]"),
        "rigid_body.inertia_kg_m2",
        "parallel-axis",
    ),
    (
        "wrong array length",
        ("linear = [18.99, 25.0, 30.0, 2.0, 4.0, 4.0]", "linear = [18.99, 25.0, 30.0, 2.0, 4.0]"),
        "damping.linear",
        "6 elements",
    ),
    (
        "negative damping",
        ("quadratic = [72.94,", "quadratic = [-72.94,"),
        "damping.quadratic[0]",
        ">= 0",
    ),
    ("bad literal", ('model = "sphere"', 'model = "cube"'), "added_mass.model", "one of"),
    (
        "boolean for a number",
        ("max_rpm = 4500.0", "max_rpm = true"),
        "thruster_model.max_rpm",
        "must be a number",
    ),
]


@pytest.mark.parametrize(
    ("what", "edit", "key", "words"), BAD_VEHICLES, ids=[b[0] for b in BAD_VEHICLES]
)
def test_bad_vehicle_profile(write_variant, what, edit, key, words) -> None:  # type: ignore[no-untyped-def]
    path = write_variant(VEHICLE_TOML, [edit], "bad_vehicle.toml")
    with pytest.raises(ProfileError) as info:
        load_vehicle_profile(path)
    err = info.value
    assert err.key == key, what
    assert str(path) in str(err) and key in str(err) and words in str(err), str(err)


def test_bad_toml_syntax_names_the_file(tmp_path: Path) -> None:
    path = tmp_path / "broken.toml"
    path.write_text("[rigid_body\nmass_kg = 1\n")
    with pytest.raises(ProfileError, match=r"broken\.toml.*not valid TOML"):
        load_vehicle_profile(path)


def test_missing_file_and_unknown_name() -> None:
    with pytest.raises(ProfileError, match=r"no_such\.toml: file not found"):
        load_vehicle_profile("no_such.toml")
    with pytest.raises(ProfileError, match=r"not a shipped vehicle profile .*adelaide_auv"):
        load_vehicle_profile("no_such_vehicle")


def test_bad_mission_profile(write_variant) -> None:  # type: ignore[no-untyped-def]
    path = write_variant(MISSION_TOML, [('default_set = "set1"', 'default_set = "set9"')])
    with pytest.raises(ProfileError, match=r"stepped_surge\.default_set: 'set9' is not one"):
        load_mission_profile(path)
    path = write_variant(MISSION_TOML, [("hold_s = 3.333", "hold_s = -1.0")], "m2.toml")
    with pytest.raises(ProfileError, match=r"stepped_surge\.hold_s: must be > 0"):
        load_mission_profile(path)


def test_mission_naming_an_unknown_thruster(write_variant) -> None:  # type: ignore[no-untyped-def]
    from hilbridge.mission import build_plan
    from hilbridge.model.vehicle import load_vehicle

    path = write_variant(
        MISSION_TOML, [('thrusters = ["HT1", "HT2"]', 'thrusters = ["HT1", "HT9"]')]
    )
    with pytest.raises(ProfileError, match=r"stepped_surge\.thrusters\[1\]: .*HT9"):
        build_plan(load_mission_profile(path), load_vehicle("adelaide_auv").thrusters)


def test_shipped_profiles_found_from_any_directory(tmp_path: Path) -> None:
    """`hilbridge sim` with shipped names works outside the repository."""
    env = {**os.environ, "PYTHONPATH": str(Path(__file__).resolve().parents[2])}
    out = tmp_path / "short.mcap"
    proc = subprocess.run(
        [
            sys.executable,
            "-m",
            "hilbridge.cli",
            "sim",
            "--duration",
            "0.5",
            "--out",
            str(out),
            "--quiet",
        ],
        cwd=tmp_path,
        env=env,
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert proc.returncode == 0, proc.stderr
    assert out.stat().st_size > 0


def test_cli_reports_a_bad_profile_in_one_line(tmp_path: Path, write_variant) -> None:  # type: ignore[no-untyped-def]
    path = write_variant(VEHICLE_TOML, [("mass_kg = 20.956", "mass_kg = -1.0")])
    env = {**os.environ, "PYTHONPATH": str(Path(__file__).resolve().parents[2])}
    proc = subprocess.run(
        [
            sys.executable,
            "-m",
            "hilbridge.cli",
            "sim",
            "--vehicle",
            str(path),
            "--out",
            str(tmp_path / "x.mcap"),
        ],
        cwd=tmp_path,
        env=env,
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert proc.returncode == 2
    assert proc.stderr.strip() == (
        f"hilbridge sim: error: {path}: rigid_body.mass_kg: must be > 0, got -1.0"
    )
    assert "Traceback" not in proc.stderr


def test_the_periodic_jobs_offsets_are_checked(tmp_path: Path) -> None:
    """A job's phase in its period (thruster_controller.status_offset_s, [mavlink.offsets_s])
    must be inside that period: refused with the file and the key."""
    from hilbridge.profiles.bridge import load_bridge_profile

    bad = tmp_path / "bad.toml"
    bad.write_text('[bridge]\nname = "b"\n[thruster_controller]\nstatus_offset_s = 0.1\n')
    with pytest.raises(ProfileError, match=r"bad\.toml.*status_offset_s: must be >= 0 and below"):
        load_bridge_profile(bad)
    bad.write_text('[bridge]\nname = "b"\n[mavlink.offsets_s]\nHEARTBEAT = -0.5\n')
    with pytest.raises(ProfileError, match=r"bad\.toml.*offsets_s\.HEARTBEAT: must be >= 0"):
        load_bridge_profile(bad)
    good = tmp_path / "good.toml"
    good.write_text(
        '[bridge]\nname = "b"\n[thruster_controller]\nstatus_offset_s = 0.05\n'
        "[mavlink.offsets_s]\nHEARTBEAT = 0.5\n"
    )
    profile = load_bridge_profile(good)
    assert profile.thruster_controller.status_offset_s == 0.05
    assert profile.mavlink.offsets_s == {"HEARTBEAT": 0.5}
