"""Run folders of an older schema version, migrated forward when they are read.

A benchmark's old runs stay comparable only if a newer aobench still reads them, so a folder is
never refused for its age: :func:`migrate_manifest` and :func:`migrate_rows` bring its manifest and
its rows forward one version at a time, in memory (the folder itself is left as it was written), and
the manifest says ``migrated_from`` (docs/experiments.md, "The run folder"). Values a version did not
record stay missing (NaN or None), never invented.

Version 1 (aobench before the run-folder contract): one AO definition, the experiment's ``ao``; view
folders ``images/<scene>__<camera>/`` without the resolution; no camera paths or post passes; a manifest
without ``metrics``, ``definitions``, ``views`` or ``methods``; fewer timing columns.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

Row = dict[str, Any]


def _rows_v1(rows: list[Row]) -> list[Row]:
    """Version 1 rows as version 2 rows: the view folder (version 1's has no resolution), the pipeline
    columns of a run without post passes, a fixed camera (no path, no frame)."""
    out = []
    for row in rows:
        row = dict(row)
        row.setdefault("view", f"{row.get('scene')}__{row.get('camera')}")
        row.setdefault("base_method", row.get("method"))
        row.setdefault("post", "[]")
        row.setdefault("path", None)
        row.setdefault("frame", None)
        out.append(row)
    return out


def _manifest_v1(manifest: dict[str, Any], rows: list[Row]) -> dict[str, Any]:
    """A version 1 manifest as a version 2 one: its metrics (the score columns its rows have, else the
    experiment's ``metrics``), its one definition (the experiment's ``ao``), its views (from its rows,
    in their order) and no record of the methods' settings."""
    from aobench.definition import AODefinition
    from aobench.metrics import METRIC_COLUMNS

    spec = manifest.get("experiment_spec") or {}
    columns = {c for row in rows for c in row}
    metrics = [m for m in METRIC_COLUMNS if m in columns] if rows else list(spec.get("metrics") or METRIC_COLUMNS)
    ao = {**AODefinition().as_dict(), **(spec.get("ao") or {})}
    definition = {k: ao[k] for k in ("radius", "falloff", "weighting")}
    views: dict[str, dict[str, Any]] = {}
    for row in rows:
        views.setdefault(
            row["view"],
            {
                "view": row["view"],
                "scene": row.get("scene"),
                "camera": row.get("camera"),
                "width": row.get("width"),
                "height": row.get("height"),
                "path": None,
                "frame": None,
            },
        )
    return {
        **manifest,
        "metrics": manifest.get("metrics") or metrics,
        "definitions": manifest.get("definitions") or [definition],
        "views": manifest.get("views") or list(views.values()),
        "methods": manifest.get("methods") or {},
        "replayed": manifest.get("replayed", False),
    }


# version -> (its rows one version on, its manifest one version on given those rows)
STEPS: dict[int, tuple[Callable[[list[Row]], list[Row]], Callable[[dict[str, Any], list[Row]], dict[str, Any]]]] = {
    1: (_rows_v1, _manifest_v1),
}


def migrate_rows(rows: list[Row], version: int, target: int) -> list[Row]:
    """``rows`` of a folder of schema ``version`` as rows of schema ``target``."""
    for v in range(version, target):
        rows = STEPS[v][0](rows)
    return rows


def migrate_manifest(manifest: dict[str, Any], rows: list[Row], target: int) -> dict[str, Any]:
    """``manifest`` (of its own ``schema_version``) as a manifest of schema ``target``; ``rows``: the
    folder's rows as written (some versions' manifests are rebuilt in part from them)."""
    version = manifest["schema_version"]
    for v in range(version, target):
        rows = STEPS[v][0](rows)
        manifest = {**STEPS[v][1](manifest, rows), "schema_version": v + 1}
    return {**manifest, "migrated_from": version}


def with_contract_columns(table, metrics: tuple[str, ...]):
    """``table`` (a results.parquet of this schema version) with every fixed column of the contract it
    lacks added as missing: a column is added within a version (the calibration's
    ``time_ms_corrected``, docs/timing.md, "Load-corrected time") and never renamed or given another
    meaning, so a folder written before it existed reads with NaN, None or an empty list there, never
    a made-up value and never a KeyError (the rows.jsonl path gets the same from tidy_table)."""
    import pandas as pd

    from aobench.results.contract import column_dtypes

    missing = {c: d for c, d in column_dtypes(metrics).items() if c not in table.columns}
    if not missing:
        return table
    table = table.copy()
    for column, dtype in missing.items():
        if dtype in ("list", "strings"):
            table[column] = [[] for _ in range(len(table))]
        elif dtype == "object":
            table[column] = pd.Series([None] * len(table), index=table.index, dtype=object)
        elif dtype == "float64":
            table[column] = pd.Series(float("nan"), index=table.index, dtype="float64")
        else:  # Int64, boolean: pandas' own missing value
            table[column] = pd.Series(pd.NA, index=table.index, dtype=dtype)
    return table


def can_migrate(version: Any, target: int) -> bool:
    """Whether a folder of schema ``version`` can be read as ``target``: an older version with a step
    for each version between (a newer one is refused: its meaning is not known here)."""
    if not isinstance(version, int) or isinstance(version, bool) or version > target:
        return False
    return all(v in STEPS for v in range(version, target))
