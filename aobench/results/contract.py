"""What a run folder holds: the schema version, the row columns and their dtypes, statuses, names.

docs/experiments.md, "The run folder": ``results/<experiment>/<run-id>/`` holds ``manifest.json``,
``rows.jsonl`` (each row as its task ends), ``results.parquet`` (every row, in plan order, with
the dtypes below) and ``images/<view>/`` (the reference and each run's accessibility, as copies
the run folder owns). A view is one scene seen by one camera at one resolution.
"""

from __future__ import annotations

import json
import math
from typing import Any

from aobench.fileio import NAME, check_name, contained  # noqa: F401 (NAME, contained: re-exported)

SCHEMA_VERSION = 2
MANIFEST_KIND = "aobench.run"

# ok: the method ran and its headline metrics are finite. failed: the task raised, the worker
# died, the method's output could not be scored, or the view's reference failed (the error
# says which). timeout: the task ran past its time limit and was stopped.
STATUSES = ("ok", "failed", "timeout")

# A row is ok only when these are finite: a NaN RMSE is a failure, never a result.
HEADLINE_METRICS = ("rmse", "mae", "bias")

# The fixed columns of results.parquet, in order, with their pandas dtypes ("object" columns
# hold str or None; "list" holds a list of floats). Metric columns follow METRIC_COLUMNS, then
# one ``param_<name>`` column per method parameter (dtype from its values), then the bookkeeping.
VIEW_COLUMNS = {
    "scene": "object",
    "camera": "object",
    "view": "object",
    "width": "Int64",
    "height": "Int64",
    "path": "object",  # a camera path's name (the camera is its frame, <path>-f<k>); None for a fixed camera
    "frame": "Int64",  # the frame index on that path
}
RUN_COLUMNS = {
    "method": "object",  # the pipeline: "hbao", or "hbao+bilateral" with a post pass
    "base_method": "object",  # the method the pipeline starts with
    "post": "object",  # its post passes as JSON: [{"name": ..., "params": {...}}, ...]
    "params": "object",  # every resolved parameter as canonical JSON (a post pass's as "<pass>.<name>")
    "seed": "Int64",
    "ao_radius": "float64",
    "ao_falloff": "object",
    "ao_weighting": "object",
    "time_ms_median": "float64",
    "time_ms_iqr": "float64",
    "time_ms_min": "float64",
    "time_ms_ci_low": "float64",  # the median's 95% bootstrap interval
    "time_ms_ci_high": "float64",
    "times_ms": "list",
    "repeats": "Int64",
    "calibration_ms": "float64",  # the calibration reading the task was timed with (aobench/timing.py)
    "calibration_age_s": "float64",  # how long before the timed runs that reading was taken
    "calibration_cost_ms": "float64",  # the kernel time this task spent (0 when it reused a reading)
    "calibration_quiet_ms": "float64",  # the machine's quiet reading of the kernel, which corrects the times below
    "time_ms_corrected": "float64",  # time_ms_median x calibration_quiet_ms / calibration_ms (docs/timing.md)
    "time_ms_corrected_ci_low": "float64",  # the median's interval, scaled alike
    "time_ms_corrected_ci_high": "float64",
    "load_avg": "float64",  # the 1-minute load average just before the task
    "method_time_ms": "float64",  # the method alone, median (= time_ms_median without post passes)
    "post_time_ms": "float64",  # the post passes alone, median (0 without)
    "gbuffer_time_ms": "float64",
    "prepare_ms": "float64",
    "clock": "object",
    "renderer": "object",  # the worker's GL renderer, or "mitsuba <variant>"
    "node": "object",  # the worker's node: "local", or the Ray node id
    "host": "object",  # the worker's host name
    "machine": "object",  # the worker's CPU, cores, OS and Python as JSON (aobench/provenance.py)
    # counted cost of the method's own pass, machine-independent (aobench/cost.py; docs/timing.md, "Counted cost")
    "fetches_px_mean": "float64",  # texture fetches per hit pixel, every sampler, mean
    "fetches_px_max": "float64",  # and the largest of any hit pixel
    "fetches_px_depth": "float64",  # fetches of the view_depth texture per hit pixel, mean
    "fetches_px_normal": "float64",  # fetches of the view_normal texture per hit pixel, mean
    "fetches_px_textures": "object",  # every sampler's mean per hit pixel as JSON {"u_view_depth": 65.0, ...}
    "shader_instructions": "float64",  # SPIR-V instructions in the shader's functions
    "shader_instructions_how": "object",  # how they were counted: "spirv-opt -O" or "glslang"
    "cost_note": "object",  # why a cost column is NaN (None when none is)
}
BOOKKEEPING_COLUMNS = {
    "status": "object",
    "error": "object",
    "cache_hit": "boolean",
    "task_key": "object",
    "image": "object",
}


# paths.parquet (docs/metrics.md, "Per-path metrics"): a row per camera path, pipeline setting and AO definition,
# over its frames in order; then one ``param_<name>`` column per parameter, as in results.parquet
PATH_COLUMNS = {
    "scene": "object",
    "path": "object",
    "width": "Int64",
    "height": "Int64",
    "method": "object",
    "base_method": "object",
    "post": "object",
    "params": "object",
    "seed": "Int64",
    "ao_radius": "float64",
    "ao_falloff": "object",
    "ao_weighting": "object",
    "frames": "Int64",  # the path's frames in the run
    "frames_ok": "Int64",  # those whose rows are ok: what the metrics below are over
    "first_frame": "Int64",
    "views": "strings",  # the frames' view folders, in order
    "static": "boolean",  # every frame the same camera
    "rmse_frames": "list",  # RMSE per frame in order: after k frames of a temporal pass, its k-th value
    "rmse_mean": "float64",
    "rmse_worst": "float64",
    "worst_frame": "Int64",
    "rmse_first": "float64",
    "rmse_last": "float64",
    "flicker_frames": "list",  # per consecutive pair of frames: the mean |change of the reprojected error|
    "flicker": "float64",  # their mean
    "temporal_std": "float64",  # a static path's mean per-pixel standard deviation of the output (else NaN)
    "reference_flicker": "float64",  # flicker of the reference itself: its noise's share of every flicker
}


def _paths_columns(rows: list[dict[str, Any]]) -> tuple[list[str], dict[str, str]]:
    """paths.parquet's columns and the fixed ones' dtypes."""
    params = sorted({k for row in rows for k in row if k.startswith("param_")})
    return [*PATH_COLUMNS, *params], PATH_COLUMNS


def paths_arrow(rows: list[dict[str, Any]]):
    """The per-path table of ``rows`` with PATH_COLUMNS' order and dtypes, then the parameter columns,
    as the Arrow table paths.parquet stores (:func:`_arrow_table`)."""
    return _arrow_table(rows, *_paths_columns(rows))


def _score_columns(metrics: tuple[str, ...] | None) -> tuple[str, ...]:
    """The score columns in order, from the metric registry (aobench.metrics.METRICS): ``metrics``
    (default every one) in METRIC_COLUMNS' order, then the native, calibrated and height-field columns.
    aobench.metrics is imported here, not with the contract: a cached rerun's replay writes a run
    folder without numpy (aobench/experiment/record/replay.py)."""
    from aobench.metrics import score_columns

    return score_columns(metrics)


def metric_dtype(name: str) -> str:
    """A score column's dtype, as its metric declares it (aobench.metrics.METRICS)."""
    from aobench.metrics import METRICS

    return METRICS[name].pandas_dtype


def column_dtypes(metrics: tuple[str, ...] | None = None) -> dict[str, str]:
    """Every fixed column of the results table with its dtype (parameter columns are added per run);
    ``metrics``: the metric columns the run computed (default every one)."""
    return {
        **VIEW_COLUMNS,
        **RUN_COLUMNS,
        **{m: metric_dtype(m) for m in _score_columns(metrics)},
        **BOOKKEEPING_COLUMNS,
    }


def row_status(metrics: dict[str, Any] | None) -> tuple[str, str | None]:
    """("ok", None) when every headline metric is finite, else ("failed", why)."""
    if not metrics:
        return "failed", "no metrics"
    bad = [m for m in HEADLINE_METRICS if not _finite(metrics.get(m))]
    if bad:
        pixels = metrics.get("pixels")
        nans = metrics.get("nan_count")
        return "failed", f"non-finite {', '.join(bad)} (scored pixels {pixels}, non-finite estimates {nans})"
    return "ok", None


def _finite(value: Any) -> bool:
    return isinstance(value, int | float) and not isinstance(value, bool) and math.isfinite(value)


def params_json(params: dict[str, Any]) -> str:
    return json.dumps(params, sort_keys=True)


def _results_columns(rows: list[dict[str, Any]], metrics: tuple[str, ...] | None) -> tuple[list[str], dict[str, str]]:
    """results.parquet's columns in order and the fixed ones' dtypes."""
    fixed = column_dtypes(metrics)
    params = sorted({k for row in rows for k in row if k.startswith("param_")})
    return [*VIEW_COLUMNS, *RUN_COLUMNS, *_score_columns(metrics), *params, *BOOKKEEPING_COLUMNS], fixed


def tidy_table(rows: list[dict[str, Any]], metrics: tuple[str, ...] | None = None):
    """The results table of ``rows`` with the contract's column order and dtypes."""
    return _typed_table(rows, *_results_columns(rows, metrics))


def results_arrow(rows: list[dict[str, Any]], metrics: tuple[str, ...] | None = None):
    """:func:`tidy_table` as the Arrow table results.parquet stores (:func:`_arrow_table`)."""
    return _arrow_table(rows, *_results_columns(rows, metrics))


def _column_dtypes(rows: list[dict[str, Any]], order: list[str], fixed: dict[str, str]) -> list[tuple[str, str]]:
    """Each column of ``order`` with its dtype: ``fixed``'s, else the one its values imply (:func:`_param_dtype`)."""
    return [(column, fixed.get(column) or _param_dtype([row.get(column) for row in rows])) for column in order]


def _typed_table(rows: list[dict[str, Any]], order: list[str], fixed: dict[str, str]):
    """``rows`` as a DataFrame with columns ``order``, each in its dtype (:func:`_column_dtypes`)."""
    import pandas as pd

    table = pd.DataFrame([{c: row.get(c) for c in order} for row in rows], columns=order)
    for column, dtype in _column_dtypes(rows, order, fixed):
        if dtype in ("list", "strings"):
            table[column] = [list(v) if isinstance(v, list | tuple) else [] for v in table[column]]
        elif dtype == "object":
            table[column] = table[column].astype(object).where(table[column].notna(), None)
        elif dtype == "float64":
            table[column] = pd.to_numeric(table[column], errors="coerce").astype("float64")
        else:
            table[column] = table[column].astype(dtype)
    return table


def _arrow_table(rows: list[dict[str, Any]], order: list[str], fixed: dict[str, str]):
    """What ``pyarrow.Table.from_pandas(_typed_table(rows, order, fixed), preserve_index=False)`` gives,
    pandas metadata included, built without pandas (aobench/results/arrow.py)."""
    from aobench.results import arrow

    return arrow.table([(c, dtype, [row.get(c) for row in rows]) for c, dtype in _column_dtypes(rows, order, fixed)])


def _param_dtype(values: list) -> str:
    """A parameter column's dtype: booleans, nullable integers, floats, or text."""
    present = [v for v in values if v is not None and not (isinstance(v, float) and math.isnan(v))]
    if present and all(isinstance(v, bool) for v in present):
        return "boolean"
    if present and all(isinstance(v, int) and not isinstance(v, bool) for v in present):
        return "Int64"
    if present and all(isinstance(v, int | float) and not isinstance(v, bool) for v in present):
        return "float64"
    return "object"


# ---------------------------------------------------------------- names and paths
#
# The checks of names and paths are aobench.fileio's (the scene loader uses them too); the view
# folder is built from checked names, and the results facade re-exports the checks for its writers.


def view_folder(scene: str, camera: str, width: int, height: int) -> str:
    """The folder of a view's images in a run folder: unique per scene name, camera and resolution."""
    return f"{check_name(scene, 'scene name')}__{check_name(camera, 'camera name')}__{int(width)}x{int(height)}"
