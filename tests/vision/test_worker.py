"""The camera worker across processes: real HTTP on 127.0.0.1, real cv2.VideoCapture, the
worker's frames in a real MCAP through the recorder's side input, scripted pose sequences
driven as a 1 kHz emulator would hand them over."""

from __future__ import annotations

import itertools
import json
import math
import os
import signal
import socket
import time
import urllib.error
import urllib.request
from dataclasses import replace
from pathlib import Path

import cv2
import numpy as np
import pytest
from mcap.reader import make_reader

from firmware_stubs.stereo_reader import eye_pairs, multipart_parts
from hilbridge.errors import CameraError
from hilbridge.log.sink import RecorderLink
from hilbridge.model.boundaries import Boundaries
from hilbridge.profiles import load_vehicle_profile
from hilbridge.vision.camera import StereoRig
from hilbridge.vision.mjpeg import Frame, FrameHub, MjpegServer
from hilbridge.vision.process import StereoCamera
from hilbridge.vision.spec import CameraSpec
from tests.vision.helpers import Eta, driven_camera, tank, truth

PERIOD_NS = 100_000_000
SHIPPED = load_vehicle_profile("adelaide_auv").sensors.stereo_camera
assert SHIPPED is not None


def _spec(seed: int = 1, **changes: object) -> CameraSpec:
    env = tank()
    return CameraSpec(replace(SHIPPED, **changes), Boundaries.of(env), env.optics, seed)


def _turning(rate_rad_s: float) -> object:
    """Mid-tank at 3 m, facing north, turning to starboard at ``rate_rad_s``."""

    def pose(t_ns: int) -> Eta:
        return (2.0, 0.0, 3.0, 0.0, 0.0, -0.6 + rate_rad_s * t_ns / 1e9)

    return pose


def _get(url: str) -> tuple[int, dict[str, str], bytes]:
    try:
        with urllib.request.urlopen(url, timeout=10) as resp:
            return resp.status, dict(resp.headers), resp.read()
    except urllib.error.HTTPError as exc:
        return exc.code, dict(exc.headers), exc.read()


def test_the_worker_serves_calibration_snapshots_and_an_index_on_loopback() -> None:
    with driven_camera(_spec(), lambda t: (2.0, 0.0, 3.0, 0.0, 0.0, 0.0)) as cam:
        ep = cam.endpoint()
        assert ep["kind"] == "camera" and ep["host"] == "127.0.0.1" and ep["loopback_only"]
        status, headers, body = _get(ep["calibration"])
        assert status == 200 and headers["Content-Type"] == "application/json"
        assert json.loads(body) == json.loads(json.dumps(StereoRig(SHIPPED).calibration()))
        for kind, width in (("left", 320), ("right", 320), ("pair", 640)):
            status, headers, body = _get(ep["snapshots"][kind])
            assert status == 200 and headers["Content-Type"] == "image/jpeg"
            image = cv2.imdecode(np.frombuffer(body, np.uint8), cv2.IMREAD_UNCHANGED)
            assert image.shape == (240, width)  # mono JPEG
            seq = int(headers["X-Frame-Sequence"])
            assert int(headers["X-Model-Time-Ns"]) == seq * PERIOD_NS
        status, _, body = _get(ep["index"])
        assert status == 200 and b'src="/pair.mjpg"' in body
        assert _get(ep["index"] + "nothing")[0] == 404
        # the listening socket is bound to 127.0.0.1 only (Linux: /proc/net/tcp, LISTEN = 0A)
        listening = [
            line.split()[1]
            for line in Path("/proc/net/tcp").read_text().splitlines()[1:]
            if line.split()[1].endswith(f":{ep['port']:04X}") and line.split()[3] == "0A"
        ]
        assert listening == [f"0100007F:{ep['port']:04X}"]


def test_a_camera_nobody_watches_renders_only_what_is_asked_and_the_same_pixels() -> None:
    """No client and no log: frames are published deferred, none rendered; a snapshot then
    renders its frame, the very JPEG an eager render of that pose and sequence gives."""
    from tests.vision.helpers import renderer

    pose = _turning(0.2)
    with driven_camera(_spec(seed=4), pose) as cam:
        deadline = time.monotonic() + 60
        while cam.counters().get("frames", 0) < 10:
            assert time.monotonic() < deadline, cam.counters()
            time.sleep(0.05)
        c = cam.counters()
        assert c["frames"] >= 10 and c["rendered"] == 0 and c["errors"] == 0, c
        status, headers, body = _get(cam.endpoint()["snapshots"]["left"])
        assert status == 200
        seq, t_ns = int(headers["X-Frame-Sequence"]), int(headers["X-Model-Time-Ns"])
        deadline = time.monotonic() + 10
        while cam.counters()["rendered"] < 1:  # the status line after the snapshot
            assert time.monotonic() < deadline, cam.counters()
            time.sleep(0.05)
        rendered = cam.counters()["rendered"]
    assert 1 <= rendered <= 2  # the snapshot's frame (and one more if it raced a new frame)
    left, right = renderer(SHIPPED, seed=4).render_pair(pose(t_ns), seq)
    assert body == Frame(seq, t_ns, left, right, SHIPPED.jpeg_quality).jpeg("left")


def test_videocapture_reads_every_stream_and_sees_the_vehicle_turn() -> None:
    """cv2.VideoCapture opens the side-by-side and both eyes' streams; over several seconds
    the image moves left frame after frame as the vehicle yaws to starboard."""
    with driven_camera(_spec(), _turning(0.25)) as cam:
        streams = cam.endpoint()["streams"]
        for kind in ("left", "right"):
            cap = cv2.VideoCapture(streams[kind])
            ok, image = cap.read()
            cap.release()
            assert ok and image.shape[:2] == (240, 320), kind
        cap = cv2.VideoCapture(streams["pair"])
        assert cap.isOpened()
        frames = []
        deadline = time.monotonic() + 60
        while len(frames) < 30:
            assert time.monotonic() < deadline, f"only {len(frames)} frames in 60 s"
            ok, image = cap.read()
            assert ok
            frames.append(cv2.cvtColor(image, cv2.COLOR_BGR2GRAY))
        cap.release()
    assert frames[0].shape == (240, 640)
    shifts = []
    for a, b in itertools.pairwise(frames):
        left_a, left_b = (f[60:180, 80:240].astype(np.float32) for f in (a, b))
        (dx, _), _ = cv2.phaseCorrelate(left_a, left_b)
        shifts.append(dx)
    # yaw to starboard: the scene moves to the image's left, ~f·ω/10 = 6 px per frame
    assert np.mean(np.array(shifts) < -1.0) > 0.8, shifts
    assert np.abs(frames[-1].astype(int) - frames[0].astype(int)).mean() > 10


def test_part_headers_carry_the_frame_and_both_eyes_match() -> None:
    with driven_camera(_spec(), _turning(0.1)) as cam:
        streams = cam.endpoint()["streams"]
        parts = multipart_parts(streams["left"])
        seqs, times = [], []
        for part in parts:
            assert part.headers["content-type"] == "image/jpeg"
            assert len(part.body) == int(part.headers["content-length"])
            seqs.append(int(part.headers["x-frame-sequence"]))
            times.append(int(part.headers["x-model-time-ns"]))
            if len(seqs) == 20:
                break
        parts.close()
        pairs = eye_pairs(streams["left"], streams["right"])
        matched = [next(pairs) for _ in range(10)]
        pairs.close()
    assert seqs == sorted(set(seqs))  # each frame once, in order (a slow reader may skip)
    assert times == [s * PERIOD_NS for s in seqs]  # model time at the nominal period
    for pair in matched:
        assert pair.seq is not None and pair.t_ns == pair.seq * PERIOD_NS
        assert pair.left.shape == pair.right.shape == (240, 320)


def _pb_fields(data: bytes) -> dict[int, list[object]]:
    """A protobuf message's fields (wire types 0, 1, 2, 5): enough to read foxglove's
    CompressedImage and CameraCalibration without generated code."""
    out: dict[int, list[object]] = {}
    i = 0

    def varint() -> int:
        nonlocal i
        shift = value = 0
        while True:
            b = data[i]
            i += 1
            value |= (b & 0x7F) << shift
            shift += 7
            if b < 0x80:
                return value

    while i < len(data):
        key = varint()
        field, wire = key >> 3, key & 7
        if wire == 0:
            out.setdefault(field, []).append(varint())
        elif wire == 1:
            out.setdefault(field, []).append(np.frombuffer(data[i : i + 8], "<f8")[0])
            i += 8
        elif wire == 2:
            n = varint()
            out.setdefault(field, []).append(data[i : i + n])
            i += n
        elif wire == 5:
            out.setdefault(field, []).append(int(np.frombuffer(data[i : i + 4], "<u4")[0]))
            i += 4
        else:  # pragma: no cover
            raise ValueError(f"wire type {wire}")
    return out


def _stamp(raw: bytes) -> int:
    f = _pb_fields(raw)
    return int(f.get(1, [0])[0]) * 1_000_000_000 + int(f.get(2, [0])[0])


def _logged_run(
    tmp_path: Path, name: str, seed: int, clock_speed: float, model_s: float = 3.0
) -> Path:
    """A run of ``model_s`` of model time at ``clock_speed``, every rendered frame logged."""
    path = tmp_path / f"{name}.mcap"
    link = RecorderLink(path, side_inputs=("camera",))
    link.wait_started()
    spec = _spec(seed, log_rate_hz=10.0)
    fd = link.side_input_fd("camera")
    try:
        with driven_camera(spec, _turning(0.3), clock_speed=clock_speed, log_fd=fd) as cam:
            link.release_side_input("camera")
            deadline = time.monotonic() + 120
            while cam.counters().get("last_t_ns", 0) < model_s * 1e9:
                assert time.monotonic() < deadline, cam.counters()
                time.sleep(0.05)
        counters = cam.counters()  # its last, once closed
    finally:
        link.close()
    # every pose offered was rendered or dropped as not ready in time; every frame logged
    assert counters["dropped_busy"] == 0 and counters["errors"] == 0
    assert counters["offered"] == counters["frames"] + counters["dropped_stale"]
    assert counters["logged_frames"] == counters["frames"]
    assert counters["log_dropped"] == 0 and counters["log_failed"] == ""
    return path


def _images(path: Path) -> dict[str, dict[int, tuple[int, bytes]]]:
    """topic → {log time: (publish time, message)} of the camera's topics."""
    out: dict[str, dict[int, tuple[int, bytes]]] = {}
    with open(path, "rb") as f:
        for schema, channel, msg in make_reader(f).iter_messages():
            if channel.topic.startswith("/sensors/stereo/"):
                assert (schema.name, schema.encoding, channel.message_encoding) in {
                    ("foxglove.CompressedImage", "protobuf", "protobuf"),
                    ("foxglove.CameraCalibration", "protobuf", "protobuf"),
                }
                out.setdefault(channel.topic, {})[msg.log_time] = (msg.publish_time, msg.data)
    return out


def test_the_worker_logs_both_cameras_in_model_time(tmp_path: Path) -> None:
    path = _logged_run(tmp_path, "run", seed=3, clock_speed=1.0)
    got = _images(path)
    assert set(got) == {
        "/sensors/stereo/left",
        "/sensors/stereo/right",
        "/sensors/stereo/left/calibration",
        "/sensors/stereo/right/calibration",
    }
    left = got["/sensors/stereo/left"]
    times = sorted(left)
    assert len(times) >= 10
    assert all(t % PERIOD_NS == 0 for t in times)  # frame k at k·100 ms of model time
    assert set(got["/sensors/stereo/right"]) == set(times)
    for t in times[:5]:
        image = _pb_fields(left[t][1])
        assert _stamp(image[1][0]) == t  # timestamp = log time = model time
        assert image[3] == [b"jpeg"] and image[4] == [b"stereo_left"]
        pixels = cv2.imdecode(np.frombuffer(image[2][0], np.uint8), cv2.IMREAD_UNCHANGED)
        assert pixels.shape == (240, 320)
        # CameraCalibration: timestamp 1, width 2, height 3, distortion_model 4, D 5, K 6,
        # R 7, P 8 (packed doubles), frame_id 9
        cal = _pb_fields(got["/sensors/stereo/right/calibration"][t][1])
        assert _stamp(cal[1][0]) == t and cal[9] == [b"stereo_right"]
        assert (cal[2], cal[3], cal[4]) == ([320], [240], [b"plumb_bob"])
        p = np.frombuffer(cal[8][0], "<f8")  # type: ignore[arg-type]
        k = StereoRig(SHIPPED).intrinsics
        np.testing.assert_allclose(p, [k.fx, 0, k.cx, -k.fx * 0.12, 0, k.fy, k.cy, 0, 0, 0, 1, 0])
    # the run's /events has the camera's start and end notes
    with open(path, "rb") as f:
        notes = [
            json.loads(m.data)["message"]
            for _, c, m in make_reader(f).iter_messages(topics=["/events"])
        ]
    assert any(n.startswith("camera: serving http://127.0.0.1:") for n in notes)
    assert any("frames made" in n for n in notes)


def test_the_same_seed_gives_the_same_frames_in_fast_clock_runs(tmp_path: Path) -> None:
    """At 5× real time the worker drops many poses, and not the same ones in each run; every
    frame rendered in both runs of a seed is the same, bit for bit, and another seed's not."""

    def run(name: str, seed: int) -> dict[int, tuple[int, bytes]]:
        path = _logged_run(tmp_path, name, seed, clock_speed=5.0, model_s=5.0)
        return _images(path)["/sensors/stereo/left"]

    a, b, c = run("a", 21), run("b", 21), run("c", 22)
    both = sorted(set(a) & set(b))
    assert len(both) >= 2, (sorted(a), sorted(b))
    for t in both:
        assert a[t][1] == b[t][1], t
    assert all(a[t][1] != c[t][1] for t in sorted(set(a) & set(c)))


def test_a_stuck_worker_costs_the_tick_nothing_and_a_dead_one_is_noticed() -> None:
    cam = StereoCamera(_spec())
    cam.start()
    try:
        pid = cam._proc.pid  # type: ignore[union-attr]
        os.kill(pid, signal.SIGSTOP)  # stuck: it takes no poses
        try:
            for k in range(200):
                t = k * PERIOD_NS
                cam.offer_pose(t, truth(t, (1.0, 0.0, 2.0, 0.0, 0.0, 0.0)))
            c = cam.counters()
            assert c["offered"] + c["dropped_busy"] == 200
            assert c["dropped_busy"] >= 200 - 4096 // 72  # the pose pipe holds 56
        finally:
            os.kill(pid, signal.SIGCONT)
        os.kill(pid, signal.SIGKILL)
        deadline = time.monotonic() + 30
        while cam.check():
            assert time.monotonic() < deadline
            time.sleep(0.02)
        assert "camera worker died" in cam.failed and "-9" in cam.failed
        assert cam.offer_pose(200 * PERIOD_NS, truth(0, (1.0, 0.0, 2.0, 0.0, 0.0, 0.0))) is False
    finally:
        cam.close()


def test_the_stop_signals_leave_the_worker_to_the_emulator() -> None:
    """SIGINT, SIGTERM and SIGHUP reach a run's whole process group: the worker ignores them,
    as the recorder does, and ends when the emulator closes its poses (EOF), with its counters."""
    cam = StereoCamera(_spec())
    cam.start()
    try:
        pid = cam._proc.pid  # type: ignore[union-attr]
        for sig in (signal.SIGINT, signal.SIGTERM, signal.SIGHUP):
            os.kill(pid, sig)
        for k in range(20):
            t = k * PERIOD_NS
            cam.offer_pose(t, truth(t, (1.0, 0.0, 2.0, 0.0, 0.0, 0.0)))
            time.sleep(0.02)
        assert cam.check(), cam.failed
        assert _get(cam.endpoint()["index"])[0] == 200  # still serving
        counters = cam.close()
        assert not cam.failed, cam.failed
        assert cam._proc.returncode == 0  # type: ignore[union-attr]
        assert counters["offered"] == 20
    finally:
        cam.close()


def test_a_busy_port_is_a_clear_error() -> None:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        s.listen()
        port = s.getsockname()[1]
        cam = StereoCamera(_spec(), port=port)
        with pytest.raises(CameraError, match=f"cannot listen on 127.0.0.1:{port}"):
            cam.start()


def test_a_client_that_stops_reading_is_dropped_and_the_others_go_on() -> None:
    """In one process: a stream client that never reads fills its socket, its send times
    out and it is dropped; a reading client gets every frame meanwhile."""
    hub = FrameHub()
    calibration = StereoRig(SHIPPED).calibration()
    server = MjpegServer(hub, calibration, send_timeout_s=0.5)
    server.start()
    rng = np.random.default_rng(0)
    noise = rng.integers(0, 255, (240, 320), dtype=np.uint8)  # ~70 KB JPEGs
    stuck = socket.create_connection(("127.0.0.1", server.port))
    stuck.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 4096)
    stuck.sendall(b"GET /pair.mjpg HTTP/1.0\r\n\r\n")
    hub.publish(Frame(0, 0, noise, noise, 80))
    reader = multipart_parts(server.url("left.mjpg"))
    try:
        got = [int(next(reader).headers["x-frame-sequence"])]
        deadline = time.monotonic() + 30
        seq = 1
        while hub.stats["pair"].timeouts == 0 or len(got) < 5:
            assert time.monotonic() < deadline, vars(hub.stats["pair"])
            hub.publish(Frame(seq, seq * PERIOD_NS, noise, np.roll(noise, seq, 1), 80))
            seq += 1
            got.append(int(next(reader).headers["x-frame-sequence"]))
        assert hub.stats["pair"].timeouts == 1 and hub.stats["pair"].clients == 0
        assert got == sorted(got) and len(got) >= 5
    finally:
        reader.close()
        stuck.close()
        server.close()


def test_a_slow_client_skips_to_the_newest_frame() -> None:
    """A client that pauses does not find seconds of old frames queued in the sockets when it
    reads again: the server holds about one part for it and sends the newest next."""
    hub = FrameHub()
    server = MjpegServer(hub, StereoRig(SHIPPED).calibration())
    server.start()
    rng = np.random.default_rng(1)
    noise = rng.integers(0, 255, (240, 320), dtype=np.uint8)  # ~70 KB JPEGs
    stats = hub.stats["left"]
    hub.publish(Frame(0, 0, noise, noise, 80))
    parts = multipart_parts(server.url("left.mjpg"))
    try:
        assert int(next(parts).headers["x-frame-sequence"]) == 0
        # the client reads nothing now; each frame is published once the last one went out,
        # until one does not go out (the sockets are full), then 20 more
        seq, stalled = 0, 0
        while stalled < 20:
            assert seq < 400, "the sockets took 400 frames of 70 KB: nothing holds them back"
            seq += 1
            sent = stats.parts
            hub.publish(Frame(seq, seq * PERIOD_NS, np.roll(noise, seq, 1), noise, 80))
            deadline = time.monotonic() + (0.5 if stalled == 0 else 0.0)
            while stats.parts == sent and time.monotonic() < deadline:
                time.sleep(0.005)
            stalled += stats.parts == sent
        newest = seq
        got = []
        while not got or got[-1] != newest:
            got.append(int(next(parts).headers["x-frame-sequence"]))
            assert len(got) <= 8, got  # what the sockets held, then the newest
        assert stats.skipped >= 15 and got == sorted(got)
    finally:
        parts.close()
        server.close()


def test_an_endpoint_lists_what_a_client_needs() -> None:
    ep = StereoCamera(_spec(), port=8080).endpoint()
    assert ep["streams"]["pair"] == "http://127.0.0.1:8080/pair.mjpg"
    assert ep["image_size"] == [320, 240] and ep["pair_layout"] == "left|right"
    assert ep["headers"] == {"sequence": "X-Frame-Sequence", "model_time_ns": "X-Model-Time-Ns"}
    assert math.isclose(ep["rate_hz"], 10.0)
