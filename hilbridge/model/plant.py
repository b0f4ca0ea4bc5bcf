"""The plant: a vehicle, its thrusters and its water, stepped at a fixed rate (or, in lockstep
with an autopilot's simulator link, by each frame's own period).

Shared by the batch simulator and the real-time emulator, so both integrate the same way. Pure:
no clock, no I/O; the caller decides when a step happens. Each :meth:`step` goes from t_k to
t_k+1 and leaves behind the truth at t_k (state, and its derivative from the step's first RK4
stage), which is what the sensors and the log see for that instant.

After the integration the hull's contact with the water's boundaries is resolved
(:mod:`hilbridge.model.contact`): the tank's walls and floor, or open water's seabed, stop the
vehicle. The contact's impulse over a step, Δν/Δt, is added to ν̇ of the next instant's truth,
so that the accelerometer feels what stopped the vehicle.
"""

from __future__ import annotations

import struct
from collections.abc import Sequence
from math import isfinite
from typing import Any

from hilbridge.errors import ModelError
from hilbridge.model.boundaries import Boundaries
from hilbridge.model.contact import ContactEvent, ContactModel
from hilbridge.model.environment import CurrentProcess
from hilbridge.model.fast import FastModel
from hilbridge.model.truth import Truth
from hilbridge.model.vehicle import Vehicle
from hilbridge.seeding import stream
from hilbridge.units import NS_PER_S


class Plant:
    def __init__(
        self, vehicle: Vehicle, dt_ns: int, seed: int, *, boundaries: Boundaries | None = None
    ) -> None:
        """``boundaries`` default to the vehicle's environment profile's (its tank, or open
        water over its seabed; open water over the default seabed without a profile)."""
        if dt_ns <= 0:
            raise ValueError(f"the physics step must be > 0 ns, got {dt_ns}")
        self.vehicle = vehicle
        self.dt_ns = dt_ns
        self.dt_s = dt_ns / NS_PER_S
        self.fast = FastModel(vehicle)
        self._raw_step = self.fast.raw_step
        self.names = vehicle.thrusters.names
        n = len(self.names)
        self._lag = self.fast.lag_factors(self.dt_s)
        self._current = CurrentProcess(
            vehicle.environment, self.dt_s, stream(seed, "environment.current")
        )
        self.k = 0
        self._t_ns = 0
        #: model time of the instant the last step started from (``last_*`` describe it)
        self.last_t_ns = 0
        #: (dt_s, lag factors) of steps of other lengths than dt_ns, computed once each
        self._other: dict[int, tuple[float, tuple[float, float]]] = {}
        self.state: tuple[float, ...] = (0.0,) * 12
        self.thrust: tuple[float, ...] = (0.0,) * n
        self.tau: tuple[float, ...] = (0.0,) * 6
        self.command: tuple[float, ...] = (0.0,) * n
        self._tau_cmd: tuple[float, ...] = (0.0,) * 6
        self._requested: tuple[float, ...] = self.command
        #: added to the environment's current (NED, m/s) by a fault scenario
        self.current_offset: tuple[float, float, float] = (0.0, 0.0, 0.0)

        # the truth at t_k, filled in by step(): derivative and current at the step's start
        self.last_state: tuple[float, ...] = self.state
        self.last_derivative: tuple[float, ...] = (0.0,) * 12
        self.last_thrust: tuple[float, ...] = self.thrust
        self.last_tau: tuple[float, ...] = self.tau
        self.last_current: tuple[float, float, float] = self._current.current()
        #: (state, τ, current, [η̇; ν̇]) of the last derivative_now(), for the next step
        self._derivative_now: tuple[Any, ...] | None = None

        env = vehicle.environment.profile
        if boundaries is None:
            boundaries = Boundaries.of(env)
        hull = vehicle.profile.hull
        #: the hull against the walls, floor or seabed: its episodes and events
        self.contact = ContactModel(
            boundaries,
            hull.corners() if hull is not None else (),
            vehicle.mass_matrix().tolist(),
            proximity_m=env.tank.proximity_warning_m
            if env is not None and env.tank.enabled
            else 0.0,
            restitution=hull.restitution if hull is not None else 0.0,
        )
        # the last contact impulse as an acceleration, for the next truth's ν̇
        self._kick: tuple[float, ...] | None = None
        #: (thrust, command, lag factor) whose lag step gave that thrust again, bit for bit
        self._settled: tuple[object, object, object] = (None, None, None)
        self._bits = struct.Struct(f"<{n}d").pack

    @property
    def t_ns(self) -> int:
        """Model time of the present state."""
        return self._t_ns

    def set_command(self, command_n: Sequence[float]) -> tuple[float, ...]:
        """Thrust command per thruster (N), saturated at the thrusters' limit; returns it."""
        # the usual case at 1 kHz: nothing new (the very tuple of the tick before, from a
        # source that keeps it while its setpoints hold: one identity test)
        if command_n is self._requested:
            return self.command
        if command_n == self._requested:  # equal values anew (a setpoint sent again)
            if type(command_n) is tuple:  # the next tick's test is the identity one again
                self._requested = command_n
            return self.command
        self._requested = tuple(command_n)
        cmd = self.vehicle.thrusters.saturate(command_n)
        if cmd != self.command:
            self.command = cmd
            self._tau_cmd = self.fast.wrench(cmd)
        return cmd

    def _step_of(self, dt_ns: int) -> tuple[float, tuple[float, float]]:
        """(dt_s, lag factors) of a step of ``dt_ns`` (an autopilot frame's own period)."""
        if dt_ns <= 0:
            raise ValueError(f"the physics step must be > 0 ns, got {dt_ns}")
        known = self._other.get(dt_ns)
        if known is None:
            dt_s = dt_ns / NS_PER_S
            known = self._other[dt_ns] = (dt_s, self.fast.lag_factors(dt_s))
        return known

    def step(self, dt_ns: int | None = None) -> None:
        """Advance one step (of ``dt_ns``, default the plant's ``dt_ns``); ``last_*`` then
        describe the instant the step started from."""
        if dt_ns is None or dt_ns == self.dt_ns:
            dt_ns, dt_s, lag = self.dt_ns, self.dt_s, self._lag
        else:
            dt_s, lag = self._step_of(dt_ns)
        current = self._current
        cur = current.value
        off = self.current_offset
        if off[0] or off[1] or off[2]:  # a scenario's current step or gust
            cur = (cur[0] + off[0], cur[1] + off[1], cur[2] + off[2])
        # derivative_now() evaluated it at this very state, τ and current: reuse it
        known, k1 = self._derivative_now, None
        if known is not None:
            if known[0] is self.state and known[1] is self.tau and known[2] == cur:
                k1 = known[3]
            self._derivative_now = None
        state, tau = self.state, self.tau
        nxt, deriv, tau_next = self._raw_step(
            state, tau, self._tau_cmd, cur, dt_s, lag[0], lag[1], k1
        )
        # from 0.0, not sum()'s int 0: the same additions (0.0 + x₀, …), so the same sum, without
        # its int start's generic first addition (some 240 instructions a step)
        if not isfinite(sum(nxt, 0.0)):
            raise ModelError(f"the state diverged at t = {self.t_ns / NS_PER_S:.3f} s")
        if self._kick is not None:
            deriv = _kicked(deriv, self._kick)
            self._kick = None
        contact = self.contact
        if contact.contact or contact.proximity or not contact.far(nxt[0], nxt[1], nxt[2]):
            nxt, dnu = contact.apply(nxt, self._t_ns + dt_ns)
            if dnu is not None:
                f = 1.0 / dt_s
                self._kick = (
                    dnu[0] * f,
                    dnu[1] * f,
                    dnu[2] * f,
                    dnu[3] * f,
                    dnu[4] * f,
                    dnu[5] * f,
                )
        self.last_state, self.last_derivative = state, deriv
        thrust, command, a = self.thrust, self.command, lag[1]
        self.last_thrust, self.last_tau, self.last_current = thrust, tau, cur
        settled = self._settled
        if thrust is not settled[0] or command is not settled[1] or a is not settled[2]:
            lagged = self.fast.thrust_lag(thrust, command, a)
            if lagged == thrust and self._bits(*lagged) == self._bits(*thrust):
                # the lag's fixed point (to the bit: ±0.0 compare equal): the thrust stays
                # this very tuple until the command or the step changes, and the lag is not
                # computed again (most steps of a run, a few time constants after a change)
                self._settled = (thrust, command, a)
            else:
                self.thrust = lagged
        self.state, self.tau = nxt, tau_next
        if current.enabled:  # a constant current has no step to take
            current.step(dt_s)
        self.last_t_ns = self._t_ns
        self._t_ns += dt_ns
        self.k += 1

    def reset_vehicle(self) -> None:
        """The vehicle back at rest at its start, thrust off (an autopilot that restarted:
        its simulator starts over); model time, the water and the log go on."""
        n = len(self.names)
        self.state = self.last_state = (0.0,) * 12
        self.last_derivative = (0.0,) * 12
        self.thrust = self.last_thrust = self.command = self._requested = (0.0,) * n
        self.tau = self.last_tau = self._tau_cmd = (0.0,) * 6
        self._kick = None

    def derivative_now(self) -> tuple[float, ...]:
        """[η̇; ν̇] at the present state (for a final sample after the last step, and an
        autopilot link's answer). Kept with its inputs: the next step starts from the same
        state, τ and current and takes it as its first RK4 stage instead of evaluating it
        again (the same floats, one evaluation fewer per frame)."""
        state, tau, cur = self.state, self.tau, self._current.current()
        d = self.fast.derivative(state, tau, cur)
        self._derivative_now = (state, tau, cur, d)
        return _kicked(d, self._kick) if self._kick is not None else d

    def take_contact_events(self) -> list[ContactEvent]:
        """Contact and proximity starts and ends since the last call (for the log)."""
        return self.contact.take_events() if self.contact.events else []

    def truth_now(self) -> Truth:
        """The truth of the present state (t_k+1, after the last step): what an autopilot's
        link answers a frame with. Costs one more evaluation of the derivative."""
        s = self.state
        return Truth(
            self._t_ns,
            s[:6],
            s[6:],
            self.derivative_now()[6:],
            self.thrust,
            self.command,
            self._current.current(),
        )

    def last_truth(self) -> Truth:
        """The truth at the start of the last step (t_k). (PhysicsStep.observe builds the same
        tuple itself for the sensors due at every step.)"""
        s, d = self.last_state, self.last_derivative
        # Truth(...) without its Python __new__
        return _new(
            Truth,
            (
                self.last_t_ns,
                s[:6],
                s[6:],
                d[6:],
                self.last_thrust,
                self.command,
                self.last_current,
            ),
        )


_new = tuple.__new__


def _kicked(deriv: tuple[float, ...], kick: tuple[float, ...]) -> tuple[float, ...]:
    """[η̇; ν̇ + kick]: the derivative with a contact's acceleration added to ν̇."""
    d = deriv
    return (
        *d[:6],
        d[6] + kick[0],
        d[7] + kick[1],
        d[8] + kick[2],
        d[9] + kick[3],
        d[10] + kick[4],
        d[11] + kick[5],
    )
