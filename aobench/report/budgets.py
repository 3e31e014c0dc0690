"""Methods compared at a fixed budget: the equal-time table (each method's best error within a time
budget), the equal-error table (each method's fastest time to reach an error), and the cross-scene
leaderboard (per method, the geometric mean over views of its error at each budget, its rank, and
its Pareto hypervolume in log time and log error).

Everything works on settings (``analysis.settings``: a method's rows with the seed averaged out),
so a lucky seed never wins a budget. The budgets are ``report: {budgets_ms: [...]}`` in the
experiment file (the manifest's copy of it), else ``DEFAULT_BUDGETS_MS``; the target errors are
``report: {errors: [...]}``, else the errors of the path tracer's own settings (so each column
reads "as good as pathtraced at N spp").
"""

from __future__ import annotations

import math
from dataclasses import dataclass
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


def best_within(method_settings: list[Setting], budget_ms: float) -> Setting | None:
    """The best setting (lowest mean error; ties by the worst seed) whose median time is within the budget."""
    return best_setting([s for s in method_settings if s.time_ms <= budget_ms])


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


@dataclass(frozen=True)
class Standing:
    """One method on the leaderboard."""

    method: str
    geomean: dict[float, float]  # budget -> geometric mean over the covered views (NaN: none)
    covered: dict[float, int]  # budget -> views where a setting fits the budget
    rank: dict[float, int | None]  # budget -> rank among methods covering every view (None: not ranked)
    hypervolume: float  # mean over the views it has settings in
    views: int  # views it has settings in


def geometric_mean(values: list[float]) -> float:
    values = [v for v in values if v > 0 and math.isfinite(v)]
    return float(math.exp(sum(math.log(v) for v in values) / len(values))) if values else math.nan


def leaderboard(views: dict[str, dict[str, list[Setting]]], budgets: tuple[float, ...]) -> list[Standing]:
    """Per method (in order of first appearance): at each budget the geometric mean over views of
    its best error within the budget, and its rank by that mean among the methods that fit the
    budget on every view (ties share the better rank; a method that misses a view is not ranked,
    since a mean over fewer views does not compare); and its mean hypervolume over its views."""
    n_views = len(views)
    methods = list(dict.fromkeys(m for by_method in views.values() for m in by_method))
    refs = {v: reference_point(by_method) for v, by_method in views.items()}
    rows = []
    for method in methods:
        geomean, covered = {}, {}
        for b in budgets:
            errors = []
            for by_method in views.values():
                best = best_within(by_method.get(method) or [], b)
                if best is not None:
                    errors.append(best.error)
            geomean[b] = geometric_mean(errors)
            covered[b] = len(errors)
        volumes = [
            settings_hypervolume(by_method[method], ref)
            for v, by_method in views.items()
            if by_method.get(method) and (ref := refs[v]) is not None
        ]
        rows.append((method, geomean, covered, float(np.mean(volumes)) if volumes else math.nan, len(volumes)))
    ranks: dict[str, dict[float, int | None]] = {m: {} for m in methods}
    for b in budgets:
        ranked = sorted((g[b], m) for m, g, c, _, _ in rows if c[b] == n_views and math.isfinite(g[b]))
        for m, _g, _c, _, _ in rows:
            ranks[m][b] = None
        for value, m in ranked:
            ranks[m][b] = 1 + sum(1 for other, _ in ranked if other < value)
    return [Standing(m, g, c, ranks[m], hv, nv) for m, g, c, hv, nv in rows]
