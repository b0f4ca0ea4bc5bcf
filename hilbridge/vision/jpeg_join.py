"""The side-by-side JPEG joined from the two eyes' JPEGs without decoding or re-encoding them.
Pure: no I/O.

A baseline JPEG (ITU-T T.81) codes its image as a raster of MCUs (minimum coded units: one
8×8 block for a grayscale image, 8·H_max × 8·V_max pixels for a colour one, Annex A.2), each
MCU's Huffman code following the one before it, the DC coefficients coded as differences from
the previous block's. A *restart interval* (the DRI segment, B.2.4.4) resets that prediction
every R MCUs and ends the interval's bytes on a byte boundary, followed by a marker RST0…RST7
(numbered modulo 8, B.2.1; byte stuffing, F.1.2.3, keeps 0xFF 0xD0–D7 out of the coded data
itself). So when each eye is encoded with R = its MCUs per row (:func:`restart_interval`),
each of its restart intervals is one MCU row of it, coded independently of everything else;
the pair's MCU row k is the left eye's row k followed by the right eye's, and the pair's
coded data is the eyes' intervals interleaved (L0, R0, L1, R1, …) with the markers
renumbered, under the eyes' own tables and a frame header of twice the width. Its coefficients
are those ``cv2.imencode`` of the side-by-side image gives (the blocks, the colour conversion
and the chroma subsampling of an eye whose width is a whole number of MCUs never reach across
the seam), so it decodes to the same pixels; only the restart markers tell them apart.

:func:`side_by_side` joins two such eyes; it returns None when the layout does not allow it
(an eye's width not a whole number of MCUs, eyes of different sizes or tables, no restart
interval of one row), and the caller encodes the side-by-side image instead.
"""

from __future__ import annotations

import re
from dataclasses import dataclass
from typing import Final

SOI: Final = b"\xff\xd8"
EOI: Final = b"\xff\xd9"
_SOF_BASELINE: Final = (0xC0, 0xC1)
_SOS: Final = 0xDA
_DRI: Final = 0xDD
_RST_MARKER: Final = re.compile(b"\xff[\xd0-\xd7]")


@dataclass(frozen=True)
class _Parsed:
    #: the bytes from SOI up to the SOF segment's width field, and from after it to the scan
    head: bytes
    tail: bytes
    width: int
    height: int
    mcu_width: int
    mcu_height: int
    restart_interval: int
    #: the coded data of each restart interval
    intervals: list[bytes]


def mcu_size(image_channels: int) -> tuple[int, int]:
    """The MCU of ``cv2.imencode``'s JPEG: 8×8 for grayscale, 16×16 for colour (libjpeg's
    default 4:2:0 subsampling)."""
    return (8, 8) if image_channels == 1 else (16, 16)


def restart_interval(width: int, image_channels: int) -> int:
    """The restart interval (MCUs) that makes one interval one MCU row of an eye ``width``
    pixels wide; 0 (no restarts) when the width is not a whole number of MCUs."""
    w, _ = mcu_size(image_channels)
    return width // w if width % w == 0 else 0


def _parse(data: bytes) -> _Parsed | None:
    """The pieces of a baseline JPEG with a restart interval, or None."""
    if not data.startswith(SOI):
        return None
    pos = 2
    sof_at = -1
    width = height = interval = 0
    mcu = (0, 0)
    while pos + 4 <= len(data):
        if data[pos] != 0xFF:
            return None
        marker = data[pos + 1]
        length = int.from_bytes(data[pos + 2 : pos + 4], "big")
        body = data[pos + 4 : pos + 2 + length]
        if marker in _SOF_BASELINE:
            height = int.from_bytes(body[1:3], "big")
            width = int.from_bytes(body[3:5], "big")
            n = body[5]
            factors = [body[6 + 3 * i + 1] for i in range(n)]
            if n == 1:  # a single component's scan is not interleaved: one block per MCU
                mcu = (8, 8)
            else:
                mcu = (8 * max(f >> 4 for f in factors), 8 * max(f & 0x0F for f in factors))
            sof_at = pos + 5  # the height and width fields
        elif 0xC2 <= marker <= 0xCF and marker not in (0xC4, 0xC8, 0xCC):
            return None  # progressive, lossless, arithmetic: not joined here
        elif marker == _DRI:
            interval = int.from_bytes(body[0:2], "big")
        elif marker == _SOS:
            scan_start = pos + 2 + length
            if sof_at < 0 or not data.endswith(EOI):
                return None
            coded = data[scan_start:-2]
            intervals = _split_intervals(coded)
            return _Parsed(
                data[:sof_at],
                data[sof_at + 4 : scan_start],
                width,
                height,
                mcu[0],
                mcu[1],
                interval,
                intervals,
            )
        pos += 2 + length
    return None


def _split_intervals(coded: bytes) -> list[bytes]:
    """The coded data cut at its RSTn markers (0xFF then 0xD0…0xD7: stuffing keeps that pair
    out of the data itself; libjpeg writes no fill bytes before a marker)."""
    return _RST_MARKER.split(coded)


def side_by_side(left: bytes, right: bytes) -> bytes | None:
    """The JPEG of left | right from the eyes' JPEGs (module docstring), or None when their
    layout does not allow a join."""
    a, b = _parse(left), _parse(right)
    if a is None or b is None or (a.head, a.tail) != (b.head, b.tail):
        return None
    if (a.width, a.height) != (b.width, b.height) or a.width % a.mcu_width:
        return None
    rows = -(-a.height // a.mcu_height)
    if a.restart_interval != a.width // a.mcu_width or len(a.intervals) != len(b.intervals):
        return None
    if len(a.intervals) != rows or 2 * a.width > 0xFFFF:
        return None
    parts = [a.head, a.height.to_bytes(2, "big"), (2 * a.width).to_bytes(2, "big"), a.tail]
    k = 0
    for row in range(rows):
        for eye in (a, b):
            if k:
                parts.append(bytes((0xFF, 0xD0 + (k - 1) % 8)))
            parts.append(eye.intervals[row])
            k += 1
    parts.append(EOI)
    return b"".join(parts)
