"""Speed controllers driven by PWM: the pulse width each thruster gets → the thrust it makes.

The curve is the vehicle profile's ``[esc]`` table (:class:`~hilbridge.profiles.vehicle.
EscProfile`), e.g. Blue Robotics' T200 bollard-thrust data with its Basic ESC at 16 V: linear
between the measured points, exactly 0 N inside the dead band (whose edges are points at 0 N),
held at the end values beyond the table (the ESC clamps its input), and 0 N for a pulse outside
the signal range (no pulse at all, e.g. a 0 in an autopilot's servo packet for an unused
channel). A thruster marked ``reversed`` makes, for pulse p, the thrust of the mirrored pulse
2·p_neutral − p: a motor spinning the other way gives the propeller's weaker reverse thrust at
full forward stick, as on the real vehicle.

Positive thrust is along the thruster's ``direction`` e_i, as everywhere in the model
(τ = B·T). Pure: no state, no clock.
"""

from __future__ import annotations

import bisect
from collections.abc import Sequence

from hilbridge.profiles.vehicle import EscProfile, VehicleProfile


class EscCurve:
    """One PWM → thrust curve (the table with the dead band's edges added)."""

    def __init__(self, profile: EscProfile) -> None:
        self.profile = profile
        lo, hi = profile.dead_band_us
        table = list(zip(profile.pwm_us, profile.thrust_n, strict=True))
        edges = [(e, 0.0) for e in dict.fromkeys((lo, hi)) if e not in profile.pwm_us]
        points = sorted(table + edges)
        self._pwm = [p for p, _ in points]
        self._thrust = [t for _, t in points]
        self.neutral_us = profile.neutral_us
        self.dead_band_us = (lo, hi)
        self.signal_range_us = profile.signal_range_us

    def thrust(self, pwm_us: float, reversed: bool = False) -> float:
        """Thrust (N, along e_i) for a pulse of ``pwm_us`` µs."""
        s_lo, s_hi = self.signal_range_us
        if not s_lo <= pwm_us <= s_hi:
            return 0.0  # no pulse: the ESC commands nothing
        p = 2.0 * self.neutral_us - pwm_us if reversed else float(pwm_us)
        lo, hi = self.dead_band_us
        if lo <= p <= hi:
            return 0.0
        xs, ys = self._pwm, self._thrust
        if p <= xs[0]:
            return ys[0]
        if p >= xs[-1]:
            return ys[-1]
        k = bisect.bisect_right(xs, p)  # xs[k-1] <= p < xs[k]
        x0, x1, y0, y1 = xs[k - 1], xs[k], ys[k - 1], ys[k]
        return y0 + (y1 - y0) * (p - x0) / (x1 - x0)


class EscMap:
    """Every thruster of a vehicle on its servo channel: servo pulses → thrust per thruster."""

    def __init__(self, vehicle: VehicleProfile) -> None:
        if vehicle.esc is None:
            raise ValueError(
                f"vehicle {vehicle.vehicle.name!r} ({vehicle.source or 'no file'}) has no [esc] "
                "table: it is not driven by PWM"
            )
        self.curve = EscCurve(vehicle.esc)
        self.names = vehicle.thruster_names
        #: 0-based index into a servo packet's channels, per thruster
        self.channels = tuple(c - 1 for c in vehicle.pwm_channels)
        self.reversed = tuple(t.reversed for t in vehicle.thrusters)
        self._pairs = tuple(zip(self.channels, self.reversed, strict=True))
        self._last_channel = max(self.channels, default=-1)
        # the curve's value per pulse, remembered: an autopilot sends whole microseconds (a
        # servo packet's uint16), so a frame costs a dict lookup per thruster, not a search
        memo = {rev: _Memo(self.curve, rev) for rev in (False, True)}
        self._lookup = tuple((memo[rev], c) for c, rev in self._pairs)

    def thrust(self, index: int, pwm_us: float) -> float:
        """Thrust (N) of thruster ``index`` (profile order) for a pulse on its channel."""
        return self.curve.thrust(pwm_us, self.reversed[index])

    def thrusts(self, channels_us: Sequence[float]) -> tuple[float, ...]:
        """Thrust per thruster (profile order) from all servo channels' pulses (channel 1
        first); a thruster whose channel is beyond the packet gets no pulse (0 N)."""
        if len(channels_us) > self._last_channel:  # every thruster's channel is in the packet
            return tuple([memo[channels_us[c]] for memo, c in self._lookup])
        n = len(channels_us)
        return tuple(memo[channels_us[c]] if c < n else 0.0 for memo, c in self._lookup)


#: at most this many pulses remembered per direction (a servo packet's pulses are uint16s:
#: at most 65 536; other callers may pass any float)
MEMO_PULSES = 1 << 16


class _Memo(dict[float, float]):
    """One direction's thrust per pulse (:meth:`EscCurve.thrust`), computed at its first use."""

    def __init__(self, curve: EscCurve, reversed: bool) -> None:
        super().__init__()
        self.curve, self.reversed = curve, reversed

    def __missing__(self, pwm_us: float) -> float:
        thrust = self.curve.thrust(pwm_us, self.reversed)
        if len(self) < MEMO_PULSES:
            self[pwm_us] = thrust
        return thrust
