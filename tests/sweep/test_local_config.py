"""The LocalCluster's workers run with their housekeeping made rarer (hilbridge.sweep.engine.
_local_config: the overhead per task, benchmarks/bench_sweep.py): read back from the worker
processes themselves, with and without the dashboard, in a process of its own."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

REPO = Path(__file__).resolve().parents[2]

READ_BACK = """
import json, sys
from hilbridge.sweep.engine import SweepOptions, _cluster


def callbacks(dask_worker):
    # what the worker's event loop wakes up for, and how often (ms)
    return {k: pc.callback_time for k, pc in dask_worker.periodic_callbacks.items()}


dashboard = sys.argv[1] if len(sys.argv) > 1 else None
with _cluster(SweepOptions(workers=1, dashboard=dashboard)) as client:
    client.wait_for_workers(1, timeout=60)
    [seen] = client.run(callbacks).values()
    print(json.dumps(seen), flush=True)
"""


def worker_callbacks(*args: str) -> dict[str, float]:
    out = subprocess.run(
        [sys.executable, "-c", READ_BACK, *args],
        cwd=REPO,
        capture_output=True,
        text=True,
        timeout=120,
        check=True,
    )
    return dict(json.loads(out.stdout.splitlines()[-1]))


def test_the_workers_housekeeping_is_rarer_and_their_profiler_off() -> None:
    seen = worker_callbacks()
    assert "profile" not in seen and "profile-cycle" not in seen, seen
    assert seen["tick"] == 1000  # Dask's default: 20 ms
    assert seen["memory_monitor"] == 500  # 100 ms
    assert seen["monitor"] == 2000  # the system monitor: 500 ms
    assert seen["heartbeat"] > 0  # the rest as Dask has it


def test_with_the_dashboard_the_profiler_and_the_system_monitor_stay() -> None:
    # the settings follow the option, not bokeh: without bokeh Dask serves no dashboard but
    # the workers are configured the same (the test runs in CI, which installs no bokeh)
    seen = worker_callbacks("127.0.0.1:0")
    assert seen["profile"] == 10 and seen["monitor"] == 500, seen
    assert seen["tick"] == 1000 and seen["memory_monitor"] == 500
