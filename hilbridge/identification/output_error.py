"""Output-error estimation: simulate the model, fit it to what the sensors recorded.

For a candidate θ the trial's thrust commands are flown on the vehicle θ describes
(:mod:`~hilbridge.identification.simulate`), from the trial's rest state, and every sensor's
measurement is predicted from the simulated state (:mod:`~hilbridge.identification.measurement`).
The residuals, each divided by its channel's noise σ_c, are minimised over θ by
``scipy.optimize.least_squares`` (trust-region reflective, within physical bounds: added mass,
damping and the time constant ≥ 0). Nothing is differentiated: the compass's angles, the DVL's
velocities, the depth and the accelerometer are compared as they are, which is why this is the
estimator for the noisy, sensor-only case. The noise σ_c is not known beforehand: it is set to
each channel's residual RMS at the start, and again at the fit's optimum, from where one
Gauss-Newton step on the re-weighted residuals finishes (Klein & Morelli 2006, §6.4: output
error with the noise covariance estimated by relaxation).

Parameters the trial cannot determine are found on the sensitivity matrix at the start point
and left out of the fit (:mod:`~hilbridge.identification.identifiability`): they keep their
prior values and are reported as not identifiable.
"""

from __future__ import annotations

import os
from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np
from scipy.optimize import least_squares

from hilbridge.errors import ModelError
from hilbridge.identification.identifiability import Verdict, covariance, judged, select
from hilbridge.identification.measurement import wrap
from hilbridge.identification.parameters import ParameterSet
from hilbridge.identification.simulate import DEFAULT_STEP_S, simulate
from hilbridge.identification.trial import Trial
from hilbridge.model.frames import Array

#: the fit's tolerances on the cost and the (normalised) parameters
TOLERANCE = 1e-8
MAX_EVALUATIONS = 60
#: a residual RMS is not taken below this fraction of the channel's nominal noise
SIGMA_FLOOR = 0.05
#: the residual of a simulation that failed (diverged, or pitched to ±90°), per component
FAILED = 1e3

#: how far a fit has got: (trial simulations run, least_squares' function evaluations); the
#: total is not known beforehand (the fit stops when it has converged)
FitProgress = Callable[[int, int], None]


@dataclass(frozen=True)
class ChannelFit:
    trial: str
    channel: str
    labels: tuple[str, ...]
    rms: tuple[float, ...]
    n: int


@dataclass(frozen=True)
class OutputErrorResult:
    values: Array
    std: Array
    verdicts: dict[int, Verdict]
    free: tuple[int, ...]
    channels: tuple[ChannelFit, ...]
    cost: float
    evaluations: int
    #: the sensitivity to the free parameters (the initial-state columns left out)
    jacobian: Array
    message: str
    #: per trial the fitted corrections to the initial heading (rad) and depth (m)
    initial: tuple[tuple[str, float], ...] = ()


#: the initial-state components fitted with the parameters, per trial (index into x, scale):
#: the heading and the depth at rest, from a compass of 0.1° steps and a pressure sensor over
#: the few samples before the first command; a heading 0.1° off at the start stays 0.1° off
#: (nothing restores it) and the yaw terms would be bent to explain it
INITIAL_STATE = (("initial heading", 5, 0.01, "compass"), ("initial depth", 2, 0.01, "depth"))


class _Problem:
    """The weighted residual vector of all trials as a function of z: the free parameters
    (divided by their scales), then each trial's fitted initial-state corrections.

    It counts the simulations it runs and remembers the last residual vector it computed (the
    Jacobian's forward differences start from the point least_squares has just evaluated)."""

    def __init__(
        self,
        params: ParameterSet,
        trials: Sequence[Trial],
        base: Array,
        free: Sequence[int],
        step_s: float,
    ) -> None:
        self.params = params
        self.trials = list(trials)
        self.base = base.copy()
        self.free = list(free)
        self.scale = params.scales()[self.free]
        self.step_s = step_s
        self.sigma = {
            (i, s.channel.name): s.sigma.copy() for i, t in enumerate(trials) for s in t.series
        }
        self.size = sum(s.y.size for t in trials for s in t.series)
        #: (trial, state index, scale, name) of each fitted initial-state component
        self.initial = [
            (i, j, scale, f"{name} ({os.path.basename(t.log)})")
            for i, t in enumerate(self.trials)
            for name, j, scale, channel in INITIAL_STATE
            if t.channel(channel) is not None
        ]
        self.simulations = 0
        #: told after each simulation of a trial (the fit's progress)
        self.on_simulation: Callable[[], None] | None = None
        self._last: tuple[bytes, Array] | None = None

    @property
    def n_params(self) -> int:
        return len(self.free)

    def z_of(self, theta: Array, initial: Array | None = None) -> Array:
        z0 = np.zeros(len(self.initial)) if initial is None else initial
        return np.concatenate([theta[self.free] / self.scale, z0])

    def full(self, z: Array) -> Array:
        theta = self.base.copy()
        theta[self.free] = z[: self.n_params] * self.scale
        return theta

    def x0(self, z: Array) -> list[Array]:
        """Each trial's initial state with the fitted corrections of ``z``."""
        out = [t.x0.copy() for t in self.trials]
        for (i, j, scale, _), dz in zip(self.initial, z[self.n_params :], strict=True):
            out[i][j] += dz * scale
        return out

    def raw(self, z: Array) -> list[list[Array]] | None:
        """Unweighted residuals per trial and channel, None if the model failed."""
        vehicle = self.params.vehicle(self.full(z))
        out = []
        for trial, x0 in zip(self.trials, self.x0(z), strict=True):
            self.simulations += 1
            try:
                trace = simulate(vehicle, trial.commands, x0, trial.t0, trial.t1,
                                 step_s=self.step_s)  # fmt: skip
            except ModelError:
                return None
            finally:
                if self.on_simulation is not None:
                    self.on_simulation()
            per = []
            for s in trial.series:
                x, xd = trace.at(s.t, s.channel.delay_s)
                r = s.channel.predict(x, xd) - s.y
                for k, angular in enumerate(s.channel.angular):
                    if angular:
                        r[:, k] = wrap(r[:, k])
                per.append(r)
            out.append(per)
        return out

    def weights(self) -> Array:
        """1/σ of every component of the residual vector, in its order."""
        parts = []
        for i, trial in enumerate(self.trials):
            for s in trial.series:
                parts.append(np.broadcast_to(1.0 / self.sigma[(i, s.channel.name)], s.y.shape))
        return np.concatenate([p.ravel() for p in parts])

    def weighted(self, z: Array, remember: bool = True) -> Array:
        """The weighted residuals at ``z``; ``remember``: keep them as the last point's (the
        Jacobian's perturbed points are not)."""
        key = np.asarray(z, dtype=float).tobytes()
        if self._last is not None and self._last[0] == key:
            return self._last[1].copy()
        raw = self.raw(z)
        if raw is None or not all(np.all(np.isfinite(r)) for per in raw for r in per):
            out = np.full(self.size, FAILED)
        else:
            out = np.concatenate([r.ravel() for per in raw for r in per]) * self.weights()
        if remember:
            self._last = (key, out)
        return out.copy()

    def relax(self, z: Array) -> None:
        """σ_c := the residual RMS of each channel component at ``z``."""
        raw = self.raw(z)
        if raw is None:
            return
        for i, (trial, per) in enumerate(zip(self.trials, raw, strict=True)):
            for s, r in zip(trial.series, per, strict=True):
                rms = np.sqrt(np.mean(r**2, axis=0))
                self.sigma[(i, s.channel.name)] = np.maximum(rms, SIGMA_FLOOR * s.sigma)
        self._last = None


def _bounds(params: ParameterSet, free: Sequence[int], n_initial: int) -> tuple[Array, Array]:
    lo, hi = [], []
    for k in free:
        p = params.params[k]
        if p.kind in ("added_mass", "linear", "quadratic"):
            lo.append(0.0)
        elif p.kind == "time_constant":
            lo.append(1e-3 / p.scale)
        else:
            lo.append(-np.inf)
        hi.append(np.inf)
    return np.array(lo + [-np.inf] * n_initial), np.array(hi + [np.inf] * n_initial)


def _jacobian(problem: _Problem, z: Array) -> Array:
    """Forward differences of the weighted residuals (what least_squares' '2-point' does)."""
    f0 = problem.weighted(z)
    jac = np.empty((len(f0), len(z)))
    for k in range(len(z)):
        h = 1e-4 * max(1.0, abs(z[k]))
        zk = z.copy()
        zk[k] += h
        jac[:, k] = (problem.weighted(zk, remember=False) - f0) / h
    return jac


def fit_output_error(
    params: ParameterSet,
    trials: Sequence[Trial],
    start: Array,
    candidates: Sequence[int],
    *,
    step_s: float = DEFAULT_STEP_S,
    fixed_verdicts: dict[int, Verdict] | None = None,
    progress: FitProgress | None = None,
) -> OutputErrorResult:
    """Fit ``candidates`` (indices of ``params``) from ``start`` (a full vector: the others
    stay there), with each trial's initial heading and depth (:data:`INITIAL_STATE`). Those
    the trials cannot determine are dropped first (subset selection on the sensitivity at
    ``start``).

    The fit is least_squares from the start with σ_c relaxed there; then σ_c is relaxed at its
    optimum and one Gauss-Newton step is taken on the re-weighted residuals with the fit's own
    sensitivity (its rows re-weighted): near the optimum the sensitivity hardly changes with
    the weights, and a second fit would cost as much as the first for a change far inside the
    confidence intervals. Each simulation of a trial is what costs: the Jacobian the subset
    selection computed is least_squares' first, and forward differences start from the point
    just evaluated. ``progress`` hears of each simulation (:data:`FitProgress`)."""
    keys = list(params.keys)
    spent = evaluations = 0

    def tell() -> None:
        if progress is not None:
            progress(spent + problem.simulations, evaluations)

    problem = _Problem(params, trials, start, candidates, step_s)
    problem.on_simulation = tell
    n_init = len(problem.initial)
    z0 = problem.z_of(start)
    problem.relax(z0)
    jac0 = _jacobian(problem, z0)
    names = [keys[k] for k in candidates] + [name for *_, name in problem.initial]
    rss = float(np.sum(problem.weighted(z0) ** 2))
    first = select(jac0, names, rss)
    verdicts = dict(fixed_verdicts or {})
    free = []
    for i, k in enumerate(candidates):
        if first[i].identifiable:
            free.append(k)
        else:
            verdicts[k] = first[i]
    base = start.copy()
    for k in candidates:
        if k not in free:
            base[k] = params.params[k].prior
    if len(free) == len(candidates):  # the same point and weights: its Jacobian is known
        problem.free = free
    else:
        spent = problem.simulations
        problem = _Problem(params, trials, base, free, step_s)
        problem.on_simulation = tell
        problem.relax(problem.z_of(base))
        jac0 = np.empty((0, 0))
    lo, hi = _bounds(params, free, n_init)
    z_start = np.clip(problem.z_of(base), lo + 1e-12, hi)

    def jacobian(zj: Array) -> Array:
        if jac0.size and np.array_equal(zj, z0):
            return jac0
        return _jacobian(problem, zj)

    def residuals(zf: Array) -> Array:
        nonlocal evaluations
        evaluations += 1  # least_squares' own count (its nfev), as it goes
        return problem.weighted(zf)

    result = least_squares(
        residuals, z_start, jac=jacobian, bounds=(lo, hi), method="trf",
        x_scale="jac", ftol=TOLERANCE, xtol=TOLERANCE, gtol=TOLERANCE,
        max_nfev=MAX_EVALUATIONS,
    )  # fmt: skip
    z = result.x
    message = str(result.message)
    jac = np.asarray(result.jac, dtype=float)  # at result.x, computed on its last step
    # relaxation: σ at the optimum, the sensitivity re-weighted with it, one Gauss-Newton step
    before = problem.weights()
    problem.relax(z)
    jac = jac * (problem.weights() / before)[:, None]
    res = problem.weighted(z)
    step = np.linalg.lstsq(jac, -res, rcond=None)[0]
    z_gn = np.clip(z + step, lo, hi)
    res_gn = problem.weighted(z_gn)
    if float(res_gn @ res_gn) < float(res @ res):
        z, res = z_gn, res_gn
        message += " Relaxed: one Gauss-Newton step on the re-weighted residuals."
    else:
        message += " Relaxed: the re-weighted residuals are lowest at the fit's optimum."
    theta = problem.full(z)
    rss = float(res @ res)
    cov = covariance(jac, rss)
    n = len(free)
    std = np.full(len(theta), np.nan)
    std[free] = np.sqrt(np.clip(np.diag(cov)[:n], 0.0, None)) * problem.scale
    final = select(jac, [keys[k] for k in free] + [name for *_, name in problem.initial], rss)
    for i, k in enumerate(free):
        ok = final[i].identifiable
        verdicts[k] = judged(theta[k], std[k], params.params[k].scale) if ok else final[i]
    raw = problem.raw(z) or []
    fits = []
    for trial, per in zip(trials, raw, strict=True):
        for s, r in zip(trial.series, per, strict=True):
            fits.append(
                ChannelFit(
                    trial.log, s.channel.name, s.channel.labels,
                    tuple(float(v) for v in np.sqrt(np.mean(r**2, axis=0))), len(r),
                )
            )  # fmt: skip
    initial = tuple(
        (name, float(dz * scale))
        for (_, _, scale, name), dz in zip(problem.initial, z[n:], strict=True)
    )
    return OutputErrorResult(
        theta, std, verdicts, tuple(free), tuple(fits), rss, spent + problem.simulations,
        jac[:, :n], message, initial,
    )  # fmt: skip
