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
    median, range, 10th and 90th percentiles and spread (p90 - p10) / median; a spread above
    CALIBRATION_SPREAD_LIMIT marks the run's timings unreliable (docs/timing.md, "Timing")."""
    import numpy as np

    from aobench.timing import CALIBRATION_SPREAD_LIMIT, calibration_spread

    fresh = [row.get("calibration_ms") for row in rows if not row.get("cache_hit")]
    values = np.array([v for v in fresh if v is not None], dtype=np.float64)
    values = values[~np.isnan(values)]
    if not values.size:
        return {"tasks": 0}
    spread = calibration_spread(values)
    p10, p90 = np.percentile(values, [10.0, 90.0])
    return {
        "tasks": int(values.size),
        "median_ms": float(np.median(values)),
        "min_ms": float(values.min()),
        "max_ms": float(values.max()),
        "p10_ms": float(p10),
        "p90_ms": float(p90),
        "spread": spread,
        "unreliable": bool(spread > CALIBRATION_SPREAD_LIMIT),
    }
