"""A method run's row, as a :class:`aobench.results.row.ResultRow` filled from the plan's job and the
worker's outcome (the run's stored metadata and its score); the columns are the contract's
(aobench/results/contract.py), never listed again here."""

from __future__ import annotations

import json
import math
from typing import TYPE_CHECKING, Any

from aobench.results import row_status
from aobench.results.contract import params_json
from aobench.results.row import ResultRow, meta_values

if TYPE_CHECKING:
    from aobench.experiment.execute.task import RunOutcome
    from aobench.experiment.plan import MethodJob, Plan


def method_row(
    job: MethodJob, plan: Plan, status: str, error: str | None, outcome: RunOutcome | None, image: str | None
) -> dict[str, Any]:
    """The row of ``job``: ``status`` and ``error`` as the task ended (an ok task whose headline
    metrics are not finite becomes a failed row, contract.row_status), ``outcome`` None for a task
    that failed, ``image`` the run folder's copy of its output."""
    from aobench.metrics import score_columns  # the registry's columns, in the contract's order

    meta: dict[str, Any] = dict(outcome.meta) if outcome else {}
    metrics: dict[str, Any] = dict(outcome.metrics) if outcome else {}
    if status == "ok":
        status, error = row_status(metrics)
    view, camera, d = job.view, job.view.camera, job.definition
    row = ResultRow(
        scene=view.scene.name,
        camera=camera.name,
        view=view.folder,
        width=camera.width,
        height=camera.height,
        path=camera.path,
        frame=camera.frame,
        method=job.method,
        base_method=job.base_method,
        post=json.dumps([{"name": name, "params": params} for name, params in job.post], sort_keys=True),
        params=params_json(job.row_params),
        seed=job.params.get("seed"),
        ao_radius=d.radius,
        ao_falloff=d.falloff,
        ao_weighting=d.weighting,
        **meta_values(meta),
        scores={m: metrics.get(m, math.nan) for m in score_columns(plan.metrics)},
        param_values={k: v for k, v in job.row_params.items() if k != "seed"},
        status=status,
        error=error,
        cache_hit=bool(outcome.cache_hit) if outcome else False,
        task_key=job.key,
        image=image,
    )
    return row.as_dict()
