"""--rt-priority with --wait spin: the kernel's real-time throttling stops a SCHED_FIFO loop
that never sleeps (a 50 ms gap a second by default); the run says so at start."""

from __future__ import annotations

from pathlib import Path

from hilbridge.runtime.affinity import rt_throttle_warning


def _proc(tmp_path: Path, runtime: str, period: str = "1000000") -> Path:
    (tmp_path / "sched_rt_runtime_us").write_text(runtime + "\n")
    (tmp_path / "sched_rt_period_us").write_text(period + "\n")
    return tmp_path


def test_a_spinning_fifo_loop_under_throttling_is_warned_of(tmp_path: Path) -> None:
    note = rt_throttle_warning(50, "spin", _proc(tmp_path, "950000"))
    assert "--rt-priority 50 with --wait spin" in note
    assert "50 ms of every 1 s" in note and "sched_rt_runtime_us = 950000" in note
    assert "--wait hybrid" in note and "kernel.sched_rt_runtime_us=-1" in note
    longer = _proc(tmp_path, "1800000", "2000000")
    assert "200 ms of every 2 s" in rt_throttle_warning(1, "spin", longer)


def test_no_warning_when_the_loop_sleeps_or_nothing_throttles(tmp_path: Path) -> None:
    proc = _proc(tmp_path, "950000")
    assert rt_throttle_warning(50, "hybrid", proc) == ""
    assert rt_throttle_warning(50, "sleep", proc) == ""
    assert rt_throttle_warning(0, "spin", proc) == ""
    assert rt_throttle_warning(50, "spin", _proc(tmp_path, "-1")) == ""  # throttling off
    assert rt_throttle_warning(50, "spin", tmp_path / "absent") == ""  # not Linux's /proc
