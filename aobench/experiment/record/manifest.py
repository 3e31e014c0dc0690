"""The run's manifest.json fields (written through aobench/results/folder.py): what is known before
anything runs, what the run ends with, and the calibration kernel's summary over the tasks it timed."""

from __future__ import annotations

import collections
from datetime import datetime, timezone
from typing import TYPE_CHECKING, Any

from aobench import __version__
from aobench.experiment.record.images import reference_name

if TYPE_CHECKING:
    from aobench.experiment.plan import Plan


def manifest_start(plan: Plan, executor_name: str, force: bool) -> dict[str, Any]:
    """The manifest's fields known before anything runs, but for the run's identity (aobench/experiment/record/output_folder.py run_identity)."""
    return {
        "experiment": plan.name,
        "status": "running",
        "aobench_version": __version__,
        **plan.environment,
        "experiment_file": str(plan.path) if plan.path else None,
        "experiment_spec": plan.spec.model_dump(),
        "metrics": list(plan.metrics),
        "definitions": [d.as_dict() for d in plan.definitions],  # the first is the primary one
        "views": [v.record() for v in plan.views],
        "methods": plan.methods,
        "counts": {k: list(v) for k, v in plan.counts().items()},
        "executor": executor_name,
        "force": force,
        "replayed": False,
    }


def manifest_end(
    plan: Plan, rows: list[dict], status: str, reference_errors: dict[str, str], task_seconds: float, fault
) -> dict[str, Any]:
    """The manifest's fields written when the run ends, but for its wall time and load after."""
    errors = reference_errors
    status_counts = collections.Counter(row["status"] for row in rows)  # the rows as results.parquet holds them
    return {
        "status": status,
        "finished": datetime.now(timezone.utc).isoformat(),
        "task_time_s": task_seconds,
        "rows": len(rows),
        "failures": len(rows) - status_counts["ok"],
        "status_counts": dict(status_counts.most_common()),
        "reference_failures": {
            f"{ref.view.folder}/{reference_name(ref, plan)}": errors[ref.key]
            for ref in plan.references
            if ref.key in errors
        },
        "error": str(fault) if fault else None,
        "calibration": calibration_summary(rows),
    }


def calibration_summary(rows: list[dict]) -> dict[str, Any]:
    """The calibration kernel over the tasks this run timed (cached rows were timed earlier): its
    median, range, 10th and 90th percentiles and spread (p90 - p10) / median over the tasks (each with
    the reading it was timed with); a spread above CALIBRATION_SPREAD_LIMIT marks the run's timings
    unreliable. What the kernel cost (its readings and their draws' time) beside the timed runs', and
    the quiet figures the rows' load-corrected times used (docs/timing.md, "Calibration and load",
    "Load-corrected time")."""
    import numpy as np

    from aobench.timing import CALIBRATION_SPREAD_LIMIT, calibration_spread

    quiet = {"quiet": quiet_summary(rows)}
    fresh_rows = [row for row in rows if not row.get("cache_hit")]
    values = np.array([_number(row.get("calibration_ms")) for row in fresh_rows], dtype=np.float64)
    values = values[~np.isnan(values)]
    if not values.size:
        return {"tasks": 0, **quiet}
    spread = calibration_spread(values)
    p10, p90 = np.percentile(values, [10.0, 90.0])
    costs = [_number(row.get("calibration_cost_ms")) for row in fresh_rows]
    timed = [sum(_number(t) for t in row.get("times_ms") or ()) for row in fresh_rows]
    return {
        "tasks": int(values.size),
        "readings": sum(1 for c in costs if c > 0),
        "kernel_s": float(np.nansum(costs)) / 1e3,
        "timed_s": float(np.nansum(timed)) / 1e3,
        "median_ms": float(np.median(values)),
        "min_ms": float(values.min()),
        "max_ms": float(values.max()),
        "p10_ms": float(p10),
        "p90_ms": float(p90),
        "spread": spread,
        "unreliable": bool(spread > CALIBRATION_SPREAD_LIMIT),
        **quiet,
    }


def _number(value: Any) -> float:
    return float(value) if isinstance(value, int | float) and not isinstance(value, bool) else float("nan")


def quiet_summary(rows: list[dict]) -> dict[str, Any]:
    """The quiet figures the rows' ``time_ms_corrected`` used (fresh and cached rows: each was corrected
    when it was timed), each with its row count and, when this machine's quiet-figure file still holds
    it (as its figure or one it replaced), how and when it was measured; and the file
    (aobench.timing.quiet_file, None when disabled)."""
    import math

    from aobench.timing import quiet_file, read_quiet_file

    counts: collections.Counter[float] = collections.Counter()
    for row in rows:
        value = _number(row.get("calibration_quiet_ms"))
        if not math.isnan(value):
            counts[value] += 1
    path = quiet_file()
    kept: list[dict[str, Any]] = []  # each entry and the figures it replaced, with the entry's renderer
    for entry in read_quiet_file(path).values() if path is not None else ():
        if isinstance(entry, dict):
            earlier = entry.get("replaced")
            history = [entry, *earlier] if isinstance(earlier, list) else [entry]
            kept += [{**e, "renderer": entry.get("renderer")} for e in history if isinstance(e, dict)]
    figures = []
    for value, n in sorted(counts.items()):
        found = next((e for e in kept if e.get("quiet_ms") == value), None)
        about = {k: found.get(k) for k in ("source", "measured", "load_avg", "renderer")} if found else {}
        figures.append({"quiet_ms": value, "rows": n, **about})
    return {"file": str(path) if path is not None else None, "figures": figures}
