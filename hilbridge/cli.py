"""The ``hilbridge`` command: one entry point, one subcommand per job.

Library code never prints or exits; this module turns results into text, and every command
runs through one error boundary (:mod:`hilbridge.cli_errors`: a one-line message and an exit
code, 2 for bad input, 1 for a failure while running; ``--debug`` for the traceback) with one
progress bar (:mod:`hilbridge.cli_progress`).
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Iterator
from contextlib import contextmanager

from hilbridge import __version__
from hilbridge.cli_errors import (
    add_force,
    int_range,
    non_negative,
    positive,
    refuse_overwrite,
    remove_partial,
    seed,
)

# the command table, the top-level parser and main live in hilbridge.cli_main (the entry
# point: `hilbridge --version` does not compile this module); here for `python -m hilbridge.cli`
from hilbridge.cli_main import COMMANDS, build_parser, main

__all__ = ["COMMANDS", "build_parser", "main"]

DEFAULT_SIM_OUT = "sim.mcap"


def _add_sim(sub: argparse._SubParsersAction[argparse.ArgumentParser]) -> None:
    # here, not at the top: importing hilbridge.profiles loads numpy (hilbridge --version)
    from hilbridge.profiles.defaults import DEFAULT_MISSION, DEFAULT_VEHICLE

    p = sub.add_parser(
        "sim",
        help="run a mission as fast as possible and log it to MCAP",
        description="Simulate a mission on a vehicle as fast as possible and write an MCAP log. "
        "With no options: the paper's stepped-thrust experiment (Table VI, set 1) on the "
        "Adelaide AUV test-bed.",
    )
    p.add_argument(
        "--vehicle",
        default=DEFAULT_VEHICLE,
        help=f"vehicle profile: shipped name or path (default {DEFAULT_VEHICLE})",
    )
    p.add_argument(
        "--environment",
        default=None,
        help="environment profile: shipped name or path (default dsto_tank_water)",
    )
    p.add_argument(
        "--mission",
        default=None,
        help="mission profile: shipped name or path (default: the vehicle profile's "
        f"default_mission, else {DEFAULT_MISSION})",
    )
    p.add_argument(
        "--set",
        dest="variant",
        default=None,
        help="thrust set of a stepped mission, e.g. set1 or set2 (default: the "
        "mission's default_set)",
    )
    p.add_argument(
        "--hold",
        type=positive,
        default=None,
        metavar="S",
        help="hold time per thrust level (s) of a stepped mission",
    )
    p.add_argument("--out", default=DEFAULT_SIM_OUT, help=f"MCAP file (default {DEFAULT_SIM_OUT})")
    add_force(p, "--out")
    p.add_argument(
        "--dt", type=positive, default=1e-3, metavar="S", help="physics step (s, default 0.001)"
    )
    p.add_argument("--seed", type=seed, default=0, help="seed of every random stream (default 0)")
    p.add_argument(
        "--duration",
        type=positive,
        default=None,
        metavar="S",
        help="simulated time (s, default: the mission's length)",
    )
    p.add_argument(
        "--truth-every",
        type=int_range(1),
        default=1,
        metavar="N",
        help="log /truth/state every N-th step (default 1: every step)",
    )
    p.add_argument(
        "--pose-rate",
        type=non_negative,
        default=50.0,
        metavar="HZ",
        help="rate of /truth/pose for viewers (Hz, default 50; 0 = off)",
    )
    p.add_argument("--quiet", action="store_true", help="no progress output")
    p.add_argument(
        "--log-process",
        action="store_true",
        help="format, compress and write the log in a recorder process on another core "
        "(default: in the simulating process; the same file either way): a SIGKILL of the sim "
        "still leaves a finished log; no faster on a 2-core machine",
    )
    p.add_argument(
        "--strict-bounds",
        action="store_true",
        help="exit 1 if the hull touches a wall, the floor or the seabed (the mission leaves "
        "the water's bounds); without it that is a warning",
    )
    p.set_defaults(func=_run_sim)


@contextmanager
def _kept_only_if_flown(out: str) -> Iterator[None]:
    """A simulation that fails leaves no log, except a model error (the log shows how the
    vehicle got there) and Ctrl-C (the log so far)."""
    from hilbridge.errors import ModelError

    try:
        yield
    except (ModelError, KeyboardInterrupt):
        raise
    except BaseException:
        remove_partial(out)
        raise


def _run_sim(args: argparse.Namespace) -> int:
    from pathlib import Path

    from hilbridge.cli_progress import progress_of
    from hilbridge.mission import build_plan
    from hilbridge.model.environment import Environment
    from hilbridge.model.vehicle import Vehicle
    from hilbridge.profiles import (
        load_environment_profile,
        load_mission_profile,
        load_vehicle_profile,
    )
    from hilbridge.profiles.defaults import DEFAULT_ENVIRONMENT, DEFAULT_MISSION
    from hilbridge.sim import open_log, simulate

    vehicle_profile = load_vehicle_profile(args.vehicle)
    env_profile = load_environment_profile(args.environment or DEFAULT_ENVIRONMENT)
    mission_profile = load_mission_profile(
        args.mission or vehicle_profile.vehicle.default_mission or DEFAULT_MISSION
    )
    vehicle = Vehicle(vehicle_profile, Environment.from_profile(env_profile))
    plan = build_plan(mission_profile, vehicle.thrusters, variant=args.variant, hold_s=args.hold)
    refuse_overwrite(args.out, args.force)  # after the profiles: their errors come first
    metadata = {
        "run": {
            "command": "sim",
            "hilbridge_version": __version__,
            "vehicle": vehicle_profile.source,
            "environment": env_profile.source,
            "mission": mission_profile.source,
            "mission_variant": plan.variant,
            "seed": str(args.seed),
            "dt_s": repr(args.dt),
        }
    }
    err = sys.stderr
    bar = progress_of(args)
    bar.simulated(0.0, 0.0, 0.0)  # the bar from the start (the sim reports each second)
    from hilbridge.runtime.signals import signal_name, stop_signals

    log = open_log(args.out, metadata, process=args.log_process)
    # Ctrl-C (SIGTERM, SIGHUP) handled, not raised: the loop ends at its next pump and the log
    # is finished, where a KeyboardInterrupt could land inside a record's write
    with _kept_only_if_flown(args.out), stop_signals() as stopped, log as recorder:
        from hilbridge.log.inputs import attach_profiles

        attach_profiles(
            recorder,
            {"vehicle": vehicle_profile, "environment": env_profile, "mission": mission_profile},
        )
        result = simulate(
            vehicle,
            plan,
            recorder,
            dt_s=args.dt,
            seed=args.seed,
            duration_s=args.duration,
            truth_every=args.truth_every,
            pose_rate_hz=args.pose_rate,
            progress=bar.simulated,
            stop=lambda: bool(stopped),
        )
    bar.close()
    if stopped:
        print(
            f"hilbridge sim: stopped by {signal_name(stopped[0])} at t = "
            f"{result.duration_s:.3f} s ({result.steps} steps); the log holds them: "
            f"{Path(args.out).resolve()}",
            file=err,
        )
        return 128 + stopped[0]
    u = result.final_nu[0]
    print(
        f"{plan.name} {plan.variant}".strip() + f" on {vehicle_profile.vehicle.name}: "
        f"{result.steps} steps of {args.dt} s = {result.duration_s:.3f} s simulated in "
        f"{result.wall_s:.2f} s ({result.steps_per_s:,.0f} steps/s, "
        f"{result.duration_s / result.wall_s:.0f}x real time)"
    )
    print(f"final: x = {result.final_eta[0]:.4f} m, u = {u:.5f} m/s")
    print(f"wrote {Path(args.out).resolve()}")
    warning = result.bounds_warning()
    if warning is not None:
        print(f"hilbridge sim: warning: {warning} (contact events in /events)", file=err)
        if args.strict_bounds:
            return 1
    return 0


def _add_run(sub: argparse._SubParsersAction[argparse.ArgumentParser]) -> None:
    # here, not at the top: importing hilbridge.profiles loads numpy (hilbridge --version)
    from hilbridge.profiles.defaults import DEFAULT_ENVIRONMENT, DEFAULT_VEHICLE

    p = sub.add_parser(
        "run",
        help="present the vehicle as real devices on virtual buses, in real time",
        description="Run the vehicle in real time and present it to onboard software as its "
        "devices: the thruster controller on CAN (slcan on a pty by default), each sensor on a "
        "pty of its own, MAVLink telemetry on UDP. Prints the endpoints and writes them as "
        "JSON; logs every frame and byte to MCAP. Ctrl-C (or SIGTERM, or SIGHUP when the "
        "terminal closes) ends the run cleanly. Security (who can reach the devices): "
        "docs/security.md.",
    )
    p.add_argument(
        "--vehicle",
        default=DEFAULT_VEHICLE,
        help=f"vehicle profile: shipped name or path (default {DEFAULT_VEHICLE})",
    )
    p.add_argument(
        "--bridge",
        default="default",
        help="bridge profile: shipped name or path (default: default)",
    )
    p.add_argument(
        "--environment",
        default=DEFAULT_ENVIRONMENT,
        help="environment profile: shipped name or path (default dsto_tank_water)",
    )
    p.add_argument("--out", default="run.mcap", help="MCAP file (default run.mcap)")
    add_force(p, "--out")
    p.add_argument(
        "--duration",
        type=positive,
        default=None,
        metavar="S",
        help="stop after S seconds of model time (default: run until Ctrl-C)",
    )
    p.add_argument(
        "--endpoints",
        default=None,
        metavar="FILE",
        help="where to write the endpoints JSON (default <run dir>/endpoints.json)",
    )
    p.add_argument(
        "--run-dir",
        default=None,
        metavar="DIR",
        help="folder for the devices' pty links, yours alone (default: the bridge profile's, "
        "else $XDG_RUNTIME_DIR/hilbridge, else <tmp>/hilbridge-<uid>); one run at a time",
    )
    p.add_argument(
        "--pty-group",
        default=None,
        metavar="GROUP",
        help="give GROUP (e.g. dialout) read and write on the ptys, and read on the run "
        "directory and endpoints file, for onboard software running as another user "
        "(default: the profile's bridge.pty_group; none: owner only)",
    )
    p.add_argument(
        "--mavlink-key",
        default=None,
        metavar="FILE",
        help="sign MAVLink 2 with the key in FILE (64 hex digits, mode 0600) and accept only "
        "messages signed with it (default: the profile's mavlink.signing_key_file)",
    )
    p.add_argument(
        "--on-recorder-death",
        choices=("stop", "continue"),
        default=None,
        help="if the recorder process dies: stop the run (default) or continue unlogged; "
        "either way the log is repaired and the exit code is 1",
    )
    p.add_argument(
        "--no-camera",
        dest="camera",
        action="store_false",
        help="leave the bridge profile's stereo camera off (its worker process, HTTP server "
        "and images in the log)",
    )
    p.add_argument(
        "--clock",
        choices=("realtime", "fast"),
        default="realtime",
        help="realtime (default) or fast: the same loop as fast as possible",
    )
    p.add_argument(
        "--wait",
        choices=("hybrid", "sleep", "spin"),
        default=None,
        help="how the real-time loop waits for each deadline: hybrid (default) sleeps, then "
        "spins the last 0.5 ms (about half a core); sleep only sleeps (no spin, later by "
        "~0.1 ms median, milliseconds at p99.9: a shared machine or CI); spin never sleeps (a "
        "whole core: for a loop with a processor to itself, no late wake-ups); default: "
        "$HILBRIDGE_WAIT, else hybrid",
    )
    p.add_argument("--seed", type=seed, default=0, help="seed of every random stream (default 0)")
    p.add_argument(
        "--rt-priority",
        type=int_range(0, 99, " (0: off)"),
        default=0,
        metavar="N",
        help="run the loop under SCHED_FIFO at priority N (1-99; needs root or "
        "CAP_SYS_NICE; default 0: the normal scheduler)",
    )
    p.add_argument(
        "--timing-spec",
        default=None,
        metavar="SPEC",
        help="a timing spec (profiles/timing/*.toml, shipped name or path): the run's log is "
        "checked against it when the run ends, and the exit code is 1 on a FAIL",
    )
    p.add_argument(
        "--mission",
        default=None,
        metavar="M",
        help="drive the thrusters from a mission profile (shipped name or path, e.g. one "
        "written by hilbridge plan) instead of the thruster controller's setpoints; the run "
        "ends with the mission unless --duration says otherwise",
    )
    p.add_argument(
        "--set",
        dest="mission_set",
        default=None,
        help="thrust set of a stepped --mission, e.g. set1 or set2",
    )
    p.add_argument(
        "--scenario",
        default=None,
        metavar="FILE",
        help="a fault scenario (profiles/scenarios/*.toml, shipped name or path): faults with "
        "start times and durations, each logged to /events when it starts and ends",
    )
    p.add_argument(
        "--foxglove",
        nargs="?",
        const=_LIVE_DEFAULT,
        default=None,
        type=_foxglove_address,
        metavar="[HOST:]PORT",
        help="serve every channel of the run live over the Foxglove WebSocket protocol "
        f"(--foxglove alone: {_LIVE_DEFAULT}; the host defaults to 127.0.0.1, loopback only; "
        "port 0: any free port). Foxglove: Open connection → Foxglove WebSocket",
    )
    p.set_defaults(func=_run_run)


_LIVE_DEFAULT = "127.0.0.1:8765"


def _foxglove_address(spec: str) -> str:
    from hilbridge.log.live import format_address, parse_address

    try:
        return format_address(*parse_address(spec))
    except ValueError as exc:
        raise argparse.ArgumentTypeError(str(exc)) from None


def _run_run(args: argparse.Namespace) -> int:
    from hilbridge.runner import RunOptions, run

    refuse_overwrite(args.out, args.force)
    scenario = None
    if args.scenario:  # a bad scenario is refused before the run
        from hilbridge.scenarios.profile import load_scenario

        scenario = load_scenario(args.scenario)
    spec = None
    if args.timing_spec:  # a bad spec fails now, not after the run
        from hilbridge.timing import load_timing_spec

        spec = load_timing_spec(args.timing_spec)
    run(
        RunOptions(
            vehicle=args.vehicle,
            bridge=args.bridge,
            environment=args.environment,
            out=args.out,
            duration_s=args.duration,
            endpoints=args.endpoints,
            clock=args.clock,
            wait=args.wait,
            seed=args.seed,
            run_dir=args.run_dir,
            rt_priority=args.rt_priority,
            timing_spec=spec,
            scenario=scenario,
            mission=args.mission,
            mission_set=args.mission_set,
            foxglove=args.foxglove,
            pty_group=args.pty_group,
            mavlink_key=args.mavlink_key,
            on_recorder_death=args.on_recorder_death,
            camera=args.camera,
        )
    )

    if spec is not None:
        from hilbridge.timing import evaluate, format_report

        report = evaluate(args.out, spec)

        print(format_report(report))
        return 0 if report.passed else 1
    return 0


def _add_replay(sub: argparse._SubParsersAction[argparse.ArgumentParser]) -> None:
    p = sub.add_parser(
        "replay",
        help="play a recorded run back onto virtual devices, or re-simulate it",
        description="playback: re-emit a `hilbridge run` log's device output (serial bytes, CAN "
        "frames, MAVLink packets) on the same kinds of virtual devices with the recorded timing, "
        "scaled by --speed; what the onboard side sends is logged to --out. resim: fly the "
        "log's thruster commands on the model (as fast as possible) and write a new run, for "
        "`hilbridge compare LOG NEW`.",
    )
    p.add_argument("log", help="the recorded MCAP")
    p.add_argument("--mode", choices=("playback", "resim"), required=True)
    p.add_argument("--speed", type=positive, default=1.0, help="playback: times real time")
    p.add_argument(
        "--clock",
        choices=("realtime", "fast"),
        default="realtime",
        help="playback: fast = as fast as possible (throughput tests; pacing and "
        "timing then hold in model time only)",
    )
    p.add_argument(
        "--devices",
        nargs="+",
        default=None,
        metavar="NAME",
        help="playback: only these devices (default: all in the log)",
    )
    p.add_argument(
        "--run-dir",
        default=None,
        help="playback: folder for the pty links (the same rules and default as `run`)",
    )
    p.add_argument(
        "--start-delay",
        type=non_negative,
        default=None,
        metavar="S",
        help="playback: start S seconds after the devices are up, instead of when a client "
        "has opened every pty device (the default: none of the log is missed)",
    )
    p.add_argument(
        "--endpoints",
        default=None,
        metavar="FILE",
        help="playback: where to write the endpoints JSON",
    )
    p.add_argument("--vehicle", default=None, help="resim: vehicle profile (default: the log's)")
    p.add_argument("--environment", default=None, help="resim: environment (default: the log's)")
    p.add_argument("--seed", type=seed, default=None, help="resim: seed (default: the log's)")
    p.add_argument("--out", default=None, help="the new MCAP (default replay.mcap / resim.mcap)")
    add_force(p, "--out")
    p.add_argument("--quiet", action="store_true", help="no progress output")
    p.set_defaults(func=_run_replay)


def _run_replay(args: argparse.Namespace) -> int:
    from pathlib import Path

    from hilbridge.cli_progress import progress_of

    if args.mode == "resim":
        from hilbridge.replay.resim import resimulate

        out = args.out or "resim.mcap"
        refuse_overwrite(out, args.force)
        bar = progress_of(args)
        bar.simulated(0.0, 0.0, 0.0)
        with _kept_only_if_flown(out):
            r = resimulate(
                args.log,
                out,
                vehicle=args.vehicle,
                environment=args.environment,
                seed=args.seed,
                progress=bar.simulated,
            )
        bar.close()
        print(
            f"re-simulated {args.log}: {r.steps} steps, {r.duration_s:.3f} s in "
            f"{r.wall_s:.2f} s; wrote {Path(out).resolve()}"
        )
        return 0
    from hilbridge.log.sink import RecorderLink
    from hilbridge.replay.playback import link_names, playback, replay_metadata
    from hilbridge.runner import endpoint_rows, format_table
    from hilbridge.runtime.clock import FastClock
    from hilbridge.runtime.run_dir import RunDir, default_run_dir
    from hilbridge.runtime.signals import stop_signals

    out = args.out or "replay.mcap"
    refuse_overwrite(out, args.force)
    run_dir = Path(args.run_dir) if args.run_dir else default_run_dir()

    bar = progress_of(args)

    def ready(ep: dict[str, object]) -> None:
        bar.close()  # the reading's bar, off the line the table starts on
        print(format_table(endpoint_rows(ep)), f"\nendpoints: {endpoints}", flush=True)

    def waiting(names: list[str]) -> None:
        bar.close()
        print(f"waiting for a client on {', '.join(names)} (or give --start-delay S)", flush=True)

    with RunDir.claim(run_dir, link_names(args.log, args.devices)) as claimed:
        if claimed.note:
            print(f"hilbridge replay: {claimed.note}", file=sys.stderr, flush=True)
        endpoints = Path(args.endpoints) if args.endpoints else claimed.path / "endpoints.json"
        with (
            stop_signals() as stop,
            RecorderLink(out, metadata=replay_metadata(args.log, args.speed)) as recorder,
        ):
            from hilbridge.log.inputs import carry_profiles

            carry_profiles(recorder, args.log)  # the profiles the recorded run ran with
            sent = playback(
                args.log,
                recorder,
                speed=args.speed,
                run_dir=claimed.path,
                devices=args.devices,
                endpoints_path=endpoints,
                clock=FastClock() if args.clock == "fast" else None,
                on_ready=ready,
                should_stop=lambda: bool(stop),
                start_delay_s=args.start_delay,
                on_waiting=waiting,
                progress=lambda done: bar.fraction(done, "playing"),
            )
    bar.close()
    why = "stopped by a signal" if stop else "end of log"
    print(f"played back {sent} recorded outputs ({why}); wrote {Path(out).resolve()}")
    return 0


def _add_inspect(sub: argparse._SubParsersAction[argparse.ArgumentParser]) -> None:
    p = sub.add_parser(
        "inspect",
        help="topics, counts, rates and time span of an MCAP log",
        description="Summarise an MCAP log: topics, message counts, rates, time "
        "span and schema names. A log cut short by a kill is read as far as it goes.",
    )
    p.add_argument("log", help="MCAP file")
    p.add_argument(
        "--repair",
        action="store_true",
        help="rewrite a log cut short (no summary: a killed recorder) as a complete MCAP file "
        "that every reader opens, keeping every complete chunk",
    )
    p.set_defaults(func=_run_inspect)


def _run_inspect(args: argparse.Namespace) -> int:
    from hilbridge.log.inspect import format_summary
    from hilbridge.log.reader import open_log

    if args.repair:
        from hilbridge.log.repair import repair_log

        print(
            repair_log(
                args.log, note="hilbridge inspect --repair: the file had no summary"
            ).describe()
        )
    print(format_summary(open_log(args.log).summary()))
    return 0


if __name__ == "__main__":
    sys.exit(main())
