"""The typed row of results.parquet: one field per fixed column of the contract (contract.py), the
score and parameter columns (whose names are a run's) as mappings.

The recorder fills a :class:`ResultRow` and writes ``row.as_dict()`` (rows.jsonl, results.parquet);
the fields are checked against the contract's columns when this module is imported, so a column
declared there and not here (or the reverse) fails at once instead of leaving a column empty.
Nothing heavy is imported: a cached rerun's replay writes rows without numpy
(aobench/experiment/record/replay.py).
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field
from typing import Any

from aobench.results.contract import BOOKKEEPING_COLUMNS, RUN_COLUMNS, VIEW_COLUMNS

# RUN_COLUMNS that say which run it is (the job's); every other one is read from the run's stored
# metadata (the worker's times and provenance), by its own name
JOB_COLUMNS = ("method", "base_method", "post", "params", "seed", "ao_radius", "ao_falloff", "ao_weighting")
META_COLUMNS = tuple(c for c in RUN_COLUMNS if c not in JOB_COLUMNS)


@dataclass
class ResultRow:
    """One method run's row. ``scores``: the metric columns (name -> value, the run's metrics in the
    contract's order); ``param_values``: the method's parameters, each written as ``param_<name>``."""

    # VIEW_COLUMNS
    scene: str
    camera: str
    view: str
    width: int
    height: int
    path: str | None
    frame: int | None
    # RUN_COLUMNS: the job's
    method: str
    base_method: str
    post: str
    params: str
    seed: int | None
    ao_radius: float
    ao_falloff: str
    ao_weighting: str
    # RUN_COLUMNS: the run's stored metadata (meta_values fills them)
    time_ms_median: float = math.nan
    time_ms_iqr: float = math.nan
    time_ms_min: float = math.nan
    time_ms_ci_low: float = math.nan
    time_ms_ci_high: float = math.nan
    times_ms: list[float] = field(default_factory=list)
    repeats: int | None = None
    calibration_ms: float = math.nan
    calibration_age_s: float = math.nan
    calibration_cost_ms: float = math.nan
    calibration_quiet_ms: float = math.nan
    time_ms_corrected: float = math.nan
    time_ms_corrected_ci_low: float = math.nan
    time_ms_corrected_ci_high: float = math.nan
    load_avg: float = math.nan
    method_time_ms: float = math.nan
    post_time_ms: float = math.nan
    gbuffer_time_ms: float = math.nan
    prepare_ms: float = math.nan
    clock: str | None = None
    renderer: str | None = None
    node: str | None = None
    host: str | None = None
    machine: str | None = None
    fetches_px_mean: float = math.nan
    fetches_px_max: float = math.nan
    fetches_px_depth: float = math.nan
    fetches_px_normal: float = math.nan
    fetches_px_textures: str | None = None
    shader_instructions: float = math.nan
    shader_instructions_how: str | None = None
    cost_note: str | None = None
    # the score and parameter columns
    scores: dict[str, Any] = field(default_factory=dict)
    param_values: dict[str, Any] = field(default_factory=dict)
    # BOOKKEEPING_COLUMNS
    status: str = "failed"
    error: str | None = None
    cache_hit: bool = False
    task_key: str = ""
    image: str | None = None

    def as_dict(self) -> dict[str, Any]:
        """The row as rows.jsonl and the contract's tables take it: the fixed columns in the contract's
        order, the scores, the ``param_<name>`` columns, then the bookkeeping."""
        out = {c: getattr(self, c) for c in (*VIEW_COLUMNS, *RUN_COLUMNS)}
        out.update(self.scores)
        out.update({f"param_{k}": v for k, v in self.param_values.items()})
        out.update({c: getattr(self, c) for c in BOOKKEEPING_COLUMNS})
        return out


def meta_values(meta: dict[str, Any]) -> dict[str, Any]:
    """META_COLUMNS' values from a run's stored metadata: each by its name, a missing one as its field's
    default (NaN, None, no times); ``repeats``, missing, is the count of the times (a run stored before
    it was recorded)."""
    defaults = {f.name: f for f in dataclasses.fields(ResultRow)}
    out: dict[str, Any] = {}
    for column in META_COLUMNS:
        default = defaults[column]
        missing = default.default_factory() if default.default_factory is not dataclasses.MISSING else default.default
        out[column] = meta.get(column, missing)
    out["times_ms"] = list(out["times_ms"] or [])
    if "repeats" not in meta:
        out["repeats"] = len(out["times_ms"]) or None
    return out


def _check_fields() -> None:
    """The contract's fixed columns and ResultRow's fields are the same names (the row is typed from
    the declaration, and nothing is left out of either)."""
    fields = {f.name for f in dataclasses.fields(ResultRow)} - {"scores", "param_values"}
    columns = {*VIEW_COLUMNS, *RUN_COLUMNS, *BOOKKEEPING_COLUMNS}
    if fields != columns:
        raise RuntimeError(
            f"ResultRow and the contract's columns differ: only in the row {sorted(fields - columns)}, "
            f"only in the contract {sorted(columns - fields)}"
        )


_check_fields()
