"""Identify the whole vehicle through the buses, as a team would in the tank: ``hilbridge run``
flies a vehicle perturbed at random (the "true" one) in real time, the onboard
``excite_runner`` flies the shipped short excitation over CAN (slcan on a pty) and logs what
the vehicle's own sensors sent (ADXL202, compass, DVL, pressure: their ptys, noise on), and
``identify --model full`` finds the vehicle from that onboard log alone with the prior profile,
by output error. Then the held-out mission, flown by the true vehicle, is predicted by the
identified profile.

The run is real time (46 s: the one long wait of these tests) on a shared machine: where the
test may (root), the emulator and the runner run under SCHED_FIFO, so that the host's load does
not stretch the vehicle's time (the identification puts the onboard log on the vehicle's clock
anyway); nothing here asserts on timing.
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
from pathlib import Path
from typing import Any

import pytest

from hilbridge.analysis.cli import main
from hilbridge.identification.identify import Identification, identify_full
from hilbridge.identification.result import format_table, write_profile
from hilbridge.identification.validate import compare_dofs
from hilbridge.model.vehicle import load_vehicle
from tests.identification.conftest import ACTUATED, HOLDOUT, MISSION, sim_log
from tests.integration.bridge_process import REPO, real_time_allowed, running_bridge

# Real-time runs with onboard software whose results (identified drag, frame counts, every
# frame counted on both sides) suffer when two such runs share the machine: each bridge pins
# its loop to the last processor. Under `pytest -n auto --dist loadgroup` they run one at a
# time, on one worker, beside the rest of the suite, with the product's hybrid wait.
pytestmark = [pytest.mark.xdist_group("realtime_hil"), pytest.mark.usefixtures("product_wait")]

#: the onboard log's tolerances per DOF (the issue's): added mass, linear and quadratic damping
TOLERANCE = {"surge": 0.05, "heave": 0.10, "yaw": 0.10, "roll": 0.20, "pitch": 0.20}
#: ... and the thruster time constant's
TIME_CONSTANT_TOLERANCE = 0.10
#: the held-out mission's per-DOF velocity RMS error relative to the trial's velocity RMS
#: (README, "Identify your own vehicle": 0.2-0.6 % measured; this leaves room for noise)
PREDICTION = dict.fromkeys(ACTUATED, 0.02)


@pytest.fixture(scope="module")
def trial(
    tmp_path_factory: pytest.TempPathFactory, perturbed: tuple[Path, dict[str, float]]
) -> dict[str, Any]:
    tmp = tmp_path_factory.mktemp("onboard_hil")
    vehicle, truth = perturbed
    rt = real_time_allowed()
    extra = ["--vehicle", str(vehicle)] + (["--rt-priority", "20"] if rt else [])
    onboard = tmp / "onboard_excite.mcap"
    mission = REPO / "profiles" / "missions" / f"{MISSION}.toml"
    with running_bridge(tmp, duration_s=120.0, extra_args=extra) as bridge:
        cmd = [sys.executable, "-m", "firmware_stubs.excite_runner",
               "--endpoints", str(tmp / "endpoints.json"), "--mission", str(mission),
               "--out", str(onboard)]  # fmt: skip
        if rt:
            cmd = ["chrt", "-f", "10", *cmd]
        proc = subprocess.run(
            cmd, cwd=tmp, env={**os.environ, "PYTHONPATH": str(REPO)},
            capture_output=True, text=True, timeout=240,
        )  # fmt: skip
        assert bridge.stop(signal.SIGINT) == 0
    assert proc.returncode == 0, proc.stderr + proc.stdout
    return {"tmp": tmp, "vehicle": vehicle, "truth": truth, "onboard": onboard,
            "stdout": proc.stdout, "run": bridge.mcap, "sched_fifo": rt}  # fmt: skip


@pytest.fixture(scope="module")
def identified(trial: dict[str, Any]) -> Identification:
    """``identify --model full onboard_excite.mcap --source onboard`` with the prior profile."""
    ident = identify_full([trial["onboard"]], "onboard", "adelaide_auv", "dsto_tank_water")
    print(format_table(ident))
    return ident


def test_the_runner_logged_every_sensor_and_command(trial: dict[str, Any]) -> None:
    from mcap.reader import make_reader

    with trial["onboard"].open("rb") as f:
        summary = make_reader(f).get_summary()
        assert summary is not None and summary.statistics is not None
        counts = {
            summary.channels[cid].topic: n
            for cid, n in summary.statistics.channel_message_counts.items()
        }
    duration = 46.47
    assert counts["/onboard/command"] == 31  # 30 segments and the end
    assert counts["/onboard/accel"] > 0.5 * duration * 1000
    assert counts["/onboard/compass"] > 0.5 * duration * 10
    assert counts["/onboard/pressure"] > 0.5 * duration * 10
    assert counts["/onboard/dvl"] > 0.5 * duration * 5
    stats = json.loads(trial["stdout"].rsplit("done ", 1)[1])
    assert stats["dvl_bad_lines"] == 0 and stats["pressure_bad_lines"] == 0
    assert stats["compass_bad_lines"] == 0 and stats["adxl_bad_lines"] == 0


def test_identify_from_the_onboard_log_meets_the_tolerances(
    trial: dict[str, Any], identified: Identification
) -> None:
    ident, truth = identified, trial["truth"]
    best = ident.best
    assert best.estimator == "output error"
    report = []
    for dof in TOLERANCE:
        for kind in ("added_mass", "linear", "quadratic"):
            k = ident.params.index[f"{kind}.{dof}"]
            err = abs(best.values[k] - truth[f"{kind}.{dof}"]) / truth[f"{kind}.{dof}"]
            report.append((dof, kind, round(100 * err, 2)))
            assert best.verdicts[k].identifiable, (dof, kind, best.verdicts[k])
    print(report)
    bad = [(d, k, e) for d, k, e in report if e >= 100 * TOLERANCE[d]]
    # the run's conditions with it: a loaded host without SCHED_FIFO delays the commands
    assert not bad, (report, f"SCHED_FIFO: {trial['sched_fifo']}", os.getloadavg())
    k = ident.params.index["time_constant"]
    err = abs(best.values[k] - truth["time_constant"]) / truth["time_constant"]
    assert err < TIME_CONSTANT_TOLERANCE, err
    for kind in ("added_mass", "linear", "quadratic"):  # sway: not actuated, not identifiable
        assert not best.verdicts[ident.params.index[f"{kind}.sway"]].identifiable


def test_the_held_out_mission_is_predicted(
    identified: Identification,
    holdout_trial: Path,
    perturbed: tuple[Path, dict[str, float]],
    tmp_path: Path,
) -> None:
    """``compare``'s per-DOF part (the command itself is run on the same kind of logs in
    test_identify_full): the identified profile's simulation against the true vehicle's."""
    profile = write_profile(identified, tmp_path / "identified.toml")
    pred = sim_log(tmp_path / "prediction.mcap", profile, HOLDOUT)
    cmp = compare_dofs(pred, holdout_trial, load_vehicle(profile), load_vehicle(perturbed[0]))
    dofs = {d.dof: d for d in cmp.dofs}
    report = {d: round(100 * dofs[d].relative, 2) for d in PREDICTION}
    print(report)
    for dof, limit in PREDICTION.items():
        assert dofs[dof].moved and dofs[dof].relative < limit, report


def test_the_onboard_log_is_compared_with_the_emulator_from_the_first_thrust(
    trial: dict[str, Any], tmp_path: Path
) -> None:
    """The emulator's truth (its model time, from its start) against what the vehicle's own
    sensors made of the same run (the onboard clock, from the runner's start): both counted
    from the first thrust, the difference is what reconstructing ν from the DVL and a
    differentiated compass costs (README: surge 4 %, heave 2 %, roll 13 %, pitch 11 %, yaw
    27 %), not a clock offset (off by the runner's 0.2 s start, surge alone was 36 %)."""
    out = tmp_path / "floor.json"
    code = main(["compare", str(trial["run"]), str(trial["onboard"]), "--source", "truth",
                 "--source-b", "onboard", "--json", str(out)])  # fmt: skip
    assert code == 0
    data = json.loads(out.read_text())
    assert data["span_s"][0] == pytest.approx(-1.0, abs=0.01)  # the rest before the dive
    floor = {"surge": 0.08, "heave": 0.06, "roll": 0.25, "pitch": 0.25, "yaw": 0.40}
    report = {d: round(100 * data["dofs"][d]["relative"], 1) for d in floor}
    print(report)
    for dof, limit in floor.items():
        assert data["dofs"][dof]["relative"] < limit, report
