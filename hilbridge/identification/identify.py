"""``hilbridge identify --model full``: every term of the six-DOF model from one or more trials.

1. Each log is read for its source (:mod:`~hilbridge.identification.trial`) with the prior
   vehicle profile, which supplies what is known (mass, inertia, thruster geometry, sensor
   mountings) and a starting point for what is not.
2. Equation error (:mod:`~hilbridge.identification.equation_error`) on ν, ν̇, η from the truth
   or reconstructed from the sensors (:mod:`~hilbridge.identification.reconstruct`); the
   thruster time constant by a scalar search on its residual (from the truth: on the produced
   thrust).
3. Output error (:mod:`~hilbridge.identification.output_error`) from the equation-error values,
   on the sensors' own measurements.

``estimator = "auto"`` reports equation error from the truth (exact data: it is exact) and
output error from sensors (the estimator that meets the noisy case); ``both`` runs and keeps
both. Parameters the trials cannot determine are reported as not identifiable, with the
condition number of their DOF and their confidence interval, and keep the prior's value.
"""

from __future__ import annotations

import math
import os
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Literal

import numpy as np

from hilbridge.analysis.identify import resolve_vehicle
from hilbridge.errors import AnalysisError
from hilbridge.identification.equation_error import (
    Form,
    design,
    fit_equation_error,
    fit_time_constant_to_thrust,
    produced_wrench,
)
from hilbridge.identification.identifiability import Verdict, condition_number
from hilbridge.identification.output_error import ChannelFit, FitProgress, fit_output_error
from hilbridge.identification.parameters import DOF_NAMES, ParameterSet
from hilbridge.identification.reconstruct import Motion, from_sensors, from_truth, smoothed
from hilbridge.identification.simulate import DEFAULT_STEP_S
from hilbridge.identification.trial import Trial, read_trial
from hilbridge.model.frames import Array
from hilbridge.model.vehicle import Vehicle
from hilbridge.planning.excite import actuated_dofs
from hilbridge.profiles.defaults import DEFAULT_ENVIRONMENT

Estimator = Literal["auto", "equation-error", "output-error", "both"]
ESTIMATORS = ("auto", "equation-error", "output-error", "both")
#: a DOF whose velocity RMS over the trials is below this (m/s, rad/s) was not moved: from
#: the truth; from sensors the noise alone reaches a few mm/s (the DVL) or mrad/s
STILL = {"truth": 1e-3, "sensor": 0.01, "onboard": 0.01}


@dataclass(frozen=True)
class Estimate:
    """One estimator's values, standard deviations and verdicts, per parameter index."""

    estimator: str
    values: Array
    std: Array
    verdicts: dict[int, Verdict]
    #: per DOF: the condition number of its own parameters' columns (unit-normalised)
    condition: tuple[float, ...]
    #: residual RMS: per equation row (equation error) or per sensor channel (output error)
    fit: tuple[tuple[str, float], ...]
    channels: tuple[ChannelFit, ...] = ()
    note: str = ""


@dataclass(frozen=True)
class Identification:
    logs: tuple[str, ...]
    source: str
    vehicle: str
    environment: str
    params: ParameterSet
    estimates: dict[str, Estimate]
    #: the estimate the table, the JSON's "values" and the written profile use
    chosen: str
    actuated: tuple[str, ...]
    #: per DOF: the RMS of its velocity over the trials (truth, or as reconstructed)
    motion_rms: tuple[float, ...]
    notes: tuple[str, ...] = field(default=())

    @property
    def best(self) -> Estimate:
        return self.estimates[self.chosen]

    def identifiable(self, k: int) -> bool:
        return self.best.verdicts[k].identifiable


def _condition(params: ParameterSet, jac: Array, cols: Sequence[int]) -> tuple[float, ...]:
    """Per DOF the condition number of its parameters' columns of ``jac`` (columns = ``cols``)."""
    out = []
    for j in range(6):
        mine = [cols.index(k) for k in params.of_dof(j) if k in cols]
        out.append(condition_number(jac[:, mine]) if mine else float("inf"))
    return tuple(out)


def _equation_error(
    params: ParameterSet,
    trials: Sequence[Trial],
    motions: Sequence[Motion],
    form: Form,
    fixed: dict[int, Verdict],
) -> Estimate:
    prior = params.prior
    truth = all(t.truth is not None for t in trials)
    if truth:
        tcs = [
            fit_time_constant_to_thrust(tr.commands, tr.truth.t, tr.truth.thrust, prior)  # type: ignore[union-attr]
            for tr in trials
        ]
        w = np.array([1.0 / max(s, 1e-12) ** 2 for _, s in tcs])
        tc = float(np.sum(w * np.array([v for v, _ in tcs])) / np.sum(w))
        tc_std = float(1.0 / np.sqrt(np.sum(w)))
        wrenches = [
            np.stack(
                [np.interp(m.t, tr.truth.t, tr.truth.thrust[:, i])  # type: ignore[union-attr]
                 for i in range(prior.thrusters.count)], axis=1,
            ) @ prior.allocation().T
            for tr, m in zip(trials, motions, strict=True)
        ]  # fmt: skip
        result = fit_equation_error(params, motions, wrenches, form, (tc, tc_std), fixed=fixed)
    else:

        def wrenches_for(tc: float) -> list[Array]:
            # smoothed as the motion was: both sides of the equations through one filter
            return [
                smoothed(m.t, produced_wrench(prior, tr.commands, m.t, tc))
                for tr, m in zip(trials, motions, strict=True)
            ]

        # smoothed to the bandwidth of the differentiated sensors, a 0.1 s lag looks like
        # inertia: the equation error cannot tell them apart, so τ_m stays the prior's here
        # (the output-error fit identifies it, from the accelerometer)
        tc = prior.thrusters.time_constant_s
        result = fit_equation_error(params, motions, wrenches_for(tc), form, fixed=fixed)
        k_tc = params.index["time_constant"]
        result.values[k_tc] = tc
        result.verdicts[k_tc] = Verdict(
            False, float("inf"), "not from the equation error on sensors: at the 1 Hz "
            "bandwidth of differentiated angles and DVL velocities a 0.1 s lag looks like inertia",
        )  # fmt: skip
    x = np.concatenate([design(params, m) for m in motions])
    cols = list(range(len(params) - 1))
    flat = np.concatenate([x[:, i, :] for i in range(6)]) * params.scales()[:-1]
    label = "equation error (joint, with C(ν))" if form == "joint" else "equation error (per DOF)"
    return Estimate(
        label,
        result.values,
        result.std,
        result.verdicts,
        _condition(params, flat, cols),
        tuple((f"{DOF_NAMES[i]} row", float(result.row_rms[i])) for i in range(6)),
    )


def identify_full(
    logs: Sequence[str | os.PathLike[str]],
    source: str = "truth",
    vehicle: str | None = None,
    environment: str | None = None,
    estimator: Estimator = "auto",
    form: Form = "joint",
    step_s: float = DEFAULT_STEP_S,
    progress: FitProgress | None = None,
) -> Identification:
    """Identify the whole vehicle from ``logs`` (see the module docstring); ``progress``
    hears how far the output-error fit has got (:data:`FitProgress`)."""
    if not logs:
        raise AnalysisError("identify needs at least one log")
    if estimator not in ESTIMATORS:
        raise AnalysisError(f"unknown estimator {estimator!r}; one of {', '.join(ESTIMATORS)}")
    first = os.fspath(logs[0])
    prior = resolve_vehicle(first, vehicle, environment)  # the first log's, if it stores them
    water = prior.environment.profile
    env = water.source if water is not None else DEFAULT_ENVIRONMENT
    params = ParameterSet(prior)
    trials = [read_trial(log, source, prior) for log in logs]
    motions = [from_truth(t) if t.truth is not None else from_sensors(t) for t in trials]
    nu = np.concatenate([m.nu for m in motions])
    motion_rms = tuple(float(np.sqrt(np.mean(nu[:, j] ** 2))) for j in range(6))
    want_ee = estimator in ("equation-error", "both") or (estimator == "auto")
    want_oe = estimator in ("output-error", "both") or (estimator == "auto" and source != "truth")
    estimates: dict[str, Estimate] = {}
    notes: list[str] = []
    # a DOF that did not move says nothing of its own inertia and damping, however exact the
    # data (the truth would otherwise fit them to round-off of a µm/s of coupled motion)
    still: dict[int, Verdict] = {}
    for j, name in enumerate(DOF_NAMES):
        if motion_rms[j] < STILL[source]:
            for kind in ("added_mass", "linear", "quadratic"):
                still[params.index[f"{kind}.{name}"]] = Verdict(
                    False, float("inf"), f"not excited: {name} velocity RMS "
                    f"{motion_rms[j]:.2g} < {STILL[source]:g}",
                )  # fmt: skip
    if want_ee:
        estimates["equation-error"] = _equation_error(params, trials, motions, form, still)
    if want_oe:
        start = params.prior_vector()
        ee = estimates.get("equation-error")
        if ee is not None:
            for k, v in ee.verdicts.items():
                if v.identifiable and np.isfinite(ee.values[k]):
                    start[k] = ee.values[k]
            # a start outside the physical bounds is brought back into them
            for k, p in enumerate(params.params):
                if p.kind in ("added_mass", "linear", "quadratic") and start[k] < 0:
                    start[k] = p.prior
        candidates = [k for k in range(len(params)) if k not in still]
        oe = fit_output_error(
            params, trials, start, candidates, step_s=step_s, fixed_verdicts=still,
            progress=progress,
        )  # fmt: skip
        free = list(oe.free)
        estimates["output-error"] = Estimate(
            "output error",
            oe.values,
            oe.std,
            oe.verdicts,
            _condition(params, oe.jacobian, free),
            tuple(
                (f"{c.channel} {lab}", r)
                for c in oe.channels
                for lab, r in zip(c.labels, c.rms, strict=True)
            ),
            oe.channels,
            f"{oe.evaluations} simulations of {len(trials)} trial(s); {oe.message} Fitted with "
            "them: "
            + ", ".join(
                f"{name} {math.degrees(v):+.3f}°" if "heading" in name else f"{name} {v:+.4f} m"
                for name, v in oe.initial
            ),
        )
    chosen = (
        "output-error"
        if "output-error" in estimates and (estimator != "auto" or source != "truth")
        else "equation-error"
    )
    if estimator == "equation-error":
        chosen = "equation-error"
    actuated = actuated_dofs(prior)
    for j, name in enumerate(DOF_NAMES):
        if name not in actuated:
            notes.append(f"{name} is not actuated on {prior.profile.vehicle.name}: no thruster "
                         "drives it, so no trial can excite it on purpose")  # fmt: skip
        elif motion_rms[j] < STILL[source]:
            notes.append(f"{name} did not move in these trials (velocity RMS {motion_rms[j]:.2g})")
    return Identification(
        tuple(os.fspath(p) for p in logs), source, prior.profile.source, env, params, estimates,
        chosen, actuated, motion_rms, tuple(notes),
    )  # fmt: skip


def vehicle_profile_of(ident: Identification) -> Vehicle:
    """The prior with the chosen estimate's identifiable values."""
    best = ident.best
    values = {
        ident.params.keys[k]: float(best.values[k])
        for k in range(len(ident.params))
        if best.verdicts[k].identifiable
    }
    return ident.params.vehicle(values)
