"""One run of a sweep: a pure function of (spec, index) on the fast clock.

:func:`run_row` builds the run's profiles from the spec's base tables and the run's parameters,
flies the mission with :func:`hilbridge.sim.simulate` into a :class:`TapRecorder` (no MCAP,
unless the logs are kept) that keeps the topics the yields need, and turns them into the row's
metrics (:mod:`hilbridge.sweep.yields`). An exception in a run is the row's ``error``, never
the end of the sweep.
"""

from __future__ import annotations

import os
import sys
import time
import tomllib
import traceback
from dataclasses import dataclass, fields, replace
from pathlib import Path
from typing import Any

import numpy as np

from hilbridge.errors import HilbridgeError, ProfileError
from hilbridge.log.tap import TapRecorder
from hilbridge.log.topics import COMMAND_TOPIC, STATE_TOPIC, sensor_topic
from hilbridge.mission import MissionPlan, build_plan
from hilbridge.model.environment import Environment
from hilbridge.model.vehicle import Vehicle
from hilbridge.sweep.overrides import apply_overrides
from hilbridge.sweep.spec import NAMESPACES, RUN_KEYS, Base, SweepSpec, build_profile
from hilbridge.sweep.version import code_version

__all__ = ["RunSetup", "prepare", "run_row", "setup_run"]

ADXL_TOPIC = sensor_topic("adxl202")


@dataclass(frozen=True)
class Planned:
    """A trajectory planned before the sweep: the reference position at its grid times."""

    t_s: np.ndarray
    position_m: np.ndarray  # (n, 3)


@dataclass
class RunSetup:
    """What a run flies: its vehicle, its plan and its settings."""

    params: dict[str, Any]
    vehicle: Vehicle
    plan: MissionPlan
    onboard: Any
    seed: int


def _by_namespace(spec: SweepSpec, params: dict[str, Any]) -> dict[str, dict[Any, Any]]:
    parts = {g.key: g.parts for g in spec.grid}
    parts.update({r.key: p for r, p in zip(spec.random, spec.random_parts, strict=True)})
    out: dict[str, dict[Any, Any]] = {}
    for key, value in params.items():
        if key in RUN_KEYS:
            continue
        p = parts[key]
        out.setdefault(str(p[0]), {})[p[1:]] = value
    return out


#: (context hash, namespace) → that base profile, built; the last few specs' kept
_BASE_PROFILES: dict[tuple[str, str], Any] = {}


def _profile(spec: SweepSpec, namespace: str, overrides: dict[Any, Any]) -> Any:
    """The run's ``namespace`` profile. One that no parameter changes is built once per process
    and shared by the runs (profiles are frozen): a planned trajectory's mission has thousands
    of segments, and building it took longer than flying it."""
    if overrides:
        return build_profile(spec.base, namespace, overrides)
    key = (spec.context_hash(), namespace)
    if key not in _BASE_PROFILES:
        if len(_BASE_PROFILES) >= 4 * len(NAMESPACES):
            _BASE_PROFILES.pop(next(iter(_BASE_PROFILES)))
        _BASE_PROFILES[key] = build_profile(spec.base, namespace, {})
    return _BASE_PROFILES[key]


def setup_run(spec: SweepSpec, params: dict[str, Any]) -> RunSetup:
    """Build the run's profiles (ProfileError names the profile file and key)."""
    ovr = _by_namespace(spec, params)
    vp = _profile(spec, "vehicle", ovr.get("vehicle", {}))
    ep = _profile(spec, "environment", ovr.get("environment", {}))
    mp = _profile(spec, "mission", ovr.get("mission", {}))
    onboard = _profile(spec, "onboard", ovr.get("onboard", {}))
    vehicle = Vehicle(vp, Environment.from_profile(ep))
    variant = params.get("set") or spec.info.set or None
    plan = build_plan(mp, vehicle.thrusters, variant=variant)
    return RunSetup(params, vehicle, plan, onboard, int(params["seed"]))


def prepare(spec: SweepSpec) -> SweepSpec:
    """Plan a trajectory (once, on the base vehicle) and check that the first run and every
    grid value of ``set`` build; called by :func:`hilbridge.sweep.spec.load_spec`."""
    if "trajectory" in spec.base.tables and spec.planned is None:
        spec = _plan_trajectory(spec)
    if spec.runs:
        setup_run(spec, spec.params(0))
    return spec


def _plan_trajectory(spec: SweepSpec) -> SweepSpec:
    from hilbridge.planning.mission_file import Origin, mission_toml
    from hilbridge.planning.plan import plan_trajectory

    tp = build_profile(spec.base, "trajectory", {})
    vp = build_profile(spec.base, "vehicle", {})
    ep = build_profile(spec.base, "environment", {})
    vehicle = Vehicle(vp, Environment.from_profile(ep))
    plan = plan_trajectory(tp, vehicle, spec.info.plan_rate_hz)
    if not plan.feasible:
        problems = "; ".join(v.describe() for v in plan.violations[:3])
        raise ProfileError(
            spec.path,
            "sweep.trajectory",
            f"{tp.source}: infeasible on the base vehicle: {problems}",
        )
    origin = Origin(vp.vehicle.name, ep.environment.name, spec.info.plan_rate_hz)
    mission = tomllib.loads(mission_toml(plan, tp, origin))
    tables = {**spec.base.tables, "mission": mission}
    sources = {**spec.base.sources, "mission": f"{tp.source} (planned)"}
    ref = plan.reference
    planned = Planned(np.asarray(ref.t_s, float), np.asarray(ref.eta, float)[:, :3].copy())
    return replace(spec, base=Base(tables, sources), planned=planned)


def _worker_name() -> str:
    # a process that has not imported distributed is no Dask worker: importing it to ask
    # took 0.4-1.2 s here, most of the first run of a serial sweep
    if "distributed" in sys.modules:
        from distributed import get_worker

        try:
            return str(get_worker().name)
        except ValueError:
            pass
    return f"pid {os.getpid()}"


def metric_columns(spec: SweepSpec) -> list[tuple[str, str]]:
    """(name, "float"/"int") of every metric the spec's yields give, in row order."""
    from hilbridge.sweep import yields

    out: list[tuple[str, str]] = []
    if spec.identify is not None:
        out += yields.IDENTIFY_COLUMNS
        if spec.identify.source == "onboard":
            out += yields.ONBOARD_COLUMNS
    if spec.compare is not None:
        out += yields.COMPARE_COLUMNS
    if spec.metrics is not None:
        out += yields.METRIC_COLUMNS
    return out


def run_row(spec: SweepSpec, index: int, logs_dir: str | None = None) -> dict[str, Any]:
    """Run ``index`` of ``spec``: its row (parameters, metrics or error, code version, key)."""
    start = time.perf_counter()
    params = spec.params(index)
    code = code_version()
    row: dict[str, Any] = {"index": index, "run_key": spec.run_key(params, code)}
    row["code_version"] = code
    row.update(params)
    metrics: dict[str, Any] = {}
    error = None
    try:
        log = None if logs_dir is None else os.path.join(logs_dir, f"run-{index:05d}.mcap")
        metrics = execute(spec, setup_run(spec, params), log, index)
    except (HilbridgeError, ArithmeticError, ValueError, LookupError, TypeError) as exc:
        error = f"{type(exc).__name__}: {exc}"
    except Exception as exc:  # a bug in a run is its row, with where it happened
        where = traceback.extract_tb(exc.__traceback__)[-1]
        error = f"{type(exc).__name__}: {exc} ({Path(where.filename).name}:{where.lineno})"
    for name, _ in metric_columns(spec):
        row[name] = metrics.get(name)
    row["error"] = error
    row["wall_s"] = time.perf_counter() - start
    row["worker"] = _worker_name()
    return row


def execute(spec: SweepSpec, run: RunSetup, log: str | None, index: int) -> dict[str, Any]:
    """Fly the run and compute its metrics."""
    from hilbridge.sweep import yields

    tap = simulate_tapped(spec, run, log, index)
    out: dict[str, Any] = {}
    if spec.identify is not None:
        out.update(yields.identify(spec.identify, run, tap))
    if spec.compare is not None:
        out.update(yields.compare(spec, spec.compare, run, tap))
    if spec.metrics is not None:
        out.update(yields.metrics(spec, spec.metrics, run, tap))
    return out


@dataclass
class Tapped:
    """What a run's TapRecorder kept, and the simulator's result."""

    taps: dict[str, list[tuple[int, Any]]]
    result: Any
    dt_s: float


def _needs_truth_every_step(spec: SweepSpec) -> bool:
    return (spec.identify is not None and spec.identify.source == "truth") or (
        spec.compare is not None
        and "truth" in (spec.compare.source, spec.compare.reference_source or spec.compare.source)
    )


def _reads_accelerometer(spec: SweepSpec) -> bool:
    sources = [spec.identify.source] if spec.identify is not None else []
    if spec.compare is not None:
        sources += [spec.compare.source, spec.compare.reference_source or spec.compare.source]
    return bool({"sensor", "onboard"} & set(sources))


def _only_sensors(vehicle: Vehicle, names: tuple[str, ...]) -> Vehicle:
    """``vehicle`` with the sensors not in ``names`` left out (the run's own vehicle keeps them
    all: the energy metric reads the thruster feedback profile's motor model)."""
    sensors = vehicle.profile.sensors
    if set(sensors.enabled()) <= set(names):
        return vehicle
    kept = replace(sensors, **{f.name: None for f in fields(sensors) if f.name not in names})
    return Vehicle(replace(vehicle.profile, sensors=kept), vehicle.environment)


def simulate_tapped(spec: SweepSpec, run: RunSetup, log: str | None, index: int) -> Tapped:
    """Fly the run into a TapRecorder keeping the topics its yields read (and, with ``log``,
    into that MCAP file as `hilbridge sim` writes it: every sensor, the truth every step)."""
    from hilbridge.log.recorder import Recorder
    from hilbridge.sim import simulate

    topics = [COMMAND_TOPIC]
    every = 1 << 62  # no truth but the first and the last sample
    if _needs_truth_every_step(spec) or log is not None:
        every = 1
    elif spec.metrics is not None:
        every = spec.metrics.truth_every
    if spec.metrics is not None or every == 1:
        topics.append(STATE_TOPIC)
    accelerometer = _reads_accelerometer(spec)
    if accelerometer:
        topics.append(ADXL_TOPIC)
    vehicle = run.vehicle
    if log is None:
        # a sensor no yield reads is not simulated: each has its own random stream, so the
        # plant and the other sensors are the same without it (tests/sweep/test_runs.py, kept
        # logs), and the sensors were a third of a metrics-only run's loop
        vehicle = _only_sensors(vehicle, ("adxl202",) if accelerometer else ())
    inner = None
    if log is not None:
        inner = Recorder(
            log,
            metadata={
                "run": {
                    "command": "sweep",
                    "sweep": spec.path,
                    "index": str(index),
                    "vehicle": run.vehicle.profile.source,
                    "seed": str(run.seed),
                },
                "sweep_params": {k: repr(v) for k, v in run.params.items()},
            },
        )
    if inner is not None:
        attach_run_profiles(inner, spec, run)
    with TapRecorder(topics, inner) as rec:
        result = simulate(
            vehicle,
            run.plan,
            rec,
            dt_s=spec.info.dt_s,
            seed=run.seed,
            duration_s=spec.info.duration_s,
            truth_every=every,
            pose_rate_hz=50.0 if log is not None else 0.0,
        )
    return Tapped(rec.taps, result, spec.info.dt_s)


#: a kept log stores these profiles of its run (``onboard`` is the spec's own table)
_STORED_KINDS = ("vehicle", "environment", "mission")


def attach_run_profiles(recorder: Any, spec: SweepSpec, run: RunSetup) -> None:
    """Store in a kept run's log the profiles it flew (:mod:`hilbridge.log.inputs`): each base
    table with the run's values set, as TOML (tomli-w; the base file's comments are not kept),
    named by the base file's path, so that ``replay --mode resim``, ``compare`` and
    ``identify`` of the log use the run's own vehicle, not the base one. The spec itself is
    stored too (``sweep:<path>``, its exact bytes)."""
    import tomli_w

    from hilbridge.log.inputs import MEDIA_TYPE, attachment_name

    ovr = _by_namespace(spec, run.params)
    for kind in _STORED_KINDS:
        if kind not in spec.base.tables:
            continue
        table = spec.base.tables[kind]
        if ovr.get(kind):
            table = apply_overrides(table, ovr[kind])
        head = f"# {spec.base.sources[kind]}, as run {run.params} of sweep {spec.path} set it\n"
        data = (head + tomli_w.dumps(dict(table))).encode()
        recorder.attach(attachment_name(kind, spec.base.sources[kind]), data, media_type=MEDIA_TYPE)
    if os.path.isfile(spec.path):
        with open(spec.path, "rb") as f:
            recorder.attach(f"sweep:{spec.path}", f.read(), media_type=MEDIA_TYPE)


_BASE_RUNS: dict[str, tuple[RunSetup, Tapped]] = {}


def base_run(spec: SweepSpec) -> tuple[RunSetup, Tapped]:
    """The spec's run with nothing varied (seed sweep.seed): ``compare``'s default reference,
    flown once per worker process (the last few kept)."""
    key = spec.context_hash()
    if key not in _BASE_RUNS:
        params: dict[str, Any] = {"seed": spec.info.seed}
        run = setup_run(replace(spec, grid=(), random=(), random_parts=()), params)
        if len(_BASE_RUNS) >= 4:
            _BASE_RUNS.pop(next(iter(_BASE_RUNS)))
        _BASE_RUNS[key] = (run, simulate_tapped(spec, run, None, -1))
    return _BASE_RUNS[key]
