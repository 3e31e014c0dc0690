"""What the report computes from the stored rows: settings (a method's rows with the seed averaged
out), best and default settings, Pareto fronts, the path tracer's speed-up at equal error with its
interval, and the series of the parameter sweeps.

Everything here works on the results table (pandas) as stored; nothing is rendered or re-scored.
"""

from __future__ import annotations

import functools
import json
import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np

# The error every "best", Pareto front and speed-up is judged by: the headline metric of rendering
# papers and of `aobench run`'s own summary. When an experiment did not compute it, the first of the
# others that it did.
PRIMARY_METRICS = ("rmse", "mae", "mse", "relmse")
TIME_COLUMN = "time_ms_median"

# The method whose time-against-error curve gives the speed-up at equal error (docs/definition.md, "The AO definition and the ground truth": the
# reference's own estimator at a fixed sample count).
PATH_TRACER = "pathtraced"

# Parameters whose values are repetitions, not settings: sweeps show the spread over them.
SEED_PARAMS = ("seed",)


def primary_metric(table) -> str | None:
    for name in PRIMARY_METRICS:
        if name in table.columns and table[name].notna().any():
            return name
    return None


def ok_rows(table, metric: str | None):
    """Rows that ran and were scored: status ok, a finite error and a finite time."""
    if table.empty or metric is None:
        return table.iloc[0:0]
    keep = table["status"].eq("ok")
    keep &= np.isfinite(table[metric].astype(float))
    if TIME_COLUMN in table.columns:
        keep &= np.isfinite(table[TIME_COLUMN].astype(float))
    return table[keep]


def params_of(row) -> dict[str, Any]:
    return json.loads(row["params"])


def swept_params(method_rows) -> list[str]:
    """The parameters whose value differs between a method's rows, in declaration order."""
    return list(_swept(tuple(method_rows["params"])))


@functools.lru_cache(maxsize=256)
def _swept(params: tuple[str, ...]) -> tuple[str, ...]:
    # memoised: the report asks again for every table row of a method
    settings = [json.loads(p) for p in params]
    names = list(dict.fromkeys(k for s in settings for k in s))
    return tuple(k for k in names if len({json.dumps(s.get(k), sort_keys=True) for s in settings}) > 1)


def setting_text(params: dict[str, Any], swept: list[str]) -> str:
    """The swept parameters of one setting: 'directions=8, jitter=hash, seed=0'; 'default' if none."""
    return ", ".join(f"{k}={_value_text(params.get(k))}" for k in swept if k in params) or "the only setting"


def labelled_setting(s: Setting, swept: list[str]) -> str:
    """A setting as the report's tables name it: its swept parameters but the seeds, then how many
    seeds its errors are the mean over ('directions=8 (2 seeds)')."""
    text = setting_text(params_of(s.row), [k for k in swept if k not in SEED_PARAMS])
    return text + (f" ({s.seeds} seeds)" if s.seeds > 1 else "")


def _value_text(value: Any) -> str:
    if isinstance(value, bool):
        return "on" if value else "off"
    if isinstance(value, float):
        return f"{value:g}"
    return str(value)


def best_row(method_rows, metric: str):
    """The row with the lowest error (ties: the faster one)."""
    rows = method_rows.sort_values([metric, TIME_COLUMN], kind="stable") if TIME_COLUMN in method_rows else method_rows
    return rows.iloc[0] if len(rows) else None


# ---------------------------------------------------------------------------------------------------
# Settings: a method's rows with the seed averaged out
# ---------------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class Setting:
    """One parameter setting of a method over its seeds: the mean error (what "best" is judged by,
    so a lucky seed never wins), the spread over seeds, and the time with its 95% interval.

    ``time_ms`` is the median of the seeds' median times; ``time_low``/``time_high`` the union of
    their intervals (the lowest ``time_ms_ci_low``, the highest ``time_ms_ci_high``), so the
    interval is never narrower than one measurement's. ``row`` is the seed whose error lies
    nearest the mean (a typical image for the grid)."""

    method: str
    key: str  # the parameters without the seed, as canonical JSON
    error: float  # mean over seeds
    error_min: float
    error_max: float
    seeds: int
    time_ms: float
    time_low: float
    time_high: float
    frame: Any = field(repr=False)  # the method's scored rows, grouped by setting (pandas DataFrame)
    span: tuple[int, int] = (0, 0)  # this setting's rows in ``frame``
    typical: int = 0  # the seed whose error lies nearest the mean, within the span
    seed_errors: tuple[float, ...] = ()  # each seed's error, in row order (what a bootstrap over seeds resamples)

    # The rows are sliced out of ``frame`` when asked for: most settings are only plotted and
    # tabulated from the numbers above, and a slice of the wide results table costs more than they do.
    @functools.cached_property
    def rows(self):
        """Every seed's row (pandas DataFrame)."""
        return self.frame.iloc[self.span[0] : self.span[1]]

    @functools.cached_property
    def row(self):
        """The typical seed's row (pandas Series)."""
        return self.frame.iloc[self.span[0] + self.typical]

    def mean(self, column: str) -> float:
        """The mean over seeds of another stored column (a metric)."""
        if column not in self.rows:
            return math.nan
        values = self.rows[column].to_numpy(float)
        values = values[np.isfinite(values)]
        return float(values.mean()) if values.size else math.nan

    def median(self, column: str) -> float:
        """The median over seeds of another stored column (a time, as ``time_ms`` is of the medians)."""
        if column not in self.rows:
            return math.nan
        values = self.rows[column].to_numpy(float)
        values = values[np.isfinite(values)]
        return float(np.median(values)) if values.size else math.nan

    @property
    def relative_half_width(self) -> float:
        """The wider side of the time interval over the median (docs/timing.md, "Timing": the protocol's
        rel_ci bounds it when the timing converged)."""
        if not (self.time_ms > 0):
            return math.nan
        return max(self.time_ms - self.time_low, self.time_high - self.time_ms) / self.time_ms


def settings(method_rows, metric: str) -> list[Setting]:
    """The scored settings of one method's rows, in the order of their first row."""
    scored = ok_rows(method_rows, metric)
    groups: dict[str, list[int]] = {}
    for i, params in enumerate(scored["params"]):
        key = json.dumps({k: v for k, v in json.loads(params).items() if k not in SEED_PARAMS}, sort_keys=True)
        groups.setdefault(key, []).append(i)
    # One take for every group (stable: each group keeps its rows' order), then a slice per group:
    # a take per group on the many-column results table was most of this function's time.
    order = np.array([i for positions in groups.values() for i in positions], dtype=np.int64)
    ordered = scored.iloc[order]
    ends = np.cumsum([len(p) for p in groups.values()])
    all_errors = ordered[metric].to_numpy(float)
    all_times = ordered[TIME_COLUMN].to_numpy(float)
    all_low = _column(ordered, "time_ms_ci_low", all_times)
    all_high = _column(ordered, "time_ms_ci_high", all_times)
    methods = ordered["method"].to_numpy()
    out = []
    for key, end, positions in zip(groups, ends, groups.values(), strict=True):
        start = int(end) - len(positions)
        errors, times = all_errors[start:end], all_times[start:end]
        mean = float(errors.mean())
        out.append(
            Setting(
                str(methods[start]),
                key,
                mean,
                float(errors.min()),
                float(errors.max()),
                len(positions),
                float(np.median(times)),
                float(np.min(all_low[start:end])),
                float(np.max(all_high[start:end])),
                ordered,
                (start, int(end)),
                int(np.argmin(np.abs(errors - mean))),
                tuple(float(e) for e in errors),
            )
        )
    return out


def _column(rows, name: str, fallback: np.ndarray) -> np.ndarray:
    """A stored interval bound, the median where a row lacks it (a run folder from before intervals)."""
    if name not in rows:
        return fallback
    values = rows[name].to_numpy(float)
    return np.where(np.isfinite(values), values, fallback)


def best_setting(method_settings: list[Setting]) -> Setting | None:
    """The lowest mean error over seeds; of equal means, the lower worst seed, then plan order:
    judged by error only, never by time."""
    if not method_settings:
        return None
    order = sorted(range(len(method_settings)), key=lambda i: (method_settings[i].error, method_settings[i].error_max, i))
    return method_settings[order[0]]


def settings_front(method_settings: list[Setting]) -> list[Setting]:
    """The settings on the Pareto front of median time against mean error, by time."""
    times = np.array([s.time_ms for s in method_settings], float)
    errors = np.array([s.error for s in method_settings], float)
    return [method_settings[i] for i in pareto_front(times, errors)]


@dataclass(frozen=True)
class DefaultSetting:
    row: Any  # the row (pandas Series) or None
    kind: str  # "default", "nearest" (the sweep lacks the declared defaults) or "unknown"
    differs: tuple[str, ...] = ()  # for "nearest": the parameters that differ from the defaults

    @property
    def label(self) -> str:
        if self.kind == "default":
            return "default"
        if self.kind == "nearest":
            return "nearest to default (differs in " + ", ".join(self.differs) + ")"
        return "default unknown"


def default_row(method_rows, defaults: dict[str, Any] | None) -> DefaultSetting:
    """The row whose setting is the method's declared defaults (resolved against the AO definition).

    A sweep need not contain the defaults: then the row that differs from them in the fewest
    parameters (ties: the lowest error, the order of the rows), labelled as such."""
    if defaults is None or not len(method_rows):
        return DefaultSetting(None, "unknown")
    best: tuple[int, int] | None = None
    chosen = None
    differs: tuple[str, ...] = ()
    for position, (_, row) in enumerate(method_rows.iterrows()):
        params = params_of(row)
        diff = tuple(k for k in defaults if json.dumps(params.get(k)) != json.dumps(defaults[k]))
        score = (len(diff), position)
        if best is None or score < best:
            best, chosen, differs = score, row, diff
    return DefaultSetting(chosen, "default" if not differs else "nearest", differs)


# ---------------------------------------------------------------------------------------------------
# Pareto fronts
# ---------------------------------------------------------------------------------------------------


def pareto_front(times: np.ndarray, errors: np.ndarray) -> np.ndarray:
    """Indices of the non-dominated points (no other point is at most as slow and at most as wrong,
    and better in one), sorted by time. Of identical points the first is kept."""
    times = np.asarray(times, float)
    errors = np.asarray(errors, float)
    order = np.lexsort((errors, times))  # by time, then error
    front = []
    best = math.inf
    for i in order:
        if errors[i] < best:
            front.append(i)
            best = errors[i]
    return np.asarray(front, dtype=int)


# ---------------------------------------------------------------------------------------------------
# Speed-up over the path tracer at equal error
# ---------------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class SpeedUp:
    """How much faster a method is than the path tracer at the same error.

    ``kind``: ``interpolated`` (the method's error lies on the path tracer's curve: ``speedup`` is
    the ratio of the path tracer's interpolated time to the method's time); ``lower_bound`` (the
    method's error is below the path tracer's lowest: the path tracer would need more than its
    slowest measured time, so ``speedup`` is a lower bound); ``upper_bound`` (above the path
    tracer's highest error: its cheapest setting is already better, ``speedup`` is an upper
    bound); ``none`` (no curve, or no usable time or error)."""

    kind: str
    speedup: float = math.nan
    path_tracer_time_ms: float = math.nan
    low: float = math.nan  # the speed-up's interval, from the timing intervals (see speedup_at_equal_error)
    high: float = math.nan

    def interval_text(self) -> str:
        return f" [{self.low:.3g}, {self.high:.3g}]" if math.isfinite(self.low) and math.isfinite(self.high) else ""

    def text(self) -> str:
        if self.kind == "interpolated":
            return f"{self.speedup:.3g}x{self.interval_text()}"
        if self.kind == "lower_bound":
            return f">= {self.speedup:.3g}x{self.interval_text()} (error below the path tracer's curve)"
        if self.kind == "upper_bound":
            return f"<= {self.speedup:.3g}x{self.interval_text()} (error above the path tracer's curve)"
        return "-"


@dataclass(frozen=True)
class Curve:
    """A time-against-error curve: the Pareto front of a method's settings, sorted by time (so the
    error falls along it); ``time_low``/``time_high``: each point's 95% time interval."""

    time_ms: np.ndarray
    error: np.ndarray
    time_low: np.ndarray | None = None
    time_high: np.ndarray | None = None

    def __len__(self) -> int:
        return len(self.time_ms)

    def bound(self, side: str) -> np.ndarray:
        values = self.time_low if side == "low" else self.time_high
        return self.time_ms if values is None else values


def path_tracer_curve(view_rows, metric: str) -> Curve | None:
    """The path tracer's settings front (seeds averaged) with positive times and errors."""
    usable = [s for s in settings(view_rows[view_rows["method"] == PATH_TRACER], metric) if s.time_ms > 0 and s.error > 0]
    if not usable:
        return None
    front = settings_front(usable)
    return Curve(
        np.array([s.time_ms for s in front]),
        np.array([s.error for s in front]),
        np.array([s.time_low for s in front]),
        np.array([s.time_high for s in front]),
    )


def speedup_at_equal_error(
    time_ms: float, error: float, curve: Curve | None, time_low: float | None = None, time_high: float | None = None
) -> SpeedUp:
    """The path tracer's time at ``error``, interpolated on its own curve, over ``time_ms``.

    Interpolated linearly in log time against log error: a Monte Carlo estimator's RMSE falls as
    time^(-1/2), a straight line on those axes, so between two measured sample counts the
    interpolation is exact for an ideal estimator (linear in the error itself it would overstate
    the time between the points). Outside the measured errors nothing is extrapolated: the
    speed-up is given as a bound and says so.

    The interval: the same interpolation through the low ends of the path tracer's time
    intervals over the high end of the method's (``time_high``), and the high ends over the low
    end; the interpolation is monotone in each point's time, so these bound every speed-up the
    timing intervals allow (without them, the interval collapses to the speed-up)."""
    if curve is None or not len(curve) or not (time_ms > 0) or not (error > 0):
        return SpeedUp("none")
    t_low = time_ms if time_low is None or not (time_low > 0) else float(time_low)
    t_high = time_ms if time_high is None or not math.isfinite(time_high) else float(time_high)
    lo, hi = float(curve.error.min()), float(curve.error.max())
    if error < lo:
        at = {side: float(curve.bound(side).max()) for side in ("low", "high")}
        kind, pt = "lower_bound", math.nan
        value = float(curve.time_ms.max()) / time_ms
    elif error > hi:
        at = {side: float(curve.bound(side).min()) for side in ("low", "high")}
        kind, pt = "upper_bound", math.nan
        value = float(curve.time_ms.min()) / time_ms
    else:
        # np.interp needs increasing x: reverse the falling log error.
        log_e = np.log(curve.error)[::-1]

        def interp(times: np.ndarray) -> float:
            return float(np.exp(np.interp(math.log(error), log_e, np.log(times)[::-1])))

        pt = interp(curve.time_ms)
        at = {side: interp(curve.bound(side)) for side in ("low", "high")}
        kind, value = "interpolated", pt / time_ms
    return SpeedUp(kind, value, pt, at["low"] / t_high, at["high"] / t_low)


# ---------------------------------------------------------------------------------------------------
# Parameter sweeps
# ---------------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class SweepLine:
    """One line of a sweep plot: the error against one parameter for fixed other parameters
    (a jitter mode, a kernel), aggregated over seeds."""

    label: str
    x: np.ndarray
    mean: np.ndarray
    low: np.ndarray  # min over seeds
    high: np.ndarray  # max over seeds
    seeds: np.ndarray  # how many distinct seeds per x (a point is one setting; its rows differ by seed only)
    points_x: np.ndarray  # every row: x, error
    points_y: np.ndarray


@dataclass(frozen=True)
class Sweep:
    method: str
    parameter: str
    partners: tuple[str, ...]  # parameters zipped with it (they advance together)
    lines: tuple[SweepLine, ...]


def zip_partners(spec: dict[str, Any], method: str) -> dict[str, tuple[str, ...]]:
    """For each parameter of ``method`` zipped in the experiment file, the others of its zip group."""
    out: dict[str, tuple[str, ...]] = {}
    for entry in spec.get("methods") or []:
        if entry.get("name") != method:
            continue
        for group in entry.get("zip") or []:
            for name in group:
                out[name] = tuple(dict.fromkeys([*out.get(name, ()), *(g for g in group if g != name)]))
    return out


def sweeps(method_rows, metric: str, spec: dict[str, Any]) -> list[Sweep]:
    """One sweep per swept numeric parameter (directions, steps, samples, spp, radius...) of a method;
    zipped parameters share one sweep, named after the first. Lines: one per combination of the
    other swept parameters (jitter or noise mode, kernel...), seeds excepted; the band is the
    spread over seeds."""
    method = str(method_rows["method"].iloc[0]) if len(method_rows) else ""
    settings = [json.loads(p) for p in method_rows["params"]]
    swept = swept_params(method_rows)
    partners = zip_partners(spec, method)
    numeric = [
        k
        for k in swept
        if k not in SEED_PARAMS
        and all(isinstance(s.get(k), int | float) and not isinstance(s.get(k), bool) for s in settings)
    ]
    out = []
    done: set[str] = set()
    errors = method_rows[metric].to_numpy(float)
    for name in numeric:
        if name in done:
            continue
        group = partners.get(name, ())
        done |= {name, *group}
        others = [k for k in swept if k != name and k not in group and k not in SEED_PARAMS]
        # A point is one setting: every swept parameter but the seed fixed. A zip that repeats a value of
        # ``name`` (directions [4, 8, 8, 16] with steps [4, 4, 8, 8]) puts two settings at one x; its
        # partners then key the lines too, so that 8 x 4 and 8 x 8 stay two points.
        partner_values: dict[float, set[tuple]] = {}
        for setting in settings:
            partner_values.setdefault(float(setting[name]), set()).add(tuple(_value_text(setting.get(g)) for g in group))
        keys = others + (list(group) if any(len(v) > 1 for v in partner_values.values()) else [])
        lines: dict[str, dict[float, list[tuple[tuple, float]]]] = {}
        for setting, err in zip(settings, errors, strict=True):
            label = ", ".join(f"{k}={_value_text(setting.get(k))}" for k in keys) or method
            seed = tuple(_value_text(setting.get(k)) for k in SEED_PARAMS)
            lines.setdefault(label, {}).setdefault(float(setting[name]), []).append((seed, float(err)))
        built = []
        for label, by_x in lines.items():
            xs = np.array(sorted(by_x))
            values = [np.asarray([e for _seed, e in by_x[x]]) for x in xs]
            seeds = [len({seed for seed, _e in by_x[x]}) for x in xs]  # distinct seeds, not rows
            built.append(
                SweepLine(
                    label,
                    xs,
                    np.array([v.mean() for v in values]),
                    np.array([v.min() for v in values]),
                    np.array([v.max() for v in values]),
                    np.array(seeds),
                    np.concatenate([[x] * len(v) for x, v in zip(xs, values, strict=True)]),
                    np.concatenate(values),
                )
            )
        out.append(Sweep(method, name, tuple(group), tuple(built)))
    return out
