"""The ``excite`` subcommand: an excitation mission for system identification.

``hilbridge.cli`` calls :func:`add_excite` on its subparsers. The mission is designed on the
prior vehicle profile (:mod:`hilbridge.planning.excite`), flown on it for a check, and written
only if the check passes (thrust within the limits, hull inside the water, tilt within the
compass's range).
"""

from __future__ import annotations

import argparse
import os
from pathlib import Path

from hilbridge.cli_errors import add_force, positive, refuse_overwrite, remove_partial, seed
from hilbridge.profiles.defaults import DEFAULT_TANK, DEFAULT_VEHICLE


def add_excite(sub: argparse._SubParsersAction[argparse.ArgumentParser]) -> None:
    p = sub.add_parser(
        "excite",
        help="design a mission that excites every actuated DOF, for `identify --model full`",
        description="Steps in each actuated DOF's own force or moment (heave first: the dive; "
        "then surge, sway, roll and pitch with free decays, yaw), sized on the prior vehicle "
        "profile for target speeds, tilts and rates, allocated to the thrusters, flown on the "
        "prior for a check, and written as a timeline mission (`hilbridge sim --mission`, "
        "`hilbridge run --mission`, `python -m firmware_stubs.excite_runner`). A DOF no "
        "thruster drives is named and left out. Hold times are drawn ±20 %% from --seed: "
        "two seeds give a mission to fit and one to hold out.",
    )
    p.add_argument("--vehicle", default=DEFAULT_VEHICLE, help="the prior vehicle profile")
    p.add_argument(
        "--environment",
        default=DEFAULT_TANK,
        help=f"the water whose walls the mission must keep off (default {DEFAULT_TANK})",
    )
    p.add_argument("--out", default="excite.toml", help="mission file (default excite.toml)")
    add_force(p, "--out")
    p.add_argument("--name", default=None, help="the mission's name (default: from --out)")
    p.add_argument(
        "--dofs",
        default=None,
        help="comma-separated DOFs to excite (default: every actuated one)",
    )
    p.add_argument("--depth", type=positive, default=2.0, help="depth after the dive (m, 2)")
    p.add_argument("--speed", type=positive, default=0.35, help="fastest translation (m/s, 0.35)")
    p.add_argument("--tilt", type=positive, default=20.0, help="roll/pitch static tilt (deg, 20)")
    p.add_argument("--yaw-rate", type=positive, default=0.5, help="yaw rate (rad/s, 0.5)")
    p.add_argument("--time-scale", type=positive, default=1.0, help="every duration × this (1)")
    p.add_argument("--seed", type=seed, default=0, help="draws the hold times (0)")
    p.add_argument("--max-tilt", type=positive, default=35.0, help="largest roll/pitch (deg, 35)")
    p.set_defaults(func=run_excite)


def run_excite(args: argparse.Namespace) -> int:
    from hilbridge.errors import PlanningError
    from hilbridge.model.environment import Environment
    from hilbridge.model.vehicle import Vehicle
    from hilbridge.planning.excite import ExcitationSpec, design_excitation
    from hilbridge.planning.excite_file import excitation_toml, header_lines
    from hilbridge.profiles import load_environment_profile, load_vehicle_profile

    vp = load_vehicle_profile(args.vehicle)
    ep = load_environment_profile(args.environment)
    vehicle = Vehicle(vp, Environment.from_profile(ep))
    dofs = tuple(d.strip() for d in args.dofs.split(",") if d.strip()) if args.dofs else None
    spec = ExcitationSpec(
        dofs=dofs,
        depth_m=args.depth,
        speed_m_s=args.speed,
        tilt_deg=args.tilt,
        yaw_rate_rad_s=args.yaw_rate,
        time_scale=args.time_scale,
        seed=args.seed,
        max_tilt_deg=args.max_tilt,
    )
    out = Path(args.out)
    refuse_overwrite(out, args.force)  # after the profiles, before the design and its check flight
    name = args.name or out.stem
    exc = design_excitation(vehicle, spec, name)
    # as given (a shipped name, or the path typed): the file names no absolute path
    vsrc = (
        args.vehicle if args.vehicle == vp.vehicle.name else f"{vp.vehicle.name} ({args.vehicle})"
    )
    esrc = (
        args.environment
        if args.environment == ep.environment.name
        else f"{ep.environment.name} ({args.environment})"
    )
    print("\n".join(header_lines(exc, vsrc, esrc)))
    text = excitation_toml(exc, vsrc, esrc)
    tmp = out.with_name(f".{out.name}.partial.toml")
    try:
        tmp.write_text(text, encoding="utf-8")
        from hilbridge.mission import build_plan
        from hilbridge.profiles import load_mission_profile

        build_plan(load_mission_profile(tmp), vehicle.thrusters)  # sim must accept it
        os.replace(tmp, out)
    except OSError as exc_:
        raise PlanningError(f"{out}: cannot write the mission: {exc_}") from exc_
    finally:
        remove_partial(tmp)  # (on a read-only mount, unlink itself fails: not the error to show)
    print(f"wrote {out.resolve()}")
    return 0
