"""The same equations as :mod:`hilbridge.model.vehicle`, unrolled on Python floats for speed.

A plain numpy RK4 of a 6-DOF model spends its time in small-array overhead (about 7,000
steps/s); the same arithmetic on Python floats runs several times faster. This module writes
that arithmetic out once per vehicle: the vehicle's constants are folded in and every product
with a zero coefficient (a centre of gravity at the origin, a block-diagonal M⁻¹, …) is dropped,
then the source is compiled. ``FastModel.source`` holds the generated code for reading.

It is tested against the matrix form for random vehicles and states (``tests/model``).

Thrust enters as the generalised force τ. Within a step each thruster's produced thrust follows
its first-order lag exactly, T(t) = T_cmd + (T₀ − T_cmd)·e^(−t/τ_m), and τ is linear in T, so
the RK4 stages use τ(c·Δt) = τ_cmd + (τ₀ − τ_cmd)·e^(−c·Δt/τ_m) — exact, with no thrust states.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence

import numpy as np

from hilbridge.errors import ModelError
from hilbridge.model.frames import GIMBAL_LOCK_COS
from hilbridge.model.vehicle import Vehicle

State = tuple[float, ...]  # 12 floats: η then ν
Wrench = tuple[float, ...]  # 6 floats: X, Y, Z, K, M, N (the generated code unpacks them)

_ZERO = 1e-300  # coefficients smaller than this in magnitude are treated as exact zeros


def _num(c: float) -> str:
    return repr(float(c))


def _lin(terms: Sequence[tuple[float, str]]) -> str:
    """Source of Σ cᵢ·eᵢ with zero terms dropped and ±1 folded; '0.0' if nothing is left."""
    parts: list[str] = []
    for c, e in terms:
        if abs(c) < _ZERO:
            continue
        if c == 1.0:
            parts.append(f"+ {e}")
        elif c == -1.0:
            parts.append(f"- {e}")
        elif c < 0:
            parts.append(f"- {_num(-c)}*{e}")
        else:
            parts.append(f"+ {_num(c)}*{e}")
    if not parts:
        return "0.0"
    text = " ".join(parts)
    return text[2:] if text.startswith("+ ") else "-" + text[2:]


Poly = dict[tuple[str, ...], float]  # monomial (sorted variable names) → coefficient


def _var(name: str) -> Poly:
    return {(name,): 1.0}


def _const(c: float) -> Poly:
    return {(): float(c)} if abs(c) > _ZERO else {}


def _add(*polys: Poly) -> Poly:
    out: Poly = {}
    for poly in polys:
        for mono, c in poly.items():
            out[mono] = out.get(mono, 0.0) + c
    return out


def _scale(k: float, poly: Poly) -> Poly:
    return {mono: k * c for mono, c in poly.items()}


def _mul(a: Poly, b: Poly) -> Poly:
    out: Poly = {}
    for ma, ca in a.items():
        for mb, cb in b.items():
            mono = tuple(sorted(ma + mb))
            out[mono] = out.get(mono, 0.0) + ca * cb
    return out


def _cross(a: Sequence[Poly], b: Sequence[Poly]) -> list[Poly]:
    """a × b for vectors of polynomials."""
    return [
        _add(_mul(a[1], b[2]), _scale(-1.0, _mul(a[2], b[1]))),
        _add(_mul(a[2], b[0]), _scale(-1.0, _mul(a[0], b[2]))),
        _add(_mul(a[0], b[1]), _scale(-1.0, _mul(a[1], b[0]))),
    ]


def _matvec(mat: np.ndarray, vec: Sequence[Poly]) -> list[Poly]:
    return [_add(*(_scale(float(mat[i, j]), vec[j]) for j in range(3))) for i in range(3)]


def _emit(poly: Poly, scale: float) -> str:
    """Source of a polynomial; coefficients below ``scale``·1e-12 are round-off and dropped."""
    cutoff = max(_ZERO, abs(scale) * 1e-12)
    terms = [
        (c, "*".join(mono) if mono else "1.0")
        for mono, c in sorted(poly.items())
        if abs(c) > cutoff
    ]
    return _lin(terms)


def _body_source(v: Vehicle, tau: Sequence[str], out: Sequence[str], current: bool) -> list[str]:
    """Lines (unindented) computing [η̇; ν̇] into the 12 names ``out`` from the state in
    phi, theta, psi, u, v, w, p, q, r, τ in the 6 names ``tau`` and the NED current in
    cn, ce, cd. ``current``: the current may be non-zero (else ν_r is ν, and uc = vc = wc =
    0.0 are the caller's). x, y, z do not enter: the model does not depend on position."""
    m = v.mass_kg
    r_g = [float(c) for c in v.r_g]
    r_b = [float(c) for c in v.r_b]
    am = v.added_mass_diagonal
    dl, dq = v.damping_linear, v.damping_quadratic
    m_inv = np.linalg.inv(v.mass_matrix())
    lines = [
        "cphi = cos(phi); sphi = sin(phi); cth = cos(theta); sth = sin(theta)",
        "cpsi = cos(psi); spsi = sin(psi)",
        f"if -{GIMBAL_LOCK_COS!r} < cth < {GIMBAL_LOCK_COS!r}:",
        "    raise ModelError(f'pitch {theta!r} rad: Euler-angle kinematics singular')",
        # R(Θ), Fossen eq. 2.18
        "r00 = cpsi*cth; r01 = -spsi*cphi + cpsi*sth*sphi; r02 = spsi*sphi + cpsi*cphi*sth",
        "r10 = spsi*cth; r11 = cpsi*cphi + sphi*sth*spsi; r12 = -cpsi*sphi + sth*spsi*cphi",
        "r20 = -sth; r21 = cth*sphi; r22 = cth*cphi",
    ]
    if current:
        # water velocity in body axes ν_c = Rᵀ·v_c, and ν_r = ν − ν_c
        lines += [
            "uc = r00*cn + r10*ce + r20*cd",
            "vc = r01*cn + r11*ce + r21*cd",
            "wc = r02*cn + r12*ce + r22*cd",
            "ur = u - uc; vr = v - vc; wr = w - wc",
        ]
        vel_names = ["ur", "vr", "wr"]
    else:
        vel_names = ["u", "v", "w"]  # ν_r = ν: the same floats without the copies
    vel = [_var(n) for n in vel_names]
    om = [_var("p"), _var("q"), _var("r")]
    rg = [_const(c) for c in r_g]
    # C_RB(ν_r)·ν_r = [m·ω×v_r + m·ω×(ω×r_g) ; m·r_g×(ω×v_r) + ω×(I·ω)]
    w_x_v = _cross(om, vel)
    w_x_w_x_rg = _cross(om, _cross(om, rg))
    force_rb = [_scale(m, _add(a, b)) for a, b in zip(w_x_v, w_x_w_x_rg, strict=True)]
    rg_x_w_x_v = _cross(rg, w_x_v)
    w_x_iw = _cross(om, _matvec(v.inertia, om))
    moment_rb = [_add(_scale(m, a), b) for a, b in zip(rg_x_w_x_v, w_x_iw, strict=True)]
    # C_A(ν_r)·ν_r with diagonal M_A: [−a₁×ω ; −a₁×v_r − a₂×ω], a₁ = A₁₁·v_r, a₂ = A₂₂·ω
    a1 = [_scale(float(am[i]), vel[i]) for i in range(3)]
    a2 = [_scale(float(am[3 + i]), om[i]) for i in range(3)]
    force_a = [_scale(-1.0, c) for c in _cross(a1, om)]
    a1_x_v, a2_x_w = _cross(a1, vel), _cross(a2, om)
    moment_a = [_scale(-1.0, _add(a, b)) for a, b in zip(a1_x_v, a2_x_w, strict=True)]
    coriolis = [_add(a, b) for a, b in zip(force_rb + moment_rb, force_a + moment_a, strict=True)]
    # g(η), Fossen eq. 4.6; W − B below round-off of W is neutral buoyancy
    w_n, b_n = v.weight_n, v.buoyancy_n
    gw = w_n - b_n if abs(w_n - b_n) > 1e-12 * w_n else 0.0
    mx, my, mz = (r_g[i] * w_n - r_b[i] * b_n for i in range(3))
    restoring = [
        _lin([(gw, "sth")]),
        _lin([(-gw, "cth*sphi")]),
        _lin([(-gw, "cth*cphi")]),
        _lin([(-my, "cth*cphi"), (mz, "cth*sphi")]),
        _lin([(mz, "sth"), (mx, "cth*cphi")]),
        _lin([(-mx, "cth*sphi"), (-my, "sth")]),
    ]
    nu_r = [*vel_names, "p", "q", "r"]
    size = max(m, float(np.max(v.inertia)))
    for i in range(6):
        damp = _lin([(dl[i], nu_r[i])])
        if abs(dq[i]) > _ZERO:
            # 1.0*|x| is |x| to the bit: the product is left out
            k = "" if dq[i] == 1.0 else f"{_num(dq[i])}*"
            damp += f" + {k}abs({nu_r[i]})*{nu_r[i]}"
        # x − (+0.0) is x to the bit (−0.0 too): a zero restoring term is left out
        rest = "" if restoring[i] == "0.0" else f" - ({restoring[i]})"
        lines.append(f"f{i} = {tau[i]} - ({_emit(coriolis[i], size)}) - ({damp}){rest}")
    o = out
    for i in range(6):  # ν̇ of the angular rates straight into the outputs
        name = f"d{i}" if i < 3 else o[6 + i]
        lines.append(f"{name} = " + _lin([(m_inv[i, j], f"f{j}") for j in range(6)]))
    # ν̇ = ν̇_r + [ν_c × ω; 0] (constant irrotational current, Fossen Property 8.1); without a
    # current the terms are kept (0.0·x can be −0.0, which turns a −0.0 of d into +0.0)
    lines += [
        f"{o[6]} = d0 + (vc*r - wc*q); {o[7]} = d1 + (wc*p - uc*r); {o[8]} = d2 + (uc*q - vc*p)",
        "tth = sth / cth",
        f"{o[0]} = r00*u + r01*v + r02*w; {o[1]} = r10*u + r11*v + r12*w",
        f"{o[2]} = r20*u + r21*v + r22*w",
        f"{o[3]} = p + sphi*tth*q + cphi*tth*r; {o[4]} = cphi*q - sphi*r",
        f"{o[5]} = (sphi*q + cphi*r) / cth",
    ]
    return lines


def _indent(lines: Sequence[str], n: int) -> list[str]:
    return [" " * n + line for line in lines]


_ETA_NU = ("x", "y", "z", "phi", "theta", "psi", "u", "v", "w", "p", "q", "r")


def _derivative_source(v: Vehicle) -> str:
    tau = ["tX", "tY", "tZ", "tK", "tM", "tN"]
    out = [f"o{i}" for i in range(12)]
    lines = [
        "def derivative(s, tau, cur):",
        f"    {', '.join(_ETA_NU)} = s",
        f"    {', '.join(tau)} = tau",
        "    cn, ce, cd = cur",
        "    if cn or ce or cd:",
        *_indent(_body_source(v, tau, out, True), 8),
        "    else:",
        "        uc = vc = wc = 0.0",
        *_indent(_body_source(v, tau, out, False), 8),
        f"    return ({', '.join(out)})",
    ]
    return "\n".join(lines) + "\n"


def _step_source(v: Vehicle) -> str:
    """RK4 with τ following the thrusters' lag exactly at the stage times, the derivative
    written out in each stage (no calls, no tuples between the stages: the same operations
    on the same floats as calling ``derivative``, bit for bit).

    Returns (next state, derivative at the start, τ at the end of the step).
    """
    idx = range(12)

    def names(prefix: str, n: int) -> list[str]:
        return [f"{prefix}{i}" for i in range(n)]

    def state_at(k: str, h: str) -> str:
        # the stage's state: only the components the derivative reads (3..11)
        return "; ".join(f"{_ETA_NU[i]} = s{i} + {h}*{k}{i}" for i in range(3, 12))

    def lagged(out: str, factor: str) -> str:
        return "; ".join(f"{out}{i} = c{i} + (t{i} - c{i})*{factor}" for i in range(6))

    def body(current: bool) -> list[str]:
        def b(tau: list[str], out: list[str]) -> list[str]:
            return _body_source(v, tau, out, current)

        return [
            "if k1 is None:",
            "    " + "; ".join(f"{_ETA_NU[i]} = s{i}" for i in range(3, 12)),
            *_indent(b(names("t", 6), names("a", 12)), 4),
            f"    k1 = ({', '.join(names('a', 12))})",
            "else:",
            f"    {', '.join(names('a', 12))} = k1",
            lagged("m", "lag_half"),
            state_at("a", "h"),
            *b(names("m", 6), names("b", 12)),
            state_at("b", "h"),
            *b(names("m", 6), names("e", 12)),
            lagged("n", "lag_full"),
            state_at("e", "dt"),
            *b(names("n", 6), names("g", 12)),
        ]

    lines = [
        "def step(s, tau0, tau_cmd, cur, dt, lag_half, lag_full, k1=None):",
        f"    {', '.join(names('s', 12))} = s",
        f"    {', '.join(names('t', 6))} = tau0",
        f"    {', '.join(names('c', 6))} = tau_cmd",
        "    h = 0.5*dt",
        "    cn, ce, cd = cur",
        "    if cn or ce or cd:",
        *_indent(body(True), 8),
        "    else:",
        "        uc = vc = wc = 0.0",
        *_indent(body(False), 8),
        "    k = dt / 6.0",
        "    return ("
        + ", ".join(f"s{i} + k*(a{i} + 2.0*(b{i} + e{i}) + g{i})" for i in idx)
        + f"), k1, ({', '.join(names('n', 6))})",
    ]
    return "\n".join(lines) + "\n"


def _thrust_lag_source(n: int) -> str:
    """Each thruster's thrust after a step of its first-order lag, T ← c + (T − c)·a, for n
    thrusters written out (a generator over zip cost more than the arithmetic)."""
    ts = ", ".join(f"t{i}" for i in range(n))
    cs = ", ".join(f"c{i}" for i in range(n))
    body = ", ".join(f"c{i} + (t{i} - c{i})*a" for i in range(n))
    lines = ["def thrust_lag(t, c, a):"]
    if n:
        lines += [f"    {ts}, = t", f"    {cs}, = c"]
    lines.append(f"    return ({body}{',' if n else ''})")
    return "\n".join(lines) + "\n"


class FastModel:
    """Compiled unrolled dynamics of one vehicle.

    ``derivative(s, tau, cur)`` → [η̇; ν̇] for a 12-float state, a 6-float τ and the NED current;
    ``step(s, tau0, tau_cmd, cur, dt)`` → (next state, derivative at s). ``source`` is the code.
    """

    def __init__(self, vehicle: Vehicle) -> None:
        self.vehicle = vehicle
        self.source = _derivative_source(vehicle) + "\n" + _step_source(vehicle)
        namespace: dict[str, object] = {
            "cos": math.cos,
            "sin": math.sin,
            "ModelError": ModelError,
            "abs": abs,
        }
        exec(
            compile(self.source, f"<hilbridge.fast:{vehicle.profile.vehicle.name}>", "exec"),
            namespace,
        )
        self.derivative: Callable[[State, Wrench, tuple[float, float, float]], State] = namespace[
            "derivative"
        ]  # type: ignore[assignment]
        self._step = namespace["step"]
        #: the compiled RK4 step, ``raw_step(s, tau0, tau_cmd, cur, dt, lag_half, lag_full, k1)``:
        #: :meth:`step` without its wrapper (the plant calls it at every physics step)
        self.raw_step: Callable[..., tuple[State, State, Wrench]] = namespace["step"]  # type: ignore[assignment]
        n = len(vehicle.thrusters.names)
        lag_source = _thrust_lag_source(n)
        exec(compile(lag_source, f"<hilbridge.fast.lag:{n}>", "exec"), namespace)
        self.source += "\n" + lag_source
        #: ``thrust_lag(thrust, command, a)`` → c + (T − c)·a per thruster (a tuple), unrolled
        self.thrust_lag: Callable[
            [tuple[float, ...], tuple[float, ...], float], tuple[float, ...]
        ] = namespace["thrust_lag"]  # type: ignore[assignment]
        self.time_constant_s = vehicle.thrusters.time_constant_s
        self._allocation = [[float(c) for c in row] for row in vehicle.allocation()]

    def wrench(self, thrusts: Sequence[float]) -> Wrench:
        """τ = B·T as Python floats (numpy scalars would slow every later operation)."""
        b = self._allocation
        return tuple(sum(row[j] * float(t) for j, t in enumerate(thrusts)) for row in b)

    def lag_factors(self, dt: float) -> tuple[float, float]:
        """e^(−Δt/2τ_m), e^(−Δt/τ_m): the part of the thrust error left mid-step and at the end."""
        tc = self.time_constant_s
        if tc == 0.0:
            return 0.0, 0.0
        return math.exp(-0.5 * dt / tc), math.exp(-dt / tc)

    def step(
        self,
        s: State,
        tau0: Wrench,
        tau_cmd: Wrench,
        cur: tuple[float, float, float],
        dt: float,
        lag: tuple[float, float] | None = None,
        k1: State | None = None,
    ) -> tuple[State, State, Wrench]:
        """One RK4 step → (next state, [η̇; ν̇] at s, τ at the end of the step).

        ``lag`` = :meth:`lag_factors` (pass it to avoid recomputing it every step); ``k1``:
        ``derivative(s, tau0, cur)`` if the caller has it already (the same floats: the step
        is then the same to the bit, one evaluation cheaper).
        """
        half, full = lag if lag is not None else self.lag_factors(dt)
        return self._step(s, tau0, tau_cmd, cur, dt, half, full, k1)  # type: ignore[operator, no-any-return]
