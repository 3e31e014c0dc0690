"""Comparing two runs: errors and times side by side, per view, matched by method and setting.

Timings measured on different machines or renderers do not compare (docs/timing.md, "Timing": never compare
timings across devices without saying so): such a comparison is refused unless asked for with
``allow_mixed_devices``, and then every table and plot says which device timed what. On the same
device, the runs are called "the same machine" only when their calibration kernels (docs/timing.md,
"Timing") ran at the same speed; otherwise the report says by how much they differ. A time that a
run reused from the cache is marked "(cached)": it was measured by an earlier run.
"""

from __future__ import annotations

import json
import math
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
        blocks.append(files.table(best_table(view, va, vb, metric, device_text)))
        blocks.append(files.table(side_by_side(view, va, vb, metric, device_text)))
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


def _timing(row) -> str:
    return f"{row.get('renderer')}; {row.get('clock')}"


def best_table(view: View, va, vb, metric: str, device_text: str) -> Table:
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
            Column("timing_a", "renderer; clock A"),
            Column("timing_b", "renderer; clock B"),
            Column("cached_a", "cached A"),
            Column("cached_b", "cached B"),
        ],
        caption=device_text + f". Best: the lowest mean {metric} over seeds. {CACHED_NOTE}",
    )
    t.hidden = {"cached_a", "cached_b"}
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


def side_by_side(view: View, va, vb, metric: str, device_text: str) -> Table:
    """Every setting of either run, matched by method and parameters: errors and times of A and B."""
    import pandas as pd

    cols = [
        c
        for c in ("status", metric, "time_ms_median", "renderer", "clock", "cache_hit")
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
            Column("renderer_a", "renderer A"),
            Column("clock_a", "clock A"),
            Column("renderer_b", "renderer B"),
            Column("clock_b", "clock B"),
            Column("cache_hit_a", "cached A"),
            Column("cache_hit_b", "cached B"),
            Column("params", "params"),
        ],
        caption=device_text + f"; '-' where a run lacks the setting or did not score it. {CACHED_NOTE}",
    )
    t.hidden = {"params", "renderer_a", "clock_a", "renderer_b", "clock_b", "cache_hit_a", "cache_hit_b"}
    swept_by_method = {
        m: an.swept_params(_concat(va[va["method"] == m], vb[vb["method"] == m])) for m in merged["method"].unique()
    }
    for _, row in merged.iterrows():
        ea, eb = _num(row.get(f"{metric}_a")), _num(row.get(f"{metric}_b"))
        ta, tb = _num(row.get("time_ms_median_a")), _num(row.get("time_ms_median_b"))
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
