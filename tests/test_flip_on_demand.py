"""FLIP only where it is read (docs/metrics.md, "Metrics"): by default the workers leave ``flip`` NaN and
the report computes FLIP for the rows its image grids show, cached in the run folder by the images'
content; ``metrics: all`` (or a list naming flip) computes it for every row, under another score key.

Reference values: ``aobench.metrics.flip_map`` on the run folder's images (the function the worker and
the report both call), compared to float32 precision, the precision both keep their maps in."""

from __future__ import annotations

import math
import re
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

import aobench.metrics
from aobench.experiment import make_plan, run
from aobench.report import report_run, write_report
from aobench.results.layout import FLIP_CACHE, flip_map_file
from tests.test_runner import ROOT


def test_flip_evaluator_is_installed():
    """flip-evaluator is a dependency (pyproject.toml): without it every test below would read NaN."""
    assert aobench.metrics.flip_available()


def _experiment(tmp: Path, **overrides) -> dict:
    """One 32 x 24 view; HBAO at two settings (one its default), SSAO at its default: a grid of 2 or 3 rows."""
    spec = {
        "name": "flip",
        "scenes": [
            {"path": str(ROOT / "scenes" / "sphere_on_plane.yaml"), "cameras": ["main"], "resolution": [32, 24]}
        ],
        "reference": {"target_stderr": 0.02, "max_spp": 256},
        "methods": [
            {"name": "hbao", "params": {"directions": [4, 8], "steps": [4, 8]}, "zip": [["directions", "steps"]]},
            "ssao",
        ],
        "timing": {"warmup": 1, "repeats": 2, "max_repeats": 2},
        "output": str(tmp / "out"),
    }
    spec.update(overrides)
    return spec


@pytest.fixture(scope="module")
def runs(tmp_path_factory):
    """A default run with its report, then the same experiment with ``metrics: all`` into the same output."""
    tmp = tmp_path_factory.mktemp("flip")
    table, run_dir = run(_experiment(tmp), progress=False)
    report_run(run_dir)
    table_all, run_dir_all = run(_experiment(tmp, metrics="all"), progress=False)
    return tmp, (table, run_dir), (table_all, run_dir_all)


def _ok(run_dir: Path) -> pd.DataFrame:
    table = pd.read_parquet(run_dir / "results.parquet")
    ok = table[table["status"].eq("ok")]
    assert len(ok) == 3
    return ok


def _expected(run_dir: Path, row) -> np.ndarray:
    ref = np.load(run_dir / "images" / row["view"] / "reference.npz")
    acc = np.load(run_dir / row["image"])["accessibility"].astype(np.float64)
    return aobench.metrics.flip_map(acc, ref["accessibility"], ref["mask"] & np.isfinite(acc))


def test_default_rows_have_nan_flip_and_no_flip_map(runs):
    _tmp, (_table, run_dir), _ = runs
    ok = _ok(run_dir)
    assert ok["flip"].isna().all()  # the column is there, NaN: computed on request only
    assert ok[["rmse", "mae", "ssim", "psnr"]].notna().all().all()  # every other metric as before
    assert not any((run_dir / flip_map_file(image)).exists() for image in ok["image"])


def test_the_report_computes_flip_for_the_rows_it_shows_and_says_so(runs):
    _tmp, (_table, run_dir), _ = runs
    ok = _ok(run_dir)
    cached = sorted((run_dir / FLIP_CACHE).glob("*.npz"))
    md = (run_dir / "report.md").read_text()
    said = re.search(r"FLIP computed by this report for (\d+) of the (\d+) rows shown", md)
    assert said, "the grid's caption says which rows have FLIP"
    computed, shown = int(said[1]), int(said[2])
    # HBAO's best and default (one cell when they are one setting) and SSAO's default
    assert computed == shown == len(cached) and shown in (2, 3)
    # each cached map is flip_map of a row's image: the rows shown, each once
    maps = {i: _expected(run_dir, row) for i, (_, row) in enumerate(ok.iterrows())}
    matched = set()
    for path in cached:
        flip = np.load(path)["flip"]
        assert flip.dtype == np.float32
        hits = [i for i, m in maps.items() if np.allclose(flip, m, rtol=1e-6, atol=1e-7, equal_nan=True)]
        assert len(hits) == 1, path.name
        matched |= set(hits)
    assert len(matched) == shown
    # the summary table leaves FLIP out where no row has it (the grid shows it)
    header = (run_dir / "report" / "tables").glob("summary__*.csv")
    assert all("flip" not in p.read_text().splitlines()[0].split(",") for p in header)


def test_a_second_report_reads_the_cache_and_a_damaged_entry_is_computed_again(runs, monkeypatch, tmp_path):
    _tmp, (_table, run_dir), _ = runs
    calls = []
    real = aobench.metrics.flip_map
    monkeypatch.setattr(aobench.metrics, "flip_map", lambda *a: calls.append(1) or real(*a))
    cached = sorted((run_dir / FLIP_CACHE).glob("*.npz"))
    before = {p: p.read_bytes() for p in cached}
    write_report(run_dir, tmp_path / "again")
    assert calls == []  # every map the grid shows came from flip-cache/
    assert {p: p.read_bytes() for p in cached} == before
    assert "FLIP computed by this report" in (tmp_path / "again" / "report.md").read_text()
    cached[0].write_bytes(cached[0].read_bytes()[:40])  # cut off: read as a miss, computed, rewritten
    write_report(run_dir, tmp_path / "third")
    assert len(calls) == 1 and cached[0].read_bytes() == before[cached[0]]


def test_metrics_all_computes_flip_for_every_row_and_reuses_the_runs(runs):
    _tmp, (_table, run_dir), (table_all, run_dir_all) = runs
    ok = _ok(run_dir_all)
    assert table_all["cache_hit"].all()  # the renders and timings of the default run: only the scores are new
    for _, row in ok.iterrows():
        expected = _expected(run_dir_all, row)
        assert row["flip"] == pytest.approx(float(np.nanmean(expected)), rel=1e-9)
        kept = np.load(run_dir_all / flip_map_file(row["image"]))["flip"]
        np.testing.assert_allclose(kept, expected, rtol=1e-6, atol=1e-7, equal_nan=True)
    default = _ok(run_dir).set_index("task_key")
    for _, row in ok.iterrows():  # the other metrics are the default run's
        assert row["rmse"] == default.loc[row["task_key"], "rmse"]


def test_the_score_key_says_whether_the_score_holds_flip(tmp_path):
    def keys(**overrides):
        plan = make_plan(_experiment(tmp_path, **overrides), renderer="test")
        return plan, {j.key: j.score_key for j in plan.runs}

    default_plan, default = keys()
    everything_plan, everything = keys(metrics="all")
    listed_plan, listed = keys(metrics=["rmse", "mae", "bias", "flip"])
    without_plan, without = keys(metrics=["rmse", "mae", "bias"])
    assert default.keys() == everything.keys() == listed.keys() == without.keys()  # the same runs
    assert all(default[k] != everything[k] for k in default)  # a score without FLIP is not one with it
    assert everything == listed  # both hold FLIP
    assert default == without  # neither does; every other metric is in every score
    assert default_plan.skipped_metrics == without_plan.skipped_metrics == ("flip",)
    assert everything_plan.skipped_metrics == listed_plan.skipped_metrics == ()
    assert "flip" in default_plan.metrics and "flip" not in without_plan.metrics  # the columns


def test_compute_metrics_leaves_out_only_what_it_is_told():
    """``without`` gives NaN for flip and changes no other metric (the same call with and without it)."""
    rng = np.random.default_rng(0)
    reference = rng.uniform(0.2, 0.9, (24, 32))
    estimate = np.clip(reference + rng.normal(0, 0.05, reference.shape), 0, 1)
    stderr, mask = np.full(reference.shape, 0.01), np.ones(reference.shape, bool)
    full = aobench.metrics.compute_metrics(estimate, reference, stderr, mask)
    part = aobench.metrics.compute_metrics(estimate, reference, stderr, mask, without=("flip",))
    assert math.isfinite(full["flip"]) and math.isnan(part["flip"])
    assert full.keys() == part.keys()
    for k in full.keys() - {"flip"}:  # NaN (the depth regions, no view depth given) on both sides alike
        assert full[k] == part[k] or (math.isnan(full[k]) and math.isnan(part[k])), k
    with pytest.raises(ValueError, match="unknown"):
        aobench.metrics.compute_metrics(estimate, reference, stderr, mask, without=("accuracy",))


def test_a_study_of_flip_needs_metrics_to_name_it(tmp_path):
    """tune.objective: flip with metrics: left out would minimise NaN: refused before any trial."""
    from aobench.errors import ConfigError
    from aobench.tune.study import run_study

    spec = _experiment(tmp_path, methods=["hbao"], tune={"objective": "flip", "trials": 1})
    with pytest.raises(ConfigError, match=r"tune.objective: 'flip' is not among the experiment's metrics"):
        run_study(spec, "hbao")
    assert not (tmp_path / "out").exists()


def test_a_run_folder_that_cannot_hold_the_cache_is_reported_once_and_still_shows_flip(runs, tmp_path, capsys):
    import shutil

    _tmp, (_table, run_dir), _ = runs
    copy = tmp_path / "run"
    shutil.copytree(run_dir, copy, ignore=shutil.ignore_patterns(FLIP_CACHE, "report*"))
    (copy / FLIP_CACHE).write_text("not a folder")  # no map can be written under it
    write_report(copy)
    err = capsys.readouterr().err
    assert err.count("aobench: warning: FLIP maps not cached:") == 1 and FLIP_CACHE in err
    assert "FLIP computed by this report for" in (copy / "report.md").read_text()
