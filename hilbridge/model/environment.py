"""The water around the vehicle: density, gravity and the current (Fossen 2011, §8.3)."""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from hilbridge.profiles.environment import EnvironmentProfile

Vec3 = tuple[float, float, float]


@dataclass(frozen=True)
class Environment:
    density_kg_m3: float
    gravity_m_s2: float
    current_mean_ned_m_s: Vec3
    gauss_markov_enabled: bool
    gauss_markov_time_constant_s: float
    gauss_markov_sigma_m_s: float
    #: the profile it came from: the sensors' site (magnetic field, seabed, …) is there too
    profile: EnvironmentProfile | None = field(default=None, compare=False, repr=False)

    @classmethod
    def from_profile(cls, profile: EnvironmentProfile) -> Environment:
        gm = profile.current.gauss_markov
        return cls(
            density_kg_m3=profile.water.density_kg_m3,
            gravity_m_s2=profile.water.gravity_m_s2,
            current_mean_ned_m_s=profile.current.velocity_ned_m_s,
            gauss_markov_enabled=gm.enabled and gm.sigma_m_s > 0,
            gauss_markov_time_constant_s=gm.time_constant_s,
            gauss_markov_sigma_m_s=gm.sigma_m_s,
            profile=profile,
        )


class CurrentProcess:
    """The current in NED: a constant mean plus an optional first-order Gauss–Markov part,

        x_{k+1} = a·x_k + σ·√(1 − a²)·n_k,  a = exp(−Δt/τ),  n_k ~ N(0, I₃),

    the exact discretisation of ẋ = −x/τ + w with stationary standard deviation σ per axis.
    It starts at the mean (x₀ = 0). Deterministic for a given numpy Generator.
    """

    _BLOCK = 4096  # normals drawn per refill: one Generator call per 4096 steps

    def __init__(self, env: Environment, dt_s: float, rng: np.random.Generator) -> None:
        self.mean = env.current_mean_ned_m_s
        self.enabled = env.gauss_markov_enabled
        self._rng = rng
        self._tau_s = env.gauss_markov_time_constant_s
        self._sigma = env.gauss_markov_sigma_m_s
        self.dt_s = dt_s
        self._a, self._b = self._factors(dt_s)
        self._other: dict[float, tuple[float, float]] = {}
        self._x = (0.0, 0.0, 0.0)
        self._noise: list[tuple[float, float, float]] = []
        #: the current now (what :meth:`current` returns), recomputed by each step
        self.value: Vec3 = self._value()

    def _factors(self, dt_s: float) -> tuple[float, float]:
        a = math.exp(-dt_s / self._tau_s) if self.enabled else 0.0
        return a, self._sigma * math.sqrt(1.0 - a * a)

    def current(self) -> Vec3:
        """The current now (NED, m/s)."""
        return self.value

    def _value(self) -> Vec3:
        x = self._x
        m = self.mean
        return (m[0] + x[0], m[1] + x[1], m[2] + x[2])

    def step(self, dt_s: float | None = None) -> Vec3:
        """Advance one time step (of ``dt_s``, default the process's own); returns the new
        current (NED, m/s). A step of another length uses that length's exact factors."""
        if self.enabled:
            if not self._noise:
                block = self._rng.standard_normal((self._BLOCK, 3)).tolist()
                block.reverse()
                self._noise = [(row[0], row[1], row[2]) for row in block]
            n = self._noise.pop()
            if dt_s is None or dt_s == self.dt_s:
                a, b = self._a, self._b
            else:
                factors = self._other.get(dt_s)
                if factors is None:
                    factors = self._other[dt_s] = self._factors(dt_s)
                a, b = factors
            x = self._x
            self._x = (a * x[0] + b * n[0], a * x[1] + b * n[1], a * x[2] + b * n[2])
            self.value = self._value()
        return self.value
