"""The modems of the shipped default bridge through `hilbridge run` as a real process: bytes
written on the vehicle's pty come out of the topside (UDP on 127.0.0.1 for the RF modem, a pty
for the acoustic one) and back, and every packet is in the MCAP with its model-time latency."""

from __future__ import annotations

import math
import re
import signal
import socket
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import pytest
import serial

from hilbridge.errors import LogError
from hilbridge.log.reader import open_log
from hilbridge.profiles.bridge import load_bridge_profile
from tests.integration import bridge_process
from tests.integration.bridge_process import Bridge, running_bridge, start_bridge

S = 1_000_000_000


def until(
    get: Callable[[], bytes],
    want: bytes,
    resend: Callable[[], object],
    tries: int = 5,
    wait_s: float = 3.0,
) -> bytes:
    """Send, and read until ``want`` arrives; send again if it was lost (the shipped modems
    lose 1–2 % of packets). Bounded: ``tries`` sends of ``wait_s`` each."""
    got = b""
    for _ in range(tries):
        resend()
        end = time.monotonic() + wait_s
        while time.monotonic() < end:
            got += get()
            if want in got:
                return got
            time.sleep(0.01)
    raise AssertionError(f"{want!r} never arrived; got {got!r}")


def udp_reader(sock: socket.socket) -> Callable[[], bytes]:
    def get() -> bytes:
        try:
            return sock.recv(4096)
        except BlockingIOError:
            return b""

    return get


@pytest.fixture
def bridge(tmp_path: Path):  # type: ignore[no-untyped-def]
    with running_bridge(tmp_path) as b:
        yield b


def test_bytes_cross_both_modems_both_ways_and_are_logged(bridge: Bridge) -> None:
    rf, ac = bridge.device("rf_modem"), bridge.device("acoustic_modem")
    assert rf["kind"] == ac["kind"] == "modem" and rf["modem"] == "rf"
    assert rf["topside"]["kind"] == "udp" and rf["topside"]["host"] == "127.0.0.1"
    assert ac["topside"]["kind"] == "serial" and Path(ac["topside"]["path"]).exists()
    topside_addr = ("127.0.0.1", rf["topside"]["port"])
    gcs = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    gcs.bind(("127.0.0.1", 0))
    gcs.setblocking(False)
    rf_onboard = serial.Serial(rf["path"], rf["baud"], timeout=0)
    ac_onboard = serial.Serial(ac["path"], ac["baud"], timeout=0)
    ac_topside = serial.Serial(ac["topside"]["path"], ac["topside"]["baud"], timeout=0)
    try:
        # RF: the ground station speaks first (so the topside learns where to answer)
        until(rf_onboard.read, b"PING", lambda: gcs.sendto(b"PING", topside_addr))
        until(udp_reader(gcs), b"PONG", lambda: rf_onboard.write(b"PONG"))
        # acoustic: pty to pty, both ways
        until(ac_topside.read, b"$DEPTH,1.5\r\n", lambda: ac_onboard.write(b"$DEPTH,1.5\r\n"))
        until(ac_onboard.read, b"SURFACE\r\n", lambda: ac_topside.write(b"SURFACE\r\n"))
    finally:
        gcs.close()
        for port in (rf_onboard, ac_onboard, ac_topside):
            port.close()
    assert bridge.stop(signal.SIGINT) == 0
    assert not (bridge.run_dir / "acoustic_modem-topside").exists()  # links removed
    table = bridge.proc.stdout.read().decode()  # type: ignore[union-attr]
    assert re.search(r"\nrf_modem topside +udp \(replies to the last sender\) +udpout:", table)
    assert rf["topside"]["url"] in table and ac["topside"]["path"] in table
    log = open_log(bridge.mcap)
    assert not log.truncated

    def packets(modem: str) -> list[dict[str, Any]]:
        return [m.data for m in log.iter_messages([f"/modem/{modem}/packets"])]

    rf_packets = packets("rf_modem")
    for p in rf_packets:
        assert p["outcome"] == "delivered" or p["reason"] == "random"
    delivered = {bytes.fromhex(p["data"]): p for p in rf_packets if p["outcome"] == "delivered"}
    assert set(delivered) == {b"PING", b"PONG"}
    for p in delivered.values():  # RF: air time + the modem's setup time, nothing queued
        assert p["latency_ns"] == math.ceil((p["n"] + 8) * 8 * S / 9600) + 800_000

    # acoustic: serialisation + slant range / sound speed, exact in model time
    section = load_bridge_profile("default").modems["acoustic_modem"]
    r = math.dist(section.position_m, section.topside_position_ned_m)  # vehicle at rest at 0
    ac_delivered = [p for p in packets("acoustic_modem") if p["outcome"] == "delivered"]
    assert {bytes.fromhex(p["data"]) for p in ac_delivered} == {b"$DEPTH,1.5\r\n", b"SURFACE\r\n"}
    for p in ac_delivered:
        air = round(section.preamble_s * S) + math.ceil((p["n"] + 16) * 8 * S / 9600)
        prop = round(r / section.sound_speed_m_s * S)
        assert p["propagation_ns"] == prop and p["air_ns"] == air
        assert p["latency_ns"] == air + prop + round(section.latency_s * S)
    # the bytes on each side, as for any serial device
    rx = b"".join(
        bytes.fromhex(m.data["data"]) for m in log.iter_messages(["/bus/serial/rf_modem/rx"])
    )
    assert b"PONG" in rx
    top_tx = [m.data for m in log.iter_messages(["/modem/rf_modem/topside/tx"])]
    assert any(bytes.fromhex(x["data"]) == b"PONG" for x in top_tx)
    links = [m.data for m in log.iter_messages(["/modem/rf_modem/link"])]
    assert links and links[0]["up"] is True


def test_rf_modem_with_its_antenna_under_water_loses_everything(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    """The default bridge with the RF antenna mounted 0.1 m below CO: at rest at the surface
    it is under water, and every packet either way is lost as antenna_submerged."""
    text = bridge_process.DEFAULT_BRIDGE.read_text()
    old = "position_m = [-0.30, 0.0, -0.40]"
    assert text.count(old) == 1
    variant = tmp_path / "submerged.toml"
    variant.write_text(text.replace(old, "position_m = [-0.30, 0.0, 0.10]"))
    monkeypatch.setattr(bridge_process, "DEFAULT_BRIDGE", variant)
    # the run outlives the 60 s wait for its packets below (it is stopped at the end): a 60 s
    # run ended during that wait on a loaded machine, and its pty with it
    b = start_bridge(tmp_path, duration_s=300.0)
    try:
        rf = b.device("rf_modem")
        gcs = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        gcs.bind(("127.0.0.1", 0))
        gcs.settimeout(0.2)
        with serial.Serial(rf["path"], rf["baud"], timeout=0) as onboard:
            for _ in range(5):
                gcs.sendto(b"DOWN?", ("127.0.0.1", rf["topside"]["port"]))
                onboard.write(b"UP?")
                time.sleep(0.3)  # apart: each is a packet of its own
            # every packet handled (in the live log) before the run is stopped: a loaded
            # machine's loop may be seconds behind the writes
            deadline = time.monotonic() + 60
            while len(_logged_packets(b.mcap)) < 10 and time.monotonic() < deadline:
                time.sleep(0.2)
            assert onboard.read(100) == b""
            with pytest.raises(TimeoutError):
                gcs.recvfrom(100)
        gcs.close()
        assert b.stop(signal.SIGINT) == 0
    finally:
        b.close()
    log = open_log(b.mcap)
    packets = [m.data for m in log.iter_messages(["/modem/rf_modem/packets"])]
    assert len(packets) == 10
    assert {(p["outcome"], p["reason"]) for p in packets} == {("lost", "antenna_submerged")}
    assert {p["direction"] for p in packets} == {"to_topside", "to_vehicle"}
    links = [m.data for m in log.iter_messages(["/modem/rf_modem/link"])]
    assert [x["up"] for x in links] == [False]


def _logged_packets(mcap: Path) -> list[dict[str, object]]:
    """The RF modem's packets in a log that may still be being written (up to its last
    whole record)."""
    try:
        return [m.data for m in open_log(mcap).iter_messages(["/modem/rf_modem/packets"])]
    except LogError:
        return []
