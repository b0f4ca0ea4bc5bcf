"""When each MAVLink telemetry message is due, at the rates a ground station can change.

Pure bookkeeping in model time (no sockets, no clock): the bridge profile's ``rates_hz``,
MAV_CMD_SET_MESSAGE_INTERVAL / GET_MESSAGE_INTERVAL and ArduSub's REQUEST_DATA_STREAM groups
(:data:`hilbridge.protocols.mavlink_telemetry.STREAM_GROUPS`).
"""

from __future__ import annotations

import math
from collections.abc import Mapping

from hilbridge.protocols.mavlink_telemetry import (
    DEFAULT_RATES_HZ,
    MESSAGE_IDS,
    MESSAGE_NAMES,
    STREAM_GROUPS,
    period_ns,
    rate_problems,
)
from hilbridge.units import NS_PER_S

#: each stream's phase on the grid by default (s after each whole period from the start): every
#: stream on a tick of its own — the real-time bridge staggers the sensors one tick apart (the
#: vehicle profile's sensor i at i ms: the serial sensors' sentences on 1–5 and 7 mod 100, the
#: GPS's at 5 ms of each second, the 30 Hz sonar's also on 40/41 and 73/74), the thruster
#: controller's status round on the 7 ticks from 10 ms (its ``status_offset_s``), so that no
#: tick carries two heavy jobs (docs/protocols.md §11). The 4 Hz VFR_HUD falls at 35, 285, 535,
#: 785 ms: on 35 and 85 mod 100, where nothing else is (at 5 ms it met the GPS's sentences)
DEFAULT_OFFSETS_S: dict[str, float] = {
    "ATTITUDE": 0.020,
    "SCALED_IMU": 0.030,
    "SCALED_PRESSURE": 0.040,
    "LOCAL_POSITION_NED": 0.060,
    "GLOBAL_POSITION_INT": 0.070,
    "SERVO_OUTPUT_RAW": 0.080,
    "VFR_HUD": 0.035,
    "HEARTBEAT": 0.050,
    "SYS_STATUS": 0.150,
    "SYSTEM_TIME": 0.250,
}


def offset_problems(
    offsets_s: Mapping[str, float], rates_hz: Mapping[str, float] | None = None
) -> list[tuple[str, str]]:
    """What is wrong with a profile's ``offsets_s`` (key, problem): a message we do not send, or
    an offset outside [0, the message's period)."""
    rates = dict(DEFAULT_RATES_HZ)
    rates.update(rates_hz or {})
    out = []
    for name, off in offsets_s.items():
        key = f"offsets_s.{name}"
        if name not in MESSAGE_IDS:
            out.append((key, f"not a message we send ({', '.join(MESSAGE_IDS)})"))
            continue
        p = period_ns(rates[name])
        if not (math.isfinite(off) and off >= 0 and (not p or round(off * NS_PER_S) < p)):
            out.append((key, f"must be >= 0 and below the message's period, got {off}"))
    return out


class _Slot:
    __slots__ = ("due_ns", "period_ns")

    def __init__(self, period: int, due_ns: int) -> None:
        self.period_ns = period
        self.due_ns = due_ns


class MessageSchedule:
    """When each telemetry message is due: absolute integer-ns deadlines in model time, the
    next due = the previous due + the period, so rates never drift.

    At most one of each message per :meth:`due` call: a rate above the caller's tick rate is
    capped at it, and the deadlines it misses are counted in :attr:`skipped` (the grid is
    kept: the next deadline is the first on it after now). Each stream's grid starts at
    ``start_ns`` plus its offset (``offsets_s`` over :data:`DEFAULT_OFFSETS_S`), so the streams
    fall on ticks of their own. A rate changed at run time starts a new grid at the time of the
    change (the first message goes out at once).
    """

    def __init__(
        self,
        rates_hz: Mapping[str, float] | None = None,
        start_ns: int = 0,
        offsets_s: Mapping[str, float] | None = None,
    ) -> None:
        rates = dict(DEFAULT_RATES_HZ)
        rates.update(rates_hz or {})
        offsets = dict(DEFAULT_OFFSETS_S)
        offsets.update(offsets_s or {})
        # a default offset a changed rate's period no longer holds wraps into it
        problems = rate_problems(rates) + offset_problems(offsets_s or {}, rates)
        if problems:
            raise ValueError("; ".join(f"{k}: {p}" for k, p in problems))
        #: the configured periods, what "default" (interval 0) returns to
        self.defaults = {name: period_ns(rates[name]) for name in MESSAGE_IDS}
        self._slots = {
            name: _Slot(p, start_ns + (round(offsets[name] * NS_PER_S) % p if p else 0))
            for name, p in self.defaults.items()
        }
        self.skipped = 0
        self._update_next()

    def period_of(self, name: str) -> int:
        """The current period (ns), 0 when off."""
        return self._slots[name].period_ns

    def rate_hz(self, name: str) -> float:
        p = self._slots[name].period_ns
        return NS_PER_S / p if p else 0.0

    def _update_next(self) -> None:
        dues = [s.due_ns for s in self._slots.values() if s.period_ns]
        self.next_due_ns = min(dues) if dues else 2**63 - 1

    def set_period(self, name: str, period: int, t_ns: int) -> None:
        """Send ``name`` every ``period`` ns (0: never) from ``t_ns`` on; the same period
        again changes nothing (ground stations repeat their requests)."""
        slot = self._slots[name]
        if period != slot.period_ns:
            slot.period_ns, slot.due_ns = max(0, period), t_ns
            self._update_next()

    def set_interval_us(self, msgid: int, interval_us: float, t_ns: int) -> bool:
        """MAV_CMD_SET_MESSAGE_INTERVAL: −1 disables, 0 restores the configured rate, > 0 is
        the interval (µs). False (the command is denied) for a message we do not send or an
        interval that means nothing."""
        name = MESSAGE_NAMES.get(msgid)
        if name is None or not math.isfinite(interval_us):
            return False
        interval = round(interval_us)
        if interval == -1:
            self.set_period(name, 0, t_ns)
        elif interval == 0:
            self.set_period(name, self.defaults[name], t_ns)
        elif interval > 0:
            self.set_period(name, interval * 1000, t_ns)
        else:
            return False
        return True

    def interval_us(self, msgid: int) -> int:
        """MESSAGE_INTERVAL.interval_us: −1 disabled, 0 not available, else the interval."""
        name = MESSAGE_NAMES.get(msgid)
        if name is None:
            return 0
        p = self._slots[name].period_ns
        return p // 1000 if p else -1

    def request_stream(
        self, stream_id: int, rate_hz: float, start: bool, t_ns: int
    ) -> tuple[str, ...]:
        """REQUEST_DATA_STREAM, as ArduPilot reads it: start at ``rate_hz`` (a rate of 0
        stops) or stop; returns the messages of the group (none for an unknown stream)."""
        names = STREAM_GROUPS.get(stream_id, ())
        period = period_ns(rate_hz) if start else 0
        for name in names:
            self.set_period(name, period, t_ns)
        return names

    def due(self, t_ns: int) -> list[str]:
        """The messages due at ``t_ns`` (each at most once), advancing their deadlines."""
        if t_ns < self.next_due_ns:
            return []
        out = []
        for name, slot in self._slots.items():
            p = slot.period_ns
            if p and slot.due_ns <= t_ns:
                out.append(name)
                slot.due_ns += p
                if slot.due_ns <= t_ns:  # behind by more than a period: keep the grid
                    missed = (t_ns - slot.due_ns) // p + 1
                    self.skipped += missed
                    slot.due_ns += missed * p
        self._update_next()
        return out
