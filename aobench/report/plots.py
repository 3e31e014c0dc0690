"""The report's plots: time against error with each method's Pareto front, and error against each
swept parameter (one line per jitter mode or other setting, the band the spread over seeds)."""

from __future__ import annotations

import math
import textwrap

import numpy as np

from aobench.report import chart
from aobench.report.analysis import TIME_COLUMN, Sweep, ok_rows, settings, settings_front
from aobench.report.chart import FONT_PX, LINE_PX, MARKERS

# Okabe and Ito's colour-blind-safe palette ("Color Universal Design", 2008), black last; every method
# also gets its own marker, so no plot tells methods apart by colour alone.
PALETTE = ("#0072B2", "#E69F00", "#009E73", "#D55E00", "#CC79A7", "#56B4E9", "#F0E442", "#000000")
DPI = 130  # the figures' sizes were set in inches at 130 dpi: 14-px text is 8 pt


def method_colours(methods) -> dict[str, str]:
    return {m: PALETTE[i % len(PALETTE)] for i, m in enumerate(dict.fromkeys(methods))}


def method_markers(methods) -> dict[str, str]:
    return {m: MARKERS[i % len(MARKERS)] for i, m in enumerate(dict.fromkeys(methods))}


def timing_label(rows) -> str:
    """'renderer; clock' of a method's timings (several when they differ, which the runner never does)."""
    renderers = sorted({str(r) for r in rows["renderer"].dropna()}) if "renderer" in rows else []
    clocks = sorted({str(c) for c in rows["clock"].dropna()}) if "clock" in rows else []
    return f"{' / '.join(renderers) or 'renderer unknown'}; clock {' / '.join(clocks) or 'unknown'}"


def time_error_figure(
    view_rows, metric: str, title: str, machine: str, noise_floor: float | None, runs=None, by_method=None
) -> chart.Figure:
    """Time against error on log-log axes: every scored run as a faint dot, each setting (seeds
    averaged) as its method's marker with its 95% time interval as a horizontal error bar, and each
    method's Pareto front over its settings as a line; the reference's noise floor as a dotted line
    (RMSE only); the legend outside the axes.

    ``runs``: for a comparison, a list of (label, rows): run A solid with filled markers, later
    runs dashed with hollow ones; else the view's rows alone. ``by_method``: the view's settings
    per method where the caller has them already (the first run's)."""
    runs = runs or [("", view_rows)]
    width, height = 8.6 * DPI, 4.4 * DPI
    title_lines = textwrap.wrap(f"{title}; machine: {machine}", 110)
    top = 12 + LINE_PX * len(title_lines)
    ax = chart.Axes(0, 0, 0, 0)
    ax.set_xscale(True)
    ax.set_yscale(True)
    methods = [m for _, rows in runs for m in rows["method"]]
    colours, markers = method_colours(methods), method_markers(methods)
    for r, (run_label, rows) in enumerate(runs):
        scored = ok_rows(rows, metric)
        for method, m in scored.groupby("method", sort=False):
            known = by_method.get(method) if by_method is not None and r == 0 else None
            found = known if known is not None else settings(m, metric)
            points = [s for s in found if s.time_ms > 0 and s.error > 0]
            if not points:
                continue
            colour, marker = colours[method], markers[method]
            ax.scatter(m[TIME_COLUMN].to_numpy(float), m[metric].to_numpy(float), colour, marker, 2.0, alpha=0.35, edge=0)
            x = np.array([s.time_ms for s in points])
            y = np.array([s.error for s in points])
            ax.xerrorbar(x, y, np.minimum([s.time_low for s in points], x), np.maximum([s.time_high for s in points], x), colour)
            front = settings_front(points)
            ax.line([s.time_ms for s in front], [s.error for s in front], colour, dash=None if r == 0 else "5 3")
            prefix = f"{run_label}: " if run_label else ""
            ax.scatter(x, y, colour, marker, 4.0, face=colour if r == 0 else "white",
                       label=f"{prefix}{method} ({timing_label(m)})")  # fmt: skip
    if noise_floor is not None and math.isfinite(noise_floor) and noise_floor > 0 and metric == "rmse":
        ax.hline(noise_floor, "#4d4d4d", dash="1.5 3", label="reference noise floor (RMS stderr)")
    ax.xlabel = "time per frame, median (ms, log scale); bars: 95% interval"
    ax.ylabel = f"{_metric_label(metric)} (log scale), mean over seeds"
    legend_w = chart.legend_size(ax.legend_entries)[0] if ax.legend_entries else 0
    left = 0.8 * DPI
    ax.box = (left, top, width - left - legend_w - 24, height - top - 0.55 * DPI)
    fig = chart.Figure(width, height)
    fig.axes.append(ax)
    fig.text_lines(width / 2, 6, title_lines)
    fig.legend(width - legend_w - 10, top, ax.legend_entries)
    return fig


def _metric_label(metric: str) -> str:
    return metric.upper() if metric in ("rmse", "mae", "mse") else metric


def sweep_figure(sweeps: list[Sweep], metric: str, title: str, machine: str) -> chart.Figure:
    """One panel per swept parameter: the mean error over seeds per line, the min-max band, the runs;
    each panel's legend under it, outside the data."""
    n = len(sweeps)
    width = (min(4.0 * n, 12.0) + 0.5) * DPI
    text = f"{title}. Lines: mean over seeds; band: min to max over seeds. Machine: {machine}"
    title_lines = textwrap.wrap(text, int(width / DPI * 12))
    top, left, gap, right = 12 + LINE_PX * len(title_lines), 0.7 * DPI, 0.7 * DPI, 0.15 * DPI
    panel_w, panel_h = (width - left - right - gap * (n - 1)) / n, 2.6 * DPI
    panels = []
    for k, sweep in enumerate(sweeps):
        ax = chart.Axes(left + k * (panel_w + gap), top, panel_w, panel_h)
        for i, line in enumerate(sweep.lines):
            colour = PALETTE[i % len(PALETTE)]
            seeds = int(line.seeds.max()) if len(line.seeds) else 0
            label = line.label + (f" ({seeds} seeds)" if seeds > 1 else "")
            if seeds > 1:
                ax.band(line.x, line.low, line.high, colour)
            ax.scatter(line.points_x, line.points_y, colour, "o", 1.7, alpha=0.5, edge=0)
            ax.line(line.x, line.mean, colour, marker=MARKERS[i % len(MARKERS)], label=label)
        xs = np.concatenate([line.x for line in sweep.lines]) if sweep.lines else np.array([])
        if len(xs) and xs.min() > 0 and xs.max() / xs.min() >= 4:
            ax.set_xscale(True, base=2)  # sample counts are swept in powers of two: a log axis spaces them evenly
        ax.xlabel = sweep.parameter + (f" (= {', '.join(sweep.partners)}, zipped)" if sweep.partners else "")
        ax.ylabel = _metric_label(metric)
        panels.append(ax)
    legend_h = max((chart.legend_size(ax.legend_entries)[1] for ax in panels if ax.legend_entries), default=0)
    below = 2 * FONT_PX + 24
    fig = chart.Figure(width, top + panel_h + below + legend_h + 8)
    fig.text_lines(width / 2, 6, title_lines)
    for ax in panels:
        fig.axes.append(ax)
        fig.legend(ax.box[0], top + panel_h + below, ax.legend_entries)
    return fig
