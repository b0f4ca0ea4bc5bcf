"""ADXL202 counter-board captures: golden lines, round trip, mutated input."""

from __future__ import annotations

import pytest
from hypothesis import given
from hypothesis import strategies as st

from hilbridge.protocols.adxl_counter import (
    AdxlCapture,
    AdxlCaptureParser,
    _digits_xor,
    decode_capture,
    encode_capture,
)
from hilbridge.protocols.errors import ErrorKind, Rejected
from hilbridge.protocols.nmea import checksum, frame
from tests.protocols.strategies import check_never_raises, golden, lines, mutations_of, sentence

GOLDEN = [
    AdxlCapture(0, 1000, 1000, 2000),
    AdxlCapture(3, 1150, 985, 2000),
    AdxlCapture(65535, 750, 1250, 2000),
]


def test_golden() -> None:
    data = golden("adxl_counter.txt")
    assert AdxlCaptureParser().feed(data) == GOLDEN
    assert b"".join(encode_capture(c.seq, c.t1_x, c.t1_y, c.t2) for c in GOLDEN) == data
    # 50 % duty is 0 g; 1150/2000 is +0.5 g at the shipped 15 %/g
    assert GOLDEN[0].duty == (0.5, 0.5)
    assert (GOLDEN[1].duty[0] - 0.5) / 0.15 == pytest.approx(0.5)


@given(st.integers(0, 10**6), st.integers(1, 2**32 - 1), st.data())
def test_round_trip(seq: int, t2: int, data: st.DataObject) -> None:
    t1x, t1y = data.draw(st.integers(0, t2)), data.draw(st.integers(0, t2))
    assert decode_capture(encode_capture(seq, t1x, t1y, t2)[:-2]) == AdxlCapture(
        seq % 65536, t1x, t1y, t2
    )


def test_checksum_by_digits_is_the_xor_of_the_digits() -> None:
    # every number below 10⁵ (each table entry, and a step of four digits over it), and
    # numbers of up to ten digits (2³² − 1: three steps), zeros inside them too
    numbers = [*range(100_000), 10**8, 100_000_001, 999_999_999, 10**9, 2**32 - 1]
    assert [_digits_xor(n) for n in numbers] == [checksum(b"%d" % n) for n in numbers]


@given(st.integers(0, 10**6), st.integers(1, 20_000) | st.integers(1, 2**32 - 1), st.data())
def test_record_is_the_nmea_frame_of_its_body(seq: int, t2: int, data: st.DataObject) -> None:
    # the record's one format and its checksum by digits: frame()'s bytes (reduce over them)
    t1x, t1y = data.draw(st.integers(0, t2)), data.draw(st.integers(0, t2))
    body = f"ADXL,{seq % 65536},{t1x},{t1y},{t2}"
    assert encode_capture(seq, t1x, t1y, t2) == frame(body)


@pytest.mark.parametrize(
    ("line", "kind"),
    [
        (sentence(b"ADXL,1,2001,1000,2000"), ErrorKind.BAD_VALUE),
        (sentence(b"ADXL,65536,1,1,2"), ErrorKind.BAD_VALUE),
        (sentence(b"ADXL,1,1,1,0"), ErrorKind.BAD_VALUE),
        (sentence(b"ADXL,1,-1,1,2"), ErrorKind.BAD_FIELD),
        (sentence(b"ADXL,1,+1,1,2"), ErrorKind.BAD_FIELD),
        (sentence(b"ADXL,1,1,2"), ErrorKind.BAD_FIELD),
        (sentence(b"ADXX,1,1,1,2"), ErrorKind.UNKNOWN_SENTENCE),
    ],
)
def test_bad_lines(line: bytes, kind: ErrorKind) -> None:
    result = decode_capture(line)
    assert isinstance(result, Rejected) and result.kind is kind


def test_encoder_refuses_impossible_counts() -> None:
    with pytest.raises(ValueError):
        encode_capture(0, 3, 1, 2)
    with pytest.raises(ValueError):
        encode_capture(0, 0, 0, 2**32)


@given(mutations_of(lines(golden("adxl_counter.txt"))), st.lists(st.integers(0, 300), max_size=6))
def test_mutated_input_never_raises(data: bytes, cuts: list[int]) -> None:
    check_never_raises(AdxlCaptureParser, data, cuts, (AdxlCapture,))
