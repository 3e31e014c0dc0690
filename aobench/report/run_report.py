"""The report of one run folder: report.md, report.html, and the figures and tables beside them.

It reads only what the run stored (manifest.json, results.parquet or rows.jsonl, images/); it
renders nothing. At the top: what is missing from an incomplete run, the timing flags (a busy
machine, wide intervals), the cross-scene leaderboard, the AO definition, the reference's noise
floor and the timing conditions. Per view (scene x camera): a summary table (each method's best
setting, by mean error over seeds, its errors, time with its interval, its speed-up over the path
tracer at equal error), the speed-up of every Pareto setting, the equal-time and equal-error
tables, per-region errors, time against error on log-log axes, error against each swept
parameter, and an image grid. At the end every failure with its error text.
"""

from __future__ import annotations

import json
import math
import textwrap
from pathlib import Path

import numpy as np

from aobench.definition import FALLOFF_MEANINGS, WEIGHTING_MEANINGS
from aobench.errors import UserError
from aobench.report import analysis as an
from aobench.report import budgets as bu
from aobench.report import document as doc
from aobench.report import flags, temporal, verdicts
from aobench.report.build import Files, slug
from aobench.report.decomposition import decomposition_blocks
from aobench.report.figures import DEFAULT_FORMATS
from aobench.report.flip import FlipCache, flip_caption
from aobench.report.images import (
    ALBEDO_SRGB,
    ALL_PANELS,
    PAGE_CELL_PX,
    PAGE_PANELS,
    PANEL_NAMES,
    Cell,
    GridMaps,
    grid_image,
    grid_maps,
    grid_scale,
    load_accessibility,
    load_reference,
)
from aobench.report.load import RunFolder, View, load_run, machine_text
from aobench.report.plots import overview_figure, sweep_figure, time_error_figure, timing_label
from aobench.report.tables import Column, Table, format_value, signed
from aobench.results import flip_map_file
from aobench.timing import DEFAULT_MAX_REPEATS

ERROR_SCALES = ("shared", "per-view")

FALLOFF_TEXT = {name: f"{name} ({meaning})" for name, meaning in FALLOFF_MEANINGS.items()}
WEIGHTING_TEXT = {name: f"{name} ({meaning})" for name, meaning in WEIGHTING_MEANINGS.items()}
AO_FORMULA = "A(x) = 1 - (1/Z) * integral over the hemisphere of V(x,w) W(d(x,w)) k(w) dw"

# The error metrics of the summary table, in this order, where the run computed them.
SUMMARY_METRICS = (
    ("rmse", "RMSE", False),
    ("mae", "MAE", False),
    ("bias", "bias", True),
    ("mse_debiased", "MSE - ref. var.", False),
    ("rmse_native", "RMSE native", False),
    ("rmse_calibrated", "RMSE calibrated", False),
    ("calibration_power", "power p", False),
    ("psnr", "PSNR (dB)", False),
    ("ssim", "SSIM", False),
    ("flip", "FLIP", False),
)
REGIONS = (("edges", "depth edges"), ("far", "far"), ("border", "screen border"))
# Shown only where a row of the view has them: FLIP on request, the native and calibrated errors for the
# methods they apply to (docs/metrics.md, "Metrics").
OPTIONAL_METRICS = ("flip", "rmse_native", "rmse_calibrated", "calibration_power")
# the time and count figures' baseline line, where the rows have rmse_flat (verdicts.flat_baseline)
FLAT_CAPTION = "; dashed grey: a flat image's rmse (the reference's mean), the baseline row of the tables"


def write_report(
    run_dir: str | Path,
    out: str | Path | None = None,
    *,
    formats: tuple[str, ...] = DEFAULT_FORMATS,
    error_scale: str = "shared",
    progress=None,
    paper: bool = False,
    cost: str = "time",
    mix_gpu_cpu: bool = False,
) -> Files:
    """Write the report of a run folder into ``out`` (default: the run folder); what was written.

    ``formats``: copies of every figure beside its own format (plots and grids SVG; png, svg, pdf);
    ``error_scale``: the image grids' error colour bars ``shared`` by every view, or ``per-view``;
    ``progress``: called with one line per step (the CLI prints them on a terminal); ``paper``: every
    figure also as PDF and SVG one and two columns wide, beside the LaTeX tables, in report/paper/
    (docs/reports.md, "Figures for a paper")."""
    if error_scale not in ERROR_SCALES:
        raise UserError(f"--error-scale: {error_scale!r}: expected one of {', '.join(ERROR_SCALES)}")
    bu.cost_axis(cost)  # one message for a cost axis that does not exist, before anything is read
    run = load_run(run_dir)
    # the leaderboard's cost axis and whether it ranks GPU and CPU-rasterizer rows together
    # (aobench/report/verdicts.py; docs/reports.md, "Cost axes")
    vars(run).update(cost_axis=cost, mix_gpu_cpu=mix_gpu_cpu)
    files = Files(
        Path(out) if out is not None else run.path,
        missing=list(run.missing),
        formats=tuple(formats),
        progress=progress,
        paper=paper,
    )
    files.say(f"read {len(run.table)} rows of {len(run.views())} views from {run.source}")
    blocks = run_blocks(run, files, error_scale)
    files.left_out = run.left_out
    files.write_documents(blocks, f"aobench report: {run.label}")
    return files


def report_run(run_dir: str | Path, progress=None) -> Path:
    """The report of a run folder, written into it (what ``aobench run`` calls at the end); report.html."""
    html = write_report(run_dir, progress=progress).html
    assert html is not None  # Files.write_documents wrote it
    return html


class ViewAnalysis:
    """What the report computes for one view before writing anything: its settings per method
    (seeds averaged), the path tracer's curve, the best and default rows, the image grid's maps."""

    def __init__(self, run: RunFolder, view: View, metric: str | None) -> None:
        self.view = view
        self.rows = run.view_rows(view)
        self.metric = metric
        floors = self.rows["noise_floor"].dropna() if "noise_floor" in self.rows else []
        self.noise_floor = float(np.median(floors)) if len(floors) else None
        self.by_method: dict[str, list[an.Setting]] = {}
        self.swept: dict[str, list[str]] = {}  # per method: its swept parameters on this view
        self.curve = None
        self.maps: GridMaps | None = None
        self.tables: tuple = (None, None, {})  # summary, regions, picks (summary_tables)
        self.timings: list[str] = []  # per method: renderer and clock, for the grid's footer
        if metric is None:
            return
        for method, m_rows in self.rows.groupby("method", sort=False):
            self.swept[method] = an.swept_params(m_rows)
            found = an.settings(m_rows, metric)
            if found:
                self.by_method[method] = found
        self.curve = an.path_tracer_curve(self.rows, metric)


def run_blocks(run: RunFolder, files: Files, error_scale: str = "shared") -> list:
    table = run.table
    metric = an.primary_metric(table) if not table.empty else None
    blocks: list = []
    busy = flags.unreliable_run(run.manifest)
    if busy:
        blocks.append(doc.Warning_(busy))
    analyses = [ViewAnalysis(run, view, metric) for view in run.views()]
    # The answer first (docs/reports.md, "Layout"): the leaderboard and every view's time against
    # error; then what the numbers mean (the AO definition, the reference's noise floor, the timing,
    # its long table of wide intervals folded), each view, and the rest.
    blocks += verdicts.leaderboard_blocks(run, files, analyses, metric)
    sectioned = temporal.section_views(run, analyses)  # a camera path's first frame stands for its frames
    blocks += overview_blocks(run, files, sectioned, metric)
    blocks += definition_blocks(run)
    blocks += reference_blocks(run, files)
    blocks += timing_blocks(run, files)
    if metric is None:
        blocks.append(doc.Text("No scored rows: nothing to tabulate or plot."))
    files.say(f"tables and image maps of {len(sectioned)} views")
    for a in sectioned:
        if metric is not None:
            a.tables = summary_tables(run, a)
            a.maps = prepare_grid(run, a, a.tables[2])
    prepared = [a.maps for a in sectioned if a.maps is not None]
    scale = grid_scale(prepared, shared=True) if error_scale == "shared" and prepared else None
    for a in sectioned:
        blocks += view_blocks(run, files, a, scale)
    blocks += temporal.temporal_blocks(run, files)
    blocks += decomposition_blocks(run, files)
    blocks += failure_blocks(run, files)
    # The top last: every file the report read has been read by now, so it can say which were damaged.
    return [*head_blocks(run), doc.Contents(), *blocks]


def overview_blocks(run: RunFolder, files: Files, analyses: list[ViewAnalysis], metric: str | None) -> list:
    """Every view's time against error in one figure, under the leaderboard: the answer at a glance."""
    axis = verdicts.chosen_axis(run)
    views = [(a.view.title, bu.axis_settings(a.by_method, axis)) for a in analyses if a.by_method]
    views = [(title, found) for title, found in views if found]
    if metric is None or not views:
        return []
    if axis.counted:  # the report's cost axis (docs/reports.md, "Cost axes")
        cost, name, xlabel = axis.words, f"overview__{axis.name}_error", f"{axis.words} ({axis.unit})"
        what = f"{axis.words} (the seeds' mean of {axis.column}) against mean {metric}"
    else:
        cost, name, xlabel = "time", "overview__time_error", "time (ms)"
        what = f"median time against mean {metric}"
    caption = (
        f"Each view's settings (seeds averaged; markers, one shape per method) and each method's Pareto front "
        f"(lines), {what} on log-log axes. {machine_caption(run)} Each view's own "
        "figure, with intervals and every run, is in its section."
    )
    return [
        doc.Heading(3, f"{cost[0].upper()}{cost[1:]} against {metric}, every view"),
        files.later(
            lambda: overview_figure(views, metric, xlabel=xlabel),
            name,
            caption,
            f"{cost} against {metric}, every view",
            paper=lambda width: overview_figure(views, metric, width, xlabel=xlabel),
        ),
    ]


def machine_caption(run: RunFolder) -> str:
    """The machine and its load, which figure titles leave to the caption (docs/reports.md, "Figures")."""
    m = run.manifest
    return (
        f"Timed on {machine_text(run.machine)}; 1-minute load average {flags._num(m.get('load_avg_before'))} before "
        f"the run, {flags._num(m.get('load_avg_after'))} after."
    )


def head_blocks(run: RunFolder) -> list:
    """The title, what the run is, what it lacks, which damaged files the report left out, the notes."""
    m, table = run.manifest, run.table
    blocks: list = [doc.Heading(1, f"aobench report: {run.label}")]
    state = "complete" if run.complete else "INCOMPLETE"
    blocks.append(
        doc.Text(
            f"Run folder {run.path} ({state}). Experiment {m.get('experiment')!r}"
            + (f": {run.spec['description'].rstrip('.')}. " if run.spec.get("description") else ". ")
            + f"Created {m.get('created', '?')}, finished {m.get('finished', 'never')}; aobench {m.get('aobench_version', '?')}, "
            f"git commit {m.get('git_commit') or 'unknown'}. Rows read from {run.source}: {len(table)}."
        )
    )
    if run.missing:
        title = (
            "This run is incomplete. Reported: what it stored. Missing:"
            if m.get("status") != "complete"
            else "This run finished, but some of what it should hold is missing:"
        )
        blocks.append(doc.Warning_(title, run.missing))
    if run.damaged:
        blocks.append(doc.Warning_(LEFT_OUT, run.left_out))
    if run.notes:
        blocks.append(doc.Warning_("Notes on reading the run folder:", run.notes))
    return blocks


# The heading of the damaged files' list (docs/reports.md, "Damaged run folders").
LEFT_OUT = "Left out: these files of the run folder are damaged; the report shows everything else:"


# ---------------------------------------------------------------------------------------------------
# The cross-scene leaderboard
# ---------------------------------------------------------------------------------------------------


# ---------------------------------------------------------------------------------------------------
# Top of the report: definition, reference, timing
# ---------------------------------------------------------------------------------------------------


def definition_blocks(run: RunFolder) -> list:
    d = run.definition
    return [
        doc.Heading(2, "AO definition"),
        doc.Text(
            f"Radius R = {d['radius']:g} (scene units); falloff {FALLOFF_TEXT.get(d['falloff'], d['falloff'])}; "
            f"weighting {WEIGHTING_TEXT.get(d['weighting'], d['weighting'])}. Accessibility in [0, 1], 1 = open:"
        ),
        doc.Code(
            AO_FORMULA + "\nV = 1 when the ray from x along w hits geometry within R; d = the hit distance; "
            "W = the falloff; k = the weighting."
        ),
        doc.Text(
            "Every method is scored against the path-traced reference of this definition, over the pixels hit in "
            "both the G-buffer and the reference; a method that estimates another definition (HBAO estimates the "
            "uniform weighting) is still scored against this one. Background pixels are never scored."
        ),
    ]


def reference_blocks(run: RunFolder, files: Files) -> list:
    ref = run.spec.get("reference") or {}
    blocks: list = [
        doc.Heading(2, "Reference and its noise floor"),
        doc.Text(
            f"Mitsuba 3 path tracer, one primary ray through each pixel centre; passes until the mean standard "
            f"error over hit pixels is at most {ref.get('target_stderr', '?')} or {ref.get('max_spp', '?')} samples "
            f"per pixel; seed {ref.get('seed', '?')}. The noise floor is the RMS of the reference's per-pixel standard "
            "error (the stored noise_floor): an RMSE below it cannot be resolved. 'MSE - ref. var.' is the MSE less the "
            "reference's own variance."
        ),
    ]
    t = Table(
        "reference",
        "The reference per view",
        [
            Column("scene", "scene"),
            Column("camera", "camera"),
            Column("resolution", "resolution"),
            Column("hit_pixels", "hit pixels", True),
            Column("noise_floor", "noise floor (RMS stderr)", True),
            Column("mean_spp", "mean spp", True),
            Column("max_stderr", "max stderr", True),
            Column("reference_file", "file"),
        ],
        caption="noise floor: the results' noise_floor; spp and stderr: images/<view>/reference.npz",
    )
    for view in run.views():
        scene, camera = view.scene, view.camera
        rows = run.view_rows(view)
        floors = rows["noise_floor"].dropna().unique() if "noise_floor" in rows else np.array([])
        floor = float(floors[0]) if len(floors) == 1 else (float(np.median(floors)) if len(floors) else math.nan)
        shown_floor = format_value(floor) if len(floors) <= 1 else f"{floors.min():.4g} to {floors.max():.4g}"
        ref_file = run.reference_file(view)
        lost = f"the reference table's hit pixels, spp and stderr of {view.title}"
        stored = load_reference(ref_file, run.on_damage(ref_file, lost))
        spp = stderr_max = hit = math.nan
        if stored is not None:
            mask = np.asarray(stored["mask"], bool)
            hit = int(mask.sum())
            spp = _masked(stored, "spp", mask, np.mean) if hit else math.nan
            stderr_max = _masked(stored, "stderr", mask, np.nanmax) if hit else math.nan
        width = rows["width"].iloc[0] if "width" in rows and len(rows) else None
        height = rows["height"].iloc[0] if "height" in rows and len(rows) else None
        t.add(
            {
                "scene": scene,
                "camera": camera,
                "resolution": f"{width}x{height}",
                "hit_pixels": hit,
                "noise_floor": floor,
                "mean_spp": spp,
                "max_stderr": stderr_max,
                "reference_file": (
                    ref_file.relative_to(run.path).as_posix() if stored is not None else _absent(run, ref_file)
                ),
            },
            {"noise_floor": shown_floor, "hit_pixels": format_value(hit) if stored is not None else "-"},
        )
    if len(t):
        blocks.append(files.table(t))
    return blocks


def _masked(stored: dict, array: str, mask: np.ndarray, reduce) -> float:
    """``reduce`` of a reference's ``array`` over its hit pixels; NaN when the file lacks it or it is of
    another shape (an .npz rewritten by hand: its other arrays are still reported)."""
    values = stored.get(array)
    if values is None or np.shape(values) != mask.shape:
        return math.nan
    return float(reduce(np.asarray(values)[mask]))


def _absent(run: RunFolder, path: Path) -> str:
    """'damaged' or 'missing': the reference table's word for a reference it could not read."""
    return "damaged" if run.relative(path) in run.damaged else "missing"


def timing_blocks(run: RunFolder, files: Files) -> list:
    timing = run.spec.get("timing") or {}
    limit = flags.rel_ci(run.spec)
    renderers = []
    if not run.table.empty and "renderer" in run.table:
        for method, rows in run.table.groupby("method", sort=False):
            renderers.append(f"{method}: {timing_label(rows)}")
    cal = flags.calibration_text("Calibration", run.manifest)
    blocks = [
        doc.Heading(2, "Timing"),
        doc.Text(
            f"Machine: {machine_text(run.machine)}. GL renderer: {run.renderer}. Protocol (docs/timing.md, \"Timing\"): "
            f"{timing.get('warmup', '?')} discarded warm-up run(s) (the first compiles the shader), then at least "
            f"{timing.get('repeats', '?')} timed runs, more until the 95% bootstrap interval of the median lies "
            f"within ±{limit * 100:g}% of it, or {timing.get('max_repeats', DEFAULT_MAX_REPEATS)} runs. Times are that median, with its "
            "interval. Clocks: wall_finish = wall clock around ctx.finish() (software rasterizers, whose GL timer "
            "queries do not time draws), gl_query = GL_TIME_ELAPSED, wall = the wall clock (Mitsuba). A "
            "screen-space method's time excludes the G-buffer (reported apart), as the path tracer's excludes its "
            f"primary rays. {cal}; 1-minute load average {flags._num(run.manifest.get('load_avg_before'))} before "
            f"the run, {flags._num(run.manifest.get('load_avg_after'))} after."
        ),
        doc.Items(renderers or ["no timings"]),
    ]
    if run.table.empty or "time_ms_median" not in run.table:
        return blocks
    wide, width = flags.wide_rows(run.table[run.table["status"].eq("ok")], limit)
    if not len(wide):
        return [*blocks, doc.Text(f"Every scored row's interval lies within ±{limit * 100:g}% of its median.")]
    t = Table(
        "wide_intervals",
        f"{len(wide)} row(s) whose 95% time interval is wider than ±{limit * 100:g}% of the median",
        [
            Column("scene", "scene"),
            Column("camera", "camera"),
            Column("method", "method"),
            Column("setting", "setting"),
            Column("time_ms_median", "time (ms)", True),
            Column("time_ms_ci_low", "95% low", True),
            Column("time_ms_ci_high", "95% high", True),
            Column("half_width", "half-width", True),
            Column("repeats", "repeats", True),
            Column("load_avg", "load", True),
            Column("calibration_ms", "calibration (ms)", True),
            Column("cache_hit", "cached"),
            Column("params", "params"),
        ],
        caption="half-width: the wider side of the interval over the median; the timing ran out of repeats "
        "(max_repeats) before it converged. load and calibration: the machine just before the task.",
    )
    t.hidden = {"params"}
    swept_of = {method: an.swept_params(rows) for method, rows in run.table.groupby("method", sort=False)}
    for (_, row), w in zip(wide.iterrows(), width, strict=True):
        swept = swept_of[row["method"]]
        t.add(
            {
                **{k: row.get(k) for k in ("scene", "camera", "method", "params", "repeats", "load_avg")},
                **{k: _float(row.get(k)) for k in ("time_ms_median", "time_ms_ci_low", "time_ms_ci_high", "calibration_ms")},
                "setting": an.setting_text(an.params_of(row), swept),
                "half_width": float(w),
                "cache_hit": bool(row.get("cache_hit")) if row.get("cache_hit") is not None else None,
            },
            {"half_width": f"±{w:.1%}"},
        )
    blocks.append(doc.Warning_(f"{len(wide)} timing(s) with a wide interval (listed below): read their ratios with care."))
    # Folded: one row per wide timing, which on a busy machine is most of them (docs/reports.md, "Layout").
    blocks.append(doc.Details(f"The {len(wide)} row(s) with a wide interval", [files.table(t)]))
    return blocks


# ---------------------------------------------------------------------------------------------------
# One view
# ---------------------------------------------------------------------------------------------------


def view_blocks(run: RunFolder, files: Files, a: ViewAnalysis, scale) -> list:
    view, view_rows, metric = a.view, a.rows, a.metric
    scene, camera, name = view.scene, view.camera, slug(view.key)
    machine = machine_text(run.machine)
    blocks: list = [doc.Heading(2, view.title)]
    if metric is None:
        return blocks
    summary, regions, picks = a.tables
    blocks.append(doc.Heading(3, "Summary"))
    mixed = flags.renderer_warning(view_rows[view_rows["status"].eq("ok")])
    if mixed:
        blocks.append(doc.Warning_(mixed))
    blocks.append(files.table(summary))
    if a.curve is None:
        blocks.append(doc.Text(f"No speed-up: the view has no scored {an.PATH_TRACER} rows to give a curve."))
    else:
        pareto = pareto_table(a, machine)
        blocks.append(doc.Details(f"Speed-up of every Pareto setting ({len(pareto)} rows)", [files.table(pareto)]))
    blocks += equal_cost_blocks(run, files, a)
    if regions is not None:
        blocks.append(doc.Details("Where the best settings err: depth edges, far, screen border", [files.table(regions)]))

    scored = an.ok_rows(view_rows, metric)
    axis = verdicts.chosen_axis(run)
    counted_axis = verdicts.compared_axis(axis)
    # time and a counted cost side by side (docs/reports.md, "Cost axes"), the report's axis first;
    # the time alone, full width, where no row has a count
    beside = bool(bu.axis_settings(a.by_method, counted_axis))
    half = (doc.TEXT_PX - 30) / 2 if beside else None
    if len(scored):
        title = f"{scene} / {camera}: time against {metric}"

        flat = verdicts.flat_baseline(a.rows) if metric == "rmse" else math.nan
        # side by side, the time and the count figure share one error scale: what the time figure draws
        span = _error_span(scored, metric, a.noise_floor, flat) if beside else None

        def draw_time_error(view_rows=view_rows, title=title, a=a, flat=flat, span=span):
            return time_error_figure(
                view_rows, metric, title, machine, a.noise_floor, by_method=a.by_method, width=half, flat=flat,
                y_span=span,
            )  # fmt: skip

        def paper_time_error(width, view_rows=view_rows, a=a, flat=flat):
            return time_error_figure(
                view_rows, metric, "", machine, a.noise_floor, by_method=a.by_method, width=width, flat=flat
            )

        caption = (
            f"Every scored run of {scene}/{camera} (faint dots) and each setting, seeds averaged (markers, one shape "
            f"per method), on log-log axes: median time against {metric}, horizontal bars the 95% interval of the "
            "time; lines: each method's Pareto front over its settings (no other setting of it is both faster and "
            f"better); dotted: the reference's noise floor{FLAT_CAPTION if math.isfinite(flat) else ''}. "
            f"{machine_caption(run)} Renderer and clock per method in the legend."
        )
        heading = f"Time and {counted_axis.words} against error" if beside else "Time against error"
        blocks += [doc.Heading(3, heading)]
        if mixed:
            blocks.append(doc.Warning_(mixed))
        time_block = files.later(
            draw_time_error, f"time_error__{name}", caption, f"time against {metric}, {scene}/{camera}",
            paper=paper_time_error,
        )  # fmt: skip
        if beside:
            count_block = _count_error_figure(run, files, a, counted_axis, half, flat, span)
            blocks.append(doc.Row([count_block, time_block] if axis.counted else [time_block, count_block]))
        else:
            blocks.append(time_block)
        files.plot_data(
            f"time_error__{name}",
            [
                "method",
                "params",
                "time_ms_median",
                "time_ms_ci_low",
                "time_ms_ci_high",
                metric,
                f"setting_{metric}_mean",
                "on_pareto_front",
                "renderer",
                "clock",
                "machine",
            ],
            _time_error_rows(a, machine),
        )

    sweep_blocks: list = []
    for method, m_rows in scored.groupby("method", sort=False):
        sweeps = an.sweeps(m_rows, metric, run.spec)
        if not sweeps:
            continue
        title = method  # the view is the section's, the machine the caption's

        def draw_sweeps(sweeps=sweeps, title=title):
            return sweep_figure(sweeps, metric, title, machine)

        def paper_sweeps(width, sweeps=sweeps):
            return sweep_figure(sweeps, metric, "", machine, width=width)

        params = ", ".join(s.parameter for s in sweeps)
        caption = (
            f"{method} on {scene}/{camera}: {metric} against {params}; one line per setting of the other swept "
            "parameters (jitter or noise mode...), the mean over seeds with the min-to-max band; dots: single runs. "
            f"{machine_caption(run)}"
        )
        sweep_blocks.append(
            files.later(
                draw_sweeps, f"sweep__{name}__{slug(method)}", caption, f"{method} sweeps, {scene}/{camera}",
                paper=paper_sweeps,
            )
        )  # fmt: skip
        files.plot_data(
            f"sweep__{name}__{slug(method)}",
            ["parameter", "line", "x", f"{metric}_mean", f"{metric}_min", f"{metric}_max", "seeds"],
            [
                [s.parameter, line.label, float(x), float(mu), float(lo), float(hi), int(n)]
                for s in sweeps
                for line in s.lines
                for x, mu, lo, hi, n in zip(line.x, line.mean, line.low, line.high, line.seeds, strict=True)
            ],
        )
    if sweep_blocks:
        blocks += [doc.Heading(3, "Parameter and jitter sweeps"), doc.Row(sweep_blocks)]  # side by side, wrapping

    blocks += image_blocks(run, files, a, picks, scale, machine)
    return blocks


def equal_cost_blocks(run: RunFolder, files: Files, a: ViewAnalysis) -> list:
    """A view's equal-cost tables: within budgets on the report's axis (docs/reports.md, "Cost axes"),
    the other axis's table folded under it (time and fetches per pixel side by side by default), the
    equal-error table with the fastest time and the fewest counted cost per target, and where time and
    the count order the methods differently."""
    axis = verdicts.chosen_axis(run)
    counted_axis = verdicts.compared_axis(axis)
    other: bu.CostAxis | None = bu.TIME_AXIS if axis.counted else counted_axis
    heading = "Equal time and equal error" if not axis.counted else f"Equal {axis.words} and equal error"
    blocks: list = [doc.Heading(3, heading)]
    first = verdicts.equal_time_table(run, a, axis)
    if first is None:  # a counted axis, and no setting of this view has a count
        blocks.append(doc.Text(f"No setting of this view has a count of {axis.words}: its equal-time table instead."))
        first, other = verdicts.equal_time_table(run, a, bu.TIME_AXIS), None
    assert first is not None  # the time axis has a table for every view
    blocks.append(files.table(first))
    second = verdicts.equal_time_table(run, a, other) if other is not None else None
    if other is not None and second is not None and len(second):
        what = "time" if not other.counted else f"{other.words} ({other.unit})"
        blocks.append(doc.Details(f"Equal {what}: the same methods within {other.unit} budgets", [files.table(second)]))
    equal_error = verdicts.equal_error_table(run, a, axis)
    if equal_error is not None:
        blocks.append(files.table(equal_error))
    said = verdicts.view_disagreement_text(run, a, counted_axis)
    if said:
        blocks.append(doc.Text(said))
    return blocks


def _error_span(scored, metric: str, noise_floor: float | None, flat: float) -> tuple[float, float]:
    """The least and largest error a view's time figure draws: its rows' ``metric``, the noise floor
    (RMSE only) and the flat image's line; NaN where there is none."""
    values = scored[metric].to_numpy(float) if metric in scored else np.array([])
    extra = [flat] + ([noise_floor] if metric == "rmse" and noise_floor is not None else [])
    values = np.concatenate([values, np.asarray(extra, float)])
    values = values[np.isfinite(values) & (values > 0)]
    return (float(values.min()), float(values.max())) if values.size else (math.nan, math.nan)


def _count_error_figure(
    run: RunFolder, files: Files, a: ViewAnalysis, axis: bu.CostAxis, width: float | None, flat: float, span
):
    """A view's counted cost (fetches per pixel, static instructions) against error, beside its time
    figure: the time figure's flat-image line (``flat``, NaN for none) and error scale (``span``:
    :func:`_error_span`)."""
    view, view_rows, metric = a.view, a.rows, a.metric
    scene, camera, name = view.scene, view.camera, slug(view.key)
    title = f"{scene} / {camera}: {axis.words} against {metric}"
    static = (
        " A static count of the compiled fragment shaders (a loop counts once), not the instructions a pixel executes."
        if axis.name == "instructions"
        else " Counted by the shaders' fetch-counting builds, post passes and SAO's depth MIP chain included "
        '(docs/timing.md, "Counted cost"): the same on any machine.'
    )
    caption = (
        f"The same runs as the time figure: each run with a count (faint dots) and each setting, seeds averaged "
        f"(markers, one shape per method), on log-log axes: {axis.words} (the seeds' mean of {axis.column}) against "
        f"{metric}; lines: each method's Pareto front on this axis; dotted: the reference's noise floor"
        f"{FLAT_CAPTION if math.isfinite(flat) else ''}.{static} Mitsuba methods have no count."
    )

    def draw(view_rows=view_rows, title=title, a=a):
        return time_error_figure(
            view_rows, metric, title, "", a.noise_floor, by_method=a.by_method, width=width, axis=axis, flat=flat,
            y_span=span,
        )  # fmt: skip

    def paper(w, view_rows=view_rows, a=a):
        return time_error_figure(
            view_rows, metric, "", "", a.noise_floor, by_method=a.by_method, width=w, axis=axis, flat=flat
        )

    return files.later(
        draw, f"{axis.name}_error__{name}", caption, f"{axis.words} against {metric}, {scene}/{camera}", paper=paper
    )


def _time_error_rows(a: ViewAnalysis, machine: str) -> list[list]:
    """Every scored row; on_pareto_front: its setting (seeds averaged) is on its method's front."""
    out = []
    names = ("method", "params", "time_ms_median", "time_ms_ci_low", "time_ms_ci_high", a.metric, "renderer", "clock")
    for settings in a.by_method.values():
        front = {s.key for s in an.settings_front(settings)}
        frames: dict[int, list] = {}  # a method's settings share one frame (analysis.settings)
        for s in settings:
            # Column by column: iterrows builds a Series of every column (a hundred) per row.
            if id(s.frame) not in frames:
                frames[id(s.frame)] = [s.frame[n].tolist() if n in s.frame else [None] * len(s.frame) for n in names]
            columns = [c[s.span[0] : s.span[1]] for c in frames[id(s.frame)]]
            for method, params, median, low, high, error, renderer, clock in zip(*columns, strict=True):
                out.append(
                    [
                        method,
                        params,
                        _float(median),
                        _float(low),
                        _float(high),
                        _float(error),
                        s.error,
                        s.key in front,
                        renderer,
                        clock,
                        machine,
                    ]
                )
    return out


def _time_shown(s: an.Setting, limit: float) -> str:
    width = s.relative_half_width
    if not math.isfinite(width):
        return "-"
    return f"±{width:.1%}" + (" (wide)" if width > limit else "")


def summary_tables(run: RunFolder, a: ViewAnalysis):
    """The summary table, the per-region table (None without region columns) and, per method, the
    best setting and the default row (for the image grid). Best: the lowest mean error over seeds."""
    view, view_rows, metric, curve = a.view, a.rows, a.metric, a.curve
    # flip is computed on request (docs/metrics.md, "Metrics"): where no row has it, the grid shows it
    metrics = [
        (k, h, s)
        for k, h, s in SUMMARY_METRICS
        if k in view_rows.columns and (k not in OPTIONAL_METRICS or view_rows[k].notna().any())
    ]
    name = slug(view.key)
    machine = machine_text(run.machine)
    limit = flags.rel_ci(run.spec)
    columns = [Column("method", "method"), Column("best_setting", "best setting")]
    columns += [Column(k, h, True) for k, h, _ in metrics]
    columns += [
        Column("time_ms_median", "time (ms)", True),
        Column("time_ms_ci", "95% interval", True),
        Column(verdicts.CORRECTED_TIME, "load-corrected (ms)", True),
        Column("time_ms_ci_low", "time 95% low (ms)", True),
        Column("time_ms_ci_high", "time 95% high (ms)", True),
        Column("time_ms_iqr", "IQR (ms)", True),
        Column("renderer", "renderer"),
        Column("clock", "clock"),
        Column("path_tracer_time_ms", f"{an.PATH_TRACER} at equal {metric} (ms)", True),
        Column("speedup", "speed-up [95%]", True, ratio=True),
        Column("speedup_low", "speed-up low", True),
        Column("speedup_high", "speed-up high", True),
        Column("speedup_kind", "speed-up kind"),
        Column("seeds", "seeds", True),
        Column("runs", "runs ok", True),
        Column("cache_hit", "cached"),
        Column("machine", "machine"),
        Column("params", "params"),
        Column("task_key", "task key"),
    ]
    summary = Table(
        f"summary__{name}",
        f"{view.title}: each method at its best setting (lowest mean {metric} over seeds)",
        columns,
        caption=(
            f"Timings on {machine}. Errors: the mean over the setting's seeds (ties: the lower worst seed; never "
            f"by time). Time: the median, ± the wider side of its 95% interval ('wide': beyond the protocol's "
            f"±{limit * 100:g}%). Speed-up: the {an.PATH_TRACER} method's time at the same {metric}, interpolated on its "
            f"own time-against-{metric} curve (its Pareto front, linear in log time against log {metric}), over the "
            "method's time, with the interval the timing intervals allow; '>=' or '<=': the error lies below or "
            "above that curve, a bound, not extrapolated."
        ),
    )
    region_cols = [c for r, _ in REGIONS for c in (f"{r}_rmse", f"{r}_bias") if c in view_rows.columns]
    regions = None
    if region_cols:
        rc = [Column("method", "method"), Column("best_setting", "best setting")]
        for r, label in REGIONS:
            if f"{r}_rmse" in view_rows.columns:
                rc += [Column(f"{r}_pixels", f"{label} px", True), Column(f"{r}_rmse", f"{label} RMSE", True)]
            if f"{r}_bias" in view_rows.columns:
                rc.append(Column(f"{r}_bias", f"{label} bias", True))
        regions = Table(
            f"regions__{name}",
            f"{view.title}: where the best settings err (per region, mean over seeds)",
            rc,
            caption="depth edges: a 3x3 neighbour with a relative depth jump above 10% or background; far: view depth "
            "above the 80th percentile; screen border: 8 px (aobench.metrics).",
        )
    picks: dict[str, tuple] = {}
    for method, m_rows in view_rows.groupby("method", sort=False):
        swept = an.swept_params(m_rows)
        ok = int(m_rows["status"].eq("ok").sum())
        settings = a.by_method.get(method) or []
        best = an.best_setting(settings)
        if best is None:
            summary.add(
                {"method": method, "best_setting": "no scored run", "runs": ok}, {"runs": f"{ok} of {len(m_rows)}"}
            )
            continue
        defaults = run.method_defaults(method)
        picks[method] = (best, an.default_row(an.ok_rows(m_rows, metric), defaults), swept)
        setting = an.labelled_setting(best, swept)
        speed = an.speedup_at_equal_error(best.time_ms, best.error, curve, best.time_low, best.time_high)
        cached = best.rows["cache_hit"].astype(bool).all() if "cache_hit" in best.rows else None
        raw = {
            "method": method,
            "best_setting": setting,
            **{k: best.mean(k) for k, _, _ in metrics},
            "time_ms_median": best.time_ms,
            "time_ms_ci": best.relative_half_width,
            verdicts.CORRECTED_TIME: best.median(verdicts.CORRECTED_TIME),
            "time_ms_ci_low": best.time_low,
            "time_ms_ci_high": best.time_high,
            "time_ms_iqr": best.mean("time_ms_iqr") if best.seeds > 1 else _float(best.row.get("time_ms_iqr")),
            "renderer": best.row.get("renderer"),
            "clock": best.row.get("clock"),
            "path_tracer_time_ms": speed.path_tracer_time_ms,
            "speedup": speed.speedup,
            "speedup_low": speed.low,
            "speedup_high": speed.high,
            "speedup_kind": speed.kind,
            "seeds": best.seeds,
            "runs": ok,
            "cache_hit": None if cached is None else bool(cached),
            "machine": machine,
            "params": best.row.get("params"),
            "task_key": best.row.get("task_key"),
        }
        shown = {k: signed(raw[k]) for k, _, s in metrics if s}
        shown["runs"] = f"{ok} of {len(m_rows)}"
        shown["time_ms_ci"] = _time_shown(best, limit)
        shown["speedup"] = speed.text() if method != an.PATH_TRACER else "1x (its own curve)"
        summary.add(raw, shown)
        if regions is not None:
            raw_r = {"method": method, "best_setting": setting}
            raw_r.update({c.key: best.mean(c.key) for c in regions.columns[2:]})
            shown_r = {c.key: signed(raw_r[c.key]) for c in regions.columns if c.key.endswith("_bias")}
            shown_r.update({c.key: format_value(int(raw_r[c.key])) for c in regions.columns if c.key.endswith("_pixels") and math.isfinite(raw_r[c.key])})
            regions.add(raw_r, shown_r)
    # The md, LaTeX and HTML tables leave out what only a script needs; the CSV keeps every column.
    summary.hidden = {
        "machine", "params", "task_key", "speedup_kind", "speedup_low", "speedup_high", "time_ms_ci_low",
        "time_ms_ci_high", "cache_hit",
    }
    if not any(math.isfinite(_float(r.get(verdicts.CORRECTED_TIME))) for r in summary.raw):
        summary.hidden.add(verdicts.CORRECTED_TIME)  # a run folder from before load-corrected times
    _renderers_in_caption(summary)
    return summary, regions, picks


def _renderers_in_caption(summary: Table) -> None:
    """The shown summary fits 1280 px (docs/reports.md, "Layout"): renderer and clock, the same for
    most methods, are said once in the caption, and the IQR and a seed count every row shares are
    left to the CSV, which keeps every column."""
    by: dict[tuple, list[str]] = {}
    for r in summary.raw:
        if r.get("renderer") is not None or r.get("clock") is not None:
            by.setdefault((r.get("renderer"), r.get("clock")), []).append(str(r["method"]))
    summary.hidden |= {"renderer", "clock", "time_ms_iqr"}
    if any(c.key == "psnr" for c in summary.columns) and any(c.key == "rmse" for c in summary.columns):
        summary.hidden.add("psnr")
        summary.caption += " PSNR (-20 log10 RMSE at data range 1, docs/metrics.md) and the IQR are in the CSV."
    runs = [shown.get("runs", "") for shown in summary.shown]
    if runs and all(" of " in r and r.split(" of ")[0] == r.split(" of ")[1] for r in runs):
        summary.hidden.add("runs")
        summary.caption += " Every run of every method was scored."
    seeds = {r.get("seeds") for r in summary.raw}
    if len(seeds) == 1 and None not in seeds:
        summary.hidden.add("seeds")
        summary.caption += f" Every row: {seeds.pop()} seed(s)."
    if by:
        summary.caption += " Renderer and clock: " + "; ".join(
            f"{', '.join(methods)}: {renderer}, clock {clock}" for (renderer, clock), methods in by.items()
        ) + "."


def pareto_table(a: ViewAnalysis, machine: str) -> Table:
    """The speed-up over the path tracer at equal error of every setting on every method's Pareto front."""
    metric = a.metric
    assert metric is not None  # a view has a path tracer's curve only with a metric
    t = Table(
        f"pareto__{slug(a.view.key)}",
        f"{a.view.title}: speed-up over {an.PATH_TRACER} at equal {metric}, every Pareto setting",
        [
            Column("method", "method"),
            Column("setting", "setting"),
            Column(metric, f"{metric} (mean)", True),
            Column("time_ms_median", "time (ms)", True),
            Column("time_ms_ci_low", "95% low", True),
            Column("time_ms_ci_high", "95% high", True),
            Column("path_tracer_time_ms", f"{an.PATH_TRACER} (ms)", True),
            Column("speedup", "speed-up [95%]", True, ratio=True),
            Column("speedup_low", "speed-up low", True),
            Column("speedup_high", "speed-up high", True),
            Column("speedup_kind", "kind"),
            Column("params", "params"),
        ],
        caption=(
            f"Each method's settings on its Pareto front (seeds averaged), fastest first; the interval of the "
            f"speed-up from the 95% intervals of the method's time and of the {an.PATH_TRACER} times it is "
            f"interpolated between. Timings on {machine}."
        ),
    )
    t.hidden = {"params", "speedup_low", "speedup_high", "speedup_kind"}
    for method, settings in a.by_method.items():
        if method == an.PATH_TRACER:
            continue
        swept = a.swept[method]
        for s in an.settings_front(settings):
            speed = an.speedup_at_equal_error(s.time_ms, s.error, a.curve, s.time_low, s.time_high)
            t.add(
                {
                    "method": method,
                    "setting": an.labelled_setting(s, swept),
                    metric: s.error,
                    "time_ms_median": s.time_ms,
                    "time_ms_ci_low": s.time_low,
                    "time_ms_ci_high": s.time_high,
                    "path_tracer_time_ms": speed.path_tracer_time_ms,
                    "speedup": speed.speedup,
                    "speedup_low": speed.low,
                    "speedup_high": speed.high,
                    "speedup_kind": speed.kind,
                    "params": s.row.get("params"),
                },
                {"speedup": speed.text()},
            )
    return t


def _float(value) -> float:
    try:
        return float(value)
    except (TypeError, ValueError):
        return math.nan


def _grid_cells(run: RunFolder, picks: dict, metric: str, title: str) -> tuple[list[Cell], list[str]]:
    cells: list[Cell] = []
    timings = []
    for method, (best, default, swept) in picks.items():
        shown = [("best", best.row, best.seeds)]
        if default.row is None:
            pass
        elif json.loads(default.row["params"]) == json.loads(best.row["params"]) or (
            best.seeds > 1 and default.row["task_key"] in set(best.rows["task_key"])
        ):
            shown = [("best = " + default.label, best.row, best.seeds)]
        else:
            shown.append((default.label, default.row, 1))
        for label, row, seeds in shown:
            setting = an.labelled_setting(best, swept) if row is best.row else an.setting_text(an.params_of(row), swept)
            text = "\n".join(textwrap.wrap(f"{method} {label}: {setting}", 28))
            error = best.error if row is best.row else _float(row.get(metric))
            note = f"{metric} {format_value(error, 3)}" + (" (mean)" if seeds > 1 and row is best.row else "")
            note += f", {format_value(_float(row.get('time_ms_median')), 3)} ms"
            image = str(row.get("image")) if row.get("image") else None
            acc = flip = None
            if image:
                where = f"the image grid of {title}"
                acc = load_accessibility(run.path / image, on_damage=run.on_damage(run.path / image, f"its cell in {where}"))
                flip_file = run.path / flip_map_file(image)
                recomputed = f"nothing: the FLIP map in {where} recomputed from its image and the reference"
                flip = load_accessibility(flip_file, "flip", run.on_damage(flip_file, recomputed))
            cells.append(Cell(text, acc, note, flip))
        timings.append(f"{method}: {best.row.get('renderer')}, clock {best.row.get('clock')}")
    return cells, timings


def prepare_grid(run: RunFolder, a: ViewAnalysis, picks: dict) -> GridMaps | None:
    if not picks or a.metric is None:  # picks are made only with a metric
        return None
    cells, a.timings = _grid_cells(run, picks, a.metric, a.view.title)
    ref = run.reference_file(a.view)
    lost = f"the error maps of the image grid of {a.view.title}"
    maps = grid_maps(load_reference(ref, run.on_damage(ref, lost)), cells)
    maps.flip_cache = FlipCache(run.path)  # FLIP of the rows shown whose score has none (aobench/report/flip.py)
    return maps


def image_blocks(run: RunFolder, files: Files, a: ViewAnalysis, picks: dict, scale, machine: str) -> list:
    if not picks or a.maps is None:
        return []
    view = a.view
    scene, camera = view.scene, view.camera
    timings = a.timings
    footer = (
        f"Pale green: background (not scored). Composite: constant albedo sRGB {ALBEDO_SRGB} x accessibility in linear "
        "light. Times: median ms; " + "; ".join(timings)
    )  # the machine is the caption's (docs/reports.md, "Figures")
    scale = scale or grid_scale([a.maps], shared=False)
    maps, title = a.maps, view.title

    def draw_grid():
        # The page's grid fits the text column; the full one (every panel, cells enlarged up to
        # CELL_PX) is linked from it (docs/reports.md, "Figures").
        page = grid_image(maps, title, footer, scale, PAGE_PANELS, fit_px=doc.TEXT_PX, cell_px=PAGE_CELL_PX)[0]
        return page, grid_image(maps, title, footer, scale)[0]

    def paper_grid(width):
        return grid_image(maps, "", "", scale, PAGE_PANELS, fit_px=width)[0]

    name = slug(view.key)
    which = "shared by every view of this report" if scale.shared else "this view's own"
    shown = ", ".join(PANEL_NAMES[i] for i in PAGE_PANELS)
    caption = (
        f"One row per image: the reference, then each method at its best and its default setting; columns: {shown} "
        f"(the full grid, linked, adds {', '.join(PANEL_NAMES[i] for i in ALL_PANELS if i not in PAGE_PANELS)}). "
        "Accessibility: the orange square marks the method's worst region. Signed error, method - reference (red: "
        f"darker than the reference; blue: brighter), one symmetric colour bar of ±{scale.error_range:.3g}, {which}. "
        "FLIP (Andersson et al. 2020) of the grey images, 0 to 1; its mean over hit pixels is the stored flip. Worst "
        "region: the window with the largest mean |error| at native resolution, one block per pixel, the method left "
        "of the reference. Composite: albedo x accessibility; CIEDE2000 between the composites of the method and of "
        f"the reference (both decoded from sRGB to CIELAB). {machine_caption(run)}"
    )
    if a.maps.reference is None:
        where = "damaged in" if _absent(run, run.reference_file(view)) == "damaged" else "missing from"
        caption += f" The reference image is {where} the run folder: no error maps."
    else:
        caption += flip_caption(a.maps.columns[1:])
    grid = files.later(
        draw_grid, f"grid__{name}", caption, f"image grid, {scene}/{camera}", pinned=True, companion=f"grid_full__{name}",
        paper=paper_grid,
    )  # fmt: skip
    return [doc.Heading(3, "Images"), grid]


# ---------------------------------------------------------------------------------------------------
# Failures
# ---------------------------------------------------------------------------------------------------


def failure_blocks(run: RunFolder, files: Files) -> list:
    table = run.table
    blocks: list = [doc.Heading(2, "Failures")]
    if table.empty:
        return [*blocks, doc.Text("No rows.")]
    errors = table["error"] if "error" in table else None
    has_error = errors.notna() & errors.astype(str).str.len().gt(0) if errors is not None else False
    failed = table[table["status"].ne("ok") | has_error]
    if not len(failed):
        return [*blocks, doc.Text(f"None: all {len(table)} method runs finished and were scored.")]
    t = Table(
        "failures",
        f"{len(failed)} of {len(table)} method runs failed or carry an error",
        [
            Column("scene", "scene"),
            Column("camera", "camera"),
            Column("method", "method"),
            Column("setting", "setting"),
            Column("status", "status"),
            Column("error", "error"),
            Column("params", "params"),
        ],
        caption="status failed: the method raised or its worker died; timeout: it ran past time_limit_s; ok with an "
        "error: scored against a reference that failed.",
    )
    for _, row in failed.iterrows():
        m_rows = table[table["method"] == row["method"]]
        setting = an.setting_text(json.loads(row["params"]), an.swept_params(m_rows))
        t.add(
            {
                **{k: row.get(k) for k in ("scene", "camera", "method", "status", "params")},
                "setting": setting,
                "error": str(row.get("error")),
            }
        )
    t.hidden = {"params"}
    blocks.append(files.table(t))
    for _, row in failed.iterrows():
        blocks.append(doc.Text(f"{row['scene']}/{row['camera']} {row['method']} {row['params']}: {row['status']}"))
        blocks.append(doc.Code(str(row.get("error"))))
    return blocks
