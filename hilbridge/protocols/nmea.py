"""NMEA 0183 sentence framing: ``$<body>*hh<CR><LF>``.

The checksum is the XOR of every byte between ``$`` and ``*`` (both excluded), written as two
upper-case hex digits (NMEA 0183; the TCM2.5/2.6 manual states the same rule for its NMEA and
its standard output word; Honeywell HMR3000 User's Guide). hilbridge's own sentences
(thruster controller, ADXL202 counter board, pressure) use the same framing.
"""

from __future__ import annotations

from functools import reduce
from operator import xor

from hilbridge.protocols.errors import ErrorKind, Rejected
from hilbridge.protocols.fields import parse_hex

#: NMEA 0183 limits a sentence to 82 characters including $ and CR LF; devices and hilbridge's
#: own sentences stay below this bound, which is what a parser needs against garbage
MAX_LINE = 120


def checksum(body: bytes) -> int:
    """XOR of the bytes (those between ``$`` and ``*``)."""
    return reduce(xor, body, 0)  # operator.xor: no Python frame per byte, as a lambda has


def frame(body: str, start: str = "$") -> bytes:
    """``<start><body>*hh\\r\\n``; the checksum covers ``body`` only."""
    raw = body.encode("ascii")
    return b"%s%s*%02X\r\n" % (start.encode("ascii"), raw, checksum(raw))


def unframe(line: bytes, *, start: bytes = b"$", require_checksum: bool = True) -> str | Rejected:
    """The body of one sentence (a line without its terminator), checksum verified.

    Without ``require_checksum`` a sentence with no ``*hh`` is accepted (NMEA 0183 makes the
    checksum optional on some input sentences); a checksum that is present must match.
    """
    if not line.startswith(start):
        return Rejected(ErrorKind.BAD_FRAMING, f"does not start with {start!r}", line)
    if not line.isascii() or any(b < 0x20 or b == 0x7F for b in line):
        return Rejected(ErrorKind.BAD_FRAMING, "non-printable or non-ASCII bytes", line)
    star = line.rfind(b"*")
    if star < 0:
        if require_checksum:
            return Rejected(ErrorKind.BAD_FRAMING, "no *hh checksum", line)
        return line[len(start) :].decode("ascii")
    body = line[len(start) : star]
    given = parse_hex(line[star + 1 :].decode("ascii"), 2)
    if given is None:
        return Rejected(ErrorKind.BAD_FRAMING, "checksum is not two hex digits", line)
    expected = checksum(body)
    if given != expected:
        return Rejected(
            ErrorKind.BAD_CHECKSUM, f"checksum {given:02X}, expected {expected:02X}", line
        )
    return body.decode("ascii")


def sentence_fields(line: bytes, name: str, n_fields: int) -> list[str] | Rejected | None:
    """The fields after ``name`` of a one-sentence line (``$NAME,f1,…,fn*hh``), checksum and
    field count checked; None for an empty line (a device's decoder starts here)."""
    if not line:
        return None
    body = unframe(line)
    if isinstance(body, Rejected):
        return body
    fields = body.split(",")
    if fields[0] != name:
        return Rejected(ErrorKind.UNKNOWN_SENTENCE, f"{fields[0]!r} is not {name}", line)
    if len(fields) != n_fields + 1:
        return Rejected(
            ErrorKind.BAD_FIELD, f"{name} has {n_fields} fields, got {len(fields) - 1}", line
        )
    return fields[1:]
