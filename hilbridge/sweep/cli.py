"""The ``sweep`` subcommand: ``hilbridge sweep SPEC [--scheduler ADDRESS] [--workers N] [--out
DIR]`` (``hilbridge.cli`` calls :func:`add_sweep`)."""

from __future__ import annotations

import argparse
import signal
import sys
from pathlib import Path
from typing import Any

from hilbridge.cli_errors import UsageError, add_force, positive, refuse_overwrite_in


def _dashboard(spec: str) -> str:
    from hilbridge.log.live import format_address, parse_address

    try:
        return format_address(*parse_address(spec))
    except ValueError as exc:
        raise argparse.ArgumentTypeError(str(exc)) from None


def _workers(text: str) -> int:
    try:
        n = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"not an integer: {text!r}") from None
    if n < 0:
        raise argparse.ArgumentTypeError(f"must be >= 0, got {n}")
    return n


def add_sweep(sub: argparse._SubParsersAction[argparse.ArgumentParser]) -> None:
    p = sub.add_parser(
        "sweep",
        help="run a batch study (many simulations) on Dask and tabulate the results",
        description="Run every run of a sweep spec (profiles/sweeps/*.toml: base profiles, the "
        "parameters varied by dotted key as a grid or seeded random draws, what each run "
        "yields) on Dask's distributed scheduler, on the fast clock, and write one row per run "
        "to DIR/results.parquet, a summary (mean, std, percentiles per metric, a sensitivity "
        "ranking of the parameters) to the terminal and to CSV. Keys: docs/sweeps.md.",
    )
    p.add_argument("spec", help="sweep spec: shipped name (identification_noise) or path")
    p.add_argument(
        "--scheduler",
        default=None,
        metavar="ADDRESS",
        help="an existing Dask scheduler (tcp://host:8786, started with `dask scheduler`); "
        "default: a local cluster on 127.0.0.1",
    )
    p.add_argument(
        "--workers",
        type=_workers,
        default=None,
        metavar="N",
        help="worker processes of the local cluster (default: one per core; 0: run serially "
        "in this process, without Dask)",
    )
    p.add_argument(
        "--out", default=None, metavar="DIR", help="results folder (default sweep_<name>)"
    )
    p.add_argument(
        "--resume",
        action="store_true",
        help="keep the finished runs of DIR/results.parquet that have the same parameters and "
        "code version, and run the rest",
    )
    p.add_argument("--keep-logs", action="store_true", help="write each run's MCAP to DIR/logs/")
    p.add_argument("--plot", default=None, metavar="DIR", help="write plots (PNG) into DIR")
    add_force(p, "an earlier sweep's results in DIR (without --resume) and plots", plural=True)
    p.add_argument(
        "--connect-timeout",
        type=positive,
        default=30.0,
        metavar="S",
        help="how long to wait for the scheduler and its first worker (default 30 s)",
    )
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    p.add_argument(
        "--dashboard",
        nargs="?",
        const="127.0.0.1:8787",
        default=None,
        type=_dashboard,
        metavar="[HOST:]PORT",
        help="serve the local cluster's Dask dashboard (needs bokeh; alone: 127.0.0.1:8787; "
        "the host defaults to 127.0.0.1). Default: off",
    )
    p.set_defaults(func=run_sweep_cli)


def run_sweep_cli(args: argparse.Namespace) -> int:
    from hilbridge.cli_progress import progress_of
    from hilbridge.sweep.engine import SweepOptions, run_sweep
    from hilbridge.sweep.plots import PLOT_PATTERNS
    from hilbridge.sweep.results import RESULTS, read_results
    from hilbridge.sweep.spec import describe, load_spec
    from hilbridge.sweep.summary import format_summary, summarise, write_csv

    spec = load_spec(args.spec)  # every problem of the spec, before anything starts
    out = Path(args.out or f"sweep_{spec.name}")
    # an earlier sweep's results are kept (--resume builds on them), and so are its plots
    if not args.resume and not args.force and (out / RESULTS).is_file():
        raise UsageError(
            f"{out / RESULTS}: exists; give another --out, --resume to run only the runs it "
            "lacks, or --force to overwrite it"
        )
    refuse_overwrite_in(args.plot, PLOT_PATTERNS, args.force, "--plot")
    print(describe(spec), flush=True)
    bar = progress_of(args)

    def progress(done: int, runs: int, failed: int) -> None:
        bar.counted(done, runs, "runs", postfix=f"{failed} failed" if failed else "")

    opts = SweepOptions(
        out_dir=str(out),
        scheduler=args.scheduler,
        workers=args.workers,
        resume=args.resume,
        keep_logs=args.keep_logs,
        progress=progress,
        dashboard=args.dashboard,
        connect_timeout_s=args.connect_timeout,
    )

    def stop(signum: int, frame: Any) -> None:
        raise KeyboardInterrupt

    # Ctrl-C and SIGTERM both end the sweep cleanly, SIGINT too when this process was started
    # with it ignored (a job a non-interactive shell put in the background: Python then
    # installs no KeyboardInterrupt of its own), as `hilbridge run` takes both
    previous = {s: signal.signal(s, stop) for s in (signal.SIGINT, signal.SIGTERM)}
    try:
        outcome = run_sweep(spec, opts)
    finally:
        bar.close()  # off the line the summary starts on
        for s, handler in previous.items():
            signal.signal(s, handler)
    reused = f", {outcome.reused} kept from the previous results" if outcome.reused else ""
    print(
        f"ran {outcome.ran} runs ({outcome.failed} failed{reused}) on {outcome.where} in "
        f"{outcome.wall_s:.1f} s; wrote {outcome.path}"
    )
    table = read_results(outcome.path)
    summary = summarise(spec, table)
    print(format_summary(summary))
    written = write_csv(summary, out)
    if args.plot:
        from hilbridge.sweep.plots import plot_results

        written += plot_results(spec, table, summary, args.plot)
    print("wrote " + ", ".join(str(p) for p in written))
    if outcome.interrupted:
        print(
            f"hilbridge sweep: interrupted: {table.num_rows} of {spec.runs} runs in "
            f"{outcome.path} (--resume runs the rest)",
            file=sys.stderr,
        )
        return 130
    return 0
