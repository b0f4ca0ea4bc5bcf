"""The onboard log's thrust commands as identification reads them: each thruster from its own
frame's time (``sent_s``), written by the excitation runner's own log writer to a real MCAP."""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

import numpy as np
import pytest

from firmware_stubs.excite_runner import RUNNER_SCHEMAS, _log_command
from firmware_stubs.step_experiment import OnboardLog
from hilbridge.errors import AnalysisError
from hilbridge.identification.simulate import Commands
from hilbridge.identification.trial import read_trial
from hilbridge.model.vehicle import load_vehicle

ORDER = ["HT1", "HT2", "VT1", "VT2", "VT3", "VT4"]
NUMBERS = {name: k + 1 for k, name in enumerate(ORDER)}
AT_REST = {"heading_deg": 10.0, "pitch_deg": 0.0, "roll_deg": 0.0, "valid": True}


def _commands(path: Path, write: Callable[[OnboardLog], None]) -> Commands:
    """An onboard log with a compass at rest (10 Hz, what read_trial needs besides commands)
    and what ``write`` adds, read back as identification reads it."""
    with path.open("wb") as f:
        log = OnboardLog(f, 100.0, RUNNER_SCHEMAS)
        for k in range(20):
            log.write("/onboard/compass", 100.0 + 0.1 * k, AT_REST)
        write(log)
        log.finish()
    return read_trial(path, "onboard", load_vehicle("adelaide_auv")).commands


def test_each_thruster_steps_at_its_own_frame_time(tmp_path: Path) -> None:
    # a zero command at 100.1 s (all frames together), then one whose six frames a loaded
    # machine spread over 5 ms from 100.5 s: VT3 and VT4 (pitch) went last
    spread = {n: 100.5 + 0.001 * (n - 1) for n in range(1, 7)}

    def write(log: OnboardLog) -> None:
        zero = {"segment": 0, "label": "rest", "thrust_n": [0.0] * 6}
        _log_command(log, dict.fromkeys(range(1, 7), 100.1), NUMBERS, ORDER, zero)
        pitch = {"segment": 1, "label": "pitch", "thrust_n": [1.0, 1.0, 0.0, 0.0, 2.0, -2.0]}
        _log_command(log, spread, NUMBERS, ORDER, pitch)

    cmds = _commands(tmp_path / "onboard.mcap", write)
    index = {n: load_vehicle("adelaide_auv").thrusters.index(n) for n in ORDER}
    # the first command at its one time; then one row per frame, each adding its thruster
    assert cmds.t[0] == pytest.approx(0.1)
    assert np.allclose(cmds.t[1:], [0.5, 0.501, 0.502, 0.503, 0.504, 0.505], atol=1e-9)
    assert cmds.thrust[1][index["HT1"]] == 1.0 and cmds.thrust[1][index["HT2"]] == 0.0
    before_vt4, last = cmds.thrust[-2], cmds.thrust[-1]
    assert before_vt4[index["VT3"]] == 2.0 and before_vt4[index["VT4"]] == 0.0
    assert last[index["VT3"]] == 2.0 and last[index["VT4"]] == -2.0 and last[index["HT1"]] == 1.0


def test_a_log_without_frame_times_steps_every_thruster_at_t(tmp_path: Path) -> None:
    """An onboard log written before ``sent_s`` existed: each command at its message time."""
    record = {
        "segment": 0,
        "label": "a",
        "thruster_names": ORDER,
        "thrust_n": [1.0, 1.0] + [0.0] * 4,
    }
    cmds = _commands(
        tmp_path / "old.mcap", lambda log: log.write("/onboard/command", 100.5, record)
    )
    assert list(cmds.t) == [pytest.approx(0.5)]
    assert np.count_nonzero(cmds.thrust[0]) == 2


def test_frame_times_that_do_not_match_the_thrusters_are_refused(tmp_path: Path) -> None:
    record = {"segment": 0, "label": "a", "thruster_names": ORDER, "thrust_n": [0.0] * 6,
              "sent_s": [0.5, 0.5]}  # fmt: skip
    with pytest.raises(AnalysisError, match=r"bad\.mcap: /onboard/command.*sent_s has 2 times"):
        _commands(tmp_path / "bad.mcap", lambda log: log.write("/onboard/command", 100.5, record))
