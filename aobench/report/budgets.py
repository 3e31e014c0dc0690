"""Methods compared at a fixed budget: the equal-time table (each method's best error within a time
budget), the equal-error table (each method's fastest time to reach an error), and the cross-scene
leaderboard (per method, the geometric mean over views of its error at each budget, its bootstrap
interval, its rank with ties, and its Pareto hypervolume in log time and log error).

Everything works on settings (``analysis.settings``: a method's rows with the seed averaged out),
so a lucky seed never wins a budget. A setting *fits* a budget only when the upper end of its time's
95% interval does; a budget inside the interval leaves it *uncertain*: not counted as fitting, but
shown (docs/reports.md, "Time budgets through timing noise"). The budgets are
``report: {budgets_ms: [...]}`` in the experiment file (the manifest's copy of it), else
``DEFAULT_BUDGETS_MS``; the target errors are ``report: {errors: [...]}``, else the errors of the
path tracer's own settings (so each column reads "as good as pathtraced at N spp").
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from aobench.errors import UserError
from aobench.report.analysis import PATH_TRACER, Setting, best_setting, pareto_front

# Frame-time budgets of real-time rendering: 1 ms (a slice of a 60 Hz frame) to 16 ms (all of it).
DEFAULT_BUDGETS_MS = (1.0, 2.0, 4.0, 8.0, 16.0)

# The hypervolume's reference point: this factor beyond the slowest setting of the view (so every
# measured setting adds area), and an error of 1 (RMSE and MAE of an accessibility in [0, 1] cannot
# exceed it; a metric that can is given the view's largest error instead).
HYPERVOLUME_TIME_FACTOR = 2.0
HYPERVOLUME_ERROR = 1.0


def _positive_list(spec: dict[str, Any], key: str) -> tuple[float, ...] | None:
    options = spec.get("report") or {}
    if not isinstance(options, dict):
        raise UserError(f"experiment_spec: report: expected a mapping, got {options!r}")
    value = options.get(key)
    if value is None:
        return None
    if not isinstance(value, list | tuple) or not value:
        raise UserError(f"experiment_spec: report.{key}: expected a list of numbers > 0, got {value!r}")
    out = []
    for item in value:
        if isinstance(item, bool) or not isinstance(item, int | float) or not (math.isfinite(item) and item > 0):
            raise UserError(f"experiment_spec: report.{key}: {item!r} is not a number > 0")
        out.append(float(item))
    return tuple(sorted(set(out)))


def budgets_ms(spec: dict[str, Any]) -> tuple[float, ...]:
    """The time budgets of the equal-time table and the leaderboard (ms, ascending)."""
    return _positive_list(spec, "budgets_ms") or DEFAULT_BUDGETS_MS


def error_targets(spec: dict[str, Any], by_method: dict[str, list[Setting]]) -> list[tuple[float, str]]:
    """The target errors of the equal-error table, each with where it comes from."""
    given = _positive_list(spec, "errors")
    if given is not None:
        return [(e, "report.errors") for e in given]
    pt = by_method.get(PATH_TRACER) or []
    out = []
    for s in sorted(pt, key=lambda s: -s.error):
        setting = s.key.strip("{}").replace('"', "").replace(": ", "=") or "its only setting"
        out.append((s.error, f"{PATH_TRACER} {setting}"))
    return out


def fits(setting: Setting, budget_ms: float) -> bool:
    """The setting's time fits the budget beyond doubt: the upper end of its 95% interval does (the
    median where a run folder has no interval, ``analysis.settings``)."""
    return setting.time_high <= budget_ms


def uncertain(setting: Setting, budget_ms: float) -> bool:
    """The budget falls inside the setting's 95% time interval: it may or may not fit."""
    return setting.time_low <= budget_ms < setting.time_high


def best_within(method_settings: list[Setting], budget_ms: float) -> Setting | None:
    """The best setting (lowest mean error; ties by the worst seed) whose time interval fits the budget."""
    return best_setting([s for s in method_settings if fits(s, budget_ms)])


def better_uncertain(method_settings: list[Setting], budget_ms: float, chosen: Setting | None) -> Setting | None:
    """The best setting the budget leaves uncertain, when it beats ``chosen`` (the best that fits, or
    None): what the method might reach within the budget if the timing noise were smaller."""
    best = best_setting([s for s in method_settings if uncertain(s, budget_ms)])
    if best is None or (chosen is not None and not best.error < chosen.error):
        return None
    return best


def fastest_to(method_settings: list[Setting], target: float) -> Setting | None:
    """The fastest setting whose mean error is at most ``target`` (ties: the lower error)."""
    reached = [s for s in method_settings if s.error <= target]
    return min(reached, key=lambda s: (s.time_ms, s.error)) if reached else None


# ---------------------------------------------------------------------------------------------------
# Hypervolume
# ---------------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class Reference:
    """The hypervolume's reference point (the worst corner of the box)."""

    time_ms: float
    error: float

    def text(self) -> str:
        return f"({self.time_ms:.4g} ms, {self.error:.4g})"


def reference_point(by_method: dict[str, list[Setting]]) -> Reference | None:
    every = [s for settings in by_method.values() for s in settings if s.time_ms > 0 and s.error > 0]
    if not every:
        return None
    slowest = max(s.time_ms for s in every)
    worst = max(s.error for s in every)
    return Reference(HYPERVOLUME_TIME_FACTOR * slowest, max(HYPERVOLUME_ERROR, worst))


def hypervolume(times: np.ndarray, errors: np.ndarray, ref: Reference) -> float:
    """The area that the points dominate below ``ref``, in decades of time x decades of error
    (log10 on both axes; larger is better): with the front sorted by time x_1 < x_2 < ... (so its
    errors y_1 > y_2 > ... fall), sum over i of (X - x_i)(y_{i-1} - y_i), y_0 = Y (Zitzler and
    Thiele 1998's S metric, swept in two dimensions). Points at or beyond ``ref`` add nothing."""
    times = np.asarray(times, float)
    errors = np.asarray(errors, float)
    keep = (times > 0) & (errors > 0) & (times < ref.time_ms) & (errors < ref.error)
    times, errors = times[keep], errors[keep]
    if not len(times):
        return 0.0
    front = pareto_front(times, errors)
    x = np.log10(times[front])
    y = np.log10(errors[front])
    big_x, big_y = math.log10(ref.time_ms), math.log10(ref.error)
    previous = np.concatenate([[big_y], y[:-1]])
    return float(np.sum((big_x - x) * (previous - y)))


def settings_hypervolume(method_settings: list[Setting], ref: Reference) -> float:
    return hypervolume(
        np.array([s.time_ms for s in method_settings]), np.array([s.error for s in method_settings]), ref
    )


# ---------------------------------------------------------------------------------------------------
# The cross-scene leaderboard
# ---------------------------------------------------------------------------------------------------


# The bootstrap behind the leaderboard's intervals: this many resamples of the views (and, within each
# view, of the chosen setting's seeds), from a generator seeded with this, so a report is reproducible.
BOOTSTRAP_RESAMPLES = 2000
BOOTSTRAP_SEED = 0
BOOTSTRAP_LEVEL = 0.95


@dataclass(frozen=True)
class Standing:
    """One method on the leaderboard."""

    method: str
    geomean: dict[float, float]  # budget -> geometric mean over the covered views (NaN: none)
    covered: dict[float, int]  # budget -> views where a setting fits the budget
    rank: dict[float, int | None]  # budget -> rank among methods covering every view (None: not ranked)
    hypervolume: float  # mean over the views it has settings in
    views: int  # views it has settings in
    low: dict[float, float] = field(default_factory=dict)  # budget -> the geometric mean's bootstrap interval
    high: dict[float, float] = field(default_factory=dict)
    tied: dict[float, bool] = field(default_factory=dict)  # budget -> another ranked method shares the rank
    uncertain: dict[float, int] = field(default_factory=dict)  # budget -> views where an uncertain setting beats the pick
    picks: dict[float, list[Setting]] = field(default_factory=dict, repr=False)  # budget -> the chosen setting per view

    def rank_text(self, budget: float) -> str:
        """'2', or '=2' when tied; '' when not ranked."""
        r = self.rank.get(budget)
        if r is None:
            return ""
        return f"={r}" if self.tied.get(budget) else str(r)


def geometric_mean(values: list[float]) -> float:
    values = [v for v in values if v > 0 and math.isfinite(v)]
    return float(math.exp(sum(math.log(v) for v in values) / len(values))) if values else math.nan


def _geomean_with_zeros(values: list[float]) -> float:
    """The geometric mean of non-negative values, 0 if one is 0 (a debiased error below what the
    reference resolves), NaN for none."""
    if not values:
        return math.nan
    if any(v <= 0 for v in values):
        return 0.0
    return geometric_mean(values)


def bootstrap_logs(picks: list[Setting], view_draws: np.ndarray, rng: np.random.Generator) -> np.ndarray:
    """Per resample, the log of the geometric mean over views of each view's mean error over seeds:
    the views resampled with replacement (``view_draws``: resamples x views, indices into ``picks``,
    the same draws for every method of a budget, so that two methods are compared on the same views)
    and, within each drawn view, the chosen setting's seeds (Efron and Tibshirani 1993, "An
    Introduction to the Bootstrap")."""
    n_resamples = view_draws.shape[0]
    per_view = np.empty((len(picks), n_resamples))
    for v, s in enumerate(picks):
        errors = np.asarray(s.seed_errors or (s.error,), float)
        if len(errors) == 1:
            per_view[v] = errors[0]
        else:
            per_view[v] = errors[rng.integers(0, len(errors), size=(n_resamples, len(errors)))].mean(axis=1)
    with np.errstate(divide="ignore"):
        logs = np.log(np.maximum(per_view, 0.0))
    return logs[view_draws, np.arange(n_resamples)[:, None]].mean(axis=1)  # resample r: its drawn views at r


def _quantiles(values: np.ndarray, level: float = BOOTSTRAP_LEVEL) -> tuple[float, float]:
    """The percentile interval (Efron and Tibshirani 1993, ch. 13)."""
    tail = (1 - level) / 2
    with np.errstate(invalid="ignore"):
        low, high = np.quantile(values, [tail, 1 - tail])
    return float(low), float(high)


def better_beyond_doubt(logs_a: np.ndarray, logs_b: np.ndarray) -> bool:
    """Method a's error is below method b's beyond the bootstrap's doubt: the 95% interval of their
    ratio (a paired comparison, on the same resampled views) lies wholly below 1. Paired, because
    the views' own difficulty moves both methods alike: their separate intervals mostly measure
    how the views differ, and overlap even where one method wins on every view."""
    with np.errstate(invalid="ignore"):
        diff = logs_a - logs_b
    diff = np.where(np.isnan(diff), 0.0, diff)  # both 0 (log -inf) on a resample: no difference
    return _quantiles(diff)[1] < 0


def tied_ranks(logs: dict[str, np.ndarray]) -> dict[str, tuple[int, bool]]:
    """Ranks with ties from the bootstrap: a method's rank is 1 + the number of methods better than
    it beyond doubt (:func:`better_beyond_doubt`); methods the bootstrap does not tell apart share
    ranks, and a rank two methods share is a tie ('=2')."""
    ranks = {m: 1 + sum(1 for o in logs if o != m and better_beyond_doubt(logs[o], logs[m])) for m in logs}
    counts: dict[int, int] = {}
    for r in ranks.values():
        counts[r] = counts.get(r, 0) + 1
    return {m: (r, counts[r] > 1) for m, r in ranks.items()}


def leaderboard(
    views: dict[str, dict[str, list[Setting]]],
    budgets: tuple[float, ...],
    *,
    resamples: int = BOOTSTRAP_RESAMPLES,
    seed: int = BOOTSTRAP_SEED,
    reference_views: dict[str, dict[str, list[Setting]]] | None = None,
) -> list[Standing]:
    """Per method (in order of first appearance): at each budget the geometric mean over views of
    its best error among the settings that fit the budget (``fits``), its bootstrap interval over
    views and seeds (:func:`bootstrap_logs`; ``resamples``, ``seed``), and its rank with ties
    (:func:`tied_ranks`, on the same resamples) among the methods that fit the budget on
    every view (a method that misses a view is not ranked, since a mean over fewer views does not
    compare); the views where a setting the budget leaves uncertain would do better; and its mean
    hypervolume over its views, below each view's reference point from ``reference_views`` (every
    method of the view, as its equal-time table has them; default ``views``)."""
    view_keys = list(views)
    n_views = len(view_keys)
    methods = list(dict.fromkeys(m for by_method in views.values() for m in by_method))
    refs = {v: reference_point((reference_views or views).get(v) or by_method) for v, by_method in views.items()}
    out: dict[str, dict[str, Any]] = {}
    for method in methods:
        entry: dict[str, Any] = {"geomean": {}, "covered": {}, "uncertain": {}, "picks": {}}
        for b in budgets:
            picks, doubtful = [], 0
            for by_method in views.values():
                settings = by_method.get(method) or []
                best = best_within(settings, b)
                if best is not None:
                    picks.append(best)
                if better_uncertain(settings, b, best) is not None:
                    doubtful += 1
            entry["geomean"][b] = _geomean_with_zeros([s.error for s in picks])
            entry["covered"][b] = len(picks)
            entry["uncertain"][b] = doubtful
            entry["picks"][b] = picks
        volumes = [
            settings_hypervolume(by_method[method], ref)
            for v, by_method in views.items()
            if by_method.get(method) and (ref := refs[v]) is not None
        ]
        entry["hypervolume"] = float(np.mean(volumes)) if volumes else math.nan
        entry["views"] = len(volumes)
        entry.update(low={}, high={}, rank={b: None for b in budgets}, tied={b: False for b in budgets})
        out[method] = entry
    for i, b in enumerate(budgets):
        ranked = [m for m in methods if out[m]["covered"][b] == n_views and math.isfinite(out[m]["geomean"][b])]
        rng = np.random.default_rng([seed, i])
        draws = rng.integers(0, n_views, size=(resamples, n_views)) if n_views else np.zeros((resamples, 0), int)
        logs = {}
        for m in methods:
            out[m]["low"][b] = out[m]["high"][b] = math.nan
            if m in ranked:
                logs[m] = bootstrap_logs(out[m]["picks"][b], draws, rng)
                low, high = _quantiles(logs[m])
                out[m]["low"][b], out[m]["high"][b] = math.exp(low), math.exp(high)
        for m, (r, tie) in tied_ranks(logs).items():
            out[m]["rank"][b], out[m]["tied"][b] = r, tie
    return [
        Standing(
            m,
            e["geomean"],
            e["covered"],
            e["rank"],
            e["hypervolume"],
            e["views"],
            e["low"],
            e["high"],
            e["tied"],
            e["uncertain"],
            e["picks"],
        )
        for m, e in out.items()
    ]


# ---------------------------------------------------------------------------------------------------
# Cost axes: time, or a counted cost in its place (docs/reports.md, "Cost axes")
# ---------------------------------------------------------------------------------------------------

FETCH_COLUMN = "fetches_px_mean"  # counted by the shader (docs/timing.md, "Counted cost")
INSTRUCTION_COLUMN = "shader_instructions"
FETCH_DISAGREE_RATIO = 1.1  # counts that differ by less than 10% are not read as an order


@dataclass(frozen=True)
class CostAxis:
    """What a budget, an equal-error column and a plot's x axis measure: the time, or a counted cost
    of each setting (the seeds' mean of ``column``; a count has no interval)."""

    name: str  # "time", "fetches", "instructions": the report's --cost
    column: str | None  # the row's column; None: the time (analysis.TIME_COLUMN with its interval)
    unit: str  # in table headers: "<= 4 fetches/px"
    key: str  # the suffix of the tables' CSV columns: "error_4fpx"
    words: str  # in sentences: "fetches per pixel"
    axis_label: str  # a plot's x axis (log scale)

    @property
    def counted(self) -> bool:
        return self.column is not None


TIME_AXIS = CostAxis("time", None, "ms", "ms", "time", "time per frame, median (ms, log scale); bars: 95% interval")
FETCH_AXIS = CostAxis(
    "fetches", FETCH_COLUMN, "fetches/px", "fpx", "fetches per pixel",
    "texture fetches per hit pixel, counted (log scale)",
)  # fmt: skip
# A static count (aobench/cost.py shader_instructions): the compiled fragment programs' size, not the
# instructions a pixel executes, which llvmpipe cannot report (Mesa 22.3 release builds print no
# statistics) and which a loop's trip count multiplies; so it ranks code size, said wherever it is used.
INSTRUCTION_AXIS = CostAxis(
    "instructions", INSTRUCTION_COLUMN, "instr.", "ins", "static shader instructions",
    "SPIR-V instructions of the compiled shaders, static: a loop counts once (log scale)",
)  # fmt: skip
COST_AXES = {a.name: a for a in (TIME_AXIS, FETCH_AXIS, INSTRUCTION_AXIS)}


def cost_axis(name: str) -> CostAxis:
    if name not in COST_AXES:
        raise UserError(f"--cost: {name!r}: expected one of {', '.join(COST_AXES)}")
    return COST_AXES[name]


def axis_settings(by_method: dict[str, list[Setting]], axis: CostAxis) -> dict[str, list[Setting]]:
    """Each setting with its cost on ``axis`` in place of the time (the seeds' mean of the counted
    column, low = high = the value); settings without a count (Mitsuba rows, runs stored before the
    count) are left out, and so are methods left with none. The time axis: ``by_method`` itself."""
    import dataclasses

    if axis.column is None:
        return by_method
    out: dict[str, list[Setting]] = {}
    for method, settings in by_method.items():
        moved = []
        for s in settings:
            f = s.mean(axis.column)
            if math.isfinite(f) and f > 0:
                moved.append(dataclasses.replace(s, time_ms=f, time_low=f, time_high=f))
        if moved:
            out[method] = moved
    return out


MAX_COUNTED_BUDGETS = 5  # as many as the time budgets: a leaderboard of five budgets fits the 1280-px page


def counted_budgets(views: dict[str, dict[str, list[Setting]]]) -> tuple[float, ...]:
    """Budgets for a counted cost (settings moved by :func:`axis_settings`): powers of two from the
    first at or above the cheapest setting's count (so the cheapest fits the lowest budget) to the
    first at or above the dearest one's, at most MAX_COUNTED_BUDGETS of them: where the counts span
    more powers of two, every second (third, ...) one down from the top, so that each budget holds the
    settings that cost at most that much and the cheapest still fit the lowest."""
    counts = [s.time_ms for by_method in views.values() for settings in by_method.values() for s in settings]
    if not counts:
        return ()
    low, high = math.ceil(math.log2(min(counts))), math.ceil(math.log2(max(counts)))
    step = max(1, math.ceil((high - low) / (MAX_COUNTED_BUDGETS - 1)))
    exponents = [high - step * i for i in range(MAX_COUNTED_BUDGETS) if high - step * i >= low]
    return tuple(float(2**k) for k in sorted(exponents))


fetch_budgets = counted_budgets


def axis_budgets(spec: dict[str, Any], views: dict[str, dict[str, list[Setting]]], axis: CostAxis) -> tuple[float, ...]:
    """The budgets on ``axis``: the experiment's time budgets (:func:`budgets_ms`), or powers of two
    around the counts of ``views`` (already moved onto the axis)."""
    return budgets_ms(spec) if axis.column is None else counted_budgets(views)


def has_count(by_method: dict[str, list[Setting]], axis: CostAxis) -> bool:
    """Some setting has a count on ``axis`` (a run stored before the counts has none)."""
    if axis.column is None:
        return True
    return any(math.isfinite(s.mean(axis.column)) for settings in by_method.values() for s in settings)


def cheapest_to(method_settings: list[Setting], target: float, axis: CostAxis) -> Setting | None:
    """The setting of least cost on ``axis`` whose mean error is at most ``target`` (ties: the lower
    error); settings without a count are not candidates."""
    if axis.column is None:
        return fastest_to(method_settings, target)
    costed = [(s.mean(axis.column), s) for s in method_settings if s.error <= target]
    costed = [(c, s) for c, s in costed if math.isfinite(c)]
    return min(costed, key=lambda cs: (cs[0], cs[1].error))[1] if costed else None


@dataclass(frozen=True)
class Disagreement:
    """Two settings of different methods on one view that time and a counted cost order oppositely."""

    view: str
    faster: Setting  # beyond its time interval faster than ``slower``...
    slower: Setting  # ...which costs at least FETCH_DISAGREE_RATIO x less on the counted axis


def order_disagreements(views: dict[str, dict[str, list[Setting]]], axis: CostAxis = FETCH_AXIS) -> list[Disagreement]:
    """The pairs of settings (of different methods, on the same view) whose order by time and by the
    counted cost of ``axis`` is opposite: one's whole time interval below the other's, while it costs
    at least FETCH_DISAGREE_RATIO x more. Largest disagreement first (the product of the time ratio
    and the cost ratio)."""
    column = axis.column or FETCH_COLUMN
    found: list[tuple[float, Disagreement]] = []
    for view, by_method in views.items():
        every = [(m, s, s.mean(column)) for m, settings in by_method.items() for s in settings]
        every = [(m, s, f) for m, s, f in every if math.isfinite(f) and f > 0 and s.time_ms > 0]
        for ma, a, fa in every:
            for mb, b, fb in every:
                if ma != mb and a.time_high < b.time_low and fa >= FETCH_DISAGREE_RATIO * fb:
                    found.append((math.log(b.time_ms / a.time_ms) + math.log(fa / fb), Disagreement(view, a, b)))
    found.sort(key=lambda x: -x[0])
    return [d for _, d in found]


def cheapest_order(by_method: dict[str, list[Setting]], target: float, axis: CostAxis) -> list[tuple[str, float]]:
    """The methods that reach ``target`` by their least cost on ``axis`` to reach it, cheapest first."""
    found = []
    for m, settings in by_method.items():
        s = cheapest_to(settings, target, axis)
        if s is not None:
            found.append((m, s.time_ms if axis.column is None else s.mean(axis.column)))
    return sorted(found, key=lambda mc: (mc[1], mc[0]))
