"""The stereo camera in `hilbridge run`, end to end, in real time: the shipped vehicle flies
the shipped `tank_stereo` mission in the DSTO tank (close on the north wall 1.4 m down, stop,
turn ~30° to starboard); meanwhile `cv2.VideoCapture` reads the streams and the onboard stereo
reader (a process of its own, OpenCV only) measures the wall beside the sonar. Everything is
checked in model time against the run's own log (the truth at each frame's time), never
against the wall clock; the run is slowed, not failed, by a busy machine.
"""

from __future__ import annotations

import json
import math
import subprocess
import sys
import time
import urllib.request
from dataclasses import dataclass
from itertools import pairwise
from pathlib import Path
from typing import Any

import cv2
import numpy as np
import pytest
from mcap.reader import make_reader
from numpy.typing import NDArray
from scipy.spatial.transform import Rotation

from hilbridge.log.reader import open_log
from tests.conftest import VEHICLE_TOML
from tests.integration.bridge_process import REPO, cli, fast_run, start_bridge
from tests.protobuf_schema import decoder

# Real-time runs with onboard software whose results (identified drag, frame counts, every
# frame counted on both sides) suffer when two such runs share the machine: each bridge pins
# its loop to the last processor. Under `pytest -n auto --dist loadgroup` they run one at a
# time, on one worker, beside the rest of the suite, with the product's hybrid wait.
pytestmark = [pytest.mark.xdist_group("realtime_hil"), pytest.mark.usefixtures("product_wait")]

PERIOD_NS = 100_000_000
#: the shipped camera's optical centres (midpoint) and the sonar's head, in body axes (m)
CAMERA_M = np.array([0.45, 0.0, 0.05])
#: the tank's north end wall (profiles/environments/dsto_tank.toml: 6 m north of the origin)
NORTH_WALL_M = 6.0
#: the mission: at rest facing the wall from ~6 s (the sonar looks ahead at 6.7 s), turning
#: 10-12 s, at rest again by 16 s (a loop catching up after a stall can cover seconds of model
#: time fast: the run goes on well past the turn)
TURN_S = (9.8, 12.6)
DURATION_S = 16.0
#: frame deadlines in the run: 0, 0.1, …, 16.0 s
FRAMES_DUE = 161


@dataclass
class CameraRun:
    stdout: str
    endpoints: dict[str, Any]
    mcap: Path
    eyes: dict[str, tuple[int, int]]
    turn: list[NDArray[np.uint8]]
    rows: list[dict[str, Any]]


def _model_time_s(snapshot_url: str) -> float:
    """The model time of the camera's latest frame (HEAD of a snapshot: its headers only)."""
    req = urllib.request.Request(snapshot_url, method="HEAD")
    with urllib.request.urlopen(req, timeout=30) as resp:
        return int(resp.headers["X-Model-Time-Ns"]) / 1e9


def _model_time_or_end(snapshot_url: str) -> float:
    try:
        return _model_time_s(snapshot_url)
    except OSError:  # the run has ended (the server is gone)
        return math.inf


@pytest.fixture(scope="module")
def camera_run(tmp_path_factory: pytest.TempPathFactory) -> CameraRun:
    tmp = tmp_path_factory.mktemp("camera_run")
    vehicle = tmp / "vehicle.toml"  # the shipped vehicle, logging every frame
    text = VEHICLE_TOML.read_text()
    assert text.count("log_rate_hz = 2.0") == 1
    vehicle.write_text(text.replace("log_rate_hz = 2.0", "log_rate_hz = 10.0"))
    bridge = start_bridge(
        tmp,
        duration_s=DURATION_S,
        extra_args=("--vehicle", str(vehicle), "--environment", "dsto_tank",
                    "--mission", "tank_stereo"),
        camera=True,
    )  # fmt: skip
    reader = None
    try:
        cam = bridge.device("camera")
        reader = subprocess.Popen(
            [sys.executable, "-m", "firmware_stubs.stereo_reader", "--endpoints",
             str(tmp / "endpoints.json"), "--source", "eyes", "--sonar", "--duration", "120"],
            cwd=REPO,
            stdout=subprocess.PIPE,
            stderr=subprocess.PIPE,
            text=True,
        )  # fmt: skip
        eyes = {}
        for eye in ("left", "right"):
            cap = cv2.VideoCapture(cam["streams"][eye])
            ok, image = cap.read()
            cap.release()
            assert ok, eye
            eyes[eye] = image.shape[:2]
        snapshot = cam["snapshots"]["left"]
        deadline = time.monotonic() + 120
        while _model_time_s(snapshot) < TURN_S[0]:
            assert time.monotonic() < deadline, "the run did not reach the turn"
            time.sleep(0.1)
        cap = cv2.VideoCapture(cam["streams"]["pair"])
        turn: list[NDArray[np.uint8]] = []
        while len(turn) % 5 or _model_time_or_end(snapshot) < TURN_S[1]:
            assert time.monotonic() < deadline, f"{len(turn)} frames of the turn"
            ok, image = cap.read()
            if not ok:  # the run has ended
                break
            turn.append(cv2.cvtColor(image, cv2.COLOR_BGR2GRAY))
        cap.release()
        assert bridge.proc.wait(120) == 0, bridge.proc.stderr.read().decode()  # type: ignore[union-attr]
        out, err = reader.communicate(timeout=60)  # its streams end with the run
        assert reader.returncode == 0, err
        stdout = bridge.proc.stdout.read().decode()  # type: ignore[union-attr]
    finally:
        if reader is not None and reader.poll() is None:
            reader.kill()
            reader.wait(10)
        bridge.close()
    rows = [json.loads(line) for line in out.splitlines()]
    return CameraRun(stdout, bridge.endpoints, bridge.mcap, eyes, turn, rows)


def test_the_run_lists_the_camera_in_its_table_and_endpoints(camera_run: CameraRun) -> None:
    cam = camera_run.endpoints["devices"]["camera"]
    assert cam["kind"] == "camera" and cam["host"] == "127.0.0.1" and cam["loopback_only"]
    base = f"http://127.0.0.1:{cam['port']}"
    assert cam["streams"] == {k: f"{base}/{k}.mjpg" for k in ("left", "right", "pair")}
    assert cam["calibration"] == f"{base}/calibration.json"
    assert cam["image_size"] == [320, 240] and cam["rate_hz"] == 10.0
    table = {line.split("  ")[0]: line.split() for line in camera_run.stdout.splitlines()}
    assert f"{base}/pair.mjpg" in table["camera"] and "(loopback" in table["camera"]
    assert f"{base}/calibration.json" in table["camera calibration"]


def test_videocapture_reads_each_stream_and_sees_the_vehicle_turn(camera_run: CameraRun) -> None:
    assert camera_run.eyes == {"left": (240, 320), "right": (240, 320)}
    frames = camera_run.turn
    # 28 frames are served over the turn; a client that a loaded machine slows gets only the
    # newest frame at each read (MJPEG), so fewer: five are enough to see the turn
    assert len(frames) >= 5 and frames[0].shape == (240, 640)
    # the left eye's centre, frame to frame: a yaw to starboard moves the wall to the left;
    # ~30° in all at f = 251 px is ~130 px
    shifts = []
    for a, b in pairwise(frames):
        (dx, _), _ = cv2.phaseCorrelate(*(f[60:180, 80:240].astype(np.float32) for f in (a, b)))
        shifts.append(dx)
    assert sum(shifts) < -60, shifts
    assert np.abs(frames[-1].astype(int) - frames[0].astype(int)).mean() > 10


def _depth_ahead_m(eta: list[float]) -> float:
    """How far the north wall is along the camera's optical axis (the depth of the image's
    centre), from the pose: scipy's zyx Euler angles, not hilbridge's frames."""
    r = Rotation.from_euler("ZYX", [eta[5], eta[4], eta[3]]).as_matrix()
    centre = np.asarray(eta[:3]) + r @ CAMERA_M
    axis = r @ [1.0, 0.0, 0.0]
    return float((NORTH_WALL_M - centre[0]) / axis[0])


def test_the_onboard_reader_measures_the_wall_within_3_percent_beside_the_sonar(
    camera_run: CameraRun,
) -> None:
    truth = {m.log_time_ns: m.data["eta"] for m in open_log(camera_run.mcap).iter_messages(
        ["/truth/state"])}  # fmt: skip
    rows = [r for r in camera_run.rows if r["model_time_s"] >= 3.0]  # 0.9 m down and deeper
    assert len(rows) >= 10, camera_run.rows
    for row in rows:
        t_ns = round(row["model_time_s"] * 1e9)
        assert t_ns == row["seq"] * PERIOD_NS
        expected = _depth_ahead_m(truth[t_ns])
        assert row["distance_ahead_m"] == pytest.approx(expected, rel=0.03), row
    # the sonar looks straight ahead once a revolution (6.7 s): its head is 5 cm behind the
    # camera's optical centres, so square on it reads 5 cm more, at 30° about the same
    beside = [r for r in rows if r["sonar_ahead_m"] is not None]
    assert beside, rows
    for row in beside:
        assert abs(row["sonar_ahead_m"] - row["distance_ahead_m"]) < 0.03 * row[
            "distance_ahead_m"] + 0.05, row  # fmt: skip


def test_frames_are_logged_at_the_nominal_period_in_the_truths_model_time(
    camera_run: CameraRun,
) -> None:
    log = open_log(camera_run.mcap)
    truth_times = {m.log_time_ns for m in log.iter_messages(["/truth/state"])}
    events = [m.data["message"] for m in log.iter_messages(["/events"])]
    times: dict[str, list[int]] = {}
    with open(camera_run.mcap, "rb") as f:
        reader = make_reader(f)
        summary = reader.get_summary()
        assert summary is not None
        decode = {}
        for ch in summary.channels.values():
            if ch.topic.startswith("/sensors/stereo/"):
                s = summary.schemas[ch.schema_id]
                decode[ch.topic] = decoder(s.name, s.data)
        for _, ch, msg in reader.iter_messages(topics=list(decode)):
            stamp = decode[ch.topic](msg.data).timestamp
            assert stamp.seconds * 10**9 + stamp.nanos == msg.log_time, ch.topic
            times.setdefault(ch.topic, []).append(msg.log_time)
    left = times["/sensors/stereo/left"]
    for topic in ("right", "left/calibration", "right/calibration"):
        assert times[f"/sensors/stereo/{topic}"] == left, topic
    # frame k's pose is the truth at k·100 ms: increasing, on the period, lined up with the
    # truth; a frame the worker had no time for is dropped (and counted below), never late
    # (how many are dropped depends on the machine: no figure here)
    assert all(t % PERIOD_NS == 0 for t in left) and left == sorted(set(left))
    assert set(left) <= truth_times and left[0] == 0
    (closed,) = [e for e in events if e.startswith("camera: closed: poses")]
    assert f"offered {FRAMES_DUE}, dropped_busy 0, missed 0" in closed
    (end,) = [e for e in events if e.startswith("camera: ") and "frames made" in e]
    rendered, dropped = (int(x) for x in (end.split()[1], end.split()[4]))
    assert rendered == len(left) and rendered + dropped == FRAMES_DUE, end


def test_no_camera_leaves_it_out(tmp_path: Path) -> None:
    out = tmp_path / "run.mcap"
    r = fast_run(tmp_path, out, 0.5, "--no-camera")
    assert r.returncode == 0, r.stderr
    rows = [line.split("  ")[0] for line in r.stdout.splitlines()]
    assert "thrusters" in rows and not any(row.startswith("camera") for row in rows)
    topics = set(open_log(out).summary().topics)
    assert "/truth/state" in topics and not any(t.startswith("/sensors/stereo") for t in topics)
    assert "--no-camera" in cli("run", "--help").stdout
