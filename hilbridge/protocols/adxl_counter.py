"""The PC104 counter board's ADXL202 captures as a serial line protocol (a hilbridge format).

The ADXL202 gives a PWM per axis; the counter board captures, per period, the high time T1 of
X and of Y and the period T2 (one R_SET for both axes, so one T2) in ticks of its clock
f_c (ADXL202/ADXL210 data sheet Rev B; AN-604 "Using the ADXL202 Duty Cycle Output"). One
record per T2 period, or every N-th period when decimated::

    $ADXL,<seq>,<t1x>,<t1y>,<t2>*hh<CR><LF>

* ``seq`` — the index of the T2 period, modulo 65536: consecutive records differ by the
  decimation factor, so a gap shows a lost record.
* ``t1x``, ``t1y``, ``t2`` — unsigned decimal counts (0 … 2³²−1) of the counter clock. The
  clock is a profile value (``sensors.adxl202.counter_clock_hz``, 2 MHz shipped, as the data
  sheet's example); a clock error scales all three alike and cancels in T1/T2.
* ``*hh`` — the NMEA checksum of the bytes between ``$`` and ``*``.

Decoding on the onboard side (AN-604): a = (T1/T2 − zero_g) / sensitivity per axis, in g.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import reduce
from operator import xor

from hilbridge.protocols.errors import ErrorKind, Rejected
from hilbridge.protocols.fields import parse_int
from hilbridge.protocols.lines import LineParser
from hilbridge.protocols.nmea import MAX_LINE, sentence_fields

SEQ_MODULO = 65536
MAX_COUNT = 2**32 - 1

#: the checksum by digits: the XOR of a record's body is that of "ADXL" and its four commas
#: (an even number of equal bytes: they cancel) and of each number's decimal digits, whatever
#: their order. A number below 10⁴ looks its digits' XOR up (_DIGITS[n]: the digits of str(n));
#: a larger one takes it four digits at a time (_DIGITS4[r]: the digits of "%04d" % r). Four
#: look-ups instead of a reduce over the 25-odd bytes of every record (the ADXL202's 1 kHz)
_TABLE = 10_000
_HEAD = reduce(xor, b"ADXL,,,,", 0)
#: "%02X" % cs of every checksum, as bytes: the record takes its two digits as they are (a
#: %02X in a bytes format goes through a str: some 700 instructions, a tenth of the record)
_HEX = [b"%02X" % cs for cs in range(256)]
_ZERO = ord("0")
_PAIRS = [(_ZERO + a) ^ (_ZERO + b) for a in range(10) for b in range(10)]  # "%02d" % n
_DIGITS4 = [hi ^ lo for hi in _PAIRS for lo in _PAIRS]  # "%04d" % n
# str(n) is "%04d" % n without its leading zeros: three (n < 10) or one (n < 1000) leave a "0"
_DIGITS = (
    [x ^ _ZERO for x in _DIGITS4[:10]]
    + _DIGITS4[10:100]
    + [x ^ _ZERO for x in _DIGITS4[100:1000]]
    + _DIGITS4[1000:]
)


def _digits_xor(n: int) -> int:
    """The XOR of the ASCII digits of ``str(n)``, ``n >= 0`` (see :data:`_DIGITS`)."""
    x = 0
    while n >= _TABLE:
        n, r = divmod(n, _TABLE)
        x ^= _DIGITS4[r]
    return x ^ _DIGITS[n]


@dataclass(frozen=True, slots=True)
class AdxlCapture:
    """One capture: counts of the board's clock."""

    seq: int
    t1_x: int
    t1_y: int
    t2: int

    @property
    def duty(self) -> tuple[float, float]:
        """T1/T2 of X and Y."""
        return self.t1_x / self.t2, self.t1_y / self.t2


def encode_capture(seq: int, t1_x: int, t1_y: int, t2: int) -> bytes:
    """``$ADXL,…``; ``seq`` wraps modulo 65536. Counts are ints, 0 … 2³²−1, and T1 ≤ T2 > 0
    (ValueError otherwise: a sensor model bug, not line noise)."""
    if 0 < t2 <= MAX_COUNT and 0 <= t1_x <= t2 and 0 <= t1_y <= t2:  # every record at 1 kHz
        # frame()'s bytes in one format (this runs every tick), the checksum by digits
        s, d = seq % SEQ_MODULO, _DIGITS
        cs = (
            _HEAD
            ^ (d[s] if s < _TABLE else _digits_xor(s))
            ^ (d[t1_x] if t1_x < _TABLE else _digits_xor(t1_x))
            ^ (d[t1_y] if t1_y < _TABLE else _digits_xor(t1_y))
            ^ (d[t2] if t2 < _TABLE else _digits_xor(t2))
        )
        return b"$ADXL,%d,%d,%d,%d*%s\r\n" % (s, t1_x, t1_y, t2, _HEX[cs])
    for name, count in (("t1_x", t1_x), ("t1_y", t1_y), ("t2", t2)):  # what is wrong
        if not 0 <= count <= MAX_COUNT:
            raise ValueError(f"{name} = {count} is not a 32-bit count")
    raise ValueError("need 0 <= T1 <= T2 and T2 > 0")


def decode_capture(line: bytes) -> AdxlCapture | Rejected | None:
    """One line (no terminator) → the capture; None for an empty line."""
    fields = sentence_fields(line, "ADXL", 4)
    if not isinstance(fields, list):
        return fields
    values = [parse_int(f) if f.isdigit() else None for f in fields]
    if any(v is None for v in values):
        return Rejected(ErrorKind.BAD_FIELD, "a field is not an unsigned integer", line)
    seq, t1_x, t1_y, t2 = (int(v or 0) for v in values)
    if seq >= SEQ_MODULO or max(t1_x, t1_y, t2) > MAX_COUNT:
        return Rejected(ErrorKind.BAD_VALUE, "seq or a count out of range", line)
    if t2 == 0 or t1_x > t2 or t1_y > t2:
        return Rejected(ErrorKind.BAD_VALUE, "T1 > T2 or T2 = 0", line)
    return AdxlCapture(seq, t1_x, t1_y, t2)


class AdxlCaptureParser(LineParser[AdxlCapture]):
    """``feed(bytes)`` → captures and errors (for tests and onboard code to copy)."""

    def __init__(self, max_line: int = MAX_LINE) -> None:
        super().__init__(decode_capture, max_line)
