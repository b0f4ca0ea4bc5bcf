"""The paper's experiment through the whole HIL path: the emulator in real time, the onboard
stub stepping Table VI's thrust over slcan and reading the ADXL202 counter board on its pty,
sensor noise on; the drag identified from what the onboard side measured (eq. 6, Table V).

Where the test may (root), the emulator and the stub run under SCHED_FIFO (as the onboard
identification test does), so that a loaded machine does not stretch the vehicle's time or
starve the ADXL202 reader; nothing here asserts on timing."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

from hilbridge.analysis.identify import identify_logs
from tests.integration.bridge_process import REPO, real_time_allowed, start_bridge

# Real-time runs with onboard software whose results (identified drag, frame counts, every
# frame counted on both sides) suffer when two such runs share the machine: each bridge pins
# its loop to the last processor. Under `pytest -n auto --dist loadgroup` they run one at a
# time, on one worker, beside the rest of the suite, with the product's hybrid wait.
pytestmark = [pytest.mark.xdist_group("realtime_hil"), pytest.mark.usefixtures("product_wait")]

K_L, K_Q = 18.99, 72.94  # the profile's (Table V's average)


def off_the_loop() -> None:
    """The onboard side on the processors the emulator does not spin on (as README advises)."""
    cpus = sorted(os.sched_getaffinity(0))
    if len(cpus) > 1:
        os.sched_setaffinity(0, cpus[:-1])


def test_both_sets_identify_the_profile_drag_within_5_percent(tmp_path: Path) -> None:
    rt = real_time_allowed()
    bridge = start_bridge(
        tmp_path, duration_s=200.0, extra_args=["--rt-priority", "20"] if rt else []
    )
    env = {**os.environ, "PYTHONPATH": str(REPO)}
    ep = tmp_path / "endpoints.json"
    logs = []
    try:
        for n in (1, 2):
            out = tmp_path / f"onboard_set{n}.mcap"
            proc = subprocess.run(
                [
                    *(["chrt", "-f", "10"] if rt else []),
                    sys.executable,
                    "-m",
                    "firmware_stubs.step_experiment",
                    "--endpoints",
                    str(ep),
                    "--set",
                    str(n),
                    "--out",
                    str(out),
                ],
                env=env,
                capture_output=True,
                text=True,
                timeout=150,
                preexec_fn=off_the_loop,
            )
            assert proc.returncode == 0, proc.stdout + proc.stderr
            stats = json.loads(proc.stdout.strip().splitlines()[-1].split("done ", 1)[1])
            assert stats["adxl_bad_checksum"] == 0 and stats["adxl_lost_records"] < 10
            logs.append(out)
    finally:
        # generous: on a loaded machine the recorder, left the other core, may still be
        # catching up with 90 s of the ADXL202's 1 kHz records when the run stops
        bridge.stop(timeout_s=180)
        bridge.close()
    result = identify_logs(logs, "onboard")
    for row, levels in zip(result.sets, ((5.61, 12.24, 18.86), (5.61, 18.86, 31.43)), strict=True):
        assert row.thrust_levels == levels
        assert row.k_L == pytest.approx(K_L, rel=0.05), row
        assert row.k_Q == pytest.approx(K_Q, rel=0.05), row
        assert 0.0 < row.mse < 5.0  # N², reported (the paper's were 8.24 and 10.14)
