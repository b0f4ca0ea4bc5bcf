"""The ground truth at one instant, as handed to the sensor models."""

from __future__ import annotations

from typing import NamedTuple


class Truth(NamedTuple):
    """The true state of the vehicle and its water at model time ``t_ns``.

    η = [x, y, z, φ, θ, ψ] (NED m, rad); ν = [u, v, w, p, q, r] (body m/s, rad/s);
    ``nu_dot`` is dν/dt in body axes (so the inertial acceleration of CO in body axes is
    ν̇₁ + ω × ν₁); thrusts are per thruster in the vehicle profile's order (N).

    Immutable. A named tuple, not a frozen dataclass: one is made at every physics step that
    samples a sensor, and a frozen dataclass's ``__init__`` (one ``object.__setattr__`` per
    field) cost several times ``tuple.__new__(Truth, fields)``, which the plant calls.
    """

    t_ns: int
    eta: tuple[float, ...]
    nu: tuple[float, ...]
    nu_dot: tuple[float, ...]
    thrust: tuple[float, ...]
    thrust_command: tuple[float, ...]
    current_ned: tuple[float, float, float]
