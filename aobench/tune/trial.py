"""One trial of a study: a parameter setting run on the training and test views through the
runner's own plan, worker and content-addressed store, so a setting run before, by a study or by
``aobench run``, is read back instead of rendered (docs/tuning.md, "Tuning")."""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

from aobench.experiment.plan import make_plan
from aobench.experiment.runner import execute


@dataclass
class Evaluation:
    """A setting's errors (the objective's mean over the views of each side) and time (the mean over
    the training views of each run's stored median, aobench/timing.py)."""

    params: dict[str, Any]  # every parameter, resolved
    train_error: float
    test_error: float
    time_ms: float
    test_time_ms: float
    cached: bool  # every run came from the store
    status: str  # ok, or failed when a view's run failed or its objective is not finite
    error: str | None
    views: list[dict[str, Any]] = field(default_factory=list)  # one row per view: split, error, time, status


class Evaluator:
    """Runs settings of one method on fixed views, with one worker kept for the whole study."""

    def __init__(self, source, output, method: str, fixed: dict[str, Any], train: set[str], test: set[str],
                 objective: str, renderer: str, pool) -> None:  # fmt: skip
        self.source, self.output, self.method, self.fixed = source, output, method, fixed
        self.train, self.test = train, test  # view folders
        self.objective, self.renderer, self.pool = objective, renderer, pool

    def evaluate(self, searched: dict[str, Any]) -> Evaluation:
        plan = make_plan(
            self.source,
            self.output,
            renderer=self.renderer,
            methods=[{"name": self.method, "params": {**self.fixed, **searched}}],
        )
        used = self.train | self.test
        refs = [r for r in plan.references if r.view.folder in used]
        runs = [j for j in plan.runs if j.view.folder in used]
        rows = execute(plan, self.pool, refs, runs).rows
        return self._summary(plan.runs[0].params if plan.runs else {}, rows)

    def _summary(self, params: dict[str, Any], rows: list[dict]) -> Evaluation:
        views, problems = [], []
        for row in sorted(rows, key=lambda r: r["view"]):
            value = float(row.get(self.objective, math.nan))
            status = row["status"]
            if status == "ok" and not math.isfinite(value):
                status, row["error"] = "failed", f"{self.objective} is not finite"
            if status != "ok":
                problems.append(f"{row['view']}: {row['error']}")
            views.append({
                "view": row["view"], "split": "train" if row["view"] in self.train else "test", "error": value,
                "time_ms": float(row["time_ms_median"]), "status": status, "cache_hit": bool(row["cache_hit"]),
                "error_text": row["error"],
            })  # fmt: skip

        def mean(split: str, key: str) -> float:
            values = [v[key] for v in views if v["split"] == split]
            return float(sum(values) / len(values)) if values and not problems else math.nan

        return Evaluation(
            params,
            mean("train", "error"),
            mean("test", "error"),
            mean("train", "time_ms"),
            mean("test", "time_ms"),
            bool(views) and all(v["cache_hit"] for v in views),
            "failed" if problems else "ok",
            "; ".join(problems) or None,
            views,
        )
