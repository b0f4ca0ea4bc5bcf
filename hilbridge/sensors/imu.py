"""A MEMS IMU: 3-axis gyro and accelerometer at a mounting point, with bias, drift and noise.

What each axis measures (sensor axes s, mounted at r in body axes with rotation R_bs):

    gyro     ω_s = R_bsᵀ·ω                                                   (rad/s)
    accel    f_s = R_bsᵀ·[(v̇ + ω × v) + ω̇ × r + ω × (ω × r) − R(Θ)ᵀ·[0, 0, g]]   (m/s²)

with ν = [v; ω] and ν̇ = dν/dt in body axes (``Truth``): the accelerometer measures specific
force, the inertial acceleration of its own point less gravity (Groves 2013, *Principles of
GNSS, Inertial, and Multisensor Integrated Navigation Systems*, 2nd ed., ch. 2 and 4; the
rigid-body point kinematics of Fossen 2011, §2), so at rest and level it reads [0, 0, −g] in
the z-down body axes, and pitched nose-up by θ its x axis reads +g·sin θ. The lever-arm terms
ω̇ × r (tangential) and ω × (ω × r) (centripetal) come from
:func:`~hilbridge.sensors.mounting.specific_force`. The gyro does not see the lever arm (one
rate for the whole rigid body). The Earth's rotation (7.3e-5 rad/s) is neglected: the model's
NED frame is inertial.

The error model per axis and sample k, at the sample period Δt (IEEE Std 952 terms; the
discrete form of Kalibr's IMU noise model, Furgale et al.):

    b_k = b_(k−1) + σ_b·√Δt·w_k           bias random walk (drift), b_0 ~ N(0, σ_b0²)
    y_k = x_k + b_k + (N/√Δt)·n_k         N the white-noise density (angle / velocity random
                                          walk), w_k and n_k independent standard normals

then clipped at ±range (flagged ``saturated``) and rounded to the resolution. Every random
number comes from the sensor's own seeded stream, drawn in a fixed order (the turn-on biases
once; per sample the six bias steps, then the six noise values), so a seed gives one sequence.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import ClassVar

import numpy as np

from hilbridge.model.truth import Truth
from hilbridge.profiles.sensors import ImuProfile
from hilbridge.sensors.base import Sensor, Site, period_ns
from hilbridge.sensors.mounting import (
    IDENTITY,
    Vec3,
    apply_transpose,
    mount_rotation,
    specific_force,
)
from hilbridge.sensors.noise import Normals
from hilbridge.units import NS_PER_S, STANDARD_GRAVITY_M_S2

_VEC = "[%.9g,%.9g,%.9g]"
_FORMAT = (
    '{"t":%.9f,"gyro_rad_s":'
    + _VEC
    + ',"accel_m_s2":'
    + _VEC
    + ',"gyro_bias_rad_s":'
    + _VEC
    + ',"accel_bias_m_s2":'
    + _VEC
    + ',"saturated":%s}'
)
_JSON_BOOL = {True: "true", False: "false"}


@dataclass(frozen=True, slots=True)
class ImuReading:
    """One sample of both triads, in the sensor's axes."""

    t_ns: int
    #: angular rate (rad/s)
    gyro_rad_s: Vec3
    #: specific force (m/s²): [0, 0, −g] at rest and level
    accel_m_s2: Vec3
    #: the biases in this sample (the truth of the error, for estimator tests)
    gyro_bias_rad_s: Vec3
    accel_bias_m_s2: Vec3
    #: an axis was beyond its range and clipped
    saturated: bool

    def to_json(self) -> bytes:
        return (
            _FORMAT
            % (
                self.t_ns / NS_PER_S,
                *self.gyro_rad_s,
                *self.accel_m_s2,
                *self.gyro_bias_rad_s,
                *self.accel_bias_m_s2,
                _JSON_BOOL[self.saturated],
            )
        ).encode()


def white_noise_sigma(density: float, dt_s: float) -> float:
    """σ of one sample of white noise of density N (unit/√Hz) sampled every Δt: N/√Δt."""
    return density / math.sqrt(dt_s)


def bias_step_sigma(walk: float, dt_s: float) -> float:
    """σ of one step of a bias random walk of σ_b (unit/√s) over Δt: σ_b·√Δt."""
    return walk * math.sqrt(dt_s)


class Imu(Sensor[ImuReading]):
    name: ClassVar[str] = "imu"
    schema_name: ClassVar[str] = "hilbridge.sensors.Imu"

    def __init__(self, profile: ImuProfile, site: Site, rng: np.random.Generator) -> None:
        self.profile = profile
        self.period_ns = period_ns(profile.rate_hz)
        dt = self.period_ns / NS_PER_S
        self._g = site.gravity_m_s2
        self._r = profile.position_m
        self._mount = mount_rotation(profile.orientation_deg)
        #: mounted along the body's axes: no rotation to apply (it would only add zeros)
        self._aligned = self._mount == IDENTITY
        deg, mg = math.pi / 180.0, 1e-3 * STANDARD_GRAVITY_M_S2
        ug = 1e-6 * STANDARD_GRAVITY_M_S2
        p = profile
        self._gyro_noise = white_noise_sigma(p.gyro_noise_density_dps_rthz * deg, dt)
        self._accel_noise = white_noise_sigma(p.accel_noise_density_ug_rthz * ug, dt)
        self._gyro_walk = bias_step_sigma(p.gyro_bias_walk_dps_per_rts * deg, dt)
        self._accel_walk = bias_step_sigma(p.accel_bias_walk_mg_per_rts * mg, dt)
        self._gyro_range = p.gyro_range_dps * deg
        self._accel_range = p.accel_range_g * STANDARD_GRAVITY_M_S2
        self._gyro_step = p.gyro_resolution_dps * deg
        self._accel_step = p.accel_resolution_mg * mg
        self._normal = normal = Normals(rng)
        sg, sa = p.gyro_bias_sigma_dps * deg, p.accel_bias_sigma_mg * mg
        self.gyro_bias: Vec3 = (sg * normal(), sg * normal(), sg * normal())
        self.accel_bias: Vec3 = (sa * normal(), sa * normal(), sa * normal())

    def true_rates(self, truth: Truth) -> Vec3:
        """ω in the sensor's axes (rad/s), without errors."""
        nu = truth.nu
        if self._aligned:
            return (nu[3], nu[4], nu[5])
        return apply_transpose(self._mount, (nu[3], nu[4], nu[5]))

    def true_specific_force(self, truth: Truth) -> Vec3:
        """f at the mounting point in the sensor's axes (m/s²), without errors."""
        f = specific_force(truth, self._r, self._g)
        return f if self._aligned else apply_transpose(self._mount, f)

    def sample(self, truth: Truth, t_ns: int) -> ImuReading:
        return ImuReading(t_ns, *self.measure(truth))

    def measure(self, truth: Truth) -> tuple[Vec3, Vec3, Vec3, Vec3, bool]:
        """:meth:`sample`'s reading as a tuple (gyro, accel, gyro bias, accel bias,
        saturated), without the reading object: what an autopilot link takes every frame."""
        # written out axis by axis (no loops, lists or calls per axis): an autopilot link
        # samples it every frame, besides the suite's own IMU; the draws keep their order:
        # the six bias steps, then the gyro's noise, then the accelerometer's
        w = self._normal.take(12)
        wg, wa = self._gyro_walk, self._accel_walk
        bg0, bg1, bg2 = self.gyro_bias
        ba0, ba1, ba2 = self.accel_bias
        bg = (bg0 + wg * w[0], bg1 + wg * w[1], bg2 + wg * w[2])
        ba = (ba0 + wa * w[3], ba1 + wa * w[4], ba2 + wa * w[5])
        self.gyro_bias, self.accel_bias = bg, ba
        gx, gy, gz = self.true_rates(truth)
        sigma, lim = self._gyro_noise, self._gyro_range
        gx, gy, gz = (
            gx + bg[0] + sigma * w[6],
            gy + bg[1] + sigma * w[7],
            gz + bg[2] + sigma * w[8],
        )
        ax, ay, az = self.true_specific_force(truth)
        sigma, alim = self._accel_noise, self._accel_range
        ax, ay, az = (
            ax + ba[0] + sigma * w[9],
            ay + ba[1] + sigma * w[10],
            az + ba[2] + sigma * w[11],
        )
        saturated = False
        if not (
            -lim <= gx <= lim
            and -lim <= gy <= lim
            and -lim <= gz <= lim
            and -alim <= ax <= alim
            and -alim <= ay <= alim
            and -alim <= az <= alim
        ):
            saturated = True
            gx, gy, gz = (_clip(v, lim) for v in (gx, gy, gz))
            ax, ay, az = (_clip(v, alim) for v in (ax, ay, az))
        step = self._gyro_step
        if step > 0:
            gx, gy, gz = round(gx / step) * step, round(gy / step) * step, round(gz / step) * step
        step = self._accel_step
        if step > 0:
            ax, ay, az = round(ax / step) * step, round(ay / step) * step, round(az / step) * step
        return (gx, gy, gz), (ax, ay, az), bg, ba, saturated


def _clip(y: float, lim: float) -> float:
    """``y`` held at ±``lim`` (the axis saturated; a NaN, which no range holds, too)."""
    return y if -lim <= y <= lim else math.copysign(lim, y)
