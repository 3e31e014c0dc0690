"""Significance in ``aobench report A B`` (aobench/report/compare.py; docs/reports.md, "Comparing two runs"): a
time change only when the Mann-Whitney U test over the two runs' repeats and the calibrated ratio say so, an
error change only beyond the references' noise, and "no significant change" otherwise."""

from __future__ import annotations

import csv
import json
import math
import shutil
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
import yaml

import aobench
from aobench.report.compare import (
    NO_CHANGE,
    TIME_ALPHA,
    error_change,
    mann_whitney_p,
    smallest_p,
    time_change,
    write_comparison,
)

ROOT = Path(__file__).resolve().parent.parent

# ---------------------------------------------------------------- the U test against closed forms


def test_the_u_test_matches_its_exact_distribution():
    # wholly apart: U = 0, and of the C(m + n, m) equally likely orderings under H0 one has U = 0 on each
    # side, so the two-sided p is 2 / C(m + n, m) (Mann and Whitney 1947)
    assert mann_whitney_p([1, 2, 3, 4, 5], [6, 7, 8, 9, 10]) == pytest.approx(2 / math.comb(10, 5))
    assert mann_whitney_p([1.0, 2, 3], [4.0, 5, 6]) == pytest.approx(2 / math.comb(6, 3))
    # m = n = 2, a = [1, 3], b = [2, 4]: U_a = 1 (only 3 > 2); the six orderings give U = 0, 1, 2, 2, 3, 4,
    # so P(U <= 1) = 2/6 and the two-sided p = 2 x 2/6
    assert mann_whitney_p([1, 3], [2, 4]) == pytest.approx(2 / 3)
    assert smallest_p(5, 5) == pytest.approx(2 / 252) and smallest_p(2, 2) == pytest.approx(1 / 3)


A = [10.0, 10.1, 10.2, 10.3, 10.4]


def test_repeats_wholly_apart_and_twice_as_long_are_slower():
    change = time_change(A, [2 * t for t in A])
    assert change.verdict == "slower" and change.significant
    assert change.p == pytest.approx(2 / 252) and change.calibrated == pytest.approx(2.0)
    assert time_change([2 * t for t in A], A).verdict == "faster"


def test_a_change_below_the_factor_is_none():
    # wholly apart (p = 2/252 < TIME_ALPHA) but 5% slower: below asv's factor 1.1
    change = time_change(A, [t + 0.5 for t in A])
    assert change.p < TIME_ALPHA and change.verdict == NO_CHANGE


def test_overlapping_repeats_are_no_change():
    assert time_change(A, [10.05, 10.15, 10.25, 10.35, 13.0]).verdict == NO_CHANGE


def test_too_few_repeats_cannot_be_significant():
    # 2 x 2 repeats: the smallest p is 1/3, never below the threshold, so the test is not run
    change = time_change([1.0, 1.1], [5.0, 5.1])
    assert change.verdict == "too few repeats" and not change.significant


def test_the_calibration_ratio_explains_a_slower_machine():
    b = [20.05, 20.25, 20.45, 20.65, 20.85]  # twice A's times, interleaved with them once halved
    assert time_change(A, b).verdict == "slower"
    calibrated = time_change(A, b, calibration_ratio=2.0)
    assert calibrated.verdict == NO_CHANGE and calibrated.ratio == pytest.approx(np.median(b) / np.median(A))


def test_one_cached_measurement_is_never_a_change():
    assert time_change(A, list(A), calibration_ratio=1.3).verdict == "same measurement"


def test_error_changes_beyond_the_references_noise():
    # noise: hypot(0.003, 0.004) = 0.005
    assert error_change("rmse", 0.10, 0.11, 0.003, 0.004).verdict == "worse"
    assert error_change("rmse", 0.10, 0.09, 0.003, 0.004).verdict == "better"
    assert error_change("rmse", 0.10, 0.104, 0.003, 0.004).verdict == NO_CHANGE
    assert error_change("flip", 0.10, 0.2, 0.003, 0.004).verdict == "not tested"  # not the reference's units
    assert error_change("rmse", 0.10, 0.2, math.nan, 0.004).verdict == "not tested"


# ---------------------------------------------------------------- two real runs


@pytest.fixture(scope="module")
def run_a(tmp_path_factory):
    folder = tmp_path_factory.mktemp("significance")
    path = folder / "sig.yaml"
    spec = {
        "name": "sig",
        "scenes": [{"path": str(ROOT / "scenes" / "groove.yaml"), "resolution": [16, 12]}],
        "reference": {"target_stderr": 0.05, "max_spp": 16, "heightfield": {"enabled": False}},
        "methods": [{"name": "hbao", "params": {"directions": [2, 4]}}, {"name": "ssao", "params": {"samples": 4}}],
        "timing": {"warmup": 1, "repeats": 5, "max_repeats": 5, "time_limit_s": 60},
        "output": str(folder / "out"),
    }
    path.write_text(yaml.safe_dump(spec, sort_keys=False))
    return aobench.run(path).run_dir


def _changes(files) -> dict[tuple[str, str], str]:
    (table,) = files.tables_dir.glob("compare_runs__*.csv")
    with open(table) as fh:
        return {(r["method"], r["params"]): r["change"] for r in csv.DictReader(fh)}


def test_a_run_against_itself_has_no_significant_change(run_a, tmp_path):
    files = write_comparison(run_a, run_a, tmp_path / "same")
    changes = _changes(files)
    assert changes and all(c.startswith(NO_CHANGE) for c in changes.values()), changes
    md = files.markdown.read_text()
    assert "Mann-Whitney U" in md and "Of the 3 settings both runs scored: no significant change in any." in md


def test_a_slower_and_worse_copy_is_marked(run_a, tmp_path):
    """B: a copy of A whose hbao rows take 100 ms longer (every repeat: wholly apart from A's) and score 0.2 more RMSE, beyond the
    references' noise floors (which the rows store); its ssao rows are A's."""
    b = tmp_path / "b"
    shutil.copytree(run_a, b)
    manifest = json.loads((b / "manifest.json").read_text())
    manifest["run_id"] = "copy"
    (b / "manifest.json").write_text(json.dumps(manifest))
    table = pd.read_parquet(b / "results.parquet")
    hbao = table["method"] == "hbao"
    assert (table.loc[hbao, "noise_floor"] < 0.2 / 2).all()  # so 0.2 is beyond hypot of the two floors
    table.loc[hbao, "times_ms"] = table.loc[hbao, "times_ms"].map(lambda ts: [t + 100 for t in ts])
    table.loc[hbao, "time_ms_median"] += 100
    table.loc[hbao, "rmse"] += 0.2
    table.to_parquet(b / "results.parquet", index=False)
    files = write_comparison(run_a, b, tmp_path / "cmp")
    changes = _changes(files)
    # two hbao settings (directions 2 and 4) and one ssao setting, said once per view above its table
    assert "Of the 3 settings both runs scored: 2 slower, 2 rmse worse; 1 with no significant change." in (
        files.markdown.read_text()
    )
    for (method, _params), change in changes.items():
        if method == "hbao":
            # five repeats a side wholly apart: p = 2 / C(10, 5) = 0.0079
            assert change.startswith("slower x") and "(p = 0.0079)" in change and "rmse worse (+0.2" in change, change
        else:
            assert change.startswith(NO_CHANGE), change
