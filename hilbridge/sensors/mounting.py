"""Kinematics of a point fixed on the body, and the sensor-frame rotation of a mounting.

For a point at r (body axes, from CO) on a rigid body with ν = [v; ω] (Fossen 2011, §2):

    velocity           v_P = v + ω × r
    acceleration       a_P = (v̇ + ω × v) + ω̇ × r + ω × (ω × r)
    specific force     f_P = a_P − Rᵀ·[0, 0, g]          (what an accelerometer measures)

with v̇ + ω × v the inertial acceleration of CO in body axes (``Truth.nu_dot`` is dν/dt).
Plain floats: these run at every ADXL202 sample.
"""

from __future__ import annotations

import math

from hilbridge.model.frames import rotation_zyx, rotation_zyx_floats
from hilbridge.model.truth import Truth

Vec3 = tuple[float, float, float]
Mat3 = tuple[Vec3, Vec3, Vec3]

IDENTITY: Mat3 = ((1.0, 0.0, 0.0), (0.0, 1.0, 0.0), (0.0, 0.0, 1.0))


def _mat(m: object) -> Mat3:
    rows = [tuple(float(c) for c in row) for row in m]  # type: ignore[attr-defined]
    return (rows[0], rows[1], rows[2])  # type: ignore[return-value]


def mount_rotation(orientation_deg: Vec3) -> Mat3:
    """R_bs: sensor axes → body axes, for [roll, pitch, yaw] of the sensor in the body (deg)."""
    if orientation_deg == (0.0, 0.0, 0.0):
        return IDENTITY
    phi, theta, psi = (math.radians(a) for a in orientation_deg)
    return _mat(rotation_zyx(phi, theta, psi))


def attitude(eta: tuple[float, ...]) -> Mat3:
    """R(Θ): body → NED (Fossen 2011, eq. 2.18), as plain floats: the same expressions as
    :func:`~hilbridge.model.frames.rotation_zyx` without its numpy array (which cost several
    microseconds a sample and gave the same floats back)."""
    return rotation_zyx_floats(eta[3], eta[4], eta[5])


def apply(m: Mat3, v: Vec3) -> Vec3:
    """m·v."""
    a, b, c = m
    x, y, z = v
    return (
        a[0] * x + a[1] * y + a[2] * z,
        b[0] * x + b[1] * y + b[2] * z,
        c[0] * x + c[1] * y + c[2] * z,
    )


def apply_transpose(m: Mat3, v: Vec3) -> Vec3:
    """mᵀ·v (for a rotation: the inverse, e.g. body → sensor with m = R_bs)."""
    a, b, c = m
    x, y, z = v
    return (
        a[0] * x + b[0] * y + c[0] * z,
        a[1] * x + b[1] * y + c[1] * z,
        a[2] * x + b[2] * y + c[2] * z,
    )


def point_velocity(truth: Truth, r: Vec3) -> Vec3:
    """v + ω × r: the velocity over ground of the point r, in body axes."""
    u, v, w, p, q, rr = truth.nu
    x, y, z = r
    return (u + q * z - rr * y, v + rr * x - p * z, w + p * y - q * x)


def point_ned(truth: Truth, r: Vec3) -> Vec3:
    """The NED position of the point r: [x, y, z] + R(Θ)·r."""
    px, py, pz = apply(attitude(truth.eta), r)
    n, e, d = truth.eta[:3]
    return (n + px, e + py, d + pz)


def point_depth(eta: tuple[float, ...], r: Vec3) -> float:
    """z of the point r (positive down): z + the third row of R(Θ)·r."""
    phi, theta = eta[3], eta[4]
    cth = math.cos(theta)
    return eta[2] - math.sin(theta) * r[0] + cth * math.sin(phi) * r[1] + cth * math.cos(phi) * r[2]


def specific_force(truth: Truth, r: Vec3, g: float) -> Vec3:
    """f = a_P − Rᵀ·[0, 0, g] at the point r, in body axes (m/s²).

    At rest and level it is [0, 0, −g]: an accelerometer's z axis (down) reads −1 g.
    """
    u, v, w, p, q, rr = truth.nu
    du, dv, dw, dp, dq, dr = truth.nu_dot
    phi, theta = truth.eta[3], truth.eta[4]
    x, y, z = r
    # ω × r and ω × (ω × r)
    cx, cy, cz = q * z - rr * y, rr * x - p * z, p * y - q * x
    sth, cth = math.sin(theta), math.cos(theta)
    gy, gz = g * cth * math.sin(phi), g * cth * math.cos(phi)
    return (
        du + q * w - rr * v + dq * z - dr * y + q * cz - rr * cy + g * sth,
        dv + rr * u - p * w + dr * x - dp * z + rr * cx - p * cz - gy,
        dw + p * v - q * u + dp * y - dq * x + p * cy - q * cx - gz,
    )
