"""``--plot DIR``: each metric against each varied parameter (scatter), each metric's histogram,
and each target's curve with the target value drawn (matplotlib, the ``plot`` extra)."""

from __future__ import annotations

import math
import os
from pathlib import Path
from typing import Any

import numpy as np
import pyarrow as pa

from hilbridge.analysis.plots import _pyplot
from hilbridge.sweep.spec import SweepSpec
from hilbridge.sweep.summary import Summary, _column, _ok, _varied

#: the names of the files plot_results writes (they depend on the results: globs), for the
#: overwrite check before the sweep runs
PLOT_PATTERNS = ("hist_*.png", "scatter_*__*.png", "targets_*__*.png")


def _log_axis(spec: SweepSpec, key: str, x: np.ndarray) -> bool:
    if any(r.key == key and r.distribution == "log_uniform" for r in spec.random):
        return True
    pos = x[np.isfinite(x) & (x > 0)]
    return len(pos) == len(x) and len(pos) > 2 and pos.max() / pos.min() >= 20


def _name(text: str) -> str:
    return "".join(c if c.isalnum() or c in "-_" else "_" for c in text).strip("_")


def plot_results(
    spec: SweepSpec, table: pa.Table, summary: Summary, out_dir: str | os.PathLike[str]
) -> list[Path]:
    plt = _pyplot()
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    ok = _ok(table)
    paths: list[Path] = []
    metrics = [s.metric for s in summary.stats]
    numeric = [
        k
        for k in _varied(spec, ok)
        if all(
            isinstance(v, int | float) and not isinstance(v, bool) for v in ok.column(k).to_pylist()
        )
    ]
    for m in metrics:
        y = _column(ok, m)
        finite = y[np.isfinite(y)]
        if not len(finite) or np.ptp(finite) == 0:  # nothing to show of a constant
            continue
        fig, ax = plt.subplots(figsize=(5, 3.5))
        ax.hist(finite, bins=max(5, min(40, int(math.sqrt(len(finite))) + 1)))
        ax.set_xlabel(m)
        ax.set_ylabel("runs")
        ax.set_title(f"{spec.name}: {m}", fontsize=9)
        paths.append(_save(fig, out / f"hist_{_name(m)}.png", plt))
        for k in numeric:
            x = np.array(ok.column(k).to_pylist(), float)
            fig, ax = plt.subplots(figsize=(5, 3.5))
            ax.scatter(x, y, s=10, alpha=0.7)
            if _log_axis(spec, k, x):
                ax.set_xscale("log")
            ax.set_xlabel(k, fontsize=8)
            ax.set_ylabel(m)
            ax.set_title(f"{spec.name}: {m} vs {_short(k)}", fontsize=9)
            paths.append(_save(fig, out / f"scatter_{_name(m)}__{_name(k)}.png", plt))
    # the targets, one figure per metric and parameter: each curve and its target value
    groups: dict[tuple[str, str], list[int]] = {}
    for i, t in enumerate(summary.targets):
        if t.curve:
            groups.setdefault((t.target.metric, t.target.parameter), []).append(i)
    for (metric, param), members in groups.items():
        fig, ax = plt.subplots(figsize=(6, 4))
        for n, i in enumerate(members):
            t = summary.targets[i]
            color = f"C{n}"
            cond = ", ".join(
                f"{_short(k)} = {v:g}" if isinstance(v, float) else f"{v}"
                for k, v in t.target.where.items()
            )
            ax.plot(
                [p[0] for p in t.curve],
                [p[1] for p in t.curve],
                "o-",
                color=color,
                label=cond or metric,
            )
            ax.axhline(
                t.target.value,
                color=color,
                ls="--",
                lw=1,
                label=t.target.label or f"{metric} = {t.target.value:g}",
            )
            if t.value is not None:
                ax.axvline(t.value, color=color, ls=":", lw=1)
                ax.annotate(
                    f"{t.value:.4g}",
                    (t.value, t.target.value),
                    color=color,
                    textcoords="offset points",
                    xytext=(4, -12 - 12 * n),
                    fontsize=8,
                )
        if summary.targets[members[0]].target.log:
            ax.set_xscale("log")
            ax.set_yscale("log")
        ax.set_xlabel(param, fontsize=8)
        ax.set_ylabel(metric)
        ax.set_title(f"{spec.name}: {metric} against {_short(param)}", fontsize=9)
        ax.grid(True, which="both", alpha=0.3)
        ax.legend(fontsize=7)
        paths.append(_save(fig, out / f"targets_{_name(metric)}__{_name(param)}.png", plt))
    return paths


def _short(key: str) -> str:
    return key.rsplit(".", 1)[-1]


def _save(fig: Any, path: Path, plt: Any) -> Path:
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path
