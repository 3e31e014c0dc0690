"""The report's verdicts: which figure each method is judged by, and the tables that rank methods with it.

Each method is ranked on its own terms (docs/reports.md, "Each method on its own terms"): what it
declares it estimates (``estimates`` in the manifest's record of each pipeline) picks its figure:

- a method that estimates the experiment's AO definition: ``rmse``, debiased where the view's reference
  noise matters (``rmse_debiased`` = sqrt(max(mse_debiased, 0)), see :func:`reference_noise_matters`);
- a method that estimates another exact definition (GTAO's cosine weighting in a uniform experiment):
  ``rmse_native``, against the reference of its own definition;
- an obscurance method (no exact AO definition): ``rmse_calibrated``, after its best global power
  A' = A^p, the power shown beside it.

The leaderboard, the equal-time and the equal-error tables use that figure and say which in a
column, with the raw ``rmse`` beside it; a second leaderboard compares like with like (every method
by raw ``rmse`` against the experiment's one definition). Methods on the Mitsuba backend (the path
tracer, on the CPU) are left out of the GL methods' time budgets and get their own leaderboard:
their times compare renderers, not algorithms (docs/reports.md, "CPU methods").

The cost the budgets are in is the report's cost axis (``aobench report --cost``, budgets.CostAxis):
the time, the counted fetches per pixel, or the shaders' static instruction count; the default
report sets fetches beside the time in each view's tables, and says where the two order the
methods differently (docs/reports.md, "Cost axes").

Everything is read from the stored rows and the manifest through the run folder's contract
(aobench/results); no planner or plugin is imported.
"""

from __future__ import annotations

import math
import re
import weakref
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from aobench.report import analysis as an
from aobench.report import budgets as bu
from aobench.report import document as doc
from aobench.report import flags
from aobench.report.build import Files, slug
from aobench.report.tables import Column, Table, format_value

# The figures, by the column (or the value computed from one) they read.
RMSE = "rmse"
RMSE_DEBIASED = "rmse_debiased"
RMSE_NATIVE = "rmse_native"
RMSE_CALIBRATED = "rmse_calibrated"
FIGURE_TEXT = {
    RMSE: "rmse",
    RMSE_DEBIASED: "rmse, debiased",
    RMSE_NATIVE: "rmse_native",
    RMSE_CALIBRATED: "rmse_calibrated",
}
FIGURE_COLUMN = "figure"  # the stored rows, with each row's figure and its value, as the verdicts read them
VALUE_COLUMN = "figure_value"

# The reference noise matters on a view when its noise floor (sqrt of the mean stderr^2) reaches this
# fraction of the lowest raw RMSE of a method estimating the experiment's definition there: the
# reference's variance is then at least 1% of that setting's MSE, and debiasing moves its RMSE by at
# least 0.5% (sqrt(1 - 0.1^2) = 0.995); below it, by less than that for every setting of the view, and
# the raw figure is kept.
NOISE_MATTERS = 0.1

# A load-corrected time (docs/timing.md, "Load-corrected time"), shown beside the raw one where a run folder has it.
CORRECTED_TIME = "time_ms_corrected"

GL, CPU = "GL", "CPU"
CPU_BACKENDS = ("mitsuba",)

# The words a test and a reader look for (docs/reports.md, "Each method on its own terms").
MIXED = "This leaderboard mixes figures"
UNCERTAIN = "uncertain"

# The baseline row of the leaderboards and the equal-time tables: a flat image, the reference's mean
# (aobench/metrics.py, rmse_flat; docs/reports.md, "Each method on its own terms").
FLAT_IMAGE = "flat image"
RMSE_FLAT = "rmse_flat"
FLAT_TEXT = (
    f"'{FLAT_IMAGE}': a baseline, not ranked: {RMSE_FLAT}, the RMSE of a flat image (the reference's mean) over the "
    "scored pixels, the reference's standard deviation there (the median over the view's rows; over views, their "
    "geometric mean). An error near it says little about where the occlusion is: on a nearly flat view any light "
    "image scores low, and a power remap flattens an image as p tends to 0. It compares with rmse and "
    "rmse_calibrated (the same reference), not with rmse_native."
)


# ---------------------------------------------------------------------------------------------------
# What each method estimates
# ---------------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class Kind:
    """What a pipeline declares it estimates, as the manifest records it, and where it runs."""

    method: str
    estimate: str  # "definition" (weighting and falloff below, None = the experiment's), "obscurance" or "unknown"
    weighting: str | None = None
    falloff: str | None = None
    backend: str = "gl"

    @property
    def group(self) -> str:
        return CPU if self.backend in CPU_BACKENDS else GL

    def native(self, weighting: Any, falloff: Any) -> bool:
        """Its definition differs from a row's (the experiment's, as the row was scored against)."""
        return (self.weighting is not None and self.weighting != weighting) or (
            self.falloff is not None and self.falloff != falloff
        )


_ESTIMATE = re.compile(r"^AO with (.+?) weighting, (.+?) falloff$")
_EXPERIMENTS = "the experiment's"


def parse_estimate(text: Any) -> tuple[str, str | None, str | None]:
    """The manifest's ``estimates`` text (aobench/methods/api.py's Estimate.text): its class, weighting, falloff."""
    if not isinstance(text, str):
        return "unknown", None, None
    if text.startswith("obscurance"):
        return "obscurance", None, None
    m = _ESTIMATE.match(text.strip())
    if not m:
        return "unknown", None, None
    w, f = m.group(1), m.group(2)
    return "definition", None if w == _EXPERIMENTS else w, None if f == _EXPERIMENTS else f


def method_kinds(run) -> dict[str, Kind]:
    """Every pipeline of the run: from the manifest's record (``methods``: backend, estimates); a
    run folder without one falls back on the rows (a ``mitsuba`` renderer: the Mitsuba backend;
    the estimate then follows each row's filled columns, :func:`row_figures`)."""
    recorded = run.manifest.get("methods") or {}
    table = run.table
    out: dict[str, Kind] = {}
    names = list(dict.fromkeys(table["method"])) if len(table) else []
    for method in dict.fromkeys([*recorded, *names]):
        info = recorded.get(method) or {}
        estimate, weighting, falloff = parse_estimate(info.get("estimates"))
        backend = info.get("backend")
        if backend is None:
            renderers = table.loc[table["method"] == method, "renderer"] if "renderer" in table else []
            mitsuba = any(isinstance(r, str) and r.startswith("mitsuba") for r in renderers)
            backend = "mitsuba" if mitsuba else "gl"
        out[method] = Kind(method, estimate, weighting, falloff, str(backend))
    return out


# ---------------------------------------------------------------------------------------------------
# Each row's figure
# ---------------------------------------------------------------------------------------------------


def _finite(rows, column: str) -> np.ndarray:
    if column not in rows:
        return np.full(len(rows), np.nan)
    return rows[column].to_numpy(float)


def reference_noise_matters(rows, kinds: dict[str, Kind]) -> bool:
    """Whether a view's reference noise matters for the methods estimating its definition
    (:data:`NOISE_MATTERS`): its noise floor against the lowest raw RMSE of such a GL setting."""
    if "mse_debiased" not in rows or "noise_floor" not in rows or not len(rows):
        return False
    floors = _finite(rows, "noise_floor")
    floors = floors[np.isfinite(floors)]
    if not floors.size:
        return False
    names, rmse = row_figures(rows, kinds, False, RMSE)
    ok = rows["status"].eq("ok").to_numpy()
    groups = [(kinds.get(m) or Kind(m, "unknown")).group for m in rows["method"]]
    candidates = [
        float(e)
        for e, name, good, group in zip(rmse, names, ok, groups, strict=True)
        if good and name == RMSE and group == GL and np.isfinite(e)
    ]
    return bool(candidates) and float(np.median(floors)) >= NOISE_MATTERS * min(candidates)


def row_figures(rows, kinds: dict[str, Kind], debias: bool, metric: str) -> tuple[list[str], np.ndarray]:
    """Each row's figure and its value (NaN where the row lacks it: a native reference that failed).

    ``metric``: the run's primary metric; when it is not ``rmse`` (a run that computed no RMSE) every
    row is judged by it. Debiasing (``debias``, :func:`reference_noise_matters`) applies to GL methods
    only: it subtracts the reference's variance, which assumes the method's noise is independent of
    the reference's (docs/metrics.md, "Metrics": mse_debiased), and a Mitsuba method draws from the
    reference's own sampler."""
    n = len(rows)
    if metric != RMSE:
        return [metric] * n, _finite(rows, metric)
    rmse = _finite(rows, RMSE)
    native = _finite(rows, RMSE_NATIVE)
    calibrated = _finite(rows, RMSE_CALIBRATED)
    debiased_mse = _finite(rows, "mse_debiased")
    names: list[str] = []
    values = np.full(n, np.nan)
    for i, (method, weighting, falloff) in enumerate(
        zip(rows["method"], rows["ao_weighting"], rows["ao_falloff"], strict=True)
    ):
        kind = kinds.get(method) or Kind(method, "unknown")
        estimate = kind.estimate
        if estimate == "unknown":  # a run folder without the record: what the row was scored for says it
            estimate = "obscurance" if np.isfinite(calibrated[i]) else "definition"
            is_native = np.isfinite(native[i]) and estimate == "definition"
        else:
            is_native = estimate == "definition" and kind.native(weighting, falloff)
        if estimate == "obscurance":
            names.append(RMSE_CALIBRATED)
            values[i] = calibrated[i]
        elif is_native:
            names.append(RMSE_NATIVE)
            values[i] = native[i]
        elif debias and kind.group == GL and np.isfinite(debiased_mse[i]):
            names.append(RMSE_DEBIASED)
            values[i] = math.sqrt(max(float(debiased_mse[i]), 0.0))
        else:
            names.append(RMSE)
            values[i] = rmse[i]
    return names, values


# ---------------------------------------------------------------------------------------------------
# One view's verdict
# ---------------------------------------------------------------------------------------------------


@dataclass
class ViewVerdict:
    """One view's settings judged by each method's own figure, and by the raw primary metric."""

    debias: bool
    by_method: dict[str, list[an.Setting]]  # each method's settings, the error its own figure
    raw: dict[str, list[an.Setting]]  # the same by the primary metric (like with like)
    figure: dict[str, str]  # method -> its figure on this view
    kinds: dict[str, Kind] = field(default_factory=dict)


_VERDICTS: weakref.WeakKeyDictionary = weakref.WeakKeyDictionary()


def view_verdict(run, a) -> ViewVerdict:
    """The verdict of one analysed view (run_report.ViewAnalysis), computed once per analysis."""
    cached = _VERDICTS.get(a)
    if cached is not None:
        return cached
    kinds = method_kinds(run)
    metric = a.metric
    rows = a.rows
    debias = metric == RMSE and reference_noise_matters(rows, kinds)
    by_method: dict[str, list[an.Setting]] = {}
    figure: dict[str, str] = {}
    if metric is not None and len(rows):
        names, values = row_figures(rows, kinds, debias, metric)
        judged = rows.assign(**{FIGURE_COLUMN: names, VALUE_COLUMN: values})
        for method, m_rows in judged.groupby("method", sort=False):
            found = an.settings(m_rows, VALUE_COLUMN)
            figs = list(dict.fromkeys(m_rows[FIGURE_COLUMN]))
            figure[str(method)] = figs[0] if len(figs) == 1 else _most_common(list(m_rows[FIGURE_COLUMN]))
            if found:
                by_method[str(method)] = found
    verdict = ViewVerdict(debias, by_method, dict(a.by_method), figure, kinds)
    _VERDICTS[a] = verdict
    return verdict


def _most_common(values: list[str]) -> str:
    return max(dict.fromkeys(values), key=values.count)


def group_of(verdict: ViewVerdict, method: str) -> str:
    kind = verdict.kinds.get(method)
    return kind.group if kind else GL


def _powers(settings: list[an.Setting]) -> list[float]:
    values = [s.mean("calibration_power") for s in settings]
    return [p for p in values if math.isfinite(p)]


def figure_label(figure: str, powers: list[float] | None = None) -> str:
    """'rmse_calibrated (p = 2.1)' or '(p 1.8 to 4.6)': a figure, with the fitted power where it has one."""
    text = FIGURE_TEXT.get(figure, figure)
    if figure == RMSE_CALIBRATED and powers:
        lo, hi = min(powers), max(powers)
        text += f" (p = {lo:.3g})" if math.isclose(lo, hi, rel_tol=1e-3) else f" (p {lo:.3g} to {hi:.3g})"
    return text


# ---------------------------------------------------------------------------------------------------
# The leaderboards
# ---------------------------------------------------------------------------------------------------


def _time_renderers(run, methods: list[str]) -> str:
    rows = run.table[run.table["status"].eq("ok") & run.table["method"].isin(methods)]
    groups = flags.renderer_groups(rows)
    return "; ".join(f"{', '.join(m)} on {r}" for r, m in groups.items()) or "no timed row"


def cpu_reason(run, cpu: list[str], gl: list[str]) -> str:
    """Why the CPU methods are not in the GL methods' time budgets (printed above their leaderboard)."""
    return (
        f"CPU methods ({', '.join(cpu)}) are left out of the GL methods' time budgets and ranked in their own "
        f"leaderboard below: they run on the Mitsuba backend, the GL methods through OpenGL "
        f"({_time_renderers(run, cpu + gl)}), so a time budget that holds both would compare renderers, not "
        "algorithms."
    )


def _figure_sentence(groups: dict[str, list[str]], kinds: dict[str, Kind]) -> str:
    """'hbao by rmse (against ...); gtao by rmse_native (against ...: gtao cosine weighting, none falloff)'."""
    parts = []
    for figure, methods in groups.items():
        what = {
            RMSE: "against the experiment's definition",
            RMSE_DEBIASED: "against the experiment's definition, less the reference's variance",
            RMSE_NATIVE: "against the reference of the definition each declares it estimates",
            RMSE_CALIBRATED: "after its best global power A' = A^p: an obscurance, no exact AO definition",
        }.get(figure, "")
        if figure == RMSE_NATIVE:
            own = [
                f"{m}: {kinds[m].weighting or 'the experiment'}{'' if kinds[m].weighting else chr(39) + 's'} weighting, "
                f"{kinds[m].falloff or 'the experiment'}{'' if kinds[m].falloff else chr(39) + 's'} falloff"
                for m in methods
                if m in kinds and kinds[m].estimate == "definition"
            ]
            if own:
                what += ", " + "; ".join(own)
        parts.append(f"{', '.join(methods)} by {FIGURE_TEXT.get(figure, figure)} ({what})")
    return "; ".join(parts)


def _leaderboard_table(
    name: str,
    title: str,
    standings: list[bu.Standing],
    budgets: tuple[float, ...],
    n: int,
    figures: dict[str, str],
    *,
    raw: bool,
    caption: str,
    unit: str = "ms",
    baseline: list[float] | None = None,
) -> Table:
    """``unit``: the budgets' unit, a cost axis's (bu.CostAxis.unit: "ms", "fetches/px" with keys
    ending in "fpx", "instr." with keys ending in "ins")."""
    u = next((a.key for a in bu.COST_AXES.values() if a.unit == unit), "ms")
    # a count's budgets bare in the headers, its unit in the title: up to eight of them fit 1280 px
    suffix = f" {unit}" if unit == "ms" else ""
    if unit != "ms":
        title += f" ({unit})"
    columns = [Column("method", "method"), Column("figure", "figure")]
    for b in budgets:
        columns += [
            Column(f"geomean_{b:g}{u}", f"<= {b:g}{suffix}", True),
            Column(f"ci_low_{b:g}{u}", f"95% low <= {b:g} {unit}", True),
            Column(f"ci_high_{b:g}{u}", f"95% high <= {b:g} {unit}", True),
            Column(f"rank_{b:g}{u}", "rank", True),
            Column(f"tie_{b:g}{u}", f"tie <= {b:g} {unit}"),
            Column(f"views_{b:g}{u}", f"views <= {b:g} {unit}", True),
            Column(f"uncertain_{b:g}{u}", f"uncertain views <= {b:g} {unit}", True),
        ]
        if raw:
            columns.append(Column(f"rmse_{b:g}{u}", "raw rmse", True))
    columns += [Column("hypervolume", "hypervolume", True), Column("views", "views", True)]
    t = Table(name, title, columns, caption=caption)
    t.hidden = {f"{k}_{b:g}{u}" for b in budgets for k in ("ci_low", "ci_high", "tie", "views", "uncertain")}
    for s in standings:
        picks_all = [p for b in budgets for p in s.picks.get(b, [])]
        figure = figures.get(s.method, RMSE)
        raw_row: dict = {
            "method": s.method,
            "figure": figure,
            "hypervolume": s.hypervolume,
            "views": s.views,
        }
        shown: dict = {"views": f"{s.views} of {n}", "figure": figure_label(figure, _powers(picks_all))}
        for b in budgets:
            key = f"{b:g}{u}"
            raw_row[f"geomean_{key}"] = s.geomean[b]
            raw_row[f"ci_low_{key}"] = s.low.get(b, math.nan)
            raw_row[f"ci_high_{key}"] = s.high.get(b, math.nan)
            raw_row[f"rank_{key}"] = s.rank[b]
            raw_row[f"tie_{key}"] = bool(s.tied.get(b)) if s.rank[b] is not None else None
            raw_row[f"views_{key}"] = s.covered[b]
            raw_row[f"uncertain_{key}"] = s.uncertain.get(b, 0)
            cell = format_value(s.geomean[b])
            if s.rank[b] is not None and math.isfinite(s.low.get(b, math.nan)):
                cell += f" [{format_value(s.low[b], 3)}, {format_value(s.high[b], 3)}]"
            if s.covered[b] and s.covered[b] < n:
                cell += f" ({s.covered[b]}/{n})"
            if s.uncertain.get(b):
                cell += f" ({UNCERTAIN} on {s.uncertain[b]}/{n})"
            shown[f"geomean_{key}"] = cell
            shown[f"rank_{key}"] = s.rank_text(b)
            if raw:
                picks = s.picks.get(b, [])
                raw_row[f"rmse_{key}"] = bu.geometric_mean([p.mean(RMSE) for p in picks]) if picks else math.nan
        t.add(raw_row, shown)
    if _add_flat_row(t, baseline or [], budgets, u, n, raw=raw):
        t.caption += " " + FLAT_TEXT
    return t


def flat_baseline(rows) -> float:
    """A view's flat-image baseline: the median over its rows of ``rmse_flat`` (every row's is the
    reference's standard deviation over its scored pixels, which differ only where an estimate is not
    finite); NaN without one (an older run folder, or an experiment whose ``metrics:`` leaves it out)."""
    if rows is None or RMSE_FLAT not in rows:
        return math.nan
    values = rows[RMSE_FLAT].to_numpy(float)
    values = values[np.isfinite(values)]
    return float(np.median(values)) if values.size else math.nan


def _add_flat_row(t: Table, values: list[float], budgets, u: str, n: int, *, raw: bool) -> bool:
    """The flat-image baseline row of a leaderboard (the geometric mean of the views' baselines, the
    same at every budget: it costs nothing); False, and no row, without a baseline on any view."""
    found = [v for v in values if math.isfinite(v)]
    if not found:
        return False
    geo = bu.geometric_mean(found)
    raw_row: dict = {"method": FLAT_IMAGE, "figure": RMSE_FLAT, "views": len(found)}
    shown: dict = {"figure": f"{RMSE_FLAT} (baseline)", "views": f"{len(found)} of {n}", "hypervolume": "-"}
    for b in budgets:
        key = f"{b:g}{u}"
        raw_row[f"geomean_{key}"] = geo
        raw_row[f"views_{key}"] = len(found)
        shown[f"geomean_{key}"] = format_value(geo) + (f" ({len(found)}/{n})" if len(found) < n else "")
        shown[f"rank_{key}"] = ""
        if raw:
            raw_row[f"rmse_{key}"] = geo  # its raw rmse is the figure: not shown twice
            shown[f"rmse_{key}"] = ""
    t.add(raw_row, shown)
    return True


def _caption(metric_text: str, budgets_note: str, axis: bu.CostAxis = bu.TIME_AXIS) -> str:
    if axis.counted:
        fits = (
            f"settings whose {axis.words} (the seeds' mean of {axis.column}) are at most the budget (a count has no "
            "interval, so nothing is uncertain)"
        )
        volume = f"log10 {axis.words} x log10 error"
        point = f"{bu.HYPERVOLUME_TIME_FACTOR:g} x the view's dearest setting's count"
    else:
        fits = (
            "settings whose time fits the budget: the upper end of the time's 95% interval at most the budget "
            f"('{UNCERTAIN} on k/N': on k views a setting whose interval the budget cuts would do better; it is not "
            "counted)"
        )
        volume = "log10 time x log10 error"
        point = f"{bu.HYPERVOLUME_TIME_FACTOR:g} x the view's slowest median time"
    return (
        f"Per budget: the geometric mean over views of the method's best {metric_text} (mean over seeds) among its "
        f"{fits}. In brackets its 95% bootstrap interval over views and seeds "
        f"({bu.BOOTSTRAP_RESAMPLES} resamples, seed {bu.BOOTSTRAP_SEED}, percentile). Rank: 1 + the number of "
        "methods better beyond doubt: the 95% bootstrap interval of the two methods' ratio, on the same resampled "
        "views, lies wholly below 1 (paired, so that how the views differ does not hide a method that wins on "
        "every view); '=2': a rank shared with a method the bootstrap does not tell apart. Only methods that fit "
        "the budget on every view are ranked "
        f"('(k/N)': it fits on k of N views only). Hypervolume: the area its settings dominate in {volume} "
        f"(decades squared, larger is better) below each view's reference point ({point}, error "
        f"{bu.HYPERVOLUME_ERROR:g} or the view's largest), the mean over the views it covers.{budgets_note}"
    )


def chosen_axis(run) -> bu.CostAxis:
    """The report's cost axis (``aobench report --cost``; time where the run object has none)."""
    return bu.cost_axis(getattr(run, "cost_axis", "time") or "time")


def compared_axis(axis: bu.CostAxis) -> bu.CostAxis:
    """The counted axis the report sets beside the time: the chosen one, fetches when it is time."""
    return axis if axis.counted else bu.FETCH_AXIS


def leaderboard_blocks(run, files: Files, analyses: list, metric: str | None) -> list:
    """The leaderboard section: the GL methods on their own terms, like with like, and the CPU methods."""
    usable = [a for a in analyses if a.by_method]
    if metric is None or not usable:
        return []
    budgets = bu.budgets_ms(run.spec)
    verdicts = {a.view.key: view_verdict(run, a) for a in usable}
    flats = {a.view.key: flat_baseline(a.rows) for a in usable}
    kinds = next(iter(verdicts.values())).kinds
    axis = chosen_axis(run)
    counted = axis.counted  # a counted cost in place of the time (docs/reports.md, "Cost axes")
    # what the report says about the other axis: time against the chosen count (fetches by default),
    # computed on the time axis's settings, the leaderboard's and the equal-cost tables'
    disagreement = disagreement_text(verdicts, compared_axis(axis), run=run, analyses=usable, suggest=not counted)
    if counted:
        import dataclasses

        verdicts = {
            key: dataclasses.replace(
                v, by_method=bu.axis_settings(v.by_method, axis), raw=bu.axis_settings(v.raw, axis)
            )
            for key, v in verdicts.items()
        }
        budgets = bu.counted_budgets({key: v.by_method for key, v in verdicts.items()})
    unit = axis.unit

    def split(which: str, attr: str) -> dict[str, dict[str, list[an.Setting]]]:
        # the views where the group has settings: a view of the path tracer alone leaves no GL method unranked
        out = {
            key: {m: s for m, s in getattr(v, attr).items() if group_of(v, m) == which} for key, v in verdicts.items()
        }
        return {key: found for key, found in out.items() if found}

    def every(attr: str) -> dict[str, dict[str, list[an.Setting]]]:
        # the hypervolume's reference point of each view: from all its methods, as in its equal-time table
        return {key: getattr(v, attr) for key, v in verdicts.items()}

    def figures(which: str) -> dict[str, str]:
        out: dict[str, str] = {}
        for v in verdicts.values():
            for m, f in v.figure.items():
                if group_of(v, m) == which:
                    out.setdefault(m, f)
                    if out[m] != f and {out[m], f} <= {RMSE, RMSE_DEBIASED}:
                        out[m] = RMSE_DEBIASED  # debiased on the views where the reference noise matters
        return out

    blocks: list = [doc.Heading(2, "Leaderboard")]
    gl_own, gl_raw = split(GL, "by_method"), split(GL, "raw")
    gl_methods = list(dict.fromkeys(m for d in gl_raw.values() for m in d))
    cpu_raw, cpu_own = split(CPU, "raw"), split(CPU, "by_method")
    cpu_methods = list(dict.fromkeys(m for d in cpu_raw.values() for m in d))
    debiased_views = sum(1 for key, v in verdicts.items() if v.debias and key in gl_own)
    note = (
        f" rmse, debiased: sqrt(max(mse_debiased, 0)), on the {debiased_views} of {len(gl_own)} views where the reference's "
        f"noise floor reaches {NOISE_MATTERS:g} x the lowest RMSE of a method estimating the experiment's definition "
        "(elsewhere debiasing would move every RMSE by less than 0.5%, and the raw one is used)."
        if debiased_views
        else ""
    )
    if counted:
        blocks.append(doc.Text(AXIS_TEXT[axis.name]))
    if cpu_methods:
        blocks.append(doc.Text(cpu_reason(run, cpu_methods, gl_methods)))
    devices = None if counted or getattr(run, "mix_gpu_cpu", False) else gpu_cpu_refusal(run, gl_methods)
    if devices:
        blocks.append(doc.Warning_(devices))
    if disagreement:
        blocks.append(doc.Text(disagreement))
    if gl_methods and not devices:
        gl_figures = figures(GL)
        used: dict[str, list[str]] = {}
        for m in gl_methods:
            used.setdefault(gl_figures.get(m, metric), []).append(m)
        own_terms = metric == RMSE and any(f != RMSE for f in used)
        if len(used) > 1:
            blocks.append(
                doc.Text(
                    f"{MIXED}: each method is ranked on its own terms, by what it declares it estimates: "
                    f"{_figure_sentence(used, kinds)}. These figures answer different questions and are not one "
                    "scale; the raw rmse of the same settings is beside each, and the like-with-like leaderboard "
                    "below ranks every method by raw rmse against the experiment's one definition."
                )
            )
        standings = bu.leaderboard(gl_own, budgets, reference_views=every("by_method"))
        blocks.append(
            files.table(
                _leaderboard_table(
                    "leaderboard",
                    f"Leaderboard over {len(gl_own)} view(s): each method's own figure within each "
                    f"{'time' if not counted else axis.words} budget",
                    standings,
                    budgets,
                    len(gl_own),
                    gl_figures,
                    raw=own_terms,
                    caption=_caption("figure (column 'figure')", note, axis),
                    unit=unit,
                    baseline=[flats[v] for v in gl_own],
                )
            )
        )
        if own_terms:
            blocks.append(doc.Heading(3, "Like with like: every method by raw rmse"))
            blocks.append(
                files.table(
                    _leaderboard_table(
                        "leaderboard_rmse",
                        f"Leaderboard over {len(gl_raw)} view(s), like with like: every method's raw {metric} "
                        "against the experiment's definition",
                        bu.leaderboard(gl_raw, budgets, reference_views=every("raw")),
                        budgets,
                        len(gl_raw),
                        dict.fromkeys(gl_methods, RMSE),
                        raw=False,
                        caption=_caption(f"raw {metric}", "", axis),
                        unit=unit,
                        baseline=[flats[v] for v in gl_raw],
                    )
                )
            )
        mixed = flags.renderer_warning(run.table[run.table["status"].eq("ok") & run.table["method"].isin(gl_methods)])
        if mixed:
            blocks.append(doc.Warning_(mixed))
    if cpu_methods:
        blocks.append(doc.Heading(3, "CPU methods"))
        blocks.append(
            files.table(
                _leaderboard_table(
                    "leaderboard_cpu",
                    f"CPU leaderboard over {len(cpu_own)} view(s): the Mitsuba methods within each time budget",
                    bu.leaderboard(cpu_own, budgets, reference_views=every("by_method")),
                    budgets,
                    len(cpu_own),
                    figures(CPU),
                    raw=False,
                    caption=_caption("figure", "")
                    + " Ranked among the CPU methods only; their figure is never debiased (they draw from the "
                    "reference's own sampler).",
                    baseline=[flats[v] for v in cpu_own],
                )
            )
        )
    return blocks


FETCH_AXIS_TEXT = (
    "Cost axis: texture fetches per hit pixel (fetches_px_mean, counted by each shader's fetch-counting build, "
    "a pipeline's post passes and SAO's depth MIP chain included; docs/timing.md, \"Counted cost\") in place of "
    "time: a budget holds the settings that read at most that many texels per pixel, a cost that does not depend "
    "on the machine. A count has no interval, so no view is uncertain; Mitsuba methods have no count and are left "
    "out."
)
INSTRUCTION_AXIS_TEXT = (
    "Cost axis: static shader instructions (shader_instructions: the SPIR-V instructions of the compiled fragment "
    'programs, a pipeline\'s post passes summed; docs/timing.md, "Counted cost") in place of time. This is the '
    "shaders' size, not the instructions a pixel executes: a loop counts once, so settings of one method that "
    "differ in sample, step or direction counts cost about the same here however many iterations they run. Read "
    "it as the error a method reaches within a code size (register pressure, instruction cache, compile time), "
    "not as work per pixel; --cost fetches or time rank the work. A count has no interval, so no view is "
    "uncertain; Mitsuba methods have no count and are left out."
)
AXIS_TEXT = {"fetches": FETCH_AXIS_TEXT, "instructions": INSTRUCTION_AXIS_TEXT}


def gpu_cpu_refusal(run, gl_methods: list[str]) -> str | None:
    """Why there is no GL leaderboard when its rows were timed on a GPU and on a CPU rasterizer
    (llvmpipe): a time budget that holds both compares devices, not methods. None otherwise."""
    from aobench.runtime.gl import is_software_renderer

    rows = run.table[run.table["status"].eq("ok") & run.table["method"].isin(gl_methods)]
    groups = flags.renderer_groups(rows)
    cpu = {r: m for r, m in groups.items() if is_software_renderer(r)}
    gpu = {r: m for r, m in groups.items() if not is_software_renderer(r)}
    if not cpu or not gpu:
        return None

    def listed(found: dict[str, list[str]]) -> str:
        return "; ".join(f"{', '.join(m)} on {r}" for r, m in found.items())

    return (
        f"No GL leaderboard: its rows were timed on a GPU ({listed(gpu)}) and on a CPU rasterizer ({listed(cpu)}), "
        "and a time budget that holds both compares devices, not methods. `aobench report --mix-gpu-cpu` ranks "
        "them together anyway; `--cost fetches` ranks every row by its counted fetches, which do not depend on "
        "the device."
    )


def _setting_words(s: an.Setting) -> str:
    """'(directions=8, steps=8)': a setting by the parameters its method sweeps on the view."""
    return f"({an.labelled_setting(s, an.swept_params(s.frame))})"


def _count_text(axis: bu.CostAxis, value: float) -> str:
    return f"{value:.3g} {axis.unit}"


def disagreement_text(
    verdicts: dict[str, ViewVerdict], axis: bu.CostAxis = bu.FETCH_AXIS, run=None, analyses=None, suggest: bool = True
) -> str | None:
    """Where time and the counted cost of ``axis`` order the GL settings differently (pairs of settings,
    bu.order_disagreements, as in the leaderboard) and, given ``run`` and ``analyses``, on how many
    views the equal-cost tables order the methods differently (:func:`table_disagreements`); one
    paragraph with the largest case; None without counts. ``suggest``: name ``--cost fetches`` (a
    report on the time axis)."""
    gl = {key: {m: s for m, s in v.by_method.items() if group_of(v, m) == GL} for key, v in verdicts.items()}
    column = axis.column or bu.FETCH_COLUMN
    counted = any(math.isfinite(s.mean(column)) for by in gl.values() for ss in by.values() for s in ss)
    if not counted:
        return None
    found = bu.order_disagreements(gl, axis)
    noun = "texels" if axis.name == "fetches" else "instructions"
    if not found:
        text = (
            f"Time and {axis.words} order the GL methods' settings alike on every view (no pair is faster "
            f"beyond its time interval while costing {bu.FETCH_DISAGREE_RATIO:g}x more {noun})."
        )
    else:
        d = found[0]
        fa, fb = d.faster.mean(column), d.slower.mean(column)
        views = len({x.view for x in found})
        verb = "reads more texels" if axis.name == "fetches" else f"has more {axis.words}"
        text = (
            f"Time and {axis.words} disagree on {len(found)} pair(s) of settings on {views} view(s): e.g. on "
            f"{d.view}, {d.faster.method} {_setting_words(d.faster)} is faster than {d.slower.method} "
            f"{_setting_words(d.slower)} "
            f"({d.faster.time_ms:.3g} vs {d.slower.time_ms:.3g} ms) but {verb} ({fa:.3g} vs {fb:.3g}"
            f"{' per pixel' if axis.name == 'fetches' else ''})."
        )
        if axis.name == "fetches" and suggest:
            text += (
                " On a GPU, where a fetch is cheap until its cache misses, such orders can change: "
                "`aobench report --cost fetches` ranks by the counts."
            )
    if run is not None and analyses:
        per_view = {a.view.title: table_disagreements(run, a, axis) for a in analyses}
        differing = [title for title, found_here in per_view.items() if found_here]
        if differing:
            text += (
                f" The equal-cost tables order the methods differently on {len(differing)} of {len(per_view)} "
                f"view(s) ({', '.join(differing[:4])}{', ...' if len(differing) > 4 else ''}); each view's section "
                "says where."
            )
        else:
            text += (
                f" The equal-cost tables order the methods alike on time and on {axis.words} on every view "
                "(by hypervolume, and by the cheapest to reach each target error)."
            )
    return text


def table_disagreements(run, a, axis: bu.CostAxis) -> list[str]:
    """Where a view's equal-cost tables order its GL methods differently on time and on ``axis``: by
    hypervolume (the equal-time table's column against the counted table's), a pair whose order flips
    with each side at least bu.FETCH_DISAGREE_RATIO x ahead; and per target error, the fastest method
    (its time interval wholly below the other's) is not the cheapest on the counted axis (by at least
    that ratio). Each case as a clause; [] where they agree or nothing is counted."""
    verdict = view_verdict(run, a)
    gl = {m: s for m, s in verdict.by_method.items() if group_of(verdict, m) == GL}
    counted = bu.axis_settings(gl, axis)
    if len(counted) < 2:
        return []
    out: list[str] = []
    r = bu.FETCH_DISAGREE_RATIO
    ref_t, ref_c = bu.reference_point(gl), bu.reference_point(counted)
    if ref_t is not None and ref_c is not None:
        hv_t = {m: bu.settings_hypervolume(gl[m], ref_t) for m in counted}
        hv_c = {m: bu.settings_hypervolume(counted[m], ref_c) for m in counted}
        flips = [(x, y) for x in counted for y in counted if x != y and hv_t[x] > r * hv_t[y] and hv_c[y] > r * hv_c[x]]
        if flips:

            def size(xy):
                x, y = xy
                return (hv_t[x] - hv_t[y]) / max(hv_t[x], 1e-300) + (hv_c[y] - hv_c[x]) / max(hv_c[y], 1e-300)

            x, y = max(flips, key=size)
            out.append(
                f"by hypervolume {x} leads {y} on time ({hv_t[x]:.3g} vs {hv_t[y]:.3g}) and {y} leads {x} on "
                f"{axis.words} ({hv_c[y]:.3g} vs {hv_c[x]:.3g})"
            )
    for e, source in bu.error_targets(run.spec, verdict.raw):
        by_time = bu.cheapest_order(gl, e, bu.TIME_AXIS)
        by_count = bu.cheapest_order(gl, e, axis)
        if not by_time or not by_count or by_time[0][0] == by_count[0][0]:
            continue
        fast, cheap = by_time[0][0], by_count[0][0]
        s_fast, s_cheap = bu.fastest_to(gl[fast], e), bu.fastest_to(gl[cheap], e)
        c_fast, c_cheap = dict(by_count).get(fast, math.inf), by_count[0][1]
        if s_fast is None or s_cheap is None or not s_fast.time_high < s_cheap.time_low:
            continue
        if not c_fast >= r * c_cheap:
            continue
        out.append(
            f"to reach {e:.3g} ({source}) {fast} is fastest ({s_fast.time_ms:.3g} vs {s_cheap.time_ms:.3g} ms for "
            f"{cheap}) but {cheap} costs least in {axis.words} ({_count_text(axis, c_cheap)} vs "
            + (_count_text(axis, c_fast) if math.isfinite(c_fast) else "no count")
            + f" for {fast})"
        )
    return out


def view_disagreement_text(run, a, axis: bu.CostAxis) -> str | None:
    """The sentence under a view's equal-cost tables: where time and ``axis`` order its methods
    differently (:func:`table_disagreements`), or that they agree; None without counts."""
    verdict = view_verdict(run, a)
    gl = {m: s for m, s in verdict.by_method.items() if group_of(verdict, m) == GL}
    if not bu.axis_settings(gl, axis):
        return None
    found = table_disagreements(run, a, axis)
    if not found:
        return (
            f"Time and {axis.words} order this view's GL methods alike in the equal-cost tables (by hypervolume, "
            f"and by the cheapest to reach each target error, beyond the time intervals and {bu.FETCH_DISAGREE_RATIO:g}x "
            "in the counts)."
        )
    return f"Time and {axis.words} order this view's GL methods differently: " + "; ".join(found) + "."


# ---------------------------------------------------------------------------------------------------
# Per view: equal time and equal error
# ---------------------------------------------------------------------------------------------------


def _ordered(verdict: ViewVerdict, methods: list[str]) -> list[str]:
    """GL methods first, then the CPU ones (each in order of appearance)."""
    return [m for m in methods if group_of(verdict, m) == GL] + [m for m in methods if group_of(verdict, m) == CPU]


def _uses_other_figures(verdict: ViewVerdict) -> bool:
    return any(f != RMSE for f in verdict.figure.values())


def equal_time_table(run, a, axis: bu.CostAxis | None = None) -> Table | None:
    """Each method's best error by its own figure among its settings that fit each budget on ``axis``
    (default: the report's, :func:`chosen_axis`): on time, the upper end of the time interval within
    it, with what a setting the budget leaves uncertain would reach; on a counted cost, the count at
    most the budget. The raw rmse of the pick, and its hypervolume. None on a counted axis where no
    setting of the view has a count."""
    axis = axis or chosen_axis(run)
    verdict = view_verdict(run, a)
    by_method = bu.axis_settings(verdict.by_method, axis)
    if axis.counted and not by_method:
        return None
    budgets = bu.axis_budgets(run.spec, {a.view.key: by_method}, axis)
    ref = bu.reference_point(by_method)
    own = _uses_other_figures(verdict)
    u, unit = axis.key, axis.unit
    # a count's budgets bare in the headers (its unit in the title): eight of them still fit 1280 px
    shown_unit = "" if axis.counted else f" {unit}"
    columns = [Column("method", "method"), Column("group", "group"), Column("figure", "figure")]
    for b in budgets:
        key = f"{b:g}{u}"
        columns += [Column(f"error_{key}", f"<= {b:g}{shown_unit}", True)]
        columns += [Column(f"rmse_{key}", "raw rmse", True)]
        columns += [
            Column(f"setting_{key}", f"setting <= {b:g} {unit}"),
            Column(f"uncertain_{key}", f"{UNCERTAIN} <= {b:g} {unit}", True),
            Column(f"uncertain_setting_{key}", f"{UNCERTAIN} setting <= {b:g} {unit}"),
        ]
    columns.append(Column("hypervolume", "hypervolume", True))
    cpu = [m for m in by_method if group_of(verdict, m) == CPU]
    if axis.counted:
        name = f"equal_{axis.name}__{slug(a.view.key)}"
        title = (
            f"{a.view.title}: equal {axis.words}, each method's best error (its own figure) within each budget "
            f"({axis.unit})"
        )
        fits = (
            f"whose {axis.words} (the seeds' mean of {axis.column}) are at most the budget ('-': none fits; a count "
            "has no interval, so nothing is uncertain). "
            + (
                "The count is the compiled shaders' static size, not the instructions a pixel executes: a loop "
                "counts once, so one method's settings of more samples or steps cost about the same here. "
                if axis.name == "instructions"
                else ""
            )
        )
        volume = f"log10 {axis.words} x log10 error"
    else:
        name = f"equal_time__{slug(a.view.key)}"
        title = f"{a.view.title}: equal time, each method's best error (its own figure) within each budget"
        fits = (
            "whose time's 95% interval lies within the budget (its upper end at most the budget; '-': none fits); "
            f"'({UNCERTAIN} 0.031)': a setting whose interval the budget cuts would reach that, not counted. "
        )
        volume = "log10 time x log10 error"
    t = Table(
        name,
        title,
        columns,
        caption=(
            "The lowest mean error over seeds, by the figure in column 'figure', among the method's settings "
            + fits
            + ("Raw rmse: the same setting's RMSE against the experiment's reference. " if own else "")
            + (
                f"CPU rows ({', '.join(cpu)}): timed on the Mitsuba backend, not comparable with the GL rows' times. "
                if cpu
                else ""
            )
            + f"Hypervolume: the area its settings dominate in {volume} below the reference point "
            f"{_reference_text(ref, axis)} (decades squared, larger is better)."
        ),
    )
    t.hidden = {f"{k}_{b:g}{u}" for b in budgets for k in ("setting", "uncertain", "uncertain_setting")}
    if not own:
        t.hidden |= {f"rmse_{b:g}{u}" for b in budgets}
    for method in _ordered(verdict, list(by_method)):
        settings = by_method[method]
        swept = a.swept.get(method, [])
        figure = verdict.figure.get(method, RMSE)
        raw: dict = {
            "method": method,
            "group": group_of(verdict, method),
            "figure": figure,
            "hypervolume": bu.settings_hypervolume(settings, ref) if ref else math.nan,
        }
        shown: dict = {}
        picked = []
        for b in budgets:
            key = f"{b:g}{u}"
            best = bu.best_within(settings, b)
            doubt = bu.better_uncertain(settings, b, best)
            raw[f"error_{key}"] = best.error if best else math.nan
            raw[f"rmse_{key}"] = best.mean(RMSE) if best else math.nan
            raw[f"setting_{key}"] = an.labelled_setting(best, swept) if best else None
            raw[f"uncertain_{key}"] = doubt.error if doubt else math.nan
            raw[f"uncertain_setting_{key}"] = an.labelled_setting(doubt, swept) if doubt else None
            cell = format_value(raw[f"error_{key}"])
            if best is not None and figure == RMSE_CALIBRATED and math.isfinite(best.mean("calibration_power")):
                cell += f" (p {best.mean('calibration_power'):.3g})"
            if doubt is not None:
                cell += f" ({UNCERTAIN} {format_value(doubt.error, 3)})"
            shown[f"error_{key}"] = cell
            picked += [s for s in (best, doubt) if s is not None]
        shown["figure"] = figure_label(figure, _powers(picked))
        t.add(raw, shown)
    flat = flat_baseline(a.rows)
    if math.isfinite(flat):
        row: dict = {"method": FLAT_IMAGE, "group": "-", "figure": RMSE_FLAT}
        text: dict = {"figure": f"{RMSE_FLAT} (baseline)", "hypervolume": "-"}
        for b in budgets:
            row[f"error_{b:g}{u}"] = row[f"rmse_{b:g}{u}"] = flat
            text[f"rmse_{b:g}{u}"] = ""  # its raw rmse is the figure: not shown twice
        t.add(row, text)
        t.caption += " " + FLAT_TEXT
    return t


def _reference_text(ref: bu.Reference | None, axis: bu.CostAxis) -> str:
    if ref is None:
        return "-"
    if not axis.counted:
        return ref.text()
    return f"({ref.time_ms:.4g} {axis.unit}, {ref.error:.4g})"


def _has_corrected(settings: dict[str, list[an.Setting]]) -> bool:
    for found in settings.values():
        for s in found:
            if CORRECTED_TIME in s.rows and math.isfinite(s.median(CORRECTED_TIME)):
                return True
    return False


def equal_error_table(run, a, axis: bu.CostAxis | None = None) -> Table | None:
    """Each method's cheapest setting to reach each target error by its own figure, on time and on a
    counted cost side by side: the fastest median time (with the load-corrected time in brackets in
    its cell where the run folder has one) and the least count on ``axis`` (default: the report's when it is counted,
    fetches per pixel when it is time), the report's axis first. The count's column is left out where
    no setting of the view has one."""
    axis = axis or chosen_axis(run)
    counted_axis = compared_axis(axis)
    verdict = view_verdict(run, a)
    targets = bu.error_targets(run.spec, verdict.raw)
    if not targets:
        return None
    corrected = _has_corrected(verdict.by_method)
    with_count = bu.has_count(verdict.by_method, counted_axis)
    count_first = axis.counted
    cname = counted_axis.name
    columns = [Column("method", "method"), Column("group", "group"), Column("figure", "figure")]
    for i, (e, _source) in enumerate(targets):
        # with a load-corrected time, it stands in the time's cell, in brackets (its own CSV column): one
        # column fewer a target keeps the table of four targets, time and count within the text column
        unit = "ms (corr.)" if corrected else "ms"
        time_cols = [Column(f"time_{i}", f"<= {e:.3g} {unit}" if not count_first else f"fastest {unit}", True)]
        if corrected:
            time_cols.append(Column(f"time_corrected_{i}", "load-corrected (ms)", True))
        count_cols = (
            [
                Column(
                    f"{cname}_{i}",
                    f"<= {e:.3g} {counted_axis.unit}" if count_first else f"fewest {counted_axis.unit}",
                    True,
                )
            ]
            if with_count
            else []
        )
        columns += [*count_cols, *time_cols] if count_first else [*time_cols, *count_cols]
        columns += [
            Column(f"time_high_{i}", f"95% high {i} (ms)", True),
            Column(f"rmse_{i}", "raw rmse", True),
            Column(f"setting_{i}", f"setting {i}"),
        ]
        if with_count:
            columns.append(Column(f"{cname}_setting_{i}", f"{cname} setting {i}"))
    cpu = [m for m in verdict.by_method if group_of(verdict, m) == CPU]
    count_text = (
        f" and the least {counted_axis.words} ({counted_axis.unit}: the seeds' mean of {counted_axis.column}), which "
        "need not be the fastest setting's"
        + (
            "; a static count of the compiled shaders, not the instructions a pixel executes (a loop counts once)"
            if counted_axis.name == "instructions"
            else ""
        )
        + (" (CPU rows have no count)." if cpu else ".")
        if with_count
        else "."
    )
    t = Table(
        f"equal_error__{slug(a.view.key)}",
        f"{a.view.title}: equal error, each method's cheapest setting to reach each error (its own figure)",
        columns,
        caption=(
            "Per target error, among the method's settings whose mean error over seeds, by the figure in column "
            "'figure', is at most the target ('-': none reaches it): the lowest median time (ms)"
            + count_text
            + " Targets: "
            + "; ".join(f"{e:.4g} ({source})" for e, source in targets)
            + ". Raw rmse: the fastest setting's RMSE against the experiment's reference."
            + (
                ' In brackets, the load-corrected time: the time scaled by the quiet calibration over the row\'s own (docs/timing.md, "Load-corrected time").'
                if corrected
                else ""
            )
            + (
                f" CPU rows ({', '.join(cpu)}): timed on the Mitsuba backend, not comparable with the GL rows' times."
                if cpu
                else ""
            )
        ),
    )
    t.hidden = {
        f"{k}_{i}" for i in range(len(targets)) for k in ("setting", "time_high", f"{cname}_setting", "time_corrected")
    }
    if not _uses_other_figures(verdict):
        t.hidden |= {f"rmse_{i}" for i in range(len(targets))}
    for method in _ordered(verdict, list(verdict.by_method)):
        settings = verdict.by_method[method]
        swept = a.swept.get(method, [])
        figure = verdict.figure.get(method, RMSE)
        raw: dict = {"method": method, "group": group_of(verdict, method), "figure": figure}
        picked = []
        for i, (e, _source) in enumerate(targets):
            fastest = bu.fastest_to(settings, e)
            raw[f"time_{i}"] = fastest.time_ms if fastest else math.nan
            raw[f"time_high_{i}"] = fastest.time_high if fastest else math.nan
            raw[f"rmse_{i}"] = fastest.mean(RMSE) if fastest else math.nan
            raw[f"setting_{i}"] = an.labelled_setting(fastest, swept) if fastest else None
            if corrected:
                raw[f"time_corrected_{i}"] = fastest.median(CORRECTED_TIME) if fastest else math.nan
            if with_count:
                cheapest = bu.cheapest_to(settings, e, counted_axis)
                raw[f"{cname}_{i}"] = cheapest.mean(str(counted_axis.column)) if cheapest else math.nan
                raw[f"{cname}_setting_{i}"] = an.labelled_setting(cheapest, swept) if cheapest else None
            if fastest is not None:
                picked.append(fastest)
        shown = {"figure": figure_label(figure, _powers(picked))}
        if corrected:
            for i in range(len(targets)):
                time, fixed = raw[f"time_{i}"], raw[f"time_corrected_{i}"]
                if math.isfinite(time) and math.isfinite(fixed):
                    shown[f"time_{i}"] = f"{format_value(time)} ({format_value(fixed)})"
        t.add(raw, shown)
    return t
