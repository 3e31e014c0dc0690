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
    view_rows,
    metric: str,
    title: str,
    machine: str = "",
    noise_floor: float | None = None,
    runs=None,
    by_method=None,
    width: float | None = None,
    axis=None,
    flat: float | None = None,
    y_span: tuple[float, float] | None = None,
) -> chart.Figure:
    """Time (or a counted cost, ``axis``) against error on log-log axes: every scored run as a faint dot, each setting (seeds
    averaged) as its method's marker with its 95% time interval as a horizontal error bar, and each
    method's Pareto front over its settings as a line; the reference's noise floor as a dotted line
    (RMSE only); the legend outside the axes (right of them, below them in a figure narrower than
    NARROW_PX).

    ``runs``: for a comparison, a list of (label, rows): run A solid with filled markers, later
    runs dashed with hollow ones; else the view's rows alone. ``by_method``: the view's settings
    per method where the caller has them already (the first run's). ``title``: drawn above the
    axes ("" for none, as a paper's figure); ``machine`` is the caption's, never the title's
    (docs/reports.md, "Figures"). ``width``: in pixels (default 8.6 in at DPI). ``axis``: a counted
    cost (aobench/report/budgets.py CostAxis: fetches per pixel, static instructions) on x in place of
    the time, each row at its count and each setting at the seeds' mean, no interval (a count has none),
    the legend without the timing. ``flat``: the view's flat-image baseline (rmse_flat, the RMSE of the
    reference's mean image), a dashed line (RMSE only: the baseline of the equal-cost tables). ``y_span``:
    errors the y axis covers besides the figure's own (a time figure and a count figure set side by side
    share one error scale, though the count figure leaves out the rows without a count)."""
    from aobench.report import budgets as bu

    del machine  # the caller's caption names the machine and its load
    counted = axis is not None and axis.counted
    runs = runs or [("", view_rows)]
    width = width or 8.6 * DPI
    height = max(3.0 * DPI, min(4.4 * DPI, width * 0.62))
    title_lines = textwrap.wrap(title, int(width / 8)) if title else []
    top = 12 + LINE_PX * len(title_lines)
    ax = chart.Axes(0, 0, 0, 0)
    ax.set_xscale(True)
    ax.set_yscale(True)
    if y_span is not None:
        ax.y_include = tuple(v for v in y_span if math.isfinite(v) and v > 0)
    methods = [m for _, rows in runs for m in rows["method"]]
    colours, markers = method_colours(methods), method_markers(methods)
    for r, (run_label, rows) in enumerate(runs):
        scored = ok_rows(rows, metric)
        for method, m in scored.groupby("method", sort=False):
            known = by_method.get(method) if by_method is not None and r == 0 else None
            found = known if known is not None else settings(m, metric)
            if counted:
                found = bu.axis_settings({method: found}, axis).get(method, [])
            points = [s for s in found if s.time_ms > 0 and s.error > 0]
            if not points:
                continue
            colour, marker = colours[method], markers[method]
            xcol = axis.column if counted else TIME_COLUMN
            if xcol in m:  # every run, faint (on a counted axis, those with a count)
                xs, ys = m[xcol].to_numpy(float), m[metric].to_numpy(float)
                if counted:
                    keep = np.isfinite(xs) & (xs > 0)
                    xs, ys = xs[keep], ys[keep]
                ax.scatter(xs, ys, colour, marker, 2.0, alpha=0.35, edge=0)
            x = np.array([s.time_ms for s in points])
            y = np.array([s.error for s in points])
            if not counted:
                low, high = np.minimum([s.time_low for s in points], x), np.maximum([s.time_high for s in points], x)
                ax.xerrorbar(x, y, low, high, colour)
            front = settings_front(points)
            ax.line([s.time_ms for s in front], [s.error for s in front], colour, dash=None if r == 0 else "5 3")
            prefix = f"{run_label}: " if run_label else ""
            # In a narrow figure the renderer and clock go on the label's second line.
            if counted:  # a count does not depend on the renderer or the clock
                label = f"{prefix}{method}"
            else:
                wide = width >= NARROW_PX
                label = f"{prefix}{method} ({timing_label(m)})" if wide else f"{prefix}{method}\n  {timing_label(m)}"
            ax.scatter(x, y, colour, marker, 4.0, face=colour if r == 0 else "white", label=label)
    if noise_floor is not None and math.isfinite(noise_floor) and noise_floor > 0 and metric == "rmse":
        ax.hline(noise_floor, "#4d4d4d", dash="1.5 3", label="reference noise floor (RMS stderr)")
    if flat is not None and math.isfinite(flat) and flat > 0 and metric == "rmse":
        ax.hline(flat, "#8c8c8c", dash="6 4", label="flat image (the reference's mean)")
    # the axis labels in full down to LABEL_PX (a half of the page's column, time beside a count), the
    # legend below the axes under NARROW_PX
    if counted:
        if width >= LABEL_PX:
            ax.xlabel, ax.ylabel = axis.axis_label, f"{_metric_label(metric)} (log scale), mean over seeds"
        else:
            ax.xlabel, ax.ylabel = f"{axis.words} ({axis.unit})", f"{_metric_label(metric)}, mean over seeds"
    elif width >= LABEL_PX:
        ax.xlabel = "time per frame, median (ms, log scale); bars: 95% interval"
        ax.ylabel = f"{_metric_label(metric)} (log scale), mean over seeds"
    else:
        ax.xlabel, ax.ylabel = "median time (ms); bars: 95% interval", f"{_metric_label(metric)}, mean over seeds"
    left = max(0.8 * DPI, ax.ylabel_room()) if width >= NARROW_PX else ax.ylabel_room()
    fig = chart.Figure(width, height)
    fig.axes.append(ax)
    if title_lines:
        fig.text_lines(width / 2, 6, title_lines)
    if width >= NARROW_PX:
        legend_w = chart.legend_size(ax.legend_entries)[0] if ax.legend_entries else 0
        ax.box = (left, top, width - left - legend_w - 24, height - top - 0.55 * DPI)
        fig.legend(width - legend_w - 10, top, ax.legend_entries)
    else:
        ax.box = (left, top, width - left - 12, height - top - 0.55 * DPI)
        fig.legend_below()
    return fig


NARROW_PX = 800  # narrower figures (a paper's column) put the legend below the axes
LABEL_PX = 540  # narrower ones shorten the axis labels too


def _metric_label(metric: str) -> str:
    return metric.upper() if metric in ("rmse", "mae", "mse") else metric


SWEEP_PANEL_PX = 260  # one sweep panel's width: three sweep figures of one panel side by side in the page


def sweep_figure(sweeps: list[Sweep], metric: str, title: str, machine: str = "", width: float | None = None) -> chart.Figure:
    """One panel per swept parameter: the mean error over seeds per line, the min-max band, the runs;
    each panel's legend under it, outside the data. The error axis is logarithmic where it spans a
    decade. Panels SWEEP_PANEL_PX wide side by side, or as many as fit ``width`` a row, wrapping;
    ``title`` (the method) above ("" for none); the machine is the caption's."""
    del machine  # the caller's caption names it
    n = len(sweeps)
    left, gap, right = 0.6 * DPI, 0.55 * DPI, 0.15 * DPI
    panels = []
    for sweep in sweeps:
        ax = chart.Axes(0, 0, 0, 0)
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
        ax.auto_log(x=False, y=True)
        ax.xlabel = sweep.parameter + (f" (= {', '.join(sweep.partners)}, zipped)" if sweep.partners else "")
        ax.ylabel = _metric_label(metric)
        panels.append(ax)
    left = max([left, *(ax.ylabel_room() for ax in panels)])  # room for the widest tick labels and the label
    # Each panel's legend hangs under it from its left margin: a column is as wide as the wider of the two.
    legend_w = max((chart.legend_size(ax.legend_entries)[0] for ax in panels if ax.legend_entries), default=0)
    legend_h = max((chart.legend_size(ax.legend_entries)[1] for ax in panels if ax.legend_entries), default=0)

    def columns_width(per_row: int, panel_w: float) -> float:
        pitch = max(panel_w + gap, legend_w + 12)
        return left + (per_row - 1) * pitch + max(panel_w + right, legend_w + 6 - left)

    if width is None:
        per_row, panel_w = n, float(SWEEP_PANEL_PX)
        width = columns_width(per_row, panel_w)
    else:
        per_row = n
        while True:
            panel_w = (width - left - right - gap * (per_row - 1)) / per_row
            if per_row == 1 or (panel_w >= SWEEP_PANEL_PX * 0.8 and columns_width(per_row, panel_w) <= width):
                break
            per_row -= 1
    pitch = max(panel_w + gap, legend_w + 12)
    title_lines = textwrap.wrap(title, int(width / 8)) if title else []
    top = (12 + LINE_PX * len(title_lines)) if title_lines else 10
    panel_h = min(2.2 * DPI, panel_w * 0.8)
    below = 2 * FONT_PX + 24
    row_h = panel_h + below + legend_h + 12
    fig = chart.Figure(width, top + math.ceil(n / per_row) * row_h)
    if title_lines:
        fig.text_lines(width / 2, 6, title_lines)
    for k, ax in enumerate(panels):
        x0 = left + (k % per_row) * pitch
        y0 = top + (k // per_row) * row_h
        ax.box = (x0, y0, panel_w, panel_h)
        fig.axes.append(ax)
        fig.legend(max(4.0, x0 - left + 6), y0 + panel_h + below, ax.legend_entries)
    return fig


def overview_figure(
    views: list[tuple[str, dict]], metric: str, width: float | None = None, xlabel: str = "time (ms)"
) -> chart.Figure:
    """The answer at a glance: one log-log panel per view (its title the view), each method's
    settings (seeds averaged) as its marker and its Pareto front of median time against mean error
    as a line; one legend below. ``views``: (title, settings per method) in the report's order, their
    cost on a counted axis where the caller moved them there (``xlabel`` then says which)."""
    width = width or 8.6 * DPI
    n = max(1, len(views))
    per_row = max(min(n, 2), min(n, int(width // (2.6 * DPI))))  # a paper's column still takes two
    left, gap, right, top = 0.62 * DPI, 0.5 * DPI, 0.12 * DPI, 8 + LINE_PX
    panel_w = (width - left - right - gap * (per_row - 1)) / per_row
    panel_h = min(2.1 * DPI, panel_w * 0.72)
    titles = [chart.wrap_px(title, panel_w + gap - 8) for title, _ in views]  # never over the next panel's
    top = 8 + LINE_PX * max(len(t) for t in titles)
    row_h = top + panel_h + 2 * FONT_PX + 26
    methods = [m for _, by_method in views for m in by_method]
    colours, markers = method_colours(methods), method_markers(methods)
    fig = chart.Figure(width, math.ceil(n / per_row) * row_h + 6)
    seen: dict[str, chart.LegendEntry] = {}
    for k, (_title, by_method) in enumerate(views):
        x0 = left + (k % per_row) * (panel_w + gap)
        y0 = (k // per_row) * row_h + top
        ax = fig.add_axes(x0, y0, panel_w, panel_h)
        ax.set_xscale(True)
        ax.set_yscale(True)
        for method, found in by_method.items():
            points = [s for s in found if s.time_ms > 0 and s.error > 0]
            if not points:
                continue
            colour, marker = colours[method], markers[method]
            front = settings_front(points)
            ax.scatter([s.time_ms for s in points], [s.error for s in points], colour, marker, 2.6, alpha=0.45, edge=0)
            ax.line([s.time_ms for s in front], [s.error for s in front], colour, marker=marker, radius=3.2)
            seen.setdefault(method, chart.LegendEntry(method, colour, marker, None, ""))
        fig.text_lines(x0 + panel_w / 2, y0 - 6 - LINE_PX * len(titles[k]), titles[k])
        ax.xlabel = xlabel if k // per_row == math.ceil(n / per_row) - 1 else ""
        ax.ylabel = _metric_label(metric) if k % per_row == 0 else ""
    if seen:
        fig.axes[0].legend_entries = list(seen.values())
        fig.legend_below()
    return fig
