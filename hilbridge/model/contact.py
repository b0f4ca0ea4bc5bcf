"""Contact of the hull with the water's boundaries: the vehicle cannot pass a wall or the floor.

The hull is a box (``[hull]`` of the vehicle profile; a point at CO without one) whose eight
corners must stay on the water side of every boundary plane but the surface
(:mod:`hilbridge.model.boundaries`). The surface is no contact: a vehicle starts on it, may
break it and must be able to float there.

After each integration step, for each plane the hull's clearance is the smallest signed
distance of a corner, s_min = n·p + d + min_i (Rᵀn)·c_i. Where s_min < 0 the model

1. moves the vehicle back along the plane's normal n by −s_min (a translation, so the deepest
   corner is on the plane again), and
2. if the contact point (the mean of the corners within ``CONTACT_SLOP_M`` of the deepest, so
   that a face flat on a wall gets no spurious torque) moves into the plane, applies the
   impulse that sets its normal velocity to −e times what it was (Newton's impact law with
   restitution e; Mirtich 1996, "Impulse-based dynamic simulation of rigid body systems", §2):

       v_n = G·ν,  G = [n_b; r × n_b],  n_b = Rᵀ·n,  λ = −(1 + e)·v_n / (G·M⁻¹·Gᵀ),
       ν ← ν + M⁻¹·Gᵀ·λ

   with M = M_RB + M_A, the mass matrix the equations of motion use (the water moved with
   the hull stops with it). The tangential velocity is kept (no friction).

So a hull pushed into a wall stops there, at rest against it while the thrust pushes. The
impulse over the step, Δν/Δt, is the contact force's acceleration; :class:`~hilbridge.model.
plant.Plant` adds it to the next step's ν̇, so an accelerometer feels the impact and, in a
resting contact, the wall holding the thrust.

Episodes: a contact starts when the clearance is ≤ ``CONTACT_SLOP_M`` and ends when it exceeds
``RELEASE_M``; a proximity warning starts below ``proximity_m`` and ends above it plus
``PROXIMITY_HYSTERESIS_M``. Each start and end is one :class:`ContactEvent`, per plane.
Cheap when far: a plane is looked at only when CO is within the hull's bounding sphere plus
the largest of these distances. Pure: no I/O.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any, Literal

import numpy as np

from hilbridge.model.boundaries import Boundaries, Plane
from hilbridge.model.frames import rotation_zyx_floats
from hilbridge.units import NS_PER_S

Vec3 = tuple[float, float, float]

#: a corner this close to a boundary (m) touches it: a hull resting on a wall is in contact
CONTACT_SLOP_M = 1e-3
#: a contact ends when the hull is this far from the boundary (m): no flicker of events
RELEASE_M = 0.01
#: a proximity warning ends this far beyond its threshold (m)
PROXIMITY_HYSTERESIS_M = 0.05
#: the plane that is never a contact (a vehicle floats there)
SURFACE = "surface"


def _far_function(planes: Sequence[tuple[float, float, float, float]]) -> Callable[..., bool]:
    """:meth:`ContactModel.far` for these (n, d − reach) planes, written out: the plant asks it
    at every physics step, and the loop over the planes cost more than their arithmetic."""
    lines = ["def far(x, y, z):"]
    for nx, ny, nz, d in planes:
        # n·p + d in its own order, zero terms left out and ±1 folded (exact): for a finite CO
        # (the plant checks it first) that changes at most the sign of a zero sum, and
        # −0.0 <= 0.0 as +0.0 does
        terms = [(c, v) for c, v in ((nx, "x"), (ny, "y"), (nz, "z")) if c != 0.0]
        if len(terms) == 1 and terms[0][0] == -1.0:
            text = f"{d!r} - {terms[0][1]}"  # −v + d is d − v to the bit
        else:
            parts = [v if c == 1.0 else f"-{v}" if c == -1.0 else f"{c!r} * {v}" for c, v in terms]
            text = " + ".join([*parts, repr(d)])
        lines.append(f"    if {text} <= 0.0:")
        lines.append("        return False")
    lines.append("    return True")
    namespace: dict[str, Any] = {}
    exec(compile("\n".join(lines) + "\n", "<hilbridge.contact.far>", "exec"), namespace)
    return namespace["far"]  # type: ignore[no-any-return]


@dataclass(frozen=True, slots=True)
class ContactEvent:
    """The start or end of a contact or proximity episode with one boundary."""

    t_ns: int
    kind: Literal["contact", "proximity"]
    edge: Literal["start", "end"]
    boundary: str
    #: the hull's clearance from the boundary then (m; < 0: it had gone through)
    clearance_m: float
    #: at a contact start: the hull's speed into the boundary (m/s); else 0
    speed_m_s: float = 0.0
    #: when the episode started (ns)
    since_ns: int = 0

    def message(self, proximity_m: float = 0.0) -> str:
        t = self.t_ns / NS_PER_S
        if self.kind == "contact":
            if self.edge == "start":
                return (
                    f"contact: the hull hit the {self.boundary} at t = {t:.3f} s "
                    f"({self.speed_m_s:.3f} m/s into it)"
                )
            held = (self.t_ns - self.since_ns) / NS_PER_S
            return f"contact: the hull left the {self.boundary} at t = {t:.3f} s after {held:.3f} s"
        if self.edge == "start":
            return (
                f"proximity: the hull is {self.clearance_m:.3f} m from the {self.boundary} at "
                f"t = {t:.3f} s (warning below {proximity_m:g} m)"
            )
        return (
            f"proximity: the hull is clear of the {self.boundary} at t = {t:.3f} s "
            f"({self.clearance_m:.3f} m)"
        )


class ContactModel:
    """The hull against the boundaries (see the module docstring)."""

    def __init__(
        self,
        boundaries: Boundaries,
        corners_m: Sequence[Vec3],
        mass_matrix: Sequence[Sequence[float]],
        *,
        proximity_m: float = 0.0,
        restitution: float = 0.0,
    ) -> None:
        if proximity_m < 0:
            raise ValueError(f"proximity_m must be >= 0, got {proximity_m}")
        if not 0.0 <= restitution <= 1.0:
            raise ValueError(f"restitution must be in 0…1, got {restitution}")
        self.boundaries = boundaries
        self.planes: tuple[Plane, ...] = tuple(p for p in boundaries.planes if p.name != SURFACE)
        self.corners: tuple[Vec3, ...] = tuple(corners_m) or ((0.0, 0.0, 0.0),)
        self.proximity_m = proximity_m
        self.restitution = restitution
        self.radius_m = max(math.sqrt(x * x + y * y + z * z) for x, y, z in self.corners)
        band = max(RELEASE_M, proximity_m + PROXIMITY_HYSTERESIS_M if proximity_m > 0 else 0.0)
        #: CO farther than this from a plane: no corner can be in contact or proximity
        self.reach_m = self.radius_m + band
        # (n, d − reach) per plane: CO is far from all when every n·p + d − reach > 0
        self._far = tuple((*p.normal, p.offset - self.reach_m) for p in self.planes)
        # the same test, unrolled
        self.far = _far_function(self._far)  # type: ignore[method-assign]
        # M⁻¹ once, as plain floats: numpy is kept out of the per-step path
        self._minv: tuple[tuple[float, ...], ...] = tuple(
            tuple(float(v) for v in row) for row in np.linalg.inv(np.asarray(mass_matrix, float))
        )
        #: boundary name → model time (ns) its contact / proximity episode started
        self.contact: dict[str, int] = {}
        self.proximity: dict[str, int] = {}
        #: starts and ends not yet taken by the caller (see :meth:`take_events`)
        self.events: list[ContactEvent] = []
        #: the first contact of the run, kept for a report at its end
        self.first_contact: ContactEvent | None = None
        #: how many contact episodes have started
        self.contacts = 0

    @property
    def active(self) -> bool:
        """True while some contact or proximity episode is open."""
        return bool(self.contact or self.proximity)

    def far(self, x: float, y: float, z: float) -> bool:
        """True when CO at (x, y, z) is too far from every plane for any episode to matter."""
        for nx, ny, nz, d in self._far:  # noqa: SIM110 (a loop: all() over a generator is slower)
            if nx * x + ny * y + nz * z + d <= 0.0:
                return False
        return True

    def take_events(self) -> list[ContactEvent]:
        """The events since the last call, oldest first."""
        out, self.events = self.events, []
        return out

    def clearances(self, state: Sequence[float]) -> dict[str, float]:
        """The hull's clearance from each plane but the surface (m; < 0: through it)."""
        rot = rotation_zyx_floats(state[3], state[4], state[5])
        return {p.name: self._clearance(p, state, rot)[0] for p in self.planes}

    def _clearance(
        self, plane: Plane, state: Sequence[float], rot: tuple[Vec3, Vec3, Vec3]
    ) -> tuple[float, Vec3, list[float]]:
        n0, n1, n2 = plane.normal
        s0 = n0 * state[0] + n1 * state[1] + n2 * state[2] + plane.offset
        a, b, c = rot
        nb = (  # Rᵀ·n: the normal in body axes
            a[0] * n0 + b[0] * n1 + c[0] * n2,
            a[1] * n0 + b[1] * n1 + c[1] * n2,
            a[2] * n0 + b[2] * n1 + c[2] * n2,
        )
        s = [s0 + nb[0] * x + nb[1] * y + nb[2] * z for x, y, z in self.corners]
        return min(s), nb, s

    def apply(
        self, state: tuple[float, ...], t_ns: int
    ) -> tuple[tuple[float, ...], tuple[float, ...] | None]:
        """Resolve contacts for ``state`` (12 values, at model time ``t_ns``) and update the
        episodes. Returns the corrected state and the change of ν the contact made (None if
        it made none)."""
        x, y, z = state[0], state[1], state[2]
        rot: tuple[Vec3, Vec3, Vec3] | None = None
        nu = list(state[6:])
        kicked = False
        for plane in self.planes:
            n0, n1, n2 = plane.normal
            name = plane.name
            if n0 * x + n1 * y + n2 * z + plane.offset > self.reach_m:
                if name in self.contact or name in self.proximity:
                    self._end(plane, t_ns, self.reach_m)
                continue
            if rot is None:
                rot = rotation_zyx_floats(state[3], state[4], state[5])
            s_min, nb, s = self._clearance(plane, (x, y, z), rot)
            if s_min <= CONTACT_SLOP_M:
                speed = self._impulse(nu, nb, s, s_min)
                kicked = kicked or speed > 0.0
                if s_min < 0.0:  # through the plane: back onto it
                    x, y, z = x - s_min * n0, y - s_min * n1, z - s_min * n2
                if name not in self.contact:
                    self._start_contact(name, t_ns, s_min, speed)
            self._episodes(plane, t_ns, s_min)
        if not kicked:
            if (x, y, z) == (state[0], state[1], state[2]):
                return state, None
            return (x, y, z, *state[3:]), None
        old = state[6:]
        dnu = (
            nu[0] - old[0],
            nu[1] - old[1],
            nu[2] - old[2],
            nu[3] - old[3],
            nu[4] - old[4],
            nu[5] - old[5],
        )
        return (x, y, z, *state[3:6], *nu), dnu

    def _impulse(self, nu: list[float], nb: Vec3, s: list[float], s_min: float) -> float:
        """Apply the impact impulse to ``nu`` (in place); returns the contact point's speed
        into the plane before it (m/s, 0 if it was not moving in)."""
        rx = ry = rz = 0.0
        k = 0
        for (cx, cy, cz), si in zip(self.corners, s, strict=True):
            if si <= s_min + CONTACT_SLOP_M:
                rx, ry, rz, k = rx + cx, ry + cy, rz + cz, k + 1
        rx, ry, rz = rx / k, ry / k, rz / k
        # G = [n_b; r × n_b]: the contact point's normal velocity is G·ν (unrolled: 1 kHz)
        g0, g1, g2 = nb
        g3, g4, g5 = ry * g2 - rz * g1, rz * g0 - rx * g2, rx * g1 - ry * g0
        vn = g0 * nu[0] + g1 * nu[1] + g2 * nu[2] + g3 * nu[3] + g4 * nu[4] + g5 * nu[5]
        if vn >= 0.0:
            return 0.0
        w = [  # M⁻¹·Gᵀ
            m[0] * g0 + m[1] * g1 + m[2] * g2 + m[3] * g3 + m[4] * g4 + m[5] * g5
            for m in self._minv
        ]
        k_eff = g0 * w[0] + g1 * w[1] + g2 * w[2] + g3 * w[3] + g4 * w[4] + g5 * w[5]
        lam = -(1.0 + self.restitution) * vn / k_eff
        for i in range(6):
            nu[i] += w[i] * lam
        return -vn

    def _start_contact(self, name: str, t_ns: int, clearance: float, speed: float) -> None:
        self.contact[name] = t_ns
        self.contacts += 1
        ev = ContactEvent(t_ns, "contact", "start", name, clearance, speed, t_ns)
        self.events.append(ev)
        if self.first_contact is None:
            self.first_contact = ev

    def _episodes(self, plane: Plane, t_ns: int, s_min: float) -> None:
        name = plane.name
        if name in self.contact and s_min > RELEASE_M:
            since = self.contact.pop(name)
            self.events.append(ContactEvent(t_ns, "contact", "end", name, s_min, 0.0, since))
        prox = self.proximity_m
        if prox > 0.0:
            if name not in self.proximity and s_min < prox:
                self.proximity[name] = t_ns
                self.events.append(ContactEvent(t_ns, "proximity", "start", name, s_min, 0.0, t_ns))
            elif name in self.proximity and s_min > prox + PROXIMITY_HYSTERESIS_M:
                since = self.proximity.pop(name)
                self.events.append(ContactEvent(t_ns, "proximity", "end", name, s_min, 0.0, since))

    def _end(self, plane: Plane, t_ns: int, clearance: float) -> None:
        """End the plane's episodes: CO is beyond reach, so the hull is at least this clear."""
        name = plane.name
        if name in self.contact:
            since = self.contact.pop(name)
            self.events.append(ContactEvent(t_ns, "contact", "end", name, clearance, 0.0, since))
        if name in self.proximity:
            since = self.proximity.pop(name)
            self.events.append(ContactEvent(t_ns, "proximity", "end", name, clearance, 0.0, since))
