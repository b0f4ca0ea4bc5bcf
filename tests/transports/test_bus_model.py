"""Bus timing (ISO 11898-1 bit counts, 8N1 byte times) and the seeded fault model."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from hilbridge.errors import ProfileError
from hilbridge.profiles.loader import build
from hilbridge.seeding import stream
from hilbridge.transports.bus_model import (
    FaultModel,
    FaultProfile,
    _stuffable_bits,
    can_crc15,
    can_frame_bits,
    can_frame_time_ns,
    can_worst_case_bits,
    serial_byte_time_ns,
    serial_time_ns,
)

BITRATE = 125_000  # 8 µs per bit


def _bits_of(data: bytes) -> list[int]:
    return [int(b) for byte in data for b in format(byte, "08b")]


def test_crc15_check_value() -> None:
    # CRC-15/CAN catalogue check value: the CRC of ASCII "123456789" is 0x059E.
    assert can_crc15(_bits_of(b"123456789")) == 0x059E


def test_unstuffed_lengths_follow_the_standard() -> None:
    # base: SOF 1 + id 11 + RTR 1 + IDE 1 + r0 1 + DLC 4 + 8n + CRC 15 + 1 + ACK 2 + EOF 7
    for n in range(9):
        assert can_frame_bits(0x085, bytes([0xAA] * n)).unstuffed == 44 + 8 * n
        assert can_frame_bits(0x085, bytes(n), extended=True).unstuffed == 64 + 8 * n
    # remote frames: a DLC but no data field
    assert can_frame_bits(0x123, b"", remote=True, dlc=8).unstuffed == 44
    assert can_frame_bits(0x123, b"", remote=True, dlc=8, extended=True).unstuffed == 64


def test_eight_byte_frame_without_stuffing_at_125k() -> None:
    # 0x085 with 0xAA × 8 has no run of five equal bits (hand-checked for SOF…data; the CRC
    # of these bits happens to have none either): 108 bits + 3 IFS = 111 bits = 0.888 ms.
    bits = can_frame_bits(0x085, bytes([0xAA] * 8))
    assert (bits.unstuffed, bits.stuff_bits, bits.ifs, bits.total) == (108, 0, 3, 111)
    assert can_frame_time_ns(BITRATE, 0x085, bytes([0xAA] * 8)) == 888_000


def test_stuffed_count_of_an_all_dominant_frame() -> None:
    # Id 0, DLC 0: SOF + 11 id + RTR + IDE + r0 + 4 DLC = 19 zeros, and the CRC of all-zero
    # bits is 0 (register starts at 0): 34 dominant bits in a row. A stuff bit (recessive)
    # goes in after each five: after bits 5, 10, 15, 20, 25, 30 → 6 stuff bits.
    bits = can_frame_bits(0x000, b"")
    assert (bits.unstuffed, bits.stuff_bits) == (44, 6)
    assert can_frame_time_ns(BITRATE, 0x000, b"") == (44 + 6 + 3) * 8_000
    assert can_frame_time_ns(BITRATE, 0, b"", include_ifs=False) == 50 * 8_000


def test_worst_case_matches_davis_et_al() -> None:
    # 8 bytes, base: 8n + 47 + ⌊(34 + 8n − 1)/4⌋ = 64 + 47 + 24 = 135 bits
    assert can_worst_case_bits(8).total == 135
    # extended, 8 bytes: 8n + 67 + ⌊(54 + 8n − 1)/4⌋ = 64 + 67 + 29 = 160 bits
    assert can_worst_case_bits(8, extended=True).total == 160
    assert can_worst_case_bits(0).total == 47 + 8


def _stuff(bits: list[int]) -> list[int]:
    """Independent stuffer: writes the stuffed stream out bit by bit."""
    out: list[int] = []
    for bit in bits:
        out.append(bit)
        if len(out) >= 5 and len(set(out[-5:])) == 1:
            out.append(1 - bit)
    return out


@given(
    ident=st.integers(0, 0x7FF),
    data=st.binary(min_size=0, max_size=8),
    extended=st.booleans(),
)
def test_exact_count_bounded_and_consistent(ident: int, data: bytes, extended: bool) -> None:
    if extended:
        ident = ident << 18 | (ident * 37 & 0x3FFFF)
    bits = can_frame_bits(ident, data, extended=extended)
    worst = can_worst_case_bits(len(data), extended=extended)
    assert bits.unstuffed == worst.unstuffed
    assert 0 <= bits.stuff_bits <= worst.stuff_bits
    # rebuild the stuffable bits and stuff them independently
    head = _stuffable_bits(ident, data, extended=extended, remote=False, dlc=len(data))
    body = head + [int(b) for b in format(can_crc15(head), "015b")]
    stuffed = _stuff(body)
    assert len(stuffed) - len(body) == bits.stuff_bits
    runs = "".join(map(str, stuffed))
    assert "000000" not in runs and "111111" not in runs


def test_bad_frames_are_rejected() -> None:
    with pytest.raises(ValueError):
        can_frame_bits(0x800, b"")
    with pytest.raises(ValueError):
        can_frame_bits(1 << 29, b"", extended=True)
    with pytest.raises(ValueError):
        can_frame_bits(1, b"\x00", dlc=4)
    with pytest.raises(ValueError):
        can_frame_time_ns(0, 1, b"")


def test_serial_byte_time() -> None:
    assert serial_byte_time_ns(9600) == round(10 / 9600 * 1e9)  # 8N1: 10 bits
    assert serial_byte_time_ns(115200) == 86_806
    assert serial_time_ns(41, 9600) == round(410 / 9600 * 1e9)
    assert serial_byte_time_ns(9600, parity="E", stop_bits=2) == round(12 / 9600 * 1e9)


def _drops(seed: int, p: float, n: int) -> np.ndarray:
    model = FaultModel(FaultProfile(drop_probability=p), stream(seed, "can"), "can")
    return np.array([model.decide(i * 1000).dropped for i in range(n)])


def test_drop_probability_is_seeded_and_near_its_value() -> None:
    n = 100_000
    a = _drops(7, 0.1, n)
    assert abs(a.mean() - 0.1) < 0.01
    assert np.array_equal(a, _drops(7, 0.1, n))
    assert not np.array_equal(a, _drops(8, 0.1, n))


def test_decisions_are_typed_records() -> None:
    model = FaultModel(
        FaultProfile(latency_s=0.002, jitter_s=0.001, jitter="uniform", drop_probability=0.5),
        stream(1, "compass"),
        "compass",
    )
    decisions = [model.decide(t) for t in range(0, 1_000_000, 1000)]
    kept = [d for d in decisions if not d.dropped]
    dropped = [d for d in decisions if d.dropped]
    assert kept and dropped
    assert all(1_000_000 <= d.delay_ns <= 3_000_000 for d in kept)
    assert all(d.deliver_ns == d.t_ns + d.delay_ns for d in kept)
    assert all(d.deliver_ns is None and d.is_fault for d in dropped)
    assert [d.index for d in decisions] == list(range(len(decisions)))
    assert model.dropped == len(dropped)
    assert dropped[0].message().startswith("compass: fault #")
    assert "delayed" in kept[0].message()


def test_normal_jitter_never_makes_a_negative_delay() -> None:
    model = FaultModel(FaultProfile(jitter_s=0.001, jitter="normal"), stream(3, "x"), "x")
    delays = np.array([model.decide(0).delay_ns for _ in range(10_000)])
    assert delays.min() >= 0
    assert 0.3e6 < delays.mean() < 0.5e6  # E[max(0, X)] = σ/√(2π) ≈ 0.40 σ


def test_no_faults_means_no_delay() -> None:
    model = FaultModel(FaultProfile(), stream(0, "x"), "x")
    d = model.decide(5)
    assert not d.is_fault and d.deliver_ns == 5


def test_fault_profile_from_toml_names_the_key() -> None:
    assert build(FaultProfile, {"drop_probability": 0.1}, "b.toml", "can.faults").active
    with pytest.raises(ProfileError, match=r"b\.toml: can\.faults\.drop_probability"):
        build(FaultProfile, {"drop_probability": 1.5}, "b.toml", "can.faults")
    with pytest.raises(ProfileError, match="jitter"):
        build(FaultProfile, {"jitter": "pink"}, "b.toml", "can.faults")


@given(
    extended=st.booleans(),
    remote=st.booleans(),
    dlc=st.integers(0, 15),
    ident=st.integers(0, 2**29 - 1),
    data=st.binary(min_size=8, max_size=8),
    runs=st.booleans(),
)
def test_table_driven_bit_count_agrees_with_the_bit_lists(
    extended: bool, remote: bool, dlc: int, ident: int, data: bytes, runs: bool
) -> None:
    """can_frame_bits counts a byte at a time from tables; the bit-by-bit reference (the
    standard's procedure written out: _stuffable_bits, can_crc15, the run count) agrees."""
    from hilbridge.transports.bus_model import _count_stuff_bits

    if not extended:
        ident &= 0x7FF
    if runs:  # long runs of equal bits: where stuffing happens
        data = bytes(0xFF if b & 1 else 0x00 for b in data)
    head = _stuffable_bits(ident, data, extended=extended, remote=remote, dlc=dlc)
    crc = [(can_crc15(head) >> (14 - i)) & 1 for i in range(15)]
    got = can_frame_bits(ident, data, extended=extended, remote=remote, dlc=dlc)
    assert got.unstuffed == len(head) + 15 + 10
    assert got.stuff_bits == _count_stuff_bits(head + crc)
