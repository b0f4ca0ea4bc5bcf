"""The ``identify`` and ``compare`` subcommands: argparse registration and handlers.

``hilbridge.cli`` calls :func:`add_identify` and :func:`add_compare` on its subparsers; each
handler prints its result and returns an exit code. ``python -m hilbridge.analysis.cli`` runs
the two on their own.
"""

from __future__ import annotations

import argparse
import json
import sys
from collections.abc import Sequence
from pathlib import Path
from typing import TYPE_CHECKING

from hilbridge.analysis.filters import DEFAULT_SETTLE_S
from hilbridge.analysis.series import SOURCES
from hilbridge.cli_errors import add_force, non_negative, refuse_overwrite, refuse_overwrite_in
from hilbridge.cli_progress import progress_of
from hilbridge.errors import AnalysisError

if TYPE_CHECKING:
    pass


def _common(p: argparse.ArgumentParser) -> None:
    p.add_argument(
        "--source",
        choices=SOURCES,
        default=None,
        help="acceleration to use: truth (/truth/state), sensor (/sensors/adxl202, the ADXL202 "
        "model) or onboard (/onboard/accel, the onboard decoder's filtered value); default: "
        "the one the log has (truth, else onboard, else sensor), said in the output",
    )
    p.add_argument(
        "--settle",
        type=non_negative,
        default=DEFAULT_SETTLE_S,
        metavar="S",
        help="a zero thrust command held S seconds ends at rest: the integrated velocity's drift "
        f"is removed there (default {DEFAULT_SETTLE_S}; 0 = no drift correction)",
    )
    p.add_argument("--quiet", action="store_true", help="no progress output")


def _pick_source(logs: Sequence[str], given: str | None) -> str:
    """``--source`` if given, else the one the logs have (all the same one), said on stdout."""
    if given is not None:
        return given
    from hilbridge.analysis.series import SOURCE_TOPICS, log_source

    found = {log: log_source(log) for log in logs}
    if len(set(found.values())) > 1:
        each = ", ".join(f"{log}: {src}" for log, src in found.items())
        raise AnalysisError(f"the logs have different sources ({each}); give --source")
    source = found[logs[0]]
    print(f"source: {source} ({SOURCE_TOPICS[source]}, what the log has; --source to choose)")
    return source


def add_identify(sub: argparse._SubParsersAction[argparse.ArgumentParser]) -> None:
    p = sub.add_parser(
        "identify",
        help="identify the surge drag k_L, k_Q (paper eq. 6, Table V), or with --model full "
        "every term of the six-DOF model",
        description="--model surge (default): ordinary least squares of the paper's eq. (6) on "
        "each log (one log = one experiment set): acceleration from --source, velocity by "
        "direct integration, thrust from the commands through the thrusters' lag; a table like "
        "Table V. --model full: added mass, linear and quadratic damping per DOF, the restoring "
        "terms and the thruster time constant from all the logs together, by equation error "
        "and output error, with 95 %% confidence intervals; a table per DOF; what the trials "
        "cannot determine is reported as not identifiable.",
    )
    p.add_argument("logs", nargs="+", metavar="LOG", help="MCAP logs, one per experiment set")
    _common(p)
    p.add_argument(
        "--vehicle",
        default=None,
        help="vehicle profile for M and the thruster lag (default: the log's, else "
        "adelaide_auv); with --model full the prior: mass, inertia, thrusters and sensor "
        "mountings are taken from it as known",
    )
    p.add_argument("--json", default=None, metavar="FILE", help="also write the result as JSON")
    p.add_argument(
        "--model",
        choices=("surge", "full"),
        default="surge",
        help="surge: the paper's k_L, k_Q (default); full: every term of the six-DOF model",
    )
    p.add_argument(
        "--estimator",
        choices=("auto", "equation-error", "output-error", "both"),
        default="auto",
        help="--model full: equation error (least squares on ν, ν̇, τ), output error "
        "(simulate and fit the sensors' outputs, scipy least_squares), or both; auto: "
        "equation error from the truth, output error from sensors",
    )
    p.add_argument(
        "--form",
        choices=("joint", "per-dof"),
        default="joint",
        help="--model full, equation error: all DOFs jointly with the coupling terms of C(ν) "
        "(default), or each DOF alone as eq. (6)",
    )
    p.add_argument(
        "--environment",
        default=None,
        help="--model full: the water (and the magnetic field the compass saw) of the trials "
        "(default: the log's, else dsto_tank_water)",
    )
    p.add_argument(
        "--write-profile",
        default=None,
        metavar="FILE",
        help="--model full: write the prior vehicle profile with the identified values (each "
        "marked [identified] with its logs), for `hilbridge sim --vehicle FILE` and `run`",
    )
    add_force(p, "the --json and --write-profile files", plural=True)
    p.set_defaults(func=run_identify)


def _writable(path: str | None, what: str) -> None:
    """Refuse an output that cannot be written before the work that fills it (an output-error
    fit takes minutes)."""
    if path is None:
        return
    parent = Path(path).resolve().parent
    if not parent.is_dir():
        raise AnalysisError(f"{path}: cannot write the {what}: no folder {parent}")
    if Path(path).is_dir():
        raise AnalysisError(f"{path}: cannot write the {what}: it is a folder")


def run_identify_full(args: argparse.Namespace) -> int:
    from hilbridge.identification.identify import identify_full
    from hilbridge.identification.result import format_table, to_json, write_profile

    _writable(args.json, "JSON")
    _writable(args.write_profile, "profile")
    bar = progress_of(args)

    def fitting(simulations: int, evaluations: int) -> None:
        bar.counted(simulations, None, "output-error fit", "simulations",
                    f"{evaluations} least-squares evaluations")  # fmt: skip

    ident = identify_full(
        args.logs,
        _pick_source(args.logs, args.source),
        args.vehicle,
        args.environment,
        args.estimator,
        args.form,
        progress=fitting,
    )
    bar.close()  # off the line the tables start on
    names = list(ident.estimates) if args.estimator == "both" else [ident.chosen]
    for i, name in enumerate(names):
        if i:
            print()
        print(format_table(ident, name))
    if args.json:
        try:
            Path(args.json).write_text(json.dumps(to_json(ident), indent=2) + "\n")
        except OSError as exc:
            raise AnalysisError(f"{args.json}: cannot write JSON: {exc}") from exc
        print(f"wrote {Path(args.json).resolve()}")
    if args.write_profile:
        path = write_profile(ident, args.write_profile)
        print(f"wrote {path.resolve()} ({ident.best.estimator})")
    return 0


def run_identify(args: argparse.Namespace) -> int:
    refuse_overwrite(args.json, args.force, "--json")  # before the fit, which takes minutes
    if args.model == "full":
        refuse_overwrite(args.write_profile, args.force, "--write-profile")
        return run_identify_full(args)
    from hilbridge.analysis.identify import format_table, identify_logs

    settle = args.settle if args.settle > 0 else None
    source = _pick_source(args.logs, args.source)
    result = identify_logs(args.logs, source, args.vehicle, settle)
    print(f"surge drag identified from {source} acceleration (paper eqs 6-7)")
    print(format_table(result))
    if args.json:
        try:
            Path(args.json).write_text(json.dumps(result.to_json(), indent=2) + "\n")
        except OSError as exc:
            raise AnalysisError(f"{args.json}: cannot write JSON: {exc}") from exc
        print(f"wrote {Path(args.json).resolve()}")
    return 0


def add_compare(sub: argparse._SubParsersAction[argparse.ArgumentParser]) -> None:
    p = sub.add_parser(
        "compare",
        help="compare two runs: acceleration, velocity, displacement, force (Figs 12-15)",
        description="Compare run B (e.g. the trial) with run A (e.g. the simulation) on A's "
        "time base: acceleration error and MSE, velocity and displacement by direct "
        "integration, force mean error and standard deviation (Fig. 14).",
    )
    p.add_argument("log_a", metavar="A", help="MCAP log A (the simulation)")
    p.add_argument("log_b", metavar="B", help="MCAP log B (the trial)")
    _common(p)
    p.add_argument(
        "--source-b",
        default=None,
        choices=SOURCES,
        help="acceleration of B, when it differs from A's (e.g. a simulation's "
        "truth against a trial's onboard data)",
    )
    p.add_argument("--vehicle-a", default=None, help="vehicle profile of A (default: A's)")

    p.add_argument("--vehicle-b", default=None, help="vehicle profile of B (default: B's)")
    p.add_argument(
        "--plot", default=None, metavar="DIR", help="write Fig. 12, 13, 15-style PNGs to DIR"
    )
    p.add_argument(
        "--json", default=None, metavar="FILE", help="also write the per-DOF comparison as JSON"
    )
    add_force(p, "the --json file and the --plot figures", plural=True)
    p.set_defaults(func=run_compare)


def _compare_sources(args: argparse.Namespace) -> tuple[str, str]:
    """A's and B's sources: --source (A, and B unless --source-b), else each log's own."""
    if args.source is not None and args.source_b is not None:
        return args.source, args.source_b
    from hilbridge.analysis.series import log_source

    a = args.source or log_source(args.log_a)
    b = args.source_b or args.source or log_source(args.log_b)
    if args.source is None:
        print(f"source: A {a}, B {b} (what each log has; --source, --source-b to choose)")
    return a, b


def run_compare(args: argparse.Namespace) -> int:
    from hilbridge.analysis.compare import compare_logs, format_report
    from hilbridge.analysis.identify import resolve_vehicle
    from hilbridge.analysis.plots import FIG12, FIG13, FIG15
    from hilbridge.identification.validate import compare_dofs, format_dofs

    refuse_overwrite(args.json, args.force, "--json")  # before the logs are read
    refuse_overwrite_in(args.plot, (FIG12, FIG13, FIG15), args.force, "--plot")
    bar = progress_of(args)
    settle = args.settle if args.settle > 0 else None
    source_a, source_b = _compare_sources(args)
    result = None
    try:
        result = compare_logs(
            args.log_a,
            args.log_b,
            source_a,
            args.vehicle_a,
            args.vehicle_b,
            settle,
            source_b=source_b,
        )
        bar.close()  # the bar, off the line the report starts on
        print(format_report(result))
    except AnalysisError as exc:  # e.g. an onboard log of the excitation runner: no surge set
        bar.close()
        print(f"surge acceleration comparison (Figs 12-15): not available: {exc}")

    dofs = compare_dofs(
        args.log_a,
        args.log_b,
        resolve_vehicle(args.log_a, args.vehicle_a),
        resolve_vehicle(args.log_b, args.vehicle_b),
        source_a,
        source_b,
    )
    bar.close()
    print()
    print(format_dofs(dofs))
    if args.json:
        try:
            Path(args.json).write_text(json.dumps(dofs.to_json(), indent=2) + "\n")
        except OSError as exc:
            raise AnalysisError(f"{args.json}: cannot write JSON: {exc}") from exc
        print(f"wrote {Path(args.json).resolve()}")
    if args.plot and result is not None:
        from hilbridge.analysis.plots import plot_comparison

        for path in plot_comparison(result, args.plot):
            print(f"wrote {path.resolve()}")
    return 0


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="python -m hilbridge.analysis.cli")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", required=True)
    add_identify(sub)
    add_compare(sub)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    from hilbridge.cli_errors import run_command

    args = build_parser().parse_args(argv)
    return run_command(args.func, args)


if __name__ == "__main__":
    sys.exit(main())
