"""The report's verdicts (docs/reports.md, "Each method on its own terms", "Time budgets through timing
noise", "CPU methods"): which figure ranks each method, a budget that cuts a time interval, ties from
the bootstrap, and the CPU methods' own leaderboard.

The run folders are written through aobench/results (write_manifest, write_results) with numbers
chosen by hand; no rendering. Every expected value is worked out in the test from those numbers:
geometric means by hand, ties and non-ties from the bootstrap's closed form (a per-view ratio that is
the same on every view gives every resample that ratio; per-view ratios of +-d on half the views each
put resamples at both ends of [-d, d] with probability 1/16 each, more than the 2.5% tails).
"""

from __future__ import annotations

import csv
import json
import math
from pathlib import Path

import pytest

from aobench.report import write_report
from aobench.results.folder import write_manifest, write_results
from tests.synthetic_runs import setting_row, view_id, write_reference

METRICS = ("rmse", "mae", "bias", "mse", "mse_debiased", "noise_floor")
GL_RENDERER = "llvmpipe (LLVM 19.1.7, 256 bits)"
SIZE = 8
VIEWS = ("alpha", "beta", "gamma", "delta")

# What each pipeline declares, as the manifest records it (aobench/methods/api.py, Estimate.text).
METHODS = {
    "exact": ("gl", "AO with the experiment's weighting, the experiment's falloff"),
    "alternating": ("gl", "AO with uniform weighting, the experiment's falloff"),
    "obscure": ("gl", "obscurance (no exact AO definition)"),
    "cosine": ("gl", "AO with cosine weighting, none falloff"),
    "pathtraced": ("mitsuba", "AO with the experiment's weighting, the experiment's falloff"),
}

# Per view: (method, params, time ms, interval half-width as a fraction, rmse, extra columns). The
# reference's noise floor is 0.0001 everywhere: below 0.1 x every RMSE (at least 0.005), so no view is debiased here. The
# views differ tenfold, as scenes do.
EXACT = {"alpha": 0.01, "beta": 0.1, "gamma": 0.02, "delta": 0.08}
# 'alternating' is 0.8 x 'exact' on alpha and gamma and 1.25 x on beta and delta: the same geometric mean
ALTERNATING = {v: e * (0.8 if v in ("alpha", "gamma") else 1.25) for v, e in EXACT.items()}
# 'cosine' is 1.5 x 'exact' by rmse_native on every view (its raw rmse is 0.2 everywhere)
COSINE = {v: 1.5 * e for v, e in EXACT.items()}
# 'obscure' is far off by raw rmse (0.3) but 0.5 x 'exact' by rmse_calibrated, at powers 2 and 3
OBSCURE = {v: 0.5 * e for v, e in EXACT.items()}
POWER = {"alpha": 2.0, "beta": 3.0, "gamma": 2.0, "delta": 3.0}
BUDGETS = [4, 16]


def _rows_of(view: str) -> list[tuple]:
    rows = [
        ("exact", {"taps": 8}, 2.0, 0.1, EXACT[view], {}),
        # slower and better: its interval [3, 5] is cut by the 4 ms budget (uncertain there)
        ("exact", {"taps": 16}, 4.0, 0.25, EXACT[view] / 2, {}),
        ("alternating", {"taps": 8}, 2.0, 0.1, ALTERNATING[view], {}),
        ("cosine", {"taps": 8}, 2.0, 0.1, 0.2, {"rmse_native": COSINE[view]}),
        (
            "obscure",
            {"taps": 8},
            2.0,
            0.1,
            0.3,
            {"rmse_calibrated": OBSCURE[view], "calibration_power": POWER[view]},
        ),
        ("pathtraced", {"spp": 4}, 3.0, 0.1, 0.04, {}),  # inside every GL budget, and left out of them
    ]
    return rows


def _write_run(
    folder: Path, rows_of=_rows_of, noise_floor: float = 0.0001, corrected: bool = False, metrics=METRICS
) -> Path:
    rows = []
    for scene in VIEWS:
        reference = write_reference(folder, view_id(scene, SIZE), SIZE, noise_floor)
        for i, (method, params, t, width, e, extra) in enumerate(rows_of(scene)):
            corrected_time = {"time_ms_corrected": 0.5 * t} if corrected else {}
            rows.append(
                setting_row(
                    folder, scene, SIZE, i, method, params, t, width, e,
                    image=reference + e, gl_renderer=GL_RENDERER, load_avg=0.5,
                    mse=e * e, mse_debiased=e * e - noise_floor**2, noise_floor=noise_floor,
                    **corrected_time, **extra,
                )
            )  # fmt: skip
    write_manifest(
        folder,
        {
            "status": "complete",
            "experiment": "verdicts",
            "run_id": folder.name,
            "experiment_spec": {
                "name": "verdicts",
                "ao": {"radius": 1.0, "falloff": "linear", "weighting": "uniform"},
                "timing": {"warmup": 1, "repeats": 5, "max_repeats": 30, "rel_ci": 0.3},
                "methods": [],
                "report": {"budgets_ms": BUDGETS},
            },
            "metrics": list(metrics),
            "machine": {"cpu": "Test CPU", "cores": 2},
            "renderer": GL_RENDERER,
            "views": [
                {"view": f"{s}__main__{SIZE}x{SIZE}", "scene": s, "camera": "main", "width": SIZE, "height": SIZE}
                for s in VIEWS
            ],
            "methods": {
                m: {"backend": b, "estimates": text, "defaults": {}, "settings": []} for m, (b, text) in METHODS.items()
            },
        },
    )
    write_results(folder, rows, metrics)
    return folder


@pytest.fixture(scope="module")
def verdicts(tmp_path_factory):
    run_dir = _write_run(tmp_path_factory.mktemp("verdicts") / "run")
    write_report(run_dir)
    return run_dir


def _csv(path: Path) -> dict[str, dict[str, str]]:
    with path.open(newline="") as fh:
        return {r["method"]: r for r in csv.DictReader(fh)}


def _geomean(values) -> float:
    return math.exp(sum(math.log(v) for v in values) / len(values))


def _table(run_dir: Path, name: str) -> dict[str, dict[str, str]]:
    return _csv(run_dir / "report" / "tables" / f"{name}.csv")


# ---------------------------------------------------------------- each method on its own terms


def test_an_obscurance_method_is_ranked_by_its_calibrated_error(verdicts):
    """obscure at 4 ms: the geometric mean of its rmse_calibrated (0.5 x exact's on every view, 0.4 or
    0.625 x alternating's, 1/3 x cosine's: better than each on every view, so on every resample), with
    its raw rmse (0.3 everywhere) beside it: rank 1. Like with like (raw rmse) it is last: 0.3 against
    cosine's 0.2 and exact's and alternating's at most 0.125, on every view."""
    board = _table(verdicts, "leaderboard")
    obscure = board["obscure"]
    assert obscure["figure"] == "rmse_calibrated"
    assert float(obscure["geomean_4ms"]) == pytest.approx(_geomean(OBSCURE.values()), rel=1e-12)
    assert float(obscure["rmse_4ms"]) == pytest.approx(0.3, rel=1e-12)
    assert obscure["rank_4ms"] == "1"
    raw = _table(verdicts, "leaderboard_rmse")
    assert float(raw["obscure"]["geomean_4ms"]) == pytest.approx(0.3, rel=1e-12)
    assert raw["obscure"]["figure"] == "rmse" and raw["obscure"]["rank_4ms"] == "4"
    md = (verdicts / "report.md").read_text()
    assert "rmse_calibrated (p 2 to 3)" in md  # the fitted powers beside the figure


def test_another_definition_is_ranked_by_its_native_error(verdicts):
    board = _table(verdicts, "leaderboard")
    assert board["cosine"]["figure"] == "rmse_native"
    assert float(board["cosine"]["geomean_4ms"]) == pytest.approx(_geomean(COSINE.values()), rel=1e-12)
    assert board["exact"]["figure"] == "rmse"  # noise floor 0.0001 < 0.1 x every RMSE: not debiased


def test_a_leaderboard_that_mixes_figures_says_so(verdicts):
    md = (verdicts / "report.md").read_text()
    top = md[md.index("## Leaderboard") : md.index("**Leaderboard over")]
    assert "This leaderboard mixes figures" in top
    assert "obscure by rmse_calibrated" in top and "cosine by rmse_native" in top
    assert "cosine: cosine weighting, none falloff" in top
    assert "like-with-like leaderboard" in top and "### Like with like" in md


def test_the_reference_noise_decides_debiasing(tmp_path):
    """A noise floor of 0.006, above 0.1 x the lowest RMSE of a method estimating the definition on
    every view (exact's 16-tap setting, 0.5 x exact: 0.005 to 0.05), so every view is debiased: exact's
    figure is sqrt(rmse^2 - 0.006^2) (rmse^2 - stderr^2 is what the rows store as mse_debiased), its raw
    rmse beside it; pathtraced (Mitsuba, sharing the reference's sampler) keeps its raw rmse."""
    run_dir = _write_run(tmp_path / "run", noise_floor=0.006)
    write_report(run_dir)
    board = _table(run_dir, "leaderboard")
    expected = _geomean([math.sqrt(e * e - 0.006**2) for e in EXACT.values()])
    assert board["exact"]["figure"] == "rmse_debiased"
    assert float(board["exact"]["geomean_4ms"]) == pytest.approx(expected, rel=1e-9)
    assert float(board["exact"]["rmse_4ms"]) == pytest.approx(_geomean(EXACT.values()), rel=1e-12)
    cpu = _table(run_dir, "leaderboard_cpu")
    assert cpu["pathtraced"]["figure"] == "rmse" and float(cpu["pathtraced"]["geomean_4ms"]) == pytest.approx(0.04)
    assert "rmse, debiased: sqrt(max(mse_debiased, 0)), on the 4 of 4 views" in (run_dir / "report.md").read_text()


# a flat image (the reference's mean) scores twice exact's error on every view: the baseline row
FLAT = {v: 2.0 * e for v, e in EXACT.items()}


def _rows_with_flat(view: str) -> list[tuple]:
    return [(m, p, t, w, e, {**extra, "rmse_flat": FLAT[view]}) for m, p, t, w, e, extra in _rows_of(view)]


def test_a_flat_image_stands_beside_the_methods_as_a_baseline(tmp_path):
    """Every row's rmse_flat is the view's flat-image baseline (the rows are written with 2 x exact's
    error): each leaderboard gets a 'flat image' row, not ranked, at the geometric mean of the views'
    baselines (2 x exact's geometric mean) in every budget, and each view's equal-time table the view's
    own; obscure's calibrated figure (0.5 x exact) lies below it. Without the column (the module's run
    folder, an older one) there is no such row."""
    run_dir = _write_run(tmp_path / "run", rows_of=_rows_with_flat, metrics=(*METRICS, "rmse_flat"))
    write_report(run_dir)
    expected = _geomean(FLAT.values())
    for name in ("leaderboard", "leaderboard_rmse", "leaderboard_cpu"):
        flat = _table(run_dir, name)["flat image"]
        assert flat["figure"] == "rmse_flat" and flat["rank_4ms"] == flat["rank_16ms"] == ""
        assert float(flat["geomean_4ms"]) == float(flat["geomean_16ms"]) == pytest.approx(expected, rel=1e-12)
        assert flat["views"] == "4"
    board = _table(run_dir, "leaderboard")
    assert float(board["obscure"]["geomean_4ms"]) < float(board["flat image"]["geomean_4ms"])
    assert board["obscure"]["rank_4ms"] == "1"  # the baseline takes no rank
    alpha = _table(run_dir, f"equal_time__alpha__main__{SIZE}x{SIZE}")["flat image"]
    assert float(alpha["error_4ms"]) == float(alpha["error_16ms"]) == pytest.approx(FLAT["alpha"])
    md = (run_dir / "report.md").read_text()
    assert "| flat image | rmse_flat (baseline) |" in md and "'flat image': a baseline, not ranked" in md
    # the time-error figure draws it as a dashed line, named in its legend and its caption
    figure = run_dir / "report" / "figures" / f"time_error__alpha__main__{SIZE}x{SIZE}.svg"
    assert "flat image (the reference's mean)" in figure.read_text()
    assert "dashed grey: a flat image's rmse" in md
    without = _write_run(tmp_path / "older")
    write_report(without)
    assert "flat image" not in _table(without, "leaderboard")
    assert "flat image" not in (without / "report.md").read_text()
    assert "flat image" not in (without / "report" / "figures" / figure.name).read_text()


# ---------------------------------------------------------------- time budgets through timing noise


def test_a_budget_inside_a_time_interval_is_uncertain(verdicts):
    """exact's 16-tap setting: median 4 ms, interval [3, 5]. Within 4 ms it does not fit (its upper end
    is 5), though its median does: the 8-tap setting (2 ms, [1.8, 2.2]) is picked, the 16-tap one shown as
    uncertain; within 16 ms it fits."""
    alpha = _table(verdicts, f"equal_time__alpha__main__{SIZE}x{SIZE}")["exact"]
    assert float(alpha["error_4ms"]) == pytest.approx(EXACT["alpha"])
    assert float(alpha["uncertain_4ms"]) == pytest.approx(EXACT["alpha"] / 2)
    assert alpha["setting_4ms"] == "taps=8" and alpha["uncertain_setting_4ms"] == "taps=16"
    assert float(alpha["error_16ms"]) == pytest.approx(EXACT["alpha"] / 2) and math.isnan(
        float(alpha["uncertain_16ms"])
    )
    board = _table(verdicts, "leaderboard")
    assert board["exact"]["uncertain_4ms"] == "4" and board["exact"]["uncertain_16ms"] == "0"
    assert float(board["exact"]["geomean_4ms"]) == pytest.approx(_geomean(EXACT.values()), rel=1e-12)
    md = (verdicts / "report.md").read_text()
    assert f"{EXACT['alpha']:g} (uncertain {EXACT['alpha'] / 2:g})" in md
    assert "(uncertain on 4/4)" in md


def test_overlapping_bootstrap_intervals_give_a_tie(verdicts):
    """exact against alternating at 4 ms: per view a ratio of 1.25 or 0.8, on half the views each, and
    the same geometric mean. Each end of the paired interval is reached by 1/16 of the resamples (all
    four views drawn from one half), more than the 2.5% tails, so it holds 1: a tie, '=2' (obscure,
    better than both on every view, is 1)."""
    board = _table(verdicts, "leaderboard")
    assert float(board["alternating"]["geomean_4ms"]) == pytest.approx(float(board["exact"]["geomean_4ms"]))
    assert board["exact"]["rank_4ms"] == board["alternating"]["rank_4ms"] == "2"
    assert board["exact"]["tie_4ms"] == board["alternating"]["tie_4ms"] == "True"
    assert board["obscure"]["tie_4ms"] == "False"
    md = (verdicts / "report.md").read_text()
    assert "| =2 |" in md
    low = [float(board[m]["ci_low_4ms"]) for m in ("exact", "alternating")]
    high = [float(board[m]["ci_high_4ms"]) for m in ("exact", "alternating")]
    assert max(low) <= min(high)  # the two intervals overlap


def test_a_method_that_loses_on_every_view_is_not_tied_by_the_views_spread(verdicts):
    """cosine is 1.5 x exact and 1.875 or 1.2 x alternating on every view: every resample puts it behind
    both (and obscure), so it ranks 4, though the views' tenfold spread makes its own interval overlap
    theirs."""
    board = _table(verdicts, "leaderboard")
    assert float(board["cosine"]["ci_low_4ms"]) < float(board["exact"]["ci_high_4ms"])
    assert board["cosine"]["rank_4ms"] == "4" and board["cosine"]["tie_4ms"] == "False"


def test_the_bootstrap_is_reproducible(verdicts, tmp_path):
    """A fixed seed: the same run folder gives the same intervals."""
    again = _write_run(tmp_path / "run")
    write_report(again)
    first, second = _table(verdicts, "leaderboard"), _table(again, "leaderboard")
    for m in ("exact", "alternating", "cosine", "obscure"):
        assert first[m]["ci_low_4ms"] == second[m]["ci_low_4ms"] and first[m]["ci_high_4ms"] == second[m]["ci_high_4ms"]


# ---------------------------------------------------------------- CPU methods


def test_the_path_tracer_is_not_in_a_gl_budget(verdicts):
    """pathtraced (3 ms, [2.7, 3.3]) fits the 4 ms budget; it is ranked among the CPU methods only."""
    board = _table(verdicts, "leaderboard")
    assert "pathtraced" not in board and "pathtraced" not in _table(verdicts, "leaderboard_rmse")
    cpu = _table(verdicts, "leaderboard_cpu")
    assert set(cpu) == {"pathtraced"} and cpu["pathtraced"]["rank_4ms"] == "1"
    assert float(cpu["pathtraced"]["geomean_4ms"]) == pytest.approx(0.04)
    md = (verdicts / "report.md").read_text()
    assert "CPU methods (pathtraced) are left out of the GL methods' time budgets" in md
    assert "compare renderers, not algorithms" in md
    # per view it stays in the equal-time table, marked as a CPU row
    alpha = _table(verdicts, f"equal_time__alpha__main__{SIZE}x{SIZE}")
    assert alpha["pathtraced"]["group"] == "CPU" and alpha["exact"]["group"] == "GL"


# ---------------------------------------------------------------- tables, old folders


def test_the_summary_shows_the_native_and_calibrated_errors(verdicts):
    summary = _table(verdicts, f"summary__alpha__main__{SIZE}x{SIZE}")
    assert float(summary["obscure"]["rmse_calibrated"]) == pytest.approx(OBSCURE["alpha"])
    assert float(summary["obscure"]["calibration_power"]) == pytest.approx(POWER["alpha"])
    assert float(summary["cosine"]["rmse_native"]) == pytest.approx(COSINE["alpha"])
    md = (verdicts / "report.md").read_text()
    assert "RMSE calibrated" in md and "power p" in md and "RMSE native" in md


def test_a_load_corrected_time_is_shown_beside_the_raw_one(tmp_path):
    run_dir = _write_run(tmp_path / "run", corrected=True)
    write_report(run_dir)
    rows = _table(run_dir, f"equal_error__alpha__main__{SIZE}x{SIZE}")
    assert float(rows["exact"]["time_corrected_0"]) == pytest.approx(0.5 * float(rows["exact"]["time_0"]))
    summary = _table(run_dir, f"summary__alpha__main__{SIZE}x{SIZE}")
    assert float(summary["exact"]["time_ms_corrected"]) == pytest.approx(
        0.5 * float(summary["exact"]["time_ms_median"])
    )
    md = (run_dir / "report.md").read_text()
    assert "load-corrected (ms)" in md  # the summary's column
    # the equal-error table: the load-corrected time in brackets in the time's cell (exact: 2 ms, half of it)
    assert "| <= 0.04 ms (corr.) | raw rmse |" in md and "| exact | GL | rmse | 2 (1) | 0.01 |" in md


def test_a_run_folder_without_the_record_or_the_new_columns_still_renders(verdicts, tmp_path):
    """Without the manifest's methods record the figure follows the filled columns; without
    time_ms_corrected no load-corrected column is shown."""
    run_dir = _write_run(tmp_path / "run")
    manifest = json.loads((run_dir / "manifest.json").read_text())
    manifest["methods"] = {}
    (run_dir / "manifest.json").write_text(json.dumps(manifest))
    write_report(run_dir)
    board = _table(run_dir, "leaderboard")
    assert board["obscure"]["figure"] == "rmse_calibrated" and board["cosine"]["figure"] == "rmse_native"
    cpu = _table(run_dir, "leaderboard_cpu")  # the renderer says where it ran
    assert set(cpu) == {"pathtraced"}
    assert "load-corrected" not in (run_dir / "report.md").read_text()


def test_a_view_of_the_path_tracer_alone_leaves_the_gl_methods_ranked(tmp_path):
    """delta has only a pathtraced row: the GL leaderboard is over the three views that have GL rows
    (else no GL method would cover every view, and none would be ranked)."""

    def rows_of(view: str) -> list[tuple]:
        rows = _rows_of(view)
        return [r for r in rows if r[0] == "pathtraced"] if view == "delta" else rows

    run_dir = _write_run(tmp_path / "run", rows_of=rows_of)
    write_report(run_dir)
    board = _table(run_dir, "leaderboard")
    assert board["exact"]["views"] == "3" and board["exact"]["rank_4ms"] != ""
    assert float(board["exact"]["geomean_4ms"]) == pytest.approx(
        _geomean([EXACT[v] for v in ("alpha", "beta", "gamma")]), rel=1e-12
    )
    assert _table(run_dir, "leaderboard_cpu")["pathtraced"]["views"] == "4"
    assert "Leaderboard over 3 view(s)" in (run_dir / "report.md").read_text()
