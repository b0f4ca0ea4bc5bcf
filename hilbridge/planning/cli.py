"""The ``plan`` subcommand: trajectory → feed-forward thrust mission (paper Fig. 2).

``hilbridge.cli`` calls :func:`add_plan` on its subparsers. The handler prints the plan's summary
and writes the mission only when the trajectory is feasible, or with ``--allow-infeasible``;
an infeasible trajectory without it is a :class:`PlanningError` (exit code 1) and no file.
"""

from __future__ import annotations

import argparse
import os
from pathlib import Path

from hilbridge.cli_errors import add_force, refuse_overwrite, remove_partial
from hilbridge.cli_progress import progress_of
from hilbridge.profiles.defaults import DEFAULT_VEHICLE

DEFAULT_RATE_HZ = 50.0
#: the physics step of `hilbridge sim` and `run` (1 kHz): commands must change on its ticks
PHYSICS_RATE_HZ = 1000.0


def _rate(text: str) -> float:
    try:
        rate = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"not a number: {text!r}") from None
    steps = PHYSICS_RATE_HZ / rate if rate > 0 else 0.0
    if not rate > 0 or abs(steps - round(steps)) > 1e-9 or round(steps) < 1:
        raise argparse.ArgumentTypeError(
            f"{text} Hz: must divide the {PHYSICS_RATE_HZ:g} Hz physics rate (e.g. 20, 25, 50, "
            "100 Hz), so that every command starts on a physics step"
        )
    return rate


def add_plan(sub: argparse._SubParsersAction[argparse.ArgumentParser]) -> None:
    p = sub.add_parser(
        "plan",
        help="turn a required trajectory into a feed-forward thrust mission (inverse dynamics)",
        description="Inverse dynamics (paper Fig. 2): sample the trajectory, compute the "
        "generalised force τ = M·ν̇ + C(ν)·ν + D(ν)·ν + g(η) it needs, allocate it to the "
        "thrusters by bounded weighted least squares, compensate the thrusters' lag, and write "
        "a timeline mission that `hilbridge sim --mission FILE` flies. Prints per thruster the "
        "peak thrust against its limit and per DOF the largest force that cannot be produced. "
        "An infeasible trajectory (a residual above tolerance, e.g. any sway; a thruster beyond "
        "its limit; out of the water) is reported and no mission is written.",
    )
    p.add_argument("trajectory", help="trajectory profile: shipped name (e.g. tank_square) or path")
    p.add_argument("--out", default="mission.toml", help="mission file (default mission.toml)")
    add_force(p, "--out")
    p.add_argument(
        "--vehicle",
        default=None,
        help="vehicle profile: shipped name or path (default: the trajectory's "
        f"[trajectory] vehicle, else {DEFAULT_VEHICLE})",
    )
    p.add_argument(
        "--environment",
        default=None,
        help="environment profile: shipped name or path (default dsto_tank_water)",
    )
    p.add_argument(
        "--rate",
        type=_rate,
        default=DEFAULT_RATE_HZ,
        metavar="HZ",
        help=f"command rate (Hz, default {DEFAULT_RATE_HZ:g}; must divide 1000)",
    )
    p.add_argument(
        "--allow-infeasible",
        action="store_true",
        help="write the mission of an infeasible trajectory anyway, clipped at the limits (its "
        "comments say what it cannot do)",
    )
    p.add_argument("--quiet", action="store_true", help="no progress output")
    p.set_defaults(func=run_plan)


def run_plan(args: argparse.Namespace) -> int:
    from hilbridge.errors import PlanningError
    from hilbridge.mission import build_plan
    from hilbridge.model.environment import Environment
    from hilbridge.model.vehicle import Vehicle
    from hilbridge.planning.mission_file import Origin, mission_toml
    from hilbridge.planning.plan import plan_trajectory
    from hilbridge.planning.profile import load_trajectory_profile
    from hilbridge.planning.report import report
    from hilbridge.profiles import (
        load_environment_profile,
        load_mission_profile,
        load_vehicle_profile,
    )
    from hilbridge.profiles.defaults import DEFAULT_ENVIRONMENT

    profile = load_trajectory_profile(args.trajectory)
    vehicle_profile = load_vehicle_profile(
        args.vehicle or profile.trajectory.vehicle or DEFAULT_VEHICLE
    )
    env_profile = load_environment_profile(args.environment or DEFAULT_ENVIRONMENT)
    vehicle = Vehicle(vehicle_profile, Environment.from_profile(env_profile))
    refuse_overwrite(args.out, args.force)  # after the profiles' errors, before the work
    bar = progress_of(args)
    plan = plan_trajectory(profile, vehicle, args.rate, lambda f: bar.fraction(f, "planning"))
    bar.close()
    print(
        f"plan of {profile.source} on {vehicle_profile.vehicle.name} "
        f"in {env_profile.environment.name}"
    )
    print(report(plan))
    out = Path(args.out)
    if not plan.feasible and not args.allow_infeasible:
        raise PlanningError(
            f"{plan.source}: trajectory {plan.name} is infeasible ({len(plan.violations)} "
            f"problem(s), listed above): {out} not written (--allow-infeasible writes it clipped)"
        )
    origin = Origin(
        vehicle=f"{vehicle_profile.vehicle.name} ({vehicle_profile.source})",
        environment=f"{env_profile.environment.name} ({env_profile.source})",
        rate_hz=args.rate,
    )
    text = mission_toml(plan, profile, origin)
    tmp = out.with_name(f".{out.name}.partial.toml")
    try:
        tmp.write_text(text, encoding="utf-8")
        # the file must be a mission `sim` loads for this vehicle, or it is not written
        build_plan(load_mission_profile(tmp), vehicle.thrusters)
        os.replace(tmp, out)
    except OSError as exc:
        raise PlanningError(f"{out}: cannot write the mission: {exc}") from exc
    finally:
        remove_partial(tmp)  # (on a read-only mount, unlink itself fails: not the error to show)
    if not plan.feasible:
        print("\nwrote the INFEASIBLE trajectory's clipped mission (--allow-infeasible)")
    print(f"wrote {out.resolve()}")
    return 0
