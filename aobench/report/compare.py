"""Comparing two runs: errors and times side by side, per view, matched by method and setting.

Timings measured on different machines or renderers do not compare (docs/timing.md, "Timing": never compare
timings across devices without saying so): such a comparison is refused unless asked for with
``allow_mixed_devices``, and then every table and plot says which device timed what. On the same
device, the runs are called "the same machine" only when their calibration kernels (docs/timing.md,
"Timing") ran at the same speed; otherwise the report says by how much they differ. A time that a
run reused from the cache is marked "(cached)": it was measured by an earlier run.

Each setting's change is judged (docs/reports.md, "Comparing two runs"): a time change is significant
only when a two-sided Mann-Whitney U test over the two runs' timed repeats (``times_ms``; B's divided by
the runs' calibration ratio, so a machine that ran slower is not read as a slower method) gives p below
TIME_ALPHA and the calibrated ratio of the medians lies beyond TIME_FACTOR, the two tests asv's compare
makes (asv/statistics.py is_different; asv compare --factor); an error change is significant when it
exceeds the two references' noise (the rows' noise_floor, combined in quadrature). Everything else says
"no significant change".
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from aobench.errors import UserError
from aobench.report import analysis as an
from aobench.report import document as doc
from aobench.report import flags
from aobench.report.build import Files, slug
from aobench.report.figures import DEFAULT_FORMATS
from aobench.report.load import RunFolder, View, load_run, machine_text
from aobench.report.plots import time_error_figure
from aobench.report.run_report import LEFT_OUT, definition_blocks
from aobench.report.tables import Column, Table, format_value, signed


def device_differences(a: RunFolder, b: RunFolder) -> list[str]:
    """How the two runs' timing devices differ (the manifests' machine and renderer, and the renderer
    of each method's rows); empty when they are the same."""
    out = []
    if a.machine != b.machine:
        keys = sorted(set(a.machine) | set(b.machine))
        diff = ", ".join(
            f"{k} {a.machine.get(k)!r} vs {b.machine.get(k)!r}" for k in keys if a.machine.get(k) != b.machine.get(k)
        )
        out.append(f"machine: A {machine_text(a.machine)}; B {machine_text(b.machine)} ({diff})")
    if a.renderer != b.renderer:
        out.append(f"renderer: A {a.renderer!r}; B {b.renderer!r}")
    for method in sorted(set(_methods(a)) & set(_methods(b))):
        ra, rb = _renderers(a, method), _renderers(b, method)
        if ra and rb and ra != rb:
            out.append(f"{method} renderer: A {', '.join(ra)}; B {', '.join(rb)}")
    return out


def _methods(run: RunFolder) -> list[str]:
    return [] if run.table.empty else list(dict.fromkeys(run.table["method"]))


def _renderers(run: RunFolder, method: str) -> list[str]:
    if run.table.empty or "renderer" not in run.table:
        return []
    rows = run.table[run.table["method"] == method]
    return sorted({str(r) for r in rows["renderer"].dropna()})


def default_out(a: RunFolder, b: RunFolder) -> Path:
    return a.path / f"compare-{slug(b.manifest.get('experiment', 'b'), b.manifest.get('run_id', b.path.name))}"


def write_comparison(
    run_a: str | Path,
    run_b: str | Path,
    out: str | Path | None = None,
    *,
    allow_mixed_devices: bool = False,
    formats: tuple[str, ...] = DEFAULT_FORMATS,
) -> Files:
    """Write the comparison report of two runs; a UserError naming the difference when their timings
    come from different devices and ``allow_mixed_devices`` is not set."""
    a, b = load_run(run_a), load_run(run_b)
    diffs = device_differences(a, b)
    if diffs and not allow_mixed_devices:
        raise UserError(
            f"{a.path} and {b.path} were timed on different devices, so their timings do not compare: "
            + "; ".join(diffs)
            + ". Pass --allow-mixed-devices to compare them anyway (the report then says which device timed what)."
        )
    missing = [f"A: {m}" for m in a.missing] + [f"B: {m}" for m in b.missing]
    files = Files(Path(out) if out is not None else default_out(a, b), missing=missing, formats=tuple(formats))
    blocks = comparison_blocks(a, b, diffs, files)
    files.left_out = [f"A: {line}" for line in a.left_out] + [f"B: {line}" for line in b.left_out]
    files.write_documents(blocks, f"aobench comparison: {a.label} vs {b.label}")
    return files


KEY = ["view", "method", "params"]


def comparison_blocks(a: RunFolder, b: RunFolder, diffs: list[str], files: Files) -> list:
    blocks: list = [doc.Heading(1, f"aobench comparison: A {a.label} vs B {b.label}")]
    for tag, run in (("A", a), ("B", b)):
        state = "complete" if run.complete else "INCOMPLETE"
        blocks.append(
            doc.Text(
                f"{tag}: {run.path} ({state}, {len(run.table)} rows from {run.source}); machine {machine_text(run.machine)}; "
                f"GL renderer {run.renderer}; git commit {run.manifest.get('git_commit') or 'unknown'}."
            )
        )
        if run.missing:
            blocks.append(doc.Warning_(f"Run {tag} is incomplete. Missing:", run.missing))
        if run.damaged:
            blocks.append(doc.Warning_(f"Run {tag}: {LEFT_OUT}", run.left_out))
    if diffs:
        blocks.append(
            doc.Warning_(
                "Timings from different devices (--allow-mixed-devices): a time ratio compares the devices as well "
                "as the methods.",
                diffs,
            )
        )
    if a.definition != b.definition:
        blocks.append(
            doc.Warning_(
                "The runs use different AO definitions: their errors are measured against different references.",
                [f"A: {a.definition}", f"B: {b.definition}"],
            )
        )
    blocks += definition_blocks(a)
    if a.table.empty or b.table.empty:
        blocks.append(doc.Text("One of the runs has no rows: nothing to put side by side."))
        return blocks
    metric = an.primary_metric(a.table) or an.primary_metric(b.table)
    if metric is None or metric not in b.table or metric not in a.table:
        blocks.append(doc.Text("The runs share no error metric: nothing to put side by side."))
        return blocks
    drift = flags.calibration_drift(a.table, b.table, KEY)
    for tag, run in (("A", a), ("B", b)):
        busy = flags.unreliable_run(run.manifest)
        if busy:
            blocks.append(doc.Warning_(f"Run {tag}: {busy}"))
    calibration = [flags.calibration_text("A", a.manifest), flags.calibration_text("B", b.manifest), drift.text()]
    if drift.flagged:
        blocks.append(
            doc.Warning_(
                f"Not the same machine speed: {drift.text()}, beyond the {flags.DRIFT_TOLERANCE:.0%} the runner "
                "allows within one run. Time ratios B / A carry that drift as well as the methods' own change.",
                calibration,
            )
        )
    else:
        blocks.append(doc.Items(calibration))
    if diffs:
        same = ""
    elif drift.flagged:
        same = f" (the same machine and renderers by name, but the calibration kernel ran {drift.ratio:.3g}x as long in B)"
    elif not drift.known:
        same = " (the same machine and renderers by name; the calibration kernels do not compare)"
    else:
        same = " (the same machine and renderers)"
    device_text = f"A timed on {machine_text(a.machine)}, B on {machine_text(b.machine)}{same}"
    views = list(dict.fromkeys(a.views() + b.views()))
    for view in views:
        va, vb = a.view_rows(view), b.view_rows(view)
        blocks.append(doc.Heading(2, view.title))
        if va.empty or vb.empty:
            blocks.append(doc.Text(f"Only in run {'A' if vb.empty else 'B'}."))
            continue
        mixed = flags.renderer_warning(_concat(va, vb)[lambda t: t["status"].eq("ok")])
        if mixed:
            blocks.append(doc.Warning_(mixed))
        blocks.append(files.table(best_table(view, va, vb, metric, device_text, drift.ratio)))
        every = side_by_side(view, va, vb, metric, device_text, drift.ratio)
        blocks.append(doc.Text(change_summary([row["change"] for row in every.raw], metric)))
        blocks.append(files.table(every))
        fig = time_error_figure(
            va,
            metric,
            f"{view.title}: time against {metric}, A (solid) and B (dashed)",
            device_text,
            None,
            runs=[("A", va), ("B", vb)],
        )
        caption = f"Runs of A (circles, solid fronts) and B (squares, dashed fronts). {device_text}."
        blocks.append(
            files.figure(fig, f"compare_time_error__{slug(view.key)}", caption, f"A vs B, {view.title}")
        )
    return blocks


# ---------------------------------------------------------------- significance (module docstring)

# Two-sided p below which a time change counts. asv's is_different uses 0.002 over its larger samples; with
# the 5 repeats a run times by default the smallest two-sided exact p is 2 / C(10, 5) = 0.0079, so 0.01 asks
# for the two runs' repeats to be wholly apart at 5 x 5, and keeps a report of ~200 settings to about two
# false alarms.
TIME_ALPHA = 0.01
TIME_FACTOR = 1.1  # asv compare's default --factor: a smaller calibrated change is none worth naming
# the metrics in the reference's units, which its noise floor (RMS of its per-pixel standard error) bounds
NOISE_METRICS = frozenset(
    {"rmse", "mae", "rmse_native", "mae_native", "rmse_calibrated", "edges_rmse", "far_rmse", "border_rmse"}
)
NO_CHANGE = "no significant change"


def mann_whitney_p(a, b) -> float:
    """The two-sided p of the Mann-Whitney U test of samples ``a`` and ``b`` (Mann and Whitney, Ann. Math.
    Statist. 18, 1947): scipy's, exact for small samples without ties, else the normal approximation with
    the tie correction."""
    from scipy.stats import mannwhitneyu

    return float(mannwhitneyu(a, b, alternative="two-sided", method="auto").pvalue)


def smallest_p(n_a: int, n_b: int) -> float:
    """The smallest two-sided p the U test can give samples of ``n_a`` and ``n_b`` (wholly apart):
    2 / C(n_a + n_b, n_a); a threshold below it can never be met."""
    return min(1.0, 2.0 / math.comb(n_a + n_b, n_a)) if n_a and n_b else 1.0


def _times(value) -> list[float]:
    """A row's ``times_ms`` (a list, an array, or missing) as its finite positive repeats."""
    if value is None or isinstance(value, float | str):
        return []
    try:
        return [float(t) for t in value if math.isfinite(float(t)) and float(t) > 0]
    except TypeError:
        return []


@dataclass(frozen=True)
class TimeChange:
    """B's time against A's for one setting: the ratio of the medians, raw and divided by the runs'
    calibration ratio, the U test's p, the repeats on each side and the verdict."""

    ratio: float
    calibrated: float
    p: float
    n_a: int
    n_b: int
    verdict: str  # "faster", "slower", NO_CHANGE, "too few repeats", "same measurement", "no times"

    @property
    def significant(self) -> bool:
        return self.verdict in ("faster", "slower")

    def text(self) -> str:
        if self.significant:
            return f"{self.verdict} x{self.calibrated:.3g} (p = {self.p:.2g})"
        if self.verdict == "too few repeats":
            return f"time not testable ({self.n_a} and {self.n_b} repeats)"
        return ""


def time_change(times_a, times_b, calibration_ratio: float = math.nan) -> TimeChange:
    """Whether B's repeats differ from A's (module docstring). ``calibration_ratio``: B's calibration
    kernel time over A's (report/flags.py calibration_drift), which B's times are divided by; NaN: not
    known, the times compared as they are. The very same repeats (a time both runs read from one cache
    entry) are one measurement, never a change."""
    a, b = _times(times_a), _times(times_b)
    if not a or not b:
        return TimeChange(math.nan, math.nan, math.nan, len(a), len(b), "no times")
    scale = calibration_ratio if math.isfinite(calibration_ratio) and calibration_ratio > 0 else 1.0
    ratio = float(np.median(b) / np.median(a))
    calibrated = ratio / scale
    if sorted(a) == sorted(b):
        return TimeChange(ratio, 1.0, 1.0, len(a), len(b), "same measurement")
    if smallest_p(len(a), len(b)) >= TIME_ALPHA:
        return TimeChange(ratio, calibrated, math.nan, len(a), len(b), "too few repeats")
    p = mann_whitney_p(a, [t / scale for t in b])
    if p < TIME_ALPHA and not (1 / TIME_FACTOR <= calibrated <= TIME_FACTOR):
        return TimeChange(ratio, calibrated, p, len(a), len(b), "slower" if calibrated > 1 else "faster")
    return TimeChange(ratio, calibrated, p, len(a), len(b), NO_CHANGE)


@dataclass(frozen=True)
class ErrorChange:
    """B's error less A's for one setting, against the two references' noise."""

    change: float
    noise: float  # hypot of the two rows' noise floors; NaN when unknown or the metric is in other units
    verdict: str  # "better", "worse", NO_CHANGE, "not tested"

    @property
    def significant(self) -> bool:
        return self.verdict in ("better", "worse")

    def text(self, metric: str) -> str:
        return f"{metric} {self.verdict} ({signed(self.change)}, noise {format_value(self.noise)})"


def error_change(metric: str, error_a: float, error_b: float, floor_a: float, floor_b: float) -> ErrorChange:
    """An error change beyond the references' noise: |B - A| above hypot(noise_floor A, noise_floor B),
    the RMS standard error of the two references together (docs/metrics.md, "Metrics": an RMSE below a
    reference's noise floor cannot be resolved). Only the metrics in the reference's units are tested."""
    change = error_b - error_a
    noise = math.hypot(floor_a, floor_b)
    if metric not in NOISE_METRICS or not (math.isfinite(change) and math.isfinite(noise)):
        return ErrorChange(change, math.nan, "not tested")
    if abs(change) > noise:
        return ErrorChange(change, noise, "worse" if change > 0 else "better")
    return ErrorChange(change, noise, NO_CHANGE)


def verdict(time: TimeChange, error: ErrorChange, metric: str) -> str:
    """One cell: each significant change, else "no significant change" (with what could not be tested)."""
    parts = [t for t in (time.text() if time.significant else "", error.text(metric) if error.significant else "") if t]
    if parts:
        return "; ".join(parts)
    untested = [t for t in (time.text(), f"{metric} not tested" if error.verdict == "not tested" else "") if t]
    return NO_CHANGE + (f" ({', '.join(untested)})" if untested else "")


def change_summary(changes: list[str], metric: str) -> str:
    """One sentence over a view's settings: how many B made faster, slower, better or worse, how many
    show no significant change (the ``change`` column of compare_runs)."""
    judged = [c for c in changes if c and c != "-"]
    counts = {
        word: sum(1 for c in judged if c.startswith(word) or f"; {word}" in c or f"{metric} {word}" in c)
        for word in ("faster", "slower", "better", "worse")
    }
    same = sum(1 for c in judged if c.startswith(NO_CHANGE))
    found = [f"{n} {word if word in ('faster', 'slower') else metric + ' ' + word}" for word, n in counts.items() if n]
    head = f"Of the {len(judged)} settings both runs scored: "
    return head + (", ".join(found) + f"; {same} with no significant change." if found else f"{NO_CHANGE} in any.")


def _floor(rows) -> float:
    """The rows' noise floor (their reference's): the median over the rows that have one."""
    if rows is None or "noise_floor" not in rows:
        return math.nan
    floors = rows["noise_floor"].to_numpy(float)
    floors = floors[np.isfinite(floors)]
    return float(np.median(floors)) if len(floors) else math.nan


def _pooled(rows) -> list[float]:
    """Every timed repeat of a setting's rows (its seeds' together)."""
    if rows is None or "times_ms" not in rows:
        return []
    return [t for value in rows["times_ms"] for t in _times(value)]


def _timing(row) -> str:
    return f"{row.get('renderer')}; {row.get('clock')}"


def _significance_note(metric: str, calibration_ratio: float) -> str:
    scaled = (
        f"B's repeats divided by the calibration ratio {calibration_ratio:.3g}"
        if math.isfinite(calibration_ratio) and calibration_ratio > 0
        else "the calibration kernels do not compare, so the times as measured"
    )
    tested = f"{metric} beyond the two references' noise floors in quadrature" if metric in NOISE_METRICS else (
        f"{metric} is not in the reference's units, so its change is not tested"
    )
    return (
        f"Change: a time change when a two-sided Mann-Whitney U test over the timed repeats gives p < {TIME_ALPHA:g} "
        f"({scaled}) and the calibrated ratio is beyond {TIME_FACTOR:g}x; an error change when {tested}; else "
        f"\"{NO_CHANGE}\" (docs/reports.md, \"Comparing two runs\")."
    )


def best_table(view: View, va, vb, metric: str, device_text: str, calibration_ratio: float = math.nan) -> Table:
    t = Table(
        f"compare_best__{slug(view.key)}",
        f"{view.title}: each method's best setting in A and in B",
        [
            Column("method", "method"),
            Column("setting_a", "best in A"),
            Column(f"{metric}_a", f"{metric} A", True),
            Column("time_ms_a", "time A (ms)", True),
            Column("setting_b", "best in B"),
            Column(f"{metric}_b", f"{metric} B", True),
            Column("time_ms_b", "time B (ms)", True),
            Column(f"{metric}_change", f"{metric} B - A", True),
            Column("time_ratio", "time B / A", True),
            Column("change", "change"),
            Column("time_p", "time p", True),
            Column("timing_a", "renderer; clock A"),
            Column("timing_b", "renderer; clock B"),
            Column("cached_a", "cached A"),
            Column("cached_b", "cached B"),
        ],
        caption=device_text + f". Best: the lowest mean {metric} over seeds; a setting's repeats pooled over its "
        f"seeds. {_significance_note(metric, calibration_ratio)} {CACHED_NOTE}",
    )
    t.hidden = {"cached_a", "cached_b", "time_p"}
    methods = list(dict.fromkeys(list(va["method"]) + list(vb["method"])))
    for method in methods:
        ba = an.best_setting(an.settings(va[va["method"] == method], metric))
        bb = an.best_setting(an.settings(vb[vb["method"] == method], metric))
        swept = [
            k for k in an.swept_params(_concat(va[va["method"] == method], vb[vb["method"] == method]))
            if k not in an.SEED_PARAMS
        ]
        raw = {"method": method}
        shown = {}
        for tag, best in (("a", ba), ("b", bb)):
            raw[f"setting_{tag}"] = an.setting_text(an.params_of(best.row), swept) if best is not None else "no scored run"
            raw[f"{metric}_{tag}"] = best.error if best is not None else math.nan
            raw[f"time_ms_{tag}"] = best.time_ms if best is not None else math.nan
            raw[f"timing_{tag}"] = _timing(best.row) if best is not None else "-"
            cached = best is not None and _all_cached(best.rows)
            raw[f"cached_{tag}"] = cached
            if cached:
                shown[f"time_ms_{tag}"] = f"{format_value(raw[f'time_ms_{tag}'])} (cached)"
        raw[f"{metric}_change"] = raw[f"{metric}_b"] - raw[f"{metric}_a"]
        raw["time_ratio"] = raw["time_ms_b"] / raw["time_ms_a"] if raw["time_ms_a"] > 0 else math.nan
        rows_a, rows_b = (ba.rows if ba is not None else None), (bb.rows if bb is not None else None)
        tc = time_change(_pooled(rows_a), _pooled(rows_b), calibration_ratio)
        ec = error_change(metric, raw[f"{metric}_a"], raw[f"{metric}_b"], _floor(rows_a), _floor(rows_b))
        raw["change"] = verdict(tc, ec, metric) if ba is not None and bb is not None else "-"
        raw["time_p"] = tc.p
        shown[f"{metric}_change"] = signed(raw[f"{metric}_change"])
        t.add(raw, shown)
    return t


CACHED_NOTE = (
    "(cached): the run reused a stored measurement from an earlier run (docs/experiments.md, \"Skipping what a scene does not "
    "need\"), timed under that run's conditions; a ratio of two cached times of one entry is 1 by construction."
)


def _all_cached(rows) -> bool:
    return "cache_hit" in rows and len(rows) > 0 and bool(rows["cache_hit"].fillna(False).astype(bool).all())


def _concat(x, y):
    import pandas as pd

    return pd.concat([x, y], ignore_index=True)


def side_by_side(view: View, va, vb, metric: str, device_text: str, calibration_ratio: float = math.nan) -> Table:
    """Every setting of either run, matched by method and parameters: errors and times of A and B."""
    import pandas as pd

    cols = [
        c
        for c in ("status", metric, "time_ms_median", "times_ms", "noise_floor", "renderer", "clock", "cache_hit")
        if c in va.columns and c in vb.columns
    ]
    merged = pd.merge(
        va[KEY + cols], vb[KEY + cols], on=KEY, how="outer", suffixes=("_a", "_b"), sort=False, indicator=True
    )
    t = Table(
        f"compare_runs__{slug(view.key)}",
        f"{view.title}: every setting, A and B side by side",
        [
            Column("method", "method"),
            Column("setting", "setting"),
            Column("status_a", "status A"),
            Column(f"{metric}_a", f"{metric} A", True),
            Column("time_ms_median_a", "time A (ms)", True),
            Column("status_b", "status B"),
            Column(f"{metric}_b", f"{metric} B", True),
            Column("time_ms_median_b", "time B (ms)", True),
            Column(f"{metric}_change", f"{metric} B - A", True),
            Column("time_ratio", "time B / A", True),
            Column("change", "change"),
            Column("time_p", "time p", True),
            Column("renderer_a", "renderer A"),
            Column("clock_a", "clock A"),
            Column("renderer_b", "renderer B"),
            Column("clock_b", "clock B"),
            Column("cache_hit_a", "cached A"),
            Column("cache_hit_b", "cached B"),
            Column("params", "params"),
        ],
        caption=device_text + f"; '-' where a run lacks the setting or did not score it. "
        f"{_significance_note(metric, calibration_ratio)} {CACHED_NOTE}",
    )
    t.hidden = {"params", "renderer_a", "clock_a", "renderer_b", "clock_b", "cache_hit_a", "cache_hit_b", "time_p"}
    swept_by_method = {
        m: an.swept_params(_concat(va[va["method"] == m], vb[vb["method"] == m])) for m in merged["method"].unique()
    }
    for _, row in merged.iterrows():
        ea, eb = _num(row.get(f"{metric}_a")), _num(row.get(f"{metric}_b"))
        ta, tb = _num(row.get("time_ms_median_a")), _num(row.get("time_ms_median_b"))
        both = row.get("status_a") == "ok" and row.get("status_b") == "ok"
        tc = time_change(row.get("times_ms_a"), row.get("times_ms_b"), calibration_ratio)
        ec = error_change(metric, ea, eb, _num(row.get("noise_floor_a")), _num(row.get("noise_floor_b")))
        raw = {
            "method": row["method"],
            "setting": an.setting_text(json.loads(row["params"]), swept_by_method[row["method"]]),
            "status_a": row.get("status_a") if isinstance(row.get("status_a"), str) else "absent",
            f"{metric}_a": ea,
            "time_ms_median_a": ta,
            "status_b": row.get("status_b") if isinstance(row.get("status_b"), str) else "absent",
            f"{metric}_b": eb,
            "time_ms_median_b": tb,
            f"{metric}_change": eb - ea,
            "time_ratio": tb / ta if ta > 0 else math.nan,
            "change": verdict(tc, ec, metric) if both else "-",
            "time_p": tc.p if both else math.nan,
            "renderer_a": row.get("renderer_a"),
            "clock_a": row.get("clock_a"),
            "renderer_b": row.get("renderer_b"),
            "clock_b": row.get("clock_b"),
            "cache_hit_a": _flag(row.get("cache_hit_a")),
            "cache_hit_b": _flag(row.get("cache_hit_b")),
            "params": row["params"],
        }
        shown = {f"{metric}_change": signed(raw[f"{metric}_change"]), "time_ratio": format_value(raw["time_ratio"], 3)}
        for tag in ("a", "b"):
            if raw[f"cache_hit_{tag}"]:
                shown[f"time_ms_median_{tag}"] = f"{format_value(raw[f'time_ms_median_{tag}'])} (cached)"
        t.add(raw, shown)
    return t


def _flag(value) -> bool | None:
    import pandas as pd

    return None if value is None or pd.isna(value) else bool(value)


def _num(value) -> float:
    try:
        v = float(value)
    except (TypeError, ValueError):
        return math.nan
    return v if not np.isnan(v) else math.nan
