"""End to end through the HIL path: `hilbridge run` in real time as one process, the onboard
`step_experiment` as another, over slcan on a pty (python-can's own slcan client) and the
ADXL202 and compass ptys. The onboard MCAP must show the commanded Table VI / Fig. 10 steps and
the accelerations they caused; the emulator's MCAP the setpoint frames it received."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
from itertools import pairwise
from pathlib import Path
from typing import Any

import pytest
from mcap.reader import make_reader

from hilbridge.log.reader import open_log
from tests.integration.bridge_process import REPO, running_bridge

# Real-time runs with onboard software whose results (identified drag, frame counts, every
# frame counted on both sides) suffer when two such runs share the machine: each bridge pins
# its loop to the last processor. Under `pytest -n auto --dist loadgroup` they run one at a
# time, on one worker, beside the rest of the suite, with the product's hybrid wait.
pytestmark = [pytest.mark.xdist_group("realtime_hil"), pytest.mark.usefixtures("product_wait")]

SET1 = (5.61, 12.24, 18.86)
HOLD, STOP, LEAD_IN = 1.5, 3.0, 1.0
WINDOW = 0.5  # s after each step over which the mean acceleration is taken


def read_onboard(path: Path) -> tuple[dict[str, list[dict[str, Any]]], dict[str, dict[str, str]]]:
    topics: dict[str, list[dict[str, Any]]] = {}
    with path.open("rb") as f:
        reader = make_reader(f)
        for _schema, channel, message in reader.iter_messages(log_time_order=True):
            topics.setdefault(channel.topic, []).append(json.loads(message.data))
        f.seek(0)
        metadata = {m.name: dict(m.metadata) for m in make_reader(f).iter_metadata()}
    return topics, metadata


def mean(xs: list[float]) -> float:
    assert xs
    return sum(xs) / len(xs)


@pytest.fixture
def bridge(tmp_path: Path):  # type: ignore[no-untyped-def]
    with running_bridge(tmp_path, duration_s=60.0) as b:
        yield b


def test_step_experiment_set1_through_slcan_and_the_adxl202_pty(bridge, tmp_path) -> None:  # type: ignore[no-untyped-def]
    onboard = tmp_path / "onboard.mcap"
    cmd = [sys.executable, "-m", "firmware_stubs.step_experiment",
           "--endpoints", str(tmp_path / "endpoints.json"), "--set", "1",
           "--hold", str(HOLD), "--stop", str(STOP), "--lead-in", str(LEAD_IN),
           "--out", str(onboard)]  # fmt: skip
    proc = subprocess.run(
        cmd, cwd=tmp_path, env={**os.environ, "PYTHONPATH": str(REPO)},
        capture_output=True, text=True, timeout=60,
    )  # fmt: skip
    assert proc.returncode == 0, proc.stderr + proc.stdout
    assert "step 9/9 stop" in proc.stdout and "done" in proc.stdout
    endpoints = (tmp_path / "endpoints.json").read_bytes()  # the run removes it when it ends
    assert bridge.stop(signal.SIGINT) == 0

    topics, metadata = read_onboard(onboard)
    assert metadata["onboard"]["set"] == "set1" and float(metadata["onboard"]["hold_s"]) == HOLD
    stats = metadata["onboard_stats"]
    assert int(stats["adxl_bad_checksum"]) == 0 and int(stats["adxl_bad_lines"]) == 0
    assert int(stats["compass_bad_checksum"]) == 0

    # the command series: Fig. 10's steps (rest, +levels, stop, −levels, stop, end)
    commands = topics["/onboard/command"]
    forces = [c["surge_force_n"] for c in commands]
    assert forces == [0.0, *SET1, 0.0, *(-f for f in SET1), 0.0, 0.0]
    assert all(c["thrust_n"] == [c["surge_force_n"] / 2] * 2 for c in commands)

    accel = topics["/onboard/accel"]
    duration = LEAD_IN + 2 * (3 * HOLD + STOP)
    assert len(accel) > 0.5 * duration * 1000  # one record per 1 ms T2 period, most of them
    assert all(b["t"] >= a["t"] for a, b in pairwise(accel))
    rest = [a["accel_x"] for a in accel if a["t"] < LEAD_IN]
    assert abs(mean(rest)) < 0.03, mean(rest)  # calibrated: ~0 at rest

    # the decoded acceleration follows the commanded steps: a force increase pushes forward,
    # a decrease (stop after forward, each reverse step) backward, the last stop forward again
    report = []
    for prev, c in pairwise(commands[:-1]):
        change = c["surge_force_n"] - prev["surge_force_n"]
        w = [a for a in accel if c["t"] <= a["t"] < c["t"] + WINDOW]
        raw, filt = mean([a["accel_x"] for a in w]), mean([a["accel_x_filtered"] for a in w])
        report.append((c["step"], round(change, 2), round(raw, 4), round(filt, 4)))
        assert raw * change > 0 and abs(raw) > 0.05, report
        assert filt * change > 0 and abs(filt) > 0.05, report
    print(*report, sep="\n")

    compass = topics["/onboard/compass"]
    assert compass and all(0.0 <= m["heading_deg"] < 360.0 for m in compass)

    # the emulator received every setpoint the driver sent, decoded without error
    log = open_log(bridge.mcap)
    rx = [m.data for m in log.iter_messages(["/bus/can/rx"])]
    assert rx and not [r for r in rx if r["error"]]
    arm = [r["signals"]["Command"] for r in rx if r["name"] == "THRUSTER_ARM"]
    assert arm[0] == 1 and arm[-1] == 0
    for n in (1, 2):
        sp = [r["signals"] for r in rx if r["name"] == f"THRUSTER_{n}_SETPOINT"]
        assert len(sp) > 10 * duration  # fed at 20 Hz: ≥ 10 Hz on average
        assert {s["Counter"] for s in sp} == set(range(16))
        thrusts = {round(s["Thrust"], 2) for s in sp}
        for f in SET1:
            assert any(abs(t - f / 2) < 0.006 for t in thrusts), (f, thrusts)
            assert any(abs(t + f / 2) < 0.006 for t in thrusts), (f, thrusts)
    # a frame whose write timed out may still have gone out (pyserial checks its deadline after
    # the write): the emulator received every frame sent, and at most those
    sent, unsure = int(stats["can_sent"]), int(stats["can_send_errors"])
    assert sent <= len(rx) <= sent + unsure, (len(rx), sent, unsure)
    assert unsure <= 0.05 * sent, (unsure, sent)

    # the onboard log stores the endpoints it ran against (an attachment)
    with onboard.open("rb") as f:
        attached = {a.name: a for a in make_reader(f).iter_attachments()}
    a = attached[f"endpoints:{(tmp_path / 'endpoints.json').resolve()}"]
    assert a.media_type == "application/json" and a.data == endpoints

    # identify and timing decide from the logs: the onboard source (the onboard log has no
    # truth), and the CAN status streams judged while the driver had the channel open
    ident = subprocess.run(
        [sys.executable, "-m", "hilbridge.cli", "identify", str(onboard)],
        cwd=tmp_path, env={**os.environ, "PYTHONPATH": str(REPO)},
        capture_output=True, text=True, timeout=120,
    )  # fmt: skip
    assert ident.returncode == 0, ident.stderr + ident.stdout
    assert ident.stdout.startswith("source: onboard (/onboard/accel")
    assert "identified from onboard acceleration" in ident.stdout
    truth = subprocess.run(
        [sys.executable, "-m", "hilbridge.cli", "identify", str(onboard), "--source", "truth"],
        cwd=tmp_path, env={**os.environ, "PYTHONPATH": str(REPO)},
        capture_output=True, text=True, timeout=120,
    )  # fmt: skip
    assert truth.returncode == 1
    assert "0 messages, need at least 3 (the log has onboard: --source onboard)" in truth.stderr
    from hilbridge.timing import evaluate

    streams = {r.spec.title: r for r in evaluate(bridge.mcap, "default").streams}
    for title in ("THRUSTER_1_STATUS 10 Hz", "CONTROLLER_STATUS 10 Hz"):
        assert [c.verdict for c in streams[title].checks] == ["PASS"], streams[title]
        assert streams[title].stats.count >= 9 * duration  # 10 Hz while the driver ran


def test_step_experiment_errors_are_clear(tmp_path: Path) -> None:
    env = {**os.environ, "PYTHONPATH": str(REPO)}
    run = [sys.executable, "-m", "firmware_stubs.step_experiment", "--endpoints"]
    p = subprocess.run(
        [*run, str(tmp_path / "none.json")], env=env, capture_output=True, text=True, timeout=30
    )
    assert p.returncode == 2 and "cannot read endpoints file" in p.stderr
    (tmp_path / "ep.json").write_text(json.dumps({"devices": {}}))
    p = subprocess.run(
        [*run, str(tmp_path / "ep.json")], env=env, capture_output=True, text=True, timeout=30
    )
    assert p.returncode == 2 and "no device 'thrusters'" in p.stderr
    p = subprocess.run(
        [*run, str(tmp_path / "ep.json"), "--set", "3"],
        env=env, capture_output=True, text=True, timeout=30,
    )  # fmt: skip
    assert p.returncode == 2 and "invalid choice" in p.stderr
