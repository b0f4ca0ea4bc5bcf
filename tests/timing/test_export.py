"""`hilbridge export`: CAN frames through python-can's writers, read back with its readers;
every other stream as CSV."""

from __future__ import annotations

import argparse
import csv
import subprocess
import sys
from pathlib import Path

import can
import pytest

import hilbridge.log.bus_schemas as bus
import hilbridge.log.topics as topics
from hilbridge.export import add_export, export_can, export_csv, flatten
from hilbridge.log.reader import open_log
from hilbridge.log.recorder import Recorder
from tests.timing.conftest import MS, add_setpoints, can_frame, copy_log

FORMATS = [".asc", ".blf", ".log", ".csv"]
WITH_DIRECTION = {".asc", ".blf", ".log"}


@pytest.fixture(scope="module")
def can_log(run_log: Path, tmp_path_factory: pytest.TempPathFactory) -> Path:
    """The run log plus setpoints and status frames, an extended frame, a remote frame and a
    frame the controller rejected."""
    setpoints = add_setpoints(run_log, list(range(500 * MS, 1_500 * MS, 50 * MS)))

    def add(rec: Recorder) -> None:
        setpoints(rec)
        rx = rec.channel(topics.CAN_RX_TOPIC, bus.CAN_FRAME_SCHEMA_NAME)
        rec.write(
            rx,
            1_600 * MS,
            can_frame(
                1_600 * MS, 0x1ABCDE01, b"\x01\x02", extended=True, error="malformed: 29-bit"
            ),
        )
        rec.write(
            rx,
            1_700 * MS,
            can_frame(1_700 * MS, 0x280, b"", remote=True, dlc=8, error="malformed: remote"),
        )
        rec.write(rx, 1_800 * MS, can_frame(1_800 * MS, 0x300, b"\x00", error="unknown_id"))

    return copy_log(run_log, tmp_path_factory.mktemp("can") / "can.mcap", add=add)


def _logged(path: Path) -> list[tuple[float, int, bool, bool, bytes, bool]]:
    out = []
    for m in open_log(path).iter_messages([topics.CAN_RX_TOPIC, topics.CAN_TX_TOPIC]):
        d = m.data
        data = b"" if d["remote"] else bytes.fromhex(d["data"])
        out.append(
            (
                m.log_time_ns / 1e9,
                d["id"],
                d["extended"],
                d["remote"],
                data,
                m.topic == topics.CAN_RX_TOPIC,
            )
        )
    return out


@pytest.mark.parametrize("suffix", FORMATS)
def test_can_export_reads_back(can_log: Path, tmp_path: Path, suffix: str) -> None:
    out = tmp_path / f"frames{suffix}"
    n = export_can(can_log, out)
    want = _logged(can_log)
    assert n == len(want) == 20 + 10 + 3
    got = list(can.LogReader(out))
    assert len(got) == len(want)
    for msg, (t, ident, ext, remote, data, rx) in zip(got, want, strict=True):
        assert msg.arbitration_id == ident
        assert msg.is_extended_id == ext
        assert msg.is_remote_frame == remote
        assert bytes(msg.data) == data
        assert msg.timestamp == pytest.approx(t, abs=1e-5)  # model time, s
        if suffix in WITH_DIRECTION:
            assert msg.is_rx == rx


@pytest.mark.parametrize("suffix", [".log", ".asc", ".blf"])
def test_can_player_plays_the_export(can_log: Path, tmp_path: Path, suffix: str) -> None:
    out = tmp_path / f"frames{suffix}"
    export_can(can_log, out)
    done = subprocess.run(
        [
            sys.executable,
            "-m",
            "can.player",
            "-i",
            "virtual",
            "-c",
            "hb_export",
            "--ignore-timestamps",
            str(out),
        ],
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert done.returncode == 0, done.stderr


def test_unknown_can_format(can_log: Path, tmp_path: Path) -> None:
    from hilbridge.errors import ExportError

    with pytest.raises(ExportError, match=r"frames\.txt.*\.asc"):
        export_can(can_log, tmp_path / "frames.txt")


def test_flatten() -> None:
    assert flatten({"a": [1, 2], "b": {"c": True, "d": None}, "e": [{"x": 1}]}) == {
        "a_0": 1,
        "a_1": 2,
        "b.c": 1,
        "b.d": "",
        "e_0.x": 1,
    }


def test_csv_export(can_log: Path, tmp_path: Path) -> None:
    paths = export_csv(can_log, tmp_path / "csv")
    summary = open_log(can_log).summary()
    assert topics.CAN_RX_TOPIC not in paths and topics.CAN_TX_TOPIC not in paths
    # every JSON topic but the CAN frames; the camera's protobuf images have no columns
    binary = {t for t, row in summary.topics.items() if row.message_encoding != "json"}
    assert binary == {topics.stereo_image_topic(e) for e in ("left", "right")} | {
        topics.stereo_calibration_topic(e) for e in ("left", "right")
    }
    assert set(paths) == set(summary.topics) - {topics.CAN_RX_TOPIC, topics.CAN_TX_TOPIC} - binary
    for topic, path in paths.items():
        with open(path, newline="") as f:
            rows = list(csv.reader(f))
        assert rows[0][:2] == ["log_time_ns", "publish_time_ns"]
        assert len(rows) - 1 == summary.topics[topic].message_count
        assert all(len(r) == len(rows[0]) for r in rows)
    with open(paths["/truth/state"], newline="") as f:
        truth = list(csv.DictReader(f))
    assert [f"eta_{i}" for i in range(6)] == [k for k in truth[0] if k.startswith("eta_")]
    assert truth[1]["log_time_ns"] == str(MS) and float(truth[1]["t"]) == 0.001
    with open(paths["/events"], newline="") as f:
        events = list(csv.DictReader(f))
    # the camera's start note also has model time 0 and comes over its own pipe: its place
    # among the t = 0 events is by arrival, so the run's own events are checked
    ours = [e for e in events if e["name"] == "hilbridge"]
    assert "timestamp.sec" in events[0] and ours[0]["message"] == "run: started"
    assert ours[0]["log_time_ns"] == "0"
    assert any(e["name"] == "camera" and e["message"].startswith("camera: serving") for e in events)
    with open(paths["/bus/serial/compass/tx"], newline="") as f:
        compass = list(csv.DictReader(f))
    assert compass[0]["text"].startswith("$C") and int(compass[0]["wire_end_ns"]) > 0


def test_export_cli(can_log: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    parser = argparse.ArgumentParser()
    add_export(parser.add_subparsers())

    def run(*argv: str) -> int:
        args = parser.parse_args(["export", *argv])
        return int(args.func(args))

    assert run(str(can_log), "--can", str(tmp_path / "f.asc"), "--csv", str(tmp_path / "c")) == 0
    out = capsys.readouterr().out
    assert "wrote 33 CAN frames" in out and "CSV files" in out
    assert run(str(can_log)) == 2
    assert run(str(can_log), "--can", str(tmp_path / "f.xyz")) == 2
    assert run(str(tmp_path / "missing.mcap"), "--can", str(tmp_path / "g.log")) == 2
    assert not (tmp_path / "g.log").exists()
