"""The report's plots: time against error with each method's Pareto front, and error against each
swept parameter (one line per jitter mode or other setting, the band the spread over seeds)."""

from __future__ import annotations

import math
import textwrap

import numpy as np

from aobench.report.analysis import TIME_COLUMN, Sweep, ok_rows, pareto_front
from aobench.report.figures import new_figure, styled

# One colour per method, in the order methods appear (matplotlib's default cycle, colour-blind
# safer than its successor for up to about six lines).
PALETTE = ("#1f77b4", "#ff7f0e", "#2ca02c", "#d62728", "#9467bd", "#8c564b", "#e377c2", "#7f7f7f")
MARKERS = ("o", "s", "^", "D", "v", "P", "X", "*")


def plain_log_axis(axis, base: float = 10) -> None:
    """Ticks as plain numbers (2, 5, 10, 20 ms; 4, 8, 16 samples) instead of powers: read at a glance."""
    from matplotlib.ticker import FuncFormatter, LogLocator, NullFormatter

    subs = (1.0, 2.0, 5.0) if base == 10 else (1.0,)
    axis.set_major_locator(LogLocator(base=base, subs=subs))
    axis.set_major_formatter(FuncFormatter(lambda v, _pos: f"{v:g}"))
    axis.set_minor_formatter(NullFormatter())


def method_colours(methods) -> dict[str, str]:
    return {m: PALETTE[i % len(PALETTE)] for i, m in enumerate(dict.fromkeys(methods))}


def timing_label(rows) -> str:
    """'renderer; clock' of a method's timings (several when they differ, which the runner never does)."""
    renderers = sorted({str(r) for r in rows["renderer"].dropna()}) if "renderer" in rows else []
    clocks = sorted({str(c) for c in rows["clock"].dropna()}) if "clock" in rows else []
    return f"{' / '.join(renderers) or 'renderer unknown'}; clock {' / '.join(clocks) or 'unknown'}"


def time_error_figure(view_rows, metric: str, title: str, machine: str, noise_floor: float | None, runs=None):
    """Every scored run as a point (median time, log axis; error), each method's Pareto front as a line.

    ``runs``: for a comparison, a list of (label, rows) drawn with one marker per run; else the
    view's rows alone."""
    runs = runs or [("", view_rows)]
    with styled():
        fig = new_figure(7.0, 4.2)
        ax = fig.add_subplot()
        methods = [m for _, rows in runs for m in rows["method"]]
        colours = method_colours(methods)
        for r, (run_label, rows) in enumerate(runs):
            scored = ok_rows(rows, metric)
            for method, m in scored.groupby("method", sort=False):
                t = m[TIME_COLUMN].to_numpy(float)
                e = m[metric].to_numpy(float)
                positive = t > 0
                t, e = t[positive], e[positive]
                if not len(t):
                    continue
                colour = colours[method]
                marker = MARKERS[r % len(MARKERS)]
                prefix = f"{run_label}: " if run_label else ""
                ax.scatter(t, e, s=14, color=colour, alpha=0.45, marker=marker, linewidths=0)
                front = pareto_front(t, e)
                ax.plot(
                    t[front],
                    e[front],
                    marker=marker,
                    color=colour,
                    linestyle="-" if r == 0 else "--",
                    markersize=5,
                    label=f"{prefix}{method} ({timing_label(m)})",
                )
        if noise_floor is not None and math.isfinite(noise_floor) and metric == "rmse":
            ax.axhline(noise_floor, color="0.4", linestyle=":", linewidth=1, label="reference noise floor (RMS stderr)")
        ax.set_xscale("log")
        plain_log_axis(ax.xaxis)
        ax.set_xlabel("time per frame, median (ms, log scale)")
        ax.set_ylabel(metric.upper() if metric in ("rmse", "mae", "mse") else metric)
        ax.set_title(f"{title}\nmachine: {machine}")
        ax.grid(True, which="both", alpha=0.25)
        ax.legend(fontsize=7, loc="best")
    return fig


def sweep_figure(sweeps: list[Sweep], metric: str, title: str, machine: str):
    """One panel per swept parameter: the mean error over seeds per line, the min-max band, the runs."""
    n = len(sweeps)
    with styled():
        fig = new_figure(min(4.0 * n, 12.0) + 0.5, 3.4)
        axes = [fig.add_subplot(1, n, i + 1) for i in range(n)]
        for ax, sweep in zip(axes, sweeps, strict=True):
            for i, line in enumerate(sweep.lines):
                colour = PALETTE[i % len(PALETTE)]
                seeds = int(line.seeds.max()) if len(line.seeds) else 0
                label = line.label + (f" ({seeds} seeds)" if seeds > 1 else "")
                ax.plot(line.x, line.mean, marker=MARKERS[i % len(MARKERS)], color=colour, markersize=4, label=label)
                if seeds > 1:
                    ax.fill_between(line.x, line.low, line.high, color=colour, alpha=0.18, linewidth=0)
                ax.scatter(line.points_x, line.points_y, s=6, color=colour, alpha=0.5, linewidths=0)
            xs = np.concatenate([line.x for line in sweep.lines]) if sweep.lines else np.array([])
            if len(xs) and xs.min() > 0 and xs.max() / xs.min() >= 4:
                # Sample counts are swept in powers of two: a log axis spaces them evenly.
                ax.set_xscale("log", base=2)
                plain_log_axis(ax.xaxis, base=2)
            name = sweep.parameter + (f" (= {', '.join(sweep.partners)}, zipped)" if sweep.partners else "")
            ax.set_xlabel(name)
            ax.set_ylabel(metric.upper() if metric in ("rmse", "mae", "mse") else metric)
            ax.grid(True, which="both", alpha=0.25)
            ax.legend(fontsize=6.5, loc="best")
        text = f"{title}. Lines: mean over seeds; band: min to max over seeds. Machine: {machine}"
        fig.suptitle("\n".join(textwrap.wrap(text, int(fig.get_figwidth() * 14))), fontsize=8)
    return fig
