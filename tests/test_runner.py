"""The experiment runner: planning and validation, the content-addressed cache, failures as rows,
kill -9 and resume, the results table and the Python API."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
import yaml

import aobench
from aobench.cli import main
from aobench.experiment import make_plan, run
from aobench.experiment.store import ArtifactStore
from aobench.methods.skeleton import new_method
from aobench.results import SCHEMA_VERSION

ROOT = Path(__file__).resolve().parent.parent


def _experiment(tmp_path: Path, **overrides) -> dict:
    """A tiny experiment: two small views, HBAO and SSAO sweeps, the path tracer; a coarse reference."""
    spec = {
        "name": "tiny",
        "scenes": [
            {"path": str(ROOT / "scenes" / "groove.yaml"), "resolution": [40, 30]},
            {"path": str(ROOT / "scenes" / "sphere_on_plane.yaml"), "cameras": ["main"], "resolution": [32, 24]},
        ],
        "ao": {"radius": 1.0, "falloff": "linear", "weighting": "uniform"},
        "reference": {"target_stderr": 0.01, "max_spp": 256},
        "methods": [
            {
                "name": "hbao",
                "params": {"directions": [4, 8], "steps": [4, 8], "jitter": ["none", "hash"]},
                "zip": [["directions", "steps"]],
            },
            {"name": "ssao", "params": {"samples": 8, "noise": ["none", "4x4"]}},
            {"name": "pathtraced", "params": {"spp": [1, 4]}},
        ],
        "timing": {"warmup": 1, "repeats": 2, "time_limit_s": 120},
        "output": str(tmp_path / "out"),
    }
    spec.update(overrides)
    return spec


def _write(tmp_path: Path, spec: dict, name: str = "exp.yaml") -> Path:
    path = tmp_path / name
    path.write_text(yaml.safe_dump(spec, sort_keys=False))
    return path


# ---------------------------------------------------------------- planning


def test_sweeps_expand_with_zip_groups_and_products(tmp_path):
    plan = make_plan(_experiment(tmp_path))
    hbao = [j for j in plan.runs if j.method == "hbao" and j.view.scene.name == "groove"]
    # (directions, steps) zipped: 2 pairs, times 2 jitter modes
    assert sorted((j.params["directions"], j.params["steps"], j.params["jitter"]) for j in hbao) == [
        (4, 4, "hash"),
        (4, 4, "none"),
        (8, 8, "hash"),
        (8, 8, "none"),
    ]
    assert len(plan.views) == 2 and len(plan.gbuffers) == 2 and len(plan.references) == 2
    assert len(plan.runs) == 2 * (4 + 2 + 2)
    # the G-buffer holds the union of the channels the methods and the height-field reference read, and only that
    assert plan.gbuffers[0].channels == ("view_depth", "view_normal", "view_normal_geo")
    only_pt = make_plan(_experiment(tmp_path, methods=[{"name": "pathtraced", "params": {"spp": 2}}]))
    assert only_pt.gbuffers[0].channels == ()


def test_the_code_that_fills_a_stored_entry_keys_it(tmp_path, monkeypatch):
    """A run entry stores the counted cost columns beside the image and the times, so a change to the
    counting code (aobench/cost.py) plans every run anew, and leaves the G-buffers' keys alone (the
    planner hashes the package's sources: a copy of them, one file edited, is planned against)."""
    import shutil

    from aobench.experiment.plan import planner

    package = tmp_path / "package"
    shutil.copytree(planner.PACKAGE, package, ignore=shutil.ignore_patterns("__pycache__"))
    monkeypatch.setattr(planner, "PACKAGE", package)
    planner.code_hash.cache_clear()
    spec = _experiment(tmp_path)
    try:
        before = make_plan(spec, renderer="test renderer")
        with open(package / "cost.py", "a") as f:
            f.write("\n# edited\n")
        planner.code_hash.cache_clear()
        after = make_plan(spec, renderer="test renderer")
    finally:
        planner.code_hash.cache_clear()
    assert {j.key for j in before.gbuffers} == {j.key for j in after.gbuffers}
    assert not {j.key for j in before.runs} & {j.key for j in after.runs}


def test_dry_run_prints_the_plan_and_renders_nothing(tmp_path, capsys):
    path = _write(tmp_path, _experiment(tmp_path))
    assert main(["run", str(path), "--dry-run"]) == 0
    out = capsys.readouterr().out
    assert "gbuffers: 2 (0 cached, 2 to compute)" in out
    assert "references: 2 (0 cached, 2 to compute)" in out
    assert "method runs: 16 (0 cached, 16 to compute)" in out
    assert not any((tmp_path / "out" / ".store").glob("*/*/*.json"))


BAD = [
    ({"scenes": [{"path": "no_such_scene.yaml"}]}, "scenes[0].path: scene file", "not found"),
    ({"methods": [{"name": "no_such_method"}]}, "methods[0].name", "unknown method 'no_such_method'"),
    (
        {"methods": [{"name": "hbao", "params": {"directions": 0}}]},
        "methods[0].params",
        "'directions' = 0 is outside its range",
    ),
    ({"methods": [{"name": "hbao", "params": {"steps": "eight"}}]}, "methods[0].params", "'steps' must be int"),
    ({"methods": [{"name": "hbao", "params": {"directions": []}}]}, "methods[0].params.directions", "empty sweep"),
    (
        {
            "methods": [
                {"name": "hbao", "params": {"directions": [4, 8], "steps": [4]}, "zip": [["directions", "steps"]]}
            ]
        },
        "methods[0].zip[0]",
        "equal lengths",
    ),
    ({"methods": []}, "methods", "at least 1"),
    ({"timing": {"repeats": 0}}, "timing.repeats", "expected a number >= 1, got 0"),
    ({"ao": {"radius": -1}}, "ao.radius", "expected a number > 0"),
    ({"colour": "red"}, "colour", "unknown key"),
    ({"scenes": [{"path": "x.yaml", "camera": "main"}]}, "scenes[0].camera", "unknown key"),
    ({"metrics": ["rmse", "accuracy"]}, "metrics", "unknown ['accuracy']"),
]


@pytest.mark.parametrize(("overrides", "where", "what"), BAD)
def test_bad_experiments_are_refused_before_rendering(tmp_path, capsys, overrides, where, what):
    path = _write(tmp_path, _experiment(tmp_path, **overrides))
    assert main(["run", str(path)]) == 1
    err = capsys.readouterr().err
    assert err.startswith(f"aobench: error: {path}") and where in err and what in err, err
    assert "Traceback" not in err
    assert not (tmp_path / "out" / "tiny").exists()


def test_an_unwritable_output_is_refused(tmp_path, capsys):
    blocker = tmp_path / "file"
    blocker.write_text("not a folder")
    path = _write(tmp_path, _experiment(tmp_path, output=str(blocker / "out")))
    assert main(["run", str(path)]) == 1
    err = capsys.readouterr().err
    assert "output: cannot write to" in err and "Traceback" not in err


def test_a_yaml_syntax_error_names_file_and_line(tmp_path, capsys):
    path = tmp_path / "broken.yaml"
    path.write_text("name: x\nscenes: [a\nmethods: []\n")
    assert main(["run", str(path)]) == 1
    assert f"{path}:3" in capsys.readouterr().err


# ---------------------------------------------------------------- running, caching, results


@pytest.fixture(scope="module")
def first_run(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("run")
    spec = _experiment(tmp)
    return tmp, spec, run(spec, progress=False)


def test_results_table_and_manifest(first_run):
    _tmp, _spec, (table, run_dir) = first_run
    assert len(table) == 16 and (table["status"] == "ok").all(), table[["method", "status", "error"]]
    for col in (
        "scene",
        "camera",
        "method",
        "params",
        "seed",
        "ao_radius",
        "ao_falloff",
        "ao_weighting",
        "param_directions",
        "param_spp",
        "time_ms_median",
        "time_ms_iqr",
        "time_ms_min",
        "clock",
        "renderer",
        "gbuffer_time_ms",
        "rmse",
        "mae",
        "bias",
        "psnr",
        "ssim",
        "flip",
        "relmse",
        "mse_debiased",
        "noise_floor",
        "nan_count",
        "out_of_range_count",
        "edges_rmse",
        "far_rmse",
        "border_rmse",
        "status",
        "error",
        "cache_hit",
    ):
        assert col in table.columns, col
    assert not table["cache_hit"].any()
    gl = table[table["method"] != "pathtraced"]
    assert set(gl["clock"]) == {"wall_finish"} and gl["renderer"].str.contains("llvmpipe").all()
    assert set(table.loc[table["method"] == "pathtraced", "clock"]) == {"wall"}
    assert (table["time_ms_min"] <= table["time_ms_median"]).all()
    stored = pd.read_parquet(run_dir / "results.parquet")
    pd.testing.assert_frame_equal(stored, table)
    manifest = json.loads((run_dir / "manifest.json").read_text())
    assert manifest["status"] == "complete" and manifest["schema_version"] == SCHEMA_VERSION
    assert manifest["experiment_spec"]["name"] == "tiny" and "versions" in manifest and "machine" in manifest
    for image in table["image"]:
        assert (run_dir / image).is_file() and (run_dir / image).with_suffix(".png").is_file()
    assert (run_dir / "images" / "groove__main__40x30" / "reference.npz").is_file()
    assert len((run_dir / "rows.jsonl").read_text().splitlines()) == 16


def test_results_parquet_is_the_file_pandas_wrote(first_run, tmp_path):
    """results.parquet and paths.parquet are written from Arrow arrays without pandas (docs/measurements.md,
    "The default experiment: a cold run and its cached reruns": importing pandas was a sixth of a cached rerun). The reference is the writer before it, the
    contract's pandas table through DataFrame.to_parquet(index=False): both files must hold the same schema,
    the pandas metadata included, and the same values, and pandas must read them back alike. Cases: the
    rows of a real run (its rows.jsonl), those with a row of missing values added (None and NaN in typed
    columns, an empty list, new boolean, integer and all-missing parameter columns), no rows at all, and
    per-path rows (list and text-list columns)."""
    import pyarrow.parquet as pq

    from aobench.results import contract
    from aobench.results.folder import PATHS, RESULTS, write_paths, write_results

    _tmp, _spec, (_table, run_dir) = first_run
    metrics = tuple(json.loads((run_dir / "manifest.json").read_text())["metrics"])
    rows = [json.loads(line) for line in (run_dir / "rows.jsonl").read_text().splitlines()]
    missing = {
        **rows[0],
        "rmse": None,
        "ssim": float("nan"),
        "pixels": None,
        "seed": float("nan"),
        "times_ms": [],
        "error": float("nan"),
        "path": None,
        "param_flag": True,
        "param_count": 3,
        "param_none": None,
    }
    path_row = {
        "scene": "s",
        "path": "orbit",
        "width": 32,
        "height": 24,
        "method": "hbao",
        "frames": 3,
        "frames_ok": 2,
        "views": ["s__orbit-f0__32x24", "s__orbit-f1__32x24"],
        "static": False,
        "rmse_frames": [0.1, float("nan"), 0.3],
        "rmse_mean": 0.2,
        "flicker_frames": [],
        "temporal_std": float("nan"),
        "param_directions": 4,
    }
    cases = [
        (RESULTS, rows, write_results, lambda r: contract.tidy_table(r, metrics)),
        (RESULTS, [*rows, missing], write_results, lambda r: contract.tidy_table(r, metrics)),
        (RESULTS, [], write_results, lambda r: contract.tidy_table(r, metrics)),
        (PATHS, [path_row, {**path_row, "path": "still", "static": None}], write_paths, None),
    ]
    for i, (name, case, write, pandas_table) in enumerate(cases):
        folder = tmp_path / f"case{i}"
        folder.mkdir()
        if write is write_paths:
            write(folder, case)
            before = contract._typed_table(case, *contract._paths_columns(case))
        else:
            write(folder, case, metrics)
            before = pandas_table(case)
        before.to_parquet(tmp_path / f"before{i}.parquet", index=False)
        new, old = folder / name, tmp_path / f"before{i}.parquet"
        assert pq.read_schema(new).equals(pq.read_schema(old), check_metadata=True), i
        assert pq.read_table(new).equals(pq.read_table(old)), i
        pd.testing.assert_frame_equal(pd.read_parquet(new), pd.read_parquet(old))


def test_metrics_in_the_table_are_those_of_the_stored_images(first_run):
    """Reference: aobench.metrics on the stored NPZ images, recomputed here."""
    from aobench.metrics import compute_metrics

    _tmp, _spec, (table, run_dir) = first_run
    row = table[table["method"] == "hbao"].iloc[0]
    acc = np.load(run_dir / row["image"])["accessibility"]
    ref = np.load(run_dir / "images" / row["view"] / "reference.npz")
    mask = np.isfinite(acc) & ref["mask"]
    m = compute_metrics(acc, ref["accessibility"], ref["stderr"], mask)
    assert row["rmse"] == pytest.approx(m["rmse"], rel=1e-9) and row["mae"] == pytest.approx(m["mae"], rel=1e-9)


def test_a_rerun_recomputes_nothing(first_run):
    _tmp, spec, (table, _) = first_run
    plan = make_plan(spec)
    assert all(cached == total for total, cached in plan.counts().values())
    again, _run_dir = run(spec, progress=False)
    assert again["cache_hit"].all()
    cols = ["task_key", "time_ms_median", "rmse", "ssim"]
    pd.testing.assert_frame_equal(again[cols], table[cols])


def test_python_api_returns_the_table_and_the_run_folder(first_run):
    _tmp, spec, _ = first_run
    table, run_dir = aobench.run(spec, progress=False)
    assert isinstance(table, pd.DataFrame) and run_dir.is_dir() and len(table) == 16


def test_editing_one_methods_shader_recomputes_only_that_method(tmp_path):
    plugins = tmp_path / "plugins"
    folder = new_method("ring", plugins)
    spec = _experiment(
        tmp_path,
        plugin_paths=[str(plugins)],
        methods=[
            {"name": "hbao", "params": {"directions": [4, 8]}},
            {"name": "ring", "params": {"samples": [4, 8]}},
        ],
    )
    first, _ = run(spec, progress=False)
    assert (first["status"] == "ok").all()
    shader = folder / "ring.frag.glsl"
    shader.write_text(shader.read_text() + "\n// an edited comment changes the source, so the outputs\n")
    plan = make_plan(spec)
    pending = {j.method for j in plan.runs if not plan.store.has("run", j.key)}
    assert pending == {"ring"}
    second, _ = run(spec, progress=False)
    assert second.loc[second["method"] == "hbao", "cache_hit"].all()
    assert not second.loc[second["method"] == "ring", "cache_hit"].any()


# ---------------------------------------------------------------- failures are rows


FAULTY = """
import os, time
from aobench.methods import GLScreenMethod, Param, register_method

class Faulty(GLScreenMethod):
    name = "faulty"
    description = "raises, hangs or crashes the process on demand"
    channels = ("view_depth",)
    shader = "faulty.frag.glsl"
    params = (Param("mode", str, "ok", "what goes wrong", choices=("ok", "raise", "hang", "crash")),)

    def prepare(self, frame, params):
        if params["mode"] == "raise":
            raise RuntimeError("this method is broken on purpose")
        if params["mode"] == "hang":
            time.sleep(600)
        if params["mode"] == "crash":
            os.kill(os.getpid(), 9)
        return super().prepare(frame, params)

register_method(Faulty)
"""

FAULTY_SHADER = """#version 430
#include "screen_pass.glsl"
void main() { out_accessibility = 1.0; }
"""


def faulty_experiment(tmp_path: Path, **overrides) -> dict:
    """The `faulty` plugin (raise, hang, crash, ok) beside HBAO on a tiny view, 8 s time limit."""
    folder = tmp_path / "plugins" / "faulty"
    folder.mkdir(parents=True)
    (folder / "__init__.py").write_text(FAULTY)
    (folder / "faulty.frag.glsl").write_text(FAULTY_SHADER)
    return _experiment(
        tmp_path,
        plugin_paths=[str(tmp_path / "plugins")],
        scenes=[{"path": str(ROOT / "scenes" / "groove.yaml"), "resolution": [24, 18]}],
        methods=[
            {"name": "faulty", "params": {"mode": ["raise", "hang", "crash", "ok"]}},
            {"name": "hbao", "params": {"directions": 4}},
        ],
        timing={"warmup": 0, "repeats": 1, "time_limit_s": 8},
        **overrides,
    )


def test_raising_hanging_and_crashing_methods_become_failure_rows(tmp_path):
    spec = faulty_experiment(tmp_path)
    table, _run_dir = run(spec, progress=False)
    status = {
        json.loads(p)["mode"] if "mode" in p else "hbao": s
        for p, s in zip(table["params"], table["status"], strict=True)
    }
    assert status == {"raise": "failed", "hang": "timeout", "crash": "failed", "ok": "ok", "hbao": "ok"}
    errors = dict(zip(table["params"], table["error"], strict=True))
    assert any("broken on purpose" in str(e) for e in errors.values())
    assert any("worker process died" in str(e) and "signal 9" in str(e) for e in errors.values())
    assert any("time limit of 8 s" in str(e) for e in errors.values())
    # failures are not cached: a rerun tries them again, the successes are cache hits
    plan = make_plan(spec)
    assert sum(not plan.store.has("run", j.key) for j in plan.runs) == 3


def test_kill_9_mid_run_leaves_no_corrupt_entry_and_the_next_run_resumes(tmp_path):
    spec = _experiment(
        tmp_path,
        methods=[{"name": "hbao", "params": {"directions": [1, 2, 3, 4, 5, 6, 7, 8], "steps": [4, 8], "seed": [0, 1]}}],
        timing={"warmup": 1, "repeats": 3, "time_limit_s": 120},
    )
    path = _write(tmp_path, spec)
    proc = subprocess.Popen(
        [sys.executable, "-m", "aobench", "run", str(path), "--no-progress"],
        start_new_session=True,
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
    )
    store = ArtifactStore(tmp_path / "out" / ".store")
    deadline = time.time() + 120
    while time.time() < deadline and len(list((store.root / "run").glob("*/*.json"))) < 5:
        time.sleep(0.05)
    os.killpg(proc.pid, signal.SIGKILL)  # the runner and its worker, mid-run
    proc.wait()
    done = len(list((store.root / "run").glob("*/*.json")))
    total = len(make_plan(spec).runs)
    assert 5 <= done < total
    for meta in store.root.glob("*/*/*.json"):  # every committed entry is whole
        kind, key = meta.parent.parent.name, meta.stem
        assert store.get(kind, key) is not None, meta
    killed_run = next((tmp_path / "out" / "tiny").iterdir())
    assert json.loads((killed_run / "manifest.json").read_text())["status"] == "running"
    table, _ = run(spec, progress=False)
    assert (table["status"] == "ok").all() and len(table) == total
    assert table["cache_hit"].sum() >= done - 2  # what finished before the kill is reused


def test_the_recorded_package_versions_are_those_importlib_metadata_gives():
    """provenance.versions reads each Version field from its metadata's header (a cached rerun's time);
    the reference is importlib.metadata.version, which parses the whole file."""
    from importlib import metadata

    from aobench.provenance import VERSIONED, versions

    expected = {}
    for dist in VERSIONED:
        try:
            expected[dist] = metadata.version(dist)
        except metadata.PackageNotFoundError:
            expected[dist] = "absent"
    assert versions() == expected
