"""The ``/truth/state`` message, formatted by hand: it is written at every physics step.

A %-format with 12 significant digits is several times faster than ``json.dumps`` of a dict and
about 3× faster than the shortest round-trip repr; 1e-12 relative is far below any model or
sensor error. Time ``t`` keeps its full repr (13+ digits at an hour of nanoseconds).
"""

from __future__ import annotations

import json
import struct
from typing import Any

#: significant digits of the logged state
TRUTH_DIGITS = 12


def truth_format(n_thrusters: int) -> str:
    """The %-format of one ``hilbridge.TruthState``: t, then 6 + 6 + 6 + n + 6 + 3 numbers.

    Registers its :class:`TailMemo` in :data:`FORMATTERS`."""
    fmt = _truth_format(n_thrusters)
    if fmt not in FORMATTERS:
        FORMATTERS[fmt] = TailMemo(fmt, 19, ',"thrust":').format
    return fmt


def _truth_format(n_thrusters: int) -> str:

    def arr(n: int) -> str:
        return "[" + ",".join([f"%.{TRUTH_DIGITS}g"] * n) + "]"

    return (
        '{"t":%r,"eta":'
        + arr(6)
        + ',"nu":'
        + arr(6)
        + ',"nu_dot":'
        + arr(6)
        + ',"thrust":'
        + arr(n_thrusters)
        + ',"tau":'
        + arr(6)
        + ',"current_ned":'
        + arr(3)
        + "}"
    )


def pose_format(frame_id: str) -> str:
    """The %-format of one ``foxglove.PoseInFrame`` (``/truth/pose``, the structure of
    :data:`hilbridge.log.schemas.POSE_IN_FRAME_SCHEMA`): sec, nsec, then position x, y, z [m]
    and the orientation quaternion x, y, z, w."""
    g = f"%.{TRUTH_DIGITS}g"
    return (
        '{"timestamp":{"sec":%d,"nsec":%d},"frame_id":'
        + json.dumps(frame_id)
        + ',"pose":{"position":{"x":'
        + g
        + ',"y":'
        + g
        + ',"z":'
        + g
        + '},"orientation":{"x":'
        + g
        + ',"y":'
        + g
        + ',"z":'
        + g
        + ',"w":'
        + g
        + "}}}"
    )


class TailMemo:
    """``fmt % values`` for a format whose last values often repeat from one message to the
    next: the truth's thrust, τ and current, constant while a command holds (the thrust reaches
    its command to the last bit a few time constants after a step) and a third of its numbers.

    The format is cut before ``cut`` (after the first ``n_head`` values). A tail that differs
    from the last one (the usual case while the thrust still lags its command: most steps of a
    stepped mission) is seen by one tuple comparison and the whole format is used, nothing
    kept; a tail equal to the last one is packed as doubles, so that only bit-equal values
    reuse its text (0.0 and -0.0 compare equal but print differently). The result is
    ``fmt % values`` exactly.
    """

    __slots__ = ("_fmt", "_head", "_key", "_last", "_n", "_pack", "_tail", "_text")

    def __init__(self, fmt: str, n_head: int, cut: str) -> None:
        at = fmt.index(cut)
        self._fmt, self._head, self._tail, self._n = fmt, fmt[:at], fmt[at:], n_head
        self._pack = struct.Struct(f"<{self._tail.count('%')}d").pack
        #: the last tail, its bits (None until a repeat needed them) and its text (None: not
        #: made yet)
        self._last: tuple[Any, ...] = ()
        self._key: bytes | None = None
        self._text: str | None = None

    def format(self, values: tuple[Any, ...]) -> str:
        n = self._n
        tail = values[n:]
        if tail == self._last:
            try:
                key = self._pack(*tail)
                if self._key is None:
                    self._key = self._pack(*self._last)
            except struct.error:  # not numbers: the plain format says what is wrong
                return self._fmt % values
            if key == self._key:
                text = self._text
                if text is None:
                    text = self._text = self._tail % tail
                return self._head % values[:n] + text
        self._last, self._key, self._text = tail, None, None
        return self._fmt % values


#: a format's faster formatter, ``f(values) == fmt % values`` (the writers of formatted
#: messages look their format up here)
FORMATTERS: dict[str, Any] = {}
