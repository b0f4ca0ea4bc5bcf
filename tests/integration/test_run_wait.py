"""``hilbridge run --wait`` / ``$HILBRIDGE_WAIT``: a real-time run with each wait says in its
log (the run and endpoints metadata) which wait it used; a fast run waits not at all."""

from __future__ import annotations

import json
from pathlib import Path

import pytest
from mcap.reader import make_reader

from tests.integration.bridge_process import bridge_profile, cli


def _run(tmp: Path, name: str, *args: str, env: dict[str, str]) -> dict[str, dict[str, str]]:
    out = tmp / f"{name}.mcap"
    r = cli(
        "run",
        "--duration",
        "0.5",
        "--no-camera",
        "--bridge",
        str(bridge_profile(tmp)),
        "--out",
        str(out),
        "--run-dir",
        str(tmp / f"run_{name}"),
        *args,
        env=env,
    )
    assert r.returncode == 0, r.stderr
    with out.open("rb") as f:
        return {m.name: dict(m.metadata) for m in make_reader(f).iter_metadata()}


@pytest.mark.parametrize(
    ("args", "env_wait", "used"),
    [
        (("--wait", "sleep"), "", "sleep"),
        (("--wait", "hybrid"), "sleep", "hybrid"),  # the option wins
        (("--wait", "spin"), "", "spin"),
        ((), "sleep", "sleep"),
        ((), "", "hybrid"),  # the default
    ],
)
def test_a_real_time_run_records_its_wait(
    tmp_path: Path, args: tuple[str, ...], env_wait: str, used: str
) -> None:
    meta = _run(tmp_path, "rt", *args, env={"HILBRIDGE_WAIT": env_wait})
    assert meta["run"]["clock"] == "realtime" and meta["run"]["wait"] == used
    run = json.loads(meta["endpoints"]["json"])["run"]
    assert run["clock"] == "realtime" and run["wait"] == used


def test_a_fast_run_records_no_wait(tmp_path: Path) -> None:
    meta = _run(tmp_path, "fast", "--clock", "fast", env={"HILBRIDGE_WAIT": "sleep"})
    assert meta["run"]["clock"] == "fast" and "wait" not in meta["run"]
    assert "wait" not in json.loads(meta["endpoints"]["json"])["run"]


def test_a_bad_wait_in_the_environment_is_one_line_naming_it(tmp_path: Path) -> None:
    out = tmp_path / "bad.mcap"
    r = cli(
        "run",
        "--duration",
        "0.5",
        "--bridge",
        str(bridge_profile(tmp_path)),
        "--out",
        str(out),
        "--run-dir",
        str(tmp_path / "run_bad"),
        env={"HILBRIDGE_WAIT": "spinning"},
    )
    assert r.returncode == 1
    assert "HILBRIDGE_WAIT: unknown wait 'spinning' (hybrid, sleep or spin)" in r.stderr
    assert len(r.stderr.strip().splitlines()) == 1 and not out.exists()
