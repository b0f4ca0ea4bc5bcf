"""ADXL202 dual-axis accelerometer, duty-cycle output (ADXL202/ADXL210 datasheet Rev B; Analog
Devices AN-604, "Using the ADXL202 Duty Cycle Output").

Per axis, one sample per PWM period T2 = R_SET / 125 MΩ:

1. the specific force at the mounting point (:func:`~hilbridge.sensors.mounting.specific_force`)
   along the sensor axis, in g — so tilt reads g·sin θ as on the real part;
2. the first-order filter set by C_X / C_Y, f_-3dB ≈ 5 µF / C, fed with white noise of the
   datasheet's density N. Discretised exactly at T2 (input held over the period):

       s_k = a·s_(k−1) + (1 − a)·x_k + σ·√(1 − a²)·n_k,   a = exp(−2π f_-3dB T2),

   with σ = N·√(π/2 · f_-3dB), the noise of a first-order filter (its noise bandwidth is
   π/2 · f_-3dB);
3. saturation at ±full scale, then duty = zero_g + sensitivity·s (per-axis values);
4. the capture counter (AN-604): a free-running counter of clock f_c captures the falling edge
   (T1) and the next rising edge (T2), so each count is ⌊phase + T·f_c⌋ and the phase walks by
   T2·f_c per period; a clock error scales T1 and T2 alike and cancels in their ratio;
5. the decoder of the onboard software: a = (T1/T2 − zero_g′) / sensitivity′ with its own
   calibration (the profile's ``decoder_*``, by default the part's values).
"""

from __future__ import annotations

import math
from typing import Any, ClassVar, NamedTuple

import numpy as np

from hilbridge.model.truth import Truth
from hilbridge.profiles.sensors import Adxl202Profile
from hilbridge.sensors.base import Sensor, Site
from hilbridge.sensors.mounting import mount_rotation
from hilbridge.sensors.noise import Normals
from hilbridge.units import NS_PER_S, STANDARD_GRAVITY_M_S2

#: f_-3dB = 5 µF / C (datasheet: the filter's 32 kΩ internal resistor)
BANDWIDTH_UF_HZ = 5.0

_T2_FORMAT = "%.9g"
_FORMAT = (
    '{"t":%.9f,"duty_x":%.9g,"duty_y":%.9g,"t2":%.9g,"t1_counts_x":%d,"t1_counts_y":%d,'
    '"t2_counts":%d,"accel":[%.9g,%.9g],"specific_force":[%.9g,%.9g]}'
)
sin, cos, copysign = math.sin, math.cos, math.copysign
#: decoded-acceleration texts kept per axis (a counter's noise gives a few hundred pairs)
_TEXTS_KEPT = 4096


class Adxl202Reading(NamedTuple):
    """One PWM period of both axes.

    A named tuple, not a dataclass: :meth:`Adxl202.sample` makes one at every physics step,
    and ``tuple.__new__`` builds it in one call where a frozen dataclass sets nine slots
    (``_fields`` and ``_replace`` stand for ``dataclasses.fields`` and ``replace``)."""

    t_ns: int
    #: T1/T2 of the analog PWM output, per axis
    duty_x: float
    duty_y: float
    #: the period (s)
    t2: float
    #: the capture counter's counts of T1 (per axis) and of T2
    t1_counts_x: int
    t1_counts_y: int
    t2_counts: int
    #: what the decoder gets from the counts, sensor x and y (m/s²)
    accel: tuple[float, float]
    #: the true specific force along sensor x and y, for reference (m/s²)
    specific_force: tuple[float, float]

    def to_json(self) -> bytes:
        fmt, values = self.json_form()
        return (fmt % values).encode()

    def json_form(self) -> tuple[str, tuple[float | int, ...]]:
        """``to_json()`` as (format, values), ``to_json() == (format % values).encode()``: a
        message the recorder process may format (:func:`hilbridge.log.deferred.writer`'s
        ``write_format``), off the tick that makes a reading every physics step."""
        # the tuple unpacked: a named tuple's field getters cost more than a slot's
        t_ns, dx, dy, t2, c1x, c1y, c2, (ax, ay), (fx, fy) = self
        return _FORMAT, (t_ns / NS_PER_S, dx, dy, t2, c1x, c1y, c2, ax, ay, fx, fy)


#: ``_new(Adxl202Reading, fields)`` is ``Adxl202Reading(*fields)`` without the named tuple's
#: Python-level ``__new__``
_new = tuple.__new__


def filter_pole(bandwidth_hz: float, t2_s: float) -> float:
    """a = exp(−2π f_-3dB T2): the filter's memory over one period."""
    return math.exp(-2.0 * math.pi * bandwidth_hz * t2_s)


def noise_sigma_g(noise_density_ug_rthz: float, bandwidth_hz: float) -> float:
    """σ = N·√(π/2 · f_-3dB) (g): white noise through a first-order filter."""
    return noise_density_ug_rthz * 1e-6 * math.sqrt(0.5 * math.pi * bandwidth_hz)


class Adxl202(Sensor[Adxl202Reading]):
    name: ClassVar[str] = "adxl202"
    schema_name: ClassVar[str] = "hilbridge.sensors.Adxl202"

    def __init__(self, profile: Adxl202Profile, site: Site, rng: np.random.Generator) -> None:
        self.profile = profile
        self.period_ns = round(profile.t2_s * NS_PER_S)
        self.t2_s = self.period_ns / NS_PER_S
        self._g = site.gravity_m_s2
        self._r = profile.position_m
        rot = mount_rotation(profile.orientation_deg)
        # the sensor's x and y axes in body axes (columns of R_bs)
        self._ax = (rot[0][0], rot[1][0], rot[2][0])
        self._ay = (rot[0][1], rot[1][1], rot[2][1])
        self.bandwidth_hz = (BANDWIDTH_UF_HZ / profile.c_x_uf, BANDWIDTH_UF_HZ / profile.c_y_uf)
        self._a = tuple(filter_pole(f, self.t2_s) for f in self.bandwidth_hz)
        self.noise_sigma_g = tuple(
            noise_sigma_g(profile.noise_density_ug_rthz, f) for f in self.bandwidth_hz
        )
        self._b = tuple(
            s * math.sqrt(1.0 - a * a) for s, a in zip(self.noise_sigma_g, self._a, strict=True)
        )
        self._zero = profile.zero_g_duty
        self._sens = profile.sensitivity_per_g
        self._dec_zero = profile.decoder_zero_g_duty or profile.zero_g_duty
        self._dec_sens = profile.decoder_sensitivity_per_g or profile.sensitivity_per_g
        self._fs = profile.full_scale_g
        clock = profile.counter_clock_hz * (1.0 + 1e-6 * profile.counter_clock_error_ppm)
        self.counts_per_period = self.t2_s * clock
        self._phase = 0.0
        self._state: tuple[float, float] | None = None
        self._normal = Normals(rng)
        #: the message's format with the constant T2 in it (one float fewer to format a sample)
        #: and the decoded accelerations as text (:meth:`_accel_text`)
        self._format = _FORMAT.replace('"t2":%.9g', '"t2":' + _T2_FORMAT % self.t2_s).replace(
            '"accel":[%.9g,%.9g]', '"accel":[%s,%s]'
        )
        # the constants _measure reads, in a few flat tuples unpacked once per sample (five
        # attribute loads instead of fifteen, and no indexing); 1 − a is the float it computed
        (ax, ay), b = self._a, self._b
        self._lever = (*self._r, self._g)
        self._axes = (*self._ax, *self._ay)
        self._filter = (ax, 1.0 - ax, b[0], ay, 1.0 - ay, b[1])
        self._output = (self._fs, *self._zero, *self._sens, self.counts_per_period)
        self._decoder = (*self._dec_zero, *self._dec_sens)
        #: sensor x and y along body x and y (a level mount): see _measure
        self._level = self._ax[0] == 1.0 == self._ay[1] and not any(
            (*self._ax[1:], self._ay[0], self._ay[2])
        )
        #: the sign of R_bs's (x, y) entry (a level mount's ±0): 0·f0 is +0 iff f0 has it
        self._uy0_up = math.copysign(1.0, self._ay[0]) > 0.0
        #: (T1 counts, T2 counts) → the decoded acceleration's text, per axis
        self._texts: tuple[dict[tuple[int, int], str], dict[tuple[int, int], str]] = ({}, {})

    def sample(self, truth: Truth, t_ns: int) -> Adxl202Reading:
        dx, dy, c1x, c1y, c2, fx, fy = self._measure(truth, t_ns)
        dzx, dzy, dsx, dsy = self._decoder
        return _new(
            Adxl202Reading,
            (
                t_ns,
                dx,
                dy,
                self.t2_s,
                c1x,
                c1y,
                c2,
                (
                    (c1x / c2 - dzx) / dsx * STANDARD_GRAVITY_M_S2,
                    (c1y / c2 - dzy) / dsy * STANDARD_GRAVITY_M_S2,
                ),
                (fx, fy),
            ),
        )

    def sample_formed(
        self, truth: Truth, t_ns: int
    ) -> tuple[Adxl202Reading, str, tuple[float | int, ...]]:
        """:meth:`sample` and its reading's :meth:`~Adxl202Reading.json_form` in one call:
        (reading, format, values), the same reading and the same (format, values). The
        emulator's step at every tick: a reading for the devices, its JSON formatted by the
        recorder process (:meth:`hilbridge.sensors.suite.SensorSuite.sample_hot`)."""
        dx, dy, c1x, c1y, c2, fx, fy = self._measure(truth, t_ns)
        dzx, dzy, dsx, dsy = self._decoder
        ax = (c1x / c2 - dzx) / dsx * STANDARD_GRAVITY_M_S2
        ay = (c1y / c2 - dzy) / dsy * STANDARD_GRAVITY_M_S2
        t2 = self.t2_s
        return (
            _new(Adxl202Reading, (t_ns, dx, dy, t2, c1x, c1y, c2, (ax, ay), (fx, fy))),
            _FORMAT,
            (t_ns / NS_PER_S, dx, dy, t2, c1x, c1y, c2, ax, ay, fx, fy),
        )

    def sample_json(self, truth: Truth, t_ns: int) -> bytes:
        # the suite's path at 1 kHz: the same message without building the dataclass
        return (self._format % self._values(truth, t_ns)).encode()

    def sample_form(self, truth: Truth, t_ns: int) -> tuple[str, tuple[Any, ...]]:
        """:meth:`sample_json` as (format, values), ``sample_json == (format %
        values).encode()``: what the suite hands a recorder process to format
        (:meth:`~hilbridge.log.sink.RecorderLink.write_format`), off the loop."""
        return self._format, self._values(truth, t_ns)

    def _values(self, truth: Truth, t_ns: int) -> tuple[Any, ...]:
        """The message's values: time, duties, counts, the decoder's accelerations as text."""
        dx, dy, c1x, c1y, c2, fx, fy = self._measure(truth, t_ns)
        tx, ty = self._texts
        ax = tx.get((c1x, c2))
        if ax is None:
            ax = self._accel_text(0, c1x, c2)
        ay = ty.get((c1y, c2))
        if ay is None:
            ay = self._accel_text(1, c1y, c2)
        return (t_ns / NS_PER_S, dx, dy, c1x, c1y, c2, ax, ay, fx, fy)

    def _accel_text(self, axis: int, t1: int, t2: int) -> str:
        """The decoder's acceleration from the counts, as the message has it (``%.9g``), kept
        for the next sample with the same counts: the decoder's output is a function of the
        two counts alone, and with the counter's noise a few hundred pairs recur all run
        (the memo starts again past :data:`_TEXTS_KEPT` pairs)."""
        zero, sens = self._decoder[axis], self._decoder[2 + axis]
        text = "%.9g" % ((t1 / t2 - zero) / sens * STANDARD_GRAVITY_M_S2)
        memo = self._texts[axis]
        if len(memo) >= _TEXTS_KEPT:
            memo.clear()
        memo[(t1, t2)] = text
        return text

    def _measure(self, truth: Truth, t_ns: int) -> tuple[float, float, int, int, int, float, float]:
        """duty x and y, the counts T1 x, T1 y and T2, and the specific force along sensor x
        and y (m/s²)."""
        # specific_force(truth, self._r, self._g) written out here (the same expressions, so
        # the same floats): this runs at every physics step, and the call and its tuple were
        # a fifth of the sample
        x, y, z, g = self._lever
        u, v, w, p, q, rr = truth.nu
        du, dv, dw, dp, dq, dr = truth.nu_dot
        eta = truth.eta
        phi, theta = eta[3], eta[4]
        cx, cy, cz = q * z - rr * y, rr * x - p * z, p * y - q * x
        # sin(±0) = ±0 and cos(±0) = 1 exactly (C99 Annex F), and x·1 = x: a level attitude
        # (a run in the vertical plane of surge, the paper's) skips the calls, same floats
        if theta:
            sth, cth = sin(theta), cos(theta)
        else:
            sth, cth = theta, 1.0
        if phi:
            gy, gz = g * cth * sin(phi), g * cth * cos(phi)
        else:
            gy, gz = g * cth * phi, g * cth
        f0 = du + q * w - rr * v + dq * z - dr * y + q * cz - rr * cy + g * sth
        f1 = dv + rr * u - p * w + dr * x - dp * z + rr * cx - p * cz - gy
        if self._level and f0 and (f1 or copysign(1.0, f1) > 0.0 or (f0 > 0.0) is self._uy0_up):
            # R_bs's columns (1, 0, 0) and (0, 1, 0), their zeros signed: f·x = 1·f0 + 0·f1 +
            # 0·f2 is f0 to the bit when f0 is not zero (x + ±0 = x), f2 finite (the plant's
            # truth is: it stops at a diverged state); so is f·y = f1 when f1 is not zero, and
            # when it is, f·y = (0·f0 + f1) + 0·f2 is +0 unless both terms in brackets are -0
            # (a sum of signed zeros is -0 only if all are): f2 is not needed
            fx, fy = f0, f1 if f1 else 0.0
        else:
            f2 = dw + p * v - q * u + dp * y - dq * x + p * cy - q * cx - gz
            ux0, ux1, ux2, uy0, uy1, uy2 = self._axes
            fx = ux0 * f0 + ux1 * f1 + ux2 * f2
            fy = uy0 * f0 + uy1 * f1 + uy2 * f2
        gx, gy = fx / STANDARD_GRAVITY_M_S2, fy / STANDARD_GRAVITY_M_S2
        buffer = self._normal.buffer
        if len(buffer) >= 2:  # Normals.pair() without its call
            nx, ny = buffer.pop(), buffer.pop()
        else:
            nx, ny = self._normal.pair()
        state = self._state
        if state is None:  # powered long before: start in the filter's steady state
            sig = self.noise_sigma_g
            sx, sy = gx + sig[0] * nx, gy + sig[1] * ny
        else:
            ax, cax, bx, ay, cay, by = self._filter
            sx = ax * state[0] + cax * gx + bx * nx
            sy = ay * state[1] + cay * gy + by * ny
        self._state = (sx, sy)
        fs, zx, zy, kx, ky, n2 = self._output
        duty_x = zx + kx * (fs if sx > fs else -fs if sx < -fs else sx)
        duty_y = zy + ky * (fs if sy > fs else -fs if sy < -fs else sy)
        phase = self._phase
        t1x = int(phase + duty_x * n2)
        t1y = int(phase + duty_y * n2)
        t2c = int(phase + n2)
        self._phase = (phase + n2) % 1.0
        return duty_x, duty_y, t1x, t1y, t2c, fx, fy
