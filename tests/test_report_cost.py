"""The report's cost axes (docs/reports.md, "Cost axes"): time, fetches per pixel and static shader
instructions in the leaderboard, the equal-cost tables and the time-error figures, the default report
with time and fetches side by side, and where the two orders disagree."""

from __future__ import annotations

import json
import math
import re
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from aobench.cli import main
from aobench.errors import UserError
from aobench.report import analysis as an
from aobench.report import budgets as bu

ROOT = Path(__file__).resolve().parent.parent


def _settings(rows: list[tuple[str, int, float, float, float, float]]) -> dict[str, list[an.Setting]]:
    """Settings from hand-made rows: (method, setting, error, time, time interval half-width, fetches)."""
    table = pd.DataFrame(
        [
            {
                "method": m,
                "params": json.dumps({"n": n, "seed": 0}),
                "status": "ok",
                "rmse": e,
                "time_ms_median": t,
                "time_ms_ci_low": t - w,
                "time_ms_ci_high": t + w,
                "fetches_px_mean": f,
                "shader_instructions": 100.0 * (1 + (m == "b")),
            }
            for m, n, e, t, w, f in rows
        ]
    )
    return {str(m): an.settings(r, "rmse") for m, r in table.groupby("method", sort=False)}


def test_a_counted_axis_moves_each_setting_onto_its_count():
    by = _settings([("a", 1, 0.1, 2.0, 0.1, 10.0), ("a", 2, 0.05, 4.0, 0.1, 40.0), ("b", 1, 0.08, 1.0, 0.1, 20.0)])
    moved = bu.axis_settings(by, bu.FETCH_AXIS)
    assert [(s.time_ms, s.time_low, s.time_high) for s in moved["a"]] == [(10.0, 10.0, 10.0), (40.0, 40.0, 40.0)]
    assert [s.time_ms for s in bu.axis_settings(by, bu.INSTRUCTION_AXIS)["b"]] == [200.0]
    assert bu.axis_settings(by, bu.TIME_AXIS) is by
    # powers of two from the first at or above the cheapest (10) to the first at or above the dearest (40)
    assert bu.counted_budgets({"v": moved}) == (16.0, 32.0, 64.0)
    # 3 to 3000 spans 2^2 .. 2^12: eleven powers, every third one kept down from the top, the cheapest fitting
    wide = bu.axis_settings(_settings([("a", 1, 0.1, 1.0, 0.1, 3.0), ("a", 2, 0.05, 2.0, 0.1, 3000.0)]), bu.FETCH_AXIS)
    assert bu.counted_budgets({"v": wide}) == (8.0, 64.0, 512.0, 4096.0)
    # the cheapest in fetches to reach 0.09 is a's 40-fetch setting... and b's 20 reaches 0.08
    assert [m for m, _ in bu.cheapest_order(by, 0.09, bu.FETCH_AXIS)] == ["b", "a"]
    assert [m for m, _ in bu.cheapest_order(by, 0.09, bu.TIME_AXIS)] == ["b", "a"]
    with pytest.raises(UserError, match="expected one of time, fetches, instructions"):
        bu.cost_axis("cycles")


def test_time_and_fetches_disagree_where_the_faster_reads_more():
    """b is faster beyond both intervals (1 +- 0.1 ms against 3 +- 0.1) and reads 4x more texels: one pair
    disagrees, and to reach 0.1 the fastest (b) is not the one that reads fewest (a)."""
    by = _settings([("a", 1, 0.09, 3.0, 0.1, 10.0), ("b", 1, 0.08, 1.0, 0.1, 40.0)])
    found = bu.order_disagreements({"v": by}, bu.FETCH_AXIS)
    assert [(d.faster.method, d.slower.method) for d in found] == [("b", "a")]
    assert bu.cheapest_order(by, 0.1, bu.TIME_AXIS)[0][0] == "b"
    assert bu.cheapest_order(by, 0.1, bu.FETCH_AXIS)[0][0] == "a"
    # overlapping intervals are not an order
    assert not bu.order_disagreements(
        {"v": _settings([("a", 1, 0.09, 1.1, 0.5, 10.0), ("b", 1, 0.08, 1.0, 0.5, 40.0)])}
    )


# ---------------------------------------------------------------- a real run, its reports


@pytest.fixture(scope="module")
def run_dir(tmp_path_factory):
    from aobench.experiment import run

    tmp = tmp_path_factory.mktemp("cost_axes")
    spec = {
        "name": "cost_axes",
        "scenes": [
            {"path": str(ROOT / "scenes" / "sphere_on_plane.yaml"), "cameras": ["main"], "resolution": [32, 24]}
        ],
        "ao": {"radius": 1.0, "falloff": "linear", "weighting": "uniform"},
        "reference": {"target_stderr": 0.05, "max_spp": 16},
        "methods": [
            {"name": "hbao", "params": {"directions": [2, 8], "steps": [2, 8], "jitter": "none"}, "zip": [["directions", "steps"]]},
            {"name": "hbao", "params": {"directions": 2, "steps": 2, "jitter": "none"}, "post": [{"name": "bilateral", "params": {"radius": 2}}]},
            {"name": "ssao", "params": {"samples": [4, 16]}},
            {"name": "pathtraced", "params": {"spp": [1, 4, 16, 64]}},  # four targets: the default run's width
        ],
        "timing": {"warmup": 1, "repeats": 2, "max_repeats": 2, "time_limit_s": 120},
        "output": str(tmp / "out"),
    }  # fmt: skip
    _, folder = run(spec, progress=False)
    return Path(folder)


def _report(run_dir, out, *extra):
    assert main(["report", str(run_dir), "--out", str(out), *extra]) == 0
    return (out / "report.md").read_text()


def _csv(out, stem):
    return pd.read_csv(out / "report" / "tables" / f"{stem}.csv")


@pytest.mark.parametrize("cost", ["time", "fetches", "instructions"])
def test_every_table_fits_the_text_column_on_every_cost_axis(run_dir, tmp_path, cost):
    """In a real Chromium at the 1280-px window (docs/reports.md, "Layout"): no table is wider than the
    box that holds it, with four error targets, the load-corrected time and a count in the equal-error
    table (the default run's six were 1296 to 1367 px in a 1168-px column before its time and
    load-corrected time shared a cell)."""
    from tests.browser import check_page

    out = tmp_path / cost
    _report(run_dir, out, "--cost", cost)
    page = check_page(out / "report.html", tmp_path / f"{cost}.png")
    assert page.scroll_width == page.viewport_width == 1280
    view = next(p.stem.split("__", 1)[1] for p in (out / "report" / "tables").glob("equal_error__*.csv"))
    targets = [c for c in _csv(out, f"equal_error__{view}").columns if re.fullmatch(r"time_\d", c)]
    assert len(targets) == 4 and any("equal error" in t["title"] for t in page.tables)
    assert all(t["width"] <= t["box_width"] for t in page.tables), [
        (t["title"][:60], t["width"], t["box_width"]) for t in page.tables if t["width"] > t["box_width"]
    ]


def test_a_pipeline_row_counts_its_post_pass(run_dir):
    table = pd.read_parquet(run_dir / "results.parquet")
    plain = table[(table["method"] == "hbao") & table["params"].str.contains('"directions": 2')].iloc[0]
    piped = table[table["method"] == "hbao+bilateral"].iloc[0]
    counters = json.loads(piped["fetches_px_textures"])
    assert counters["u_view_depth"] == plain["fetches_px_depth"] == 5  # HBAO 2 x 2: its own, unchanged
    post = sum(v for k, v in counters.items() if k.startswith("bilateral: "))
    assert post > 0 and piped["fetches_px_mean"] == pytest.approx(plain["fetches_px_mean"] + post)
    assert piped["shader_instructions"] > plain["shader_instructions"]


def test_the_default_report_sets_time_and_fetches_side_by_side(run_dir, tmp_path):
    out = tmp_path / "t"
    md = _report(run_dir, out)
    view = next(p.stem.split("__", 1)[1] for p in (out / "report" / "tables").glob("equal_time__*.csv"))
    # the per-view figures: time, and fetches per pixel beside it
    assert f"time_error__{view}.svg" in md and f"fetches_error__{view}.svg" in md
    assert "Time and fetches per pixel against error" in md
    # side by side on one error scale: the same y ticks at the same heights (the fetch figure leaves out
    # the path tracer's rows, which reach lower errors)
    figures = out / "report" / "figures"
    y_ticks = [
        re.findall(r'<text x="[0-9.]+" y="([0-9.]+)" text-anchor="end">([^<]+)</text>', (figures / f).read_text())
        for f in (f"time_error__{view}.svg", f"fetches_error__{view}.svg")
    ]
    assert y_ticks[0] and y_ticks[0] == y_ticks[1]
    # the equal-time table shown, the equal-fetches one folded under it
    assert md.index(f"equal_time__{view}.csv") < md.index(f"equal_fetches__{view}.csv")
    assert "Equal fetches per pixel (fetches/px): the same methods within fetches/px budgets" in md
    # the equal-error table: fastest time and fewest fetches per target, the fewest an independent minimum
    err = _csv(out, f"equal_error__{view}")
    table = pd.read_parquet(run_dir / "results.parquet")
    ok = table[table["status"].eq("ok")]
    # independently: the first target is the path tracer's largest raw rmse (bu.error_targets), and
    # ssao, an obscurance, is judged by rmse_calibrated; the fewest fetches among its settings reaching it
    target = float(ok[ok["method"] == "pathtraced"]["rmse"].max())
    ssao = ok[ok["method"] == "ssao"]
    reaching = ssao[ssao["rmse_calibrated"] <= target]["fetches_px_mean"]
    picked = float(err[err["method"] == "ssao"]["fetches_0"].iloc[0])
    if len(reaching):
        assert picked == pytest.approx(float(reaching.min()), rel=1e-12)
    else:
        assert math.isnan(picked)
    assert math.isnan(float(err[err["method"] == "pathtraced"]["fetches_0"].iloc[0]))  # no count
    assert "Time and fetches per pixel order this view's GL methods" in md
    assert "equal-cost tables order the methods" in md  # the leaderboard's sentence covers them


def test_the_fetch_axis_ranks_tables_and_figures_by_counts(run_dir, tmp_path):
    out = tmp_path / "f"
    md = _report(run_dir, out, "--cost", "fetches")
    view = next(p.stem.split("__", 1)[1] for p in (out / "report" / "tables").glob("equal_fetches__*.csv"))
    assert md.index(f"equal_fetches__{view}.csv") < md.index(f"equal_time__{view}.csv")
    assert "overview__fetches_error.svg" in md and "Fetches per pixel against rmse, every view" in md
    assert "within each fetches per pixel budget" in md
    eq = _csv(out, f"equal_fetches__{view}")
    assert "pathtraced" not in set(eq["method"])  # no count
    assert any(c.startswith("error_") and c.endswith("fpx") for c in eq.columns)
    # the counted figure has no time interval bars and says what its axis is
    svg = (out / "report" / "figures" / f"fetches_error__{view}.svg").read_text()
    assert "fetches per pixel" in svg


def test_the_instruction_axis_says_it_is_a_static_count(run_dir, tmp_path):
    out = tmp_path / "i"
    md = _report(run_dir, out, "--cost", "instructions")
    assert "Cost axis: static shader instructions" in md
    assert "not the instructions a pixel executes" in md
    lb = _csv(out, "leaderboard")
    assert any(c.startswith("geomean_") and c.endswith("ins") for c in lb.columns)
    table = pd.read_parquet(run_dir / "results.parquet")
    budgets = sorted(float(c[len("geomean_") : -3]) for c in lb.columns if c.startswith("geomean_"))
    counts = table["shader_instructions"].dropna()
    # powers of two spanning the counts (bu.counted_budgets): the cheapest fits the lowest, the dearest the highest
    assert counts.min() <= budgets[0] < 2 * counts.min() and counts.max() <= budgets[-1] < 2 * counts.max()
    assert len(budgets) <= bu.MAX_COUNTED_BUDGETS
    assert all(math.log2(b).is_integer() for b in budgets)
    assert np.isfinite(counts).all()


def test_an_unknown_cost_axis_is_one_message(run_dir, capsys):
    from aobench.report.run_report import write_report

    with pytest.raises(UserError, match="--cost: 'cycles'"):
        write_report(run_dir, cost="cycles")
    with pytest.raises(SystemExit) as exit_:  # argparse's choices, with did-you-mean (aobench/cli)
        main(["report", str(run_dir), "--cost", "cycles"])
    assert exit_.value.code == 2 and "time, fetches, instructions" in capsys.readouterr().err
