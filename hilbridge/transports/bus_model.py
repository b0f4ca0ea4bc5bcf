"""Bus timing and faults, pure: how long a CAN frame or a serial byte occupies its wire, and a
seeded fault model (added latency, jitter, drops) whose every decision is a typed record.

Nothing here does I/O or reads a clock; a transport asks, and logs the decisions to ``/events``.

CAN frame layout (ISO 11898-1:2015, §10.4 "Frame formats", classic CAN):

============  ========================================  ==========================================
field          base format (11-bit id)                   extended format (29-bit id)
============  ========================================  ==========================================
SOF            1                                         1
arbitration    id 11, RTR 1                              base id 11, SRR 1, IDE 1, id ext 18, RTR 1
control        IDE 1, r0 1, DLC 4                        r1 1, r0 1, DLC 4
data           8 × n (n = min(DLC, 8); none in a remote frame)
CRC            sequence 15, delimiter 1
ACK            slot 1, delimiter 1
EOF            7
IFS            intermission 3 (the minimum gap before the next frame)
============  ========================================  ==========================================

So an unstuffed base data frame is 44 + 8n bits (+ 3 IFS), an extended one 64 + 8n (+ 3).
Bit stuffing (ISO 11898-1 §10.5): from SOF through the CRC sequence, after five consecutive
bits of equal value the transmitter inserts one of the opposite value, and a stuff bit counts
towards the next run. The exact count needs the frame's bits, hence its CRC (§10.4.2.6:
generator x¹⁵ + x¹⁴ + x¹⁰ + x⁸ + x⁷ + x⁴ + x³ + 1, register initialised to 0). The worst case
over all payloads is ⌊(g − 1)/4⌋ stuff bits for g stuffable bits (34 + 8n base, 54 + 8n
extended; Davis, Burns, Bril & Lukkien 2007, "Controller Area Network (CAN) schedulability
analysis: refuted, revisited and revised", eq. 2).

Serial (asynchronous start–stop framing, e.g. 8N1 = 1 start + 8 data + no parity + 1 stop =
10 bit times per byte).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Final, Literal

import numpy as np

from hilbridge.units import NS_PER_S

__all__ = [
    "CAN_CRC15_POLY",
    "CanFrameBits",
    "FaultDecision",
    "FaultModel",
    "FaultProfile",
    "can_crc15",
    "can_frame_bits",
    "can_frame_time_ns",
    "can_worst_case_bits",
    "serial_bits_per_byte",
    "serial_byte_time_ns",
    "serial_time_ns",
]

#: CRC-15/CAN generator polynomial without the x¹⁵ term (ISO 11898-1 §10.4.2.6)
CAN_CRC15_POLY: Final = 0x4599
#: bits after the CRC sequence: CRC delimiter 1, ACK slot 1, ACK delimiter 1, EOF 7
_TRAILER_BITS: Final = 10
#: intermission between frames (ISO 11898-1 §10.4.5)
IFS_BITS: Final = 3
_MAX_STANDARD_ID: Final = 0x7FF
_MAX_EXTENDED_ID: Final = 0x1FFFFFFF


# -- CAN ------------------------------------------------------------------------------------


def can_crc15(bits: list[int]) -> int:
    """CRC-15/CAN of a bit sequence (ISO 11898-1 §10.4.2.6; register starts at 0)."""
    crc = 0
    for bit in bits:
        nxt = bit ^ ((crc >> 14) & 1)
        crc = (crc << 1) & 0x7FFF
        if nxt:
            crc ^= CAN_CRC15_POLY
    return crc


def _bits(value: int, width: int) -> list[int]:
    return [(value >> (width - 1 - i)) & 1 for i in range(width)]


def _data_length(dlc: int, remote: bool) -> int:
    if not 0 <= dlc <= 15:
        raise ValueError(f"DLC must be 0…15, got {dlc}")
    return 0 if remote else min(dlc, 8)


def _stuffable_bits(
    arbitration_id: int, data: bytes, *, extended: bool, remote: bool, dlc: int
) -> list[int]:
    """SOF through the last data bit (the CRC is computed over these), unstuffed."""
    n = _data_length(dlc, remote)
    if len(data) < n:
        raise ValueError(f"DLC {dlc} needs {n} data bytes, got {len(data)}")
    rtr = 1 if remote else 0
    bits = [0]  # SOF, dominant
    if extended:
        if not 0 <= arbitration_id <= _MAX_EXTENDED_ID:
            raise ValueError(f"extended id must be < 2**29, got {arbitration_id:#x}")
        bits += _bits(arbitration_id >> 18, 11)  # base id
        bits += [1, 1]  # SRR (recessive), IDE (recessive: extended)
        bits += _bits(arbitration_id & 0x3FFFF, 18)  # id extension
        bits += [rtr, 0, 0]  # RTR, r1, r0
    else:
        if not 0 <= arbitration_id <= _MAX_STANDARD_ID:
            raise ValueError(f"standard id must be < 2**11, got {arbitration_id:#x}")
        bits += _bits(arbitration_id, 11)
        bits += [rtr, 0, 0]  # RTR, IDE (dominant: base format), r0
    bits += _bits(dlc, 4)
    for byte in data[:n]:
        bits += _bits(byte, 8)
    return bits


def _count_stuff_bits(bits: list[int]) -> int:
    """Stuff bits a transmitter inserts into ``bits`` (ISO 11898-1 §10.5)."""
    stuffed = 0
    run_value, run = -1, 0
    for bit in bits:
        if bit == run_value:
            run += 1
        else:
            run_value, run = bit, 1
        if run == 5:
            stuffed += 1
            run_value, run = 1 - bit, 1  # the stuff bit starts the next run
    return stuffed


@dataclass(frozen=True)
class CanFrameBits:
    """The bit count of one classic CAN frame (ISO 11898-1 §10.4).

    ``unstuffed`` runs from SOF to the end of EOF; ``total`` adds the stuff bits and, with
    ``include_ifs``, the 3-bit intermission that must follow before the next frame.
    """

    unstuffed: int
    stuff_bits: int
    ifs: int

    @property
    def total(self) -> int:
        """Bits on the wire: unstuffed + stuff bits + intermission."""
        return self.unstuffed + self.stuff_bits + self.ifs


def can_frame_bits(
    arbitration_id: int,
    data: bytes = b"",
    *,
    extended: bool = False,
    remote: bool = False,
    dlc: int | None = None,
    include_ifs: bool = True,
) -> CanFrameBits:
    """Exact bit count of a classic CAN frame with these bytes, stuffing counted.

    :param dlc: the data length code (default ``len(data)``); a remote frame carries a DLC
        but no data field; DLC 9…15 mean 8 bytes in classic CAN.
    """
    code = len(data) if dlc is None else dlc
    head, n = _stuffable_int(arbitration_id, data, extended=extended, remote=remote, dlc=code)
    stuffable = (head << 15) | _crc15_int(head, n)
    return CanFrameBits(
        unstuffed=n + 15 + _TRAILER_BITS,
        stuff_bits=_count_stuff_int(stuffable, n + 15),
        ifs=IFS_BITS if include_ifs else 0,
    )


# The same bits, CRC and stuff count as _stuffable_bits, can_crc15 and _count_stuff_bits, a
# byte at a time from tables instead of a bit at a time from lists: a status frame's timing
# cost the thruster controller's tick some 30 µs (tests/transports/test_bus_model.py checks
# both ways agree).


def _stuffable_int(
    arbitration_id: int, data: bytes, *, extended: bool, remote: bool, dlc: int
) -> tuple[int, int]:
    """:func:`_stuffable_bits` as an integer (SOF the most significant bit) and its length."""
    n = _data_length(dlc, remote)
    if len(data) < n:
        raise ValueError(f"DLC {dlc} needs {n} data bytes, got {len(data)}")
    rtr = 1 if remote else 0
    if extended:
        if not 0 <= arbitration_id <= _MAX_EXTENDED_ID:
            raise ValueError(f"extended id must be < 2**29, got {arbitration_id:#x}")
        # SOF 0, base id 11, SRR 1, IDE 1, id extension 18, RTR, r1 0, r0 0, DLC 4
        v = ((arbitration_id >> 18) << 2 | 0b11) << 18 | (arbitration_id & 0x3FFFF)
        v = (v << 3 | rtr << 2) << 4 | dlc
        width = 1 + 11 + 2 + 18 + 3 + 4
    else:
        if not 0 <= arbitration_id <= _MAX_STANDARD_ID:
            raise ValueError(f"standard id must be < 2**11, got {arbitration_id:#x}")
        v = (arbitration_id << 3 | rtr << 2) << 4 | dlc  # SOF 0, id, RTR, IDE 0, r0 0, DLC
        width = 1 + 11 + 3 + 4
    if n:
        v = v << (8 * n) | int.from_bytes(data[:n], "big")
    return v, width + 8 * n


def _crc15_table() -> list[int]:
    table = []
    for i in range(256):
        r = i << 7
        for _ in range(8):
            r = (r << 1) ^ CAN_CRC15_POLY if r & 0x4000 else r << 1
            r &= 0x7FFF
        table.append(r)
    return table


_CRC15_TABLE: Final = _crc15_table()


def _crc15_int(bits: int, n: int) -> int:
    """:func:`can_crc15` of the ``n``-bit sequence ``bits`` (the first bit most significant):
    the leading ``n % 8`` bits one at a time, then whole bytes from the table."""
    crc = 0
    lead = n % 8
    for i in range(lead - 1, -1, -1):
        nxt = ((bits >> (n - lead + i)) & 1) ^ ((crc >> 14) & 1)
        crc = (crc << 1) & 0x7FFF
        if nxt:
            crc ^= CAN_CRC15_POLY
    table = _CRC15_TABLE
    for byte in (bits & ((1 << (n - lead)) - 1)).to_bytes((n - lead) // 8, "big"):
        crc = ((crc << 8) & 0x7FFF) ^ table[((crc >> 7) ^ byte) & 0xFF]
    return crc


def _stuff_step(state: int, value: int, width: int) -> tuple[int, int]:
    """Stuff bits in ``width`` bits of ``value`` (most significant first) from ``state``
    (run value × 8 + run length; 16 before the first bit), and the state after."""
    run_value, run = (-1, 0) if state == 16 else divmod(state, 8)
    stuffed = 0
    for i in range(width - 1, -1, -1):
        bit = (value >> i) & 1
        if bit == run_value:
            run += 1
        else:
            run_value, run = bit, 1
        if run == 5:
            stuffed += 1
            run_value, run = 1 - bit, 1
    return stuffed, run_value * 8 + run


#: (state << 8 | byte) → stuff bits << 5 | the state after (_stuff_step of 8 bits)
_STUFF_TABLE: Final = [
    (lambda st: st[0] << 5 | st[1])(_stuff_step(state, byte, 8))
    for state in range(17)
    for byte in range(256)
]


def _count_stuff_int(bits: int, n: int) -> int:
    """:func:`_count_stuff_bits` of the ``n``-bit sequence ``bits``."""
    lead = n % 8
    stuffed, state = _stuff_step(16, bits >> (n - lead), lead)
    table = _STUFF_TABLE
    for byte in (bits & ((1 << (n - lead)) - 1)).to_bytes((n - lead) // 8, "big"):
        got = table[state << 8 | byte]
        stuffed += got >> 5
        state = got & 31
    return stuffed


def can_worst_case_bits(
    n_bytes: int, *, extended: bool = False, include_ifs: bool = True
) -> CanFrameBits:
    """Largest bit count of a frame with ``n_bytes`` data bytes over all ids and payloads:
    ⌊(g − 1)/4⌋ stuff bits for g = 34 + 8n (base) or 54 + 8n (extended) stuffable bits
    (Davis et al. 2007, eq. 2). A remote frame is the case ``n_bytes = 0``."""
    if not 0 <= n_bytes <= 8:
        raise ValueError(f"a classic CAN frame carries 0…8 bytes, got {n_bytes}")
    g = (54 if extended else 34) + 8 * n_bytes
    return CanFrameBits(
        unstuffed=g + _TRAILER_BITS,
        stuff_bits=(g - 1) // 4,
        ifs=IFS_BITS if include_ifs else 0,
    )


def _bits_to_ns(bits: int, bit_rate: float) -> int:
    if bit_rate <= 0:
        raise ValueError(f"bit rate must be > 0, got {bit_rate}")
    return round(bits * NS_PER_S / bit_rate)


def can_frame_time_ns(
    bitrate: float,
    arbitration_id: int,
    data: bytes = b"",
    *,
    extended: bool = False,
    remote: bool = False,
    dlc: int | None = None,
    include_ifs: bool = True,
) -> int:
    """Time the frame holds the bus at ``bitrate`` bit/s, stuffing counted, in ns."""
    bits = can_frame_bits(
        arbitration_id, data, extended=extended, remote=remote, dlc=dlc, include_ifs=include_ifs
    )
    return _bits_to_ns(bits.total, bitrate)


# -- serial ---------------------------------------------------------------------------------


def serial_bits_per_byte(
    data_bits: int = 8, parity: Literal["N", "E", "O"] = "N", stop_bits: float = 1
) -> float:
    """Bit times per character of asynchronous framing: start + data + parity + stop
    (8N1 → 10)."""
    if data_bits not in (5, 6, 7, 8):
        raise ValueError(f"data bits must be 5…8, got {data_bits}")
    if stop_bits not in (1, 1.5, 2):
        raise ValueError(f"stop bits must be 1, 1.5 or 2, got {stop_bits}")
    return 1 + data_bits + (0 if parity == "N" else 1) + stop_bits


def serial_byte_time_ns(
    baud: float,
    data_bits: int = 8,
    parity: Literal["N", "E", "O"] = "N",
    stop_bits: float = 1,
) -> int:
    """Time one character occupies the line at ``baud`` (8N1: 10 bit times), in ns."""
    return serial_time_ns(1, baud, data_bits, parity, stop_bits)


def serial_time_ns(
    n_bytes: int,
    baud: float,
    data_bits: int = 8,
    parity: Literal["N", "E", "O"] = "N",
    stop_bits: float = 1,
) -> int:
    """Time ``n_bytes`` back to back occupy the line, in ns (rounded once, no drift)."""
    if baud <= 0:
        raise ValueError(f"baud must be > 0, got {baud}")
    per_byte = serial_bits_per_byte(data_bits, parity, stop_bits)
    return round(n_bytes * per_byte * NS_PER_S / baud)


# -- faults ---------------------------------------------------------------------------------


@dataclass(frozen=True)
class FaultProfile:
    """Faults injected on one transport; every field defaults to "none".

    A table of a bridge profile (loadable with :func:`hilbridge.profiles.loader.build`)::

        [can.faults]
        latency_s = 0.002        # added to every frame
        jitter_s = 0.0005        # uniform: ± jitter_s; normal: standard deviation
        jitter = "uniform"       # or "normal"
        drop_probability = 0.01  # each frame independently
    """

    latency_s: float = 0.0
    jitter_s: float = 0.0
    jitter: Literal["uniform", "normal"] = "uniform"
    drop_probability: float = 0.0

    def problems(self) -> list[tuple[str, str]]:
        """Physical problems as (key, message) pairs, for the profile loader."""
        out = []
        if self.latency_s < 0:
            out.append(("latency_s", f"must be >= 0, got {self.latency_s}"))
        if self.jitter_s < 0:
            out.append(("jitter_s", f"must be >= 0, got {self.jitter_s}"))
        if not 0.0 <= self.drop_probability <= 1.0:
            out.append(("drop_probability", f"must be in [0, 1], got {self.drop_probability}"))
        return out

    @property
    def active(self) -> bool:
        """True if this profile changes anything."""
        return self.latency_s > 0 or self.jitter_s > 0 or self.drop_probability > 0


@dataclass(frozen=True)
class FaultDecision:
    """What the fault model decided for one frame or write; the caller logs it to /events.

    ``index`` counts the decisions of the model from 0; ``t_ns`` is when the item was offered
    and ``deliver_ns`` when it may leave (``t_ns + delay_ns``), or ``None`` if dropped.
    """

    transport: str
    index: int
    t_ns: int
    dropped: bool
    delay_ns: int

    @property
    def deliver_ns(self) -> int | None:
        """Model time the item may be delivered; ``None`` if it was dropped."""
        return None if self.dropped else self.t_ns + self.delay_ns

    @property
    def is_fault(self) -> bool:
        """True if the item is dropped or delayed (worth an /events entry)."""
        return self.dropped or self.delay_ns > 0

    def message(self) -> str:
        """One line for /events, e.g. ``can: fault #12 dropped``."""
        if self.dropped:
            return f"{self.transport}: fault #{self.index} dropped"
        return f"{self.transport}: fault #{self.index} delayed {self.delay_ns / 1e3:.1f} µs"


class FaultModel:
    """Seeded faults of one transport: each :meth:`decide` is one independent decision.

    Delay = ``latency_s`` + jitter (uniform on [−jitter_s, +jitter_s] or normal with standard
    deviation ``jitter_s``), clamped at 0 — a frame never leaves before it was sent. Jitter
    may reorder items whose offers are closer than the jitter; a transport that must keep
    order (CAN: one queue per node) delivers no earlier than the previous item.
    The random numbers come from ``rng`` only (one stream per transport, hilbridge.seeding).
    """

    def __init__(self, profile: FaultProfile, rng: np.random.Generator, transport: str) -> None:
        bad = profile.problems()
        if bad:
            key, problem = bad[0]
            raise ValueError(f"{transport}: {key}: {problem}")
        self.profile = profile
        self.transport = transport
        self._rng = rng
        self._latency_ns = round(profile.latency_s * NS_PER_S)
        self._jitter_ns = profile.jitter_s * NS_PER_S
        self._index = 0
        self.dropped = 0

    def decide(self, t_ns: int) -> FaultDecision:
        """The decision for one item offered at model time ``t_ns``."""
        p = self.profile
        dropped = p.drop_probability > 0 and bool(self._rng.random() < p.drop_probability)
        delay = self._latency_ns
        if not dropped and self._jitter_ns > 0:
            if p.jitter == "uniform":
                j = self._rng.uniform(-self._jitter_ns, self._jitter_ns)
            else:
                j = self._rng.normal(0.0, self._jitter_ns)
            delay = max(0, round(delay + j))
        decision = FaultDecision(self.transport, self._index, t_ns, dropped, delay)
        self._index += 1
        self.dropped += dropped
        return decision

    @property
    def decisions(self) -> int:
        """How many decisions were made so far."""
        return self._index
