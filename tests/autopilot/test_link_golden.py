"""Golden samples of both autopilot links: for a fixed sequence of frames, the bytes on the wire
and the logged ``/autopilot/*`` messages are exactly those recorded before the links' frame
work was made cheaper (issue 15, item 8), so that a faster link is checked to say the same.

The samples are in ``tests/data/autopilot/``; ``HILBRIDGE_WRITE_GOLDEN=1`` writes them anew
(only when a change of the wire or the log is meant).
"""

from __future__ import annotations

import json
import os
from dataclasses import replace
from pathlib import Path
from typing import Any

import pytest

from hilbridge.log.reader import open_log
from tests.autopilot.link_bridge import ardusub_bridge, link_bridge, px4_bridge
from tests.autopilot.px4_client import Px4Client
from tests.autopilot.sitl_client import NEUTRAL_16, SitlClient, pwm16

GOLDEN = Path(__file__).resolve().parents[1] / "data" / "autopilot"
WRITE = os.environ.get("HILBRIDGE_WRITE_GOLDEN") == "1"


def _check(name: str, got: dict[str, Any]) -> None:
    path = GOLDEN / name
    if WRITE:
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(json.dumps(got, indent=1, sort_keys=True) + "\n")
    want = json.loads(path.read_text())
    # the wire first (the clearest message), then each topic message by message
    assert got["wire"] == want["wire"]
    for topic, messages in want["log"].items():
        assert len(got["log"][topic]) == len(messages), topic
        for i, (g, w) in enumerate(zip(got["log"][topic], messages, strict=True)):
            assert g == w, f"{topic} message {i}"
    assert got == want


def _logged(mcap: Path, topics: list[str]) -> dict[str, list[Any]]:
    out: dict[str, list[Any]] = {t: [] for t in topics}
    with open_log(mcap) as log:
        for m in log.iter_messages(topics):
            out[m.topic].append({"log_time_ns": m.log_time_ns, "data": m.data})
    return out


@pytest.mark.parametrize(
    ("wait", "recorder_process"), [("block", False), ("spin", False), ("block", True)]
)
def test_the_ardupilot_link_says_and_logs_what_it_did(
    tmp_path: Path, wait: str, recorder_process: bool
) -> None:
    """Neutral, then thrust (the vehicle moves, turns and tilts), a resend, a gap, a datagram
    refused, 32 channels, SITL's 1200 Hz, and a restart; the same whether the link blocks or
    spins while it waits (``[autopilot] wait``), and whether the log is written in this
    process or by the recorder's (which formats the records the link defers)."""
    wire: list[str] = []
    bridge = ardusub_bridge()
    bridge = replace(bridge, autopilot=replace(bridge.autopilot, wait=wait))
    with (
        link_bridge(tmp_path, bridge=bridge, recorder_process=recorder_process) as b,
        SitlClient(b.port) as sitl,
    ):
        assert (b.link.spin_s > 0) == (wait == "spin")  # type: ignore[attr-defined]

        def frame(pwm: list[int], **kw: int) -> None:
            wire.append(sitl.frame(pwm, **kw).raw.decode("ascii"))

        for _ in range(5):
            frame(NEUTRAL_16)
        for _ in range(40):
            frame(pwm16(m1=1700, m2=1650, m3=1400, m4=1350, m5=1600, m6=1450, m7=1580, m8=1420))
        frame(pwm16(m1=1700), count=sitl.count - 1)  # SITL resent the last frame
        frame(pwm16(m2=1800), count=sitl.count + 3)  # three frames lost
        sitl.send(b"\x00" * 17)  # not a servo packet: refused, never answered
        assert sitl.no_reply(0.2)
        for _ in range(5):
            frame(pwm16(m3=1900) + [1500] * 16)  # the 32-channel form
        sitl.rate_hz = 1200
        for _ in range(5):
            frame(pwm16(m4=1250))
        sitl.count = 0  # SITL restarted
        for _ in range(3):
            frame(NEUTRAL_16)
    logged = _logged(b.mcap, ["/autopilot/servo", "/autopilot/state"])
    _check("ardupilot_link.json", {"wire": wire, "log": logged})


def _frame_only(packet: str, seq: int) -> str:
    """A MAVLink 2 packet (hex) numbered ``seq`` and without its CRC (which covers the number):
    the number it has among the messages that are not COMMAND_ACKs. The ACK falls among the
    frames' messages where PX4's COMMAND_LONG was read (wall time) and takes a number of the
    link's one sequence; what the link really sent is checked exactly beside (consecutive
    numbers, the log's bytes the wire's)."""
    raw = bytearray.fromhex(packet)
    raw[4] = seq % 256
    return raw[:-2].hex()


def test_the_px4_link_says_and_logs_what_it_did(tmp_path: Path) -> None:
    """PX4's start (HEARTBEAT, the state interval), then lockstep frames answered with zero
    controls (so that the freewheeling start, which depends on the wall clock, cannot change
    what follows): every message out but the COMMAND_ACK, on the wire and in the log (each
    numbered as if the ACK took no number and without its CRC: :func:`_frame_only`), and what
    came in, logged. What went out is numbered 0, 1, 2, … (the ACK included: MAVLink's ``seq``
    counts every message) and logged byte for byte as it was sent."""
    with link_bridge(tmp_path, bridge=px4_bridge()) as b, Px4Client(b.port) as px4:
        px4.heartbeat()
        px4.set_state_interval(5000)
        px4.frames(100)
        end = px4.sensor()  # the next frame went: everything before it has come
        seen = [m for m in px4.received if int(getattr(m, "time_usec", 0)) <= int(end.time_usec)]
    assert [m.get_seq() for m in seen] == [k % 256 for k in range(len(seen))]
    assert sum(m.get_type() == "COMMAND_ACK" for m in seen) == 1
    sent = [bytes(m.get_msgbuf()).hex() for m in seen]
    frames = [pkt for pkt, m in zip(sent, seen, strict=True) if m.get_type() != "COMMAND_ACK"]
    wire = [_frame_only(pkt, k) for k, pkt in enumerate(frames)]
    tx_all = _logged(b.mcap, ["/autopilot/tx"])["/autopilot/tx"]
    assert [m["data"]["data"] for m in tx_all[: len(sent)]] == sent
    tx = [m for m in tx_all if m["data"]["name"] != "COMMAND_ACK"]
    for k, m in enumerate(tx):
        m["data"]["data"] = _frame_only(m["data"]["data"], k)
    # only what the wire test saw (the log may hold one frame more, sent as the bridge stopped)
    logged = {"/autopilot/tx": tx[: len(wire)]}
    # what came in, without the model time it was read at (the first answer may come after
    # a second freewheeling frame: wall time)
    rx = _logged(b.mcap, ["/autopilot/rx"])["/autopilot/rx"][:100]
    for m in rx:
        del m["log_time_ns"], m["data"]["t"]
    logged["/autopilot/rx"] = rx
    _check("px4_link.json", {"wire": wire, "log": logged})
