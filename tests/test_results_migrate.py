"""A run folder of an older schema version is migrated forward on read, never refused
(aobench/results/migrate.py; docs/experiments.md, "The run folder")."""

from __future__ import annotations

import json
import math

import numpy as np
import pandas as pd
import pytest

import aobench
from aobench.errors import UserError
from aobench.results import SCHEMA_VERSION, layout
from aobench.results.folder import read_manifest, read_results

# results.parquet as schema version 1 wrote it (aobench/experiment/runner.py before the run-folder
# contract): no view, path, frame, pipeline or interval columns, metrics after the timing
V1_ROWS = [
    {
        "scene": "groove",
        "camera": "main",
        "method": "hbao",
        "params": json.dumps({"directions": d}),
        "seed": None,
        "ao_radius": 1.0,
        "ao_falloff": "linear",
        "ao_weighting": "uniform",
        "width": 32,
        "height": 24,
        "param_directions": d,
        "time_ms_median": 1.5 * d,
        "time_ms_iqr": 0.1,
        "time_ms_min": 1.4 * d,
        "gbuffer_time_ms": 0.3,
        "prepare_ms": 2.0,
        "clock": "wall_finish",
        "renderer": "llvmpipe",
        "rmse": 0.1 / d,
        "mae": 0.05 / d,
        "bias": -0.01,
        "status": "ok",
        "error": None,
        "cache_hit": False,
        "task_key": f"{d:064x}",
        "image": f"images/groove__main/hbao-{d:012x}.npz",
    }
    for d in (4, 8)
]


def _v1_folder(tmp_path):
    run_dir = tmp_path / "results" / "old" / "20260101-000000-1"
    images = run_dir / "images" / "groove__main"
    images.mkdir(parents=True)
    manifest = {
        "schema_version": 1,
        "kind": "aobench.run",
        "experiment": "old",
        "run_id": run_dir.name,
        "status": "complete",
        "created": "2026-01-01T00:00:00+00:00",
        "aobench_version": "0.0.1",
        "git_commit": None,
        "experiment_file": None,
        "experiment_spec": {"name": "old", "ao": {"radius": 1.0, "falloff": "linear", "weighting": "uniform"}},
        "counts": {"method runs": [2, 0]},
        "executor": "local",
        "finished": "2026-01-01T00:00:10+00:00",
        "wall_time_s": 10.0,
        "task_time_s": 8.0,
        "rows": 2,
        "failures": 0,
    }
    (run_dir / "manifest.json").write_text(json.dumps(manifest))
    pd.DataFrame(V1_ROWS).to_parquet(run_dir / "results.parquet", index=False)
    acc = np.full((24, 32), 0.5, np.float32)
    np.savez(images / "reference.npz", accessibility=acc, stderr=acc * 0, mask=np.ones(acc.shape, bool))
    for row in V1_ROWS:
        np.savez(run_dir / row["image"], accessibility=acc)
    return run_dir


def test_a_version_1_folder_is_read_as_the_current_version(tmp_path):
    run_dir = _v1_folder(tmp_path)
    manifest = read_manifest(run_dir)
    assert manifest["schema_version"] == SCHEMA_VERSION and manifest["migrated_from"] == 1
    assert manifest["definitions"] == [{"radius": 1.0, "falloff": "linear", "weighting": "uniform"}]
    assert [v["view"] for v in manifest["views"]] == ["groove__main"]  # version 1's folder: no resolution
    assert manifest["metrics"] == ["rmse", "mae", "bias"]

    table = aobench.load(run_dir)
    assert list(table["view"]) == ["groove__main"] * 2
    assert list(table["base_method"]) == ["hbao", "hbao"] and list(table["post"]) == ["[]", "[]"]
    assert table["path"].isna().all() and table["frame"].isna().all()
    assert list(table["rmse"]) == [r["rmse"] for r in V1_ROWS]
    assert list(table["param_directions"]) == [4, 8]
    assert all(math.isnan(v) for v in table["time_ms_ci_low"])  # not recorded in version 1: missing, not made up
    _, _, _, notes = read_results(run_dir, tuple(manifest["metrics"]))
    assert any("schema version 1" in note for note in notes)


def test_the_report_reads_a_version_1_folder(tmp_path):
    from aobench.report.load import load_run

    run = load_run(_v1_folder(tmp_path))
    (view,) = run.views()
    assert run.reference_file(view) == run.path / layout.npz(f"{layout.view_images('groove__main')}/reference")
    assert run.reference_file(view).is_file()
    assert not [m for m in run.missing if "reference" in m]
    assert len(run.view_rows(view)) == 2


def test_a_folder_of_a_newer_version_is_refused(tmp_path):
    run_dir = _v1_folder(tmp_path)
    manifest = json.loads((run_dir / "manifest.json").read_text())
    (run_dir / "manifest.json").write_text(json.dumps({**manifest, "schema_version": SCHEMA_VERSION + 1}))
    with pytest.raises(UserError, match=f"schema version {SCHEMA_VERSION + 1}"):
        read_manifest(run_dir)
