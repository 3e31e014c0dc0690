"""The report's paper tables and flags on a synthetic run folder: equal-time and equal-error tables,
the cross-scene leaderboard with its hypervolume, the best setting by mean error over seeds, the
speed-up's interval, the timing flags, the renderer warning, the LaTeX and HTML forms, the shared
colour scale of the image grids and the figure formats.

The run folder is written through aobench/results (write_manifest, write_results) with numbers
chosen by hand; no rendering. Every expected value is worked out by hand in the test from those
numbers (the path tracer follows a Monte Carlo law, time = 2 ms x spp and RMSE = 0.4 / sqrt(spp) on
view alpha, so its curve is known in closed form), never read back from the report's own code.
"""

from __future__ import annotations

import csv
import json
import math
import re
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from aobench.report import write_report
from aobench.report.cli import main
from aobench.report.images import zoom_window
from aobench.results.folder import write_manifest, write_results
from tests.synthetic_runs import PT_RENDERER, setting_row, view_id, write_reference

METRICS = ("rmse", "mae", "bias", "noise_floor")
FAST_RENDERER = "llvmpipe (LLVM 19.1.7, 256 bits)"
SIZE = 8

# (method, params, time ms, rmse, interval half-width as a fraction, image offset from the reference)
ALPHA = [
    ("fast", {"samples": 4, "seed": 0}, 0.5, 0.10, 0.1, 0.02),
    ("fast", {"samples": 4, "seed": 1}, 0.5, 0.12, 0.1, 0.02),
    ("fast", {"samples": 8, "seed": 0}, 3.0, 0.05, 0.1, 0.10),  # the lucky seed: the best single row
    ("fast", {"samples": 8, "seed": 1}, 3.0, 0.09, 0.1, 0.05),
    ("fast", {"samples": 16, "seed": 0}, 6.0, 0.06, 0.1, 0.03),
    ("fast", {"samples": 16, "seed": 1}, 6.0, 0.06, 0.1, 0.03),
    ("partial", {"taps": 2}, 0.2, 0.02, 0.1, 0.01),  # only on view alpha
    ("pathtraced", {"spp": 1}, 2.0, 0.4, 0.1, 0.04),
    ("pathtraced", {"spp": 4}, 8.0, 0.2, 0.1, 0.04),
    ("pathtraced", {"spp": 16}, 32.0, 0.1, 0.1, 0.04),
]
BETA = [
    ("fast", {"samples": 4, "seed": 0}, 0.8, 0.2, 0.1, 0.05),
    ("fast", {"samples": 4, "seed": 1}, 0.8, 0.2, 0.1, 0.05),
    ("fast", {"samples": 8, "seed": 0}, 5.0, 0.1, 0.1, 0.30),  # beta's largest |error| map: 0.3
    ("fast", {"samples": 8, "seed": 1}, 5.0, 0.1, 0.1, 0.30),
    ("fast", {"samples": 16, "seed": 0}, 20.0, 0.08, 0.5, 0.02),  # a wide interval: +-50%
    ("fast", {"samples": 16, "seed": 1}, 20.0, 0.08, 0.1, 0.02),
    ("pathtraced", {"spp": 1}, 4.0, 0.5, 0.1, 0.04),
    ("pathtraced", {"spp": 4}, 16.0, 0.25, 0.1, 0.04),
    ("pathtraced", {"spp": 16}, 64.0, 0.125, 0.1, 0.04),
]
BUDGETS = [1, 4, 16]


def _view_id(scene: str) -> str:
    return view_id(scene, SIZE)


def _write_run(folder: Path, *, report: dict | None = None) -> Path:
    rows = []
    for scene, entries in (("alpha", ALPHA), ("beta", BETA)):
        reference = write_reference(folder, _view_id(scene), SIZE, 0.01)
        for i, (method, params, t, e, width, offset) in enumerate(entries):
            rows.append(
                setting_row(
                    folder, scene, SIZE, i, method, params, t, width, e,
                    image=reference + offset, gl_renderer=FAST_RENDERER, load_avg=3.5, noise_floor=0.01,
                )
            )  # fmt: skip
    spec = {
        "name": "synthetic",
        "ao": {"radius": 1.0, "falloff": "linear", "weighting": "uniform"},
        "timing": {"warmup": 1, "repeats": 5, "max_repeats": 30, "rel_ci": 0.15},
        "methods": [],
    }
    if report is not None:
        spec["report"] = report
    write_manifest(
        folder,
        {
            "status": "complete",
            "experiment": "synthetic",
            "run_id": folder.name,
            "experiment_spec": spec,
            "metrics": list(METRICS),
            "machine": {"cpu": "Test CPU", "cores": 2},
            "renderer": FAST_RENDERER,
            "views": [
                {"view": _view_id(s), "scene": s, "camera": "main", "width": SIZE, "height": SIZE}
                for s in ("alpha", "beta")
            ],
            "methods": {
                "fast": {"defaults": {"samples": 8, "seed": 0}, "settings": []},
                "partial": {"defaults": {"taps": 2}, "settings": []},
                "pathtraced": {"defaults": {"spp": 16}, "settings": []},
            },
            "load_avg_before": 3.5,
            "load_avg_after": 4.25,
            "calibration": {
                "tasks": 19,
                "median_ms": 4.0,
                "min_ms": 3.0,
                "max_ms": 5.0,
                "spread": 0.5,
                "unreliable": True,
            },
        },
    )
    write_results(folder, rows, METRICS)
    return folder


@pytest.fixture(scope="module")
def synthetic(tmp_path_factory):
    run_dir = _write_run(tmp_path_factory.mktemp("synthetic") / "run", report={"budgets_ms": BUDGETS})
    files = write_report(run_dir)
    return run_dir, files


def _csv(path: Path) -> list[dict[str, str]]:
    with path.open(newline="") as fh:
        return list(csv.DictReader(fh))


def _by_method(path: Path) -> dict[str, dict[str, str]]:
    return {r["method"]: r for r in _csv(path)}


def _num(text: str) -> float:
    return float(text) if text not in ("", "nan") else math.nan


# ---------------------------------------------------------------- best setting, speed-up


def test_best_setting_is_the_lowest_mean_over_seeds(synthetic):
    """fast on alpha: samples=8 has the best single row (seed 0: 0.05) but a mean of (0.05 + 0.09) / 2
    = 0.07; samples=16 reads 0.06 on both seeds, the lowest mean: it is the best setting."""
    run_dir, _files = synthetic
    fast = _by_method(run_dir / "report" / "tables" / f"summary__{_view_id('alpha')}.csv")["fast"]
    assert fast["best_setting"] == "samples=16 (2 seeds)"
    assert float(fast["rmse"]) == pytest.approx(0.06, rel=1e-12)
    assert float(fast["mae"]) == pytest.approx(0.03, rel=1e-12) and int(fast["seeds"]) == 2
    assert float(fast["time_ms_median"]) == 6.0
    assert float(fast["time_ms_ci_low"]) == pytest.approx(5.4) and float(fast["time_ms_ci_high"]) == pytest.approx(6.6)


def test_speedup_interval_from_the_timing_intervals(synthetic):
    """The path tracer on alpha: t = 2 spp ms, RMSE = 0.4 / sqrt(spp), so on its curve t = 0.32 / e^2
    (log-log linear, which the interpolation is exact for). fast samples=4 (mean RMSE 0.11, 0.5 ms
    +-10%) lies on it: the path tracer needs 0.32 / 0.11^2 ms; every interval is +-10%, so the
    speed-up's interval is [0.9 T / 0.55, 1.1 T / 0.45]. samples=8 (0.07) and samples=16 (0.06) are
    below the curve's lowest error 0.1: lower bounds 32 ms / their time."""
    run_dir, _files = synthetic
    rows = _csv(run_dir / "report" / "tables" / f"pareto__{_view_id('alpha')}.csv")
    fast = [r for r in rows if r["method"] == "fast"]
    assert [r["setting"] for r in fast] == ["samples=4 (2 seeds)", "samples=8 (2 seeds)", "samples=16 (2 seeds)"]
    pt = 0.32 / 0.11**2
    first = fast[0]
    assert first["speedup_kind"] == "interpolated"
    assert float(first["path_tracer_time_ms"]) == pytest.approx(pt, rel=1e-9)
    assert float(first["speedup"]) == pytest.approx(pt / 0.5, rel=1e-9)
    assert float(first["speedup_low"]) == pytest.approx(0.9 * pt / 0.55, rel=1e-9)
    assert float(first["speedup_high"]) == pytest.approx(1.1 * pt / 0.45, rel=1e-9)
    for r, t in zip(fast[1:], (3.0, 6.0), strict=True):
        assert r["speedup_kind"] == "lower_bound"
        assert float(r["speedup"]) == pytest.approx(32.0 / t, rel=1e-12)
        assert float(r["speedup_low"]) == pytest.approx(0.9 * 32.0 / (1.1 * t), rel=1e-12)
        assert float(r["speedup_high"]) == pytest.approx(1.1 * 32.0 / (0.9 * t), rel=1e-12)
    assert "partial" in {r["method"] for r in rows} and "pathtraced" not in {r["method"] for r in rows}


# ---------------------------------------------------------------- equal time, equal error, leaderboard


def test_equal_time_table(synthetic):
    """Budgets 1, 4, 16 ms (report.budgets_ms). alpha, fast (setting means 0.11 at 0.5 ms, 0.07 at 3 ms,
    0.06 at 6 ms): 0.11, 0.07, 0.06; the path tracer (0.4 at 2, 0.2 at 8, 0.1 at 32 ms): none, 0.4, 0.2.
    beta, fast (0.2 at 0.8, 0.1 at 5, 0.08 at 20 ms): 0.2, 0.2, 0.1."""
    run_dir, _files = synthetic
    tables = run_dir / "report" / "tables"
    alpha = _by_method(tables / f"equal_time__{_view_id('alpha')}.csv")
    assert [_num(alpha["fast"][f"error_{b}ms"]) for b in BUDGETS] == pytest.approx([0.11, 0.07, 0.06], rel=1e-12)
    pt = [_num(alpha["pathtraced"][f"error_{b}ms"]) for b in BUDGETS]
    assert math.isnan(pt[0]) and pt[1:] == pytest.approx([0.4, 0.2])
    assert alpha["fast"]["setting_4ms"] == "samples=8 (2 seeds)"
    beta = _by_method(tables / f"equal_time__{_view_id('beta')}.csv")
    assert [_num(beta["fast"][f"error_{b}ms"]) for b in BUDGETS] == pytest.approx([0.2, 0.2, 0.1], rel=1e-12)
    assert "partial" not in beta


def test_equal_error_table_targets_the_path_tracers_errors(synthetic):
    """Targets on alpha: the path tracer's errors 0.4, 0.2, 0.1. fast reaches 0.4 and 0.2 with its
    0.5 ms setting and 0.1 first with the 3 ms one (0.07); the path tracer with 2, 8 and 32 ms."""
    run_dir, _files = synthetic
    rows = _by_method(run_dir / "report" / "tables" / f"equal_error__{_view_id('alpha')}.csv")
    assert [float(rows["fast"][f"time_{i}"]) for i in range(3)] == [0.5, 0.5, 3.0]
    assert [float(rows["pathtraced"][f"time_{i}"]) for i in range(3)] == [2.0, 8.0, 32.0]
    assert float(rows["partial"]["time_0"]) == 0.2


def _area_by_columns(points: list[tuple[float, float]], ref: tuple[float, float]) -> float:
    """The dominated area cut into vertical strips (the implementation cuts it into horizontal ones):
    between consecutive front times, the height from the best error so far up to the reference."""
    xs = sorted(points)
    total, best = 0.0, math.inf
    for i, (t, e) in enumerate(xs):
        best = min(best, e)
        right = xs[i + 1][0] if i + 1 < len(xs) else ref[0]
        total += (math.log10(right) - math.log10(t)) * (math.log10(ref[1]) - math.log10(best))
    return total


def test_leaderboard_geometric_means_ranks_and_hypervolume(synthetic):
    """Per budget the geometric mean over the two views of the equal-time errors above: fast
    sqrt(0.11 x 0.2), sqrt(0.07 x 0.2), sqrt(0.06 x 0.1); the path tracer none, 0.4 on alpha only (beta's
    4 ms +-10% is cut by the budget: uncertain, not counted), sqrt(0.2 x 0.5) (beta's 16 ms +-10% again),
    in its own CPU leaderboard (docs/reports.md, "CPU methods"), where it is the only
    method; partial fits only alpha (0.02), so it is not ranked. Hypervolume reference points (from every
    method of the view, as in its equal-time table): (2 x 32 ms, 1) on alpha and (2 x 64 ms, 1) on beta."""
    run_dir, _files = synthetic
    board = _by_method(run_dir / "report" / "tables" / "leaderboard.csv")
    fast, partial = board["fast"], board["partial"]
    assert "pathtraced" not in board
    pt = _by_method(run_dir / "report" / "tables" / "leaderboard_cpu.csv")["pathtraced"]
    assert [float(fast[f"geomean_{b}ms"]) for b in BUDGETS] == pytest.approx(
        [math.sqrt(0.11 * 0.2), math.sqrt(0.07 * 0.2), math.sqrt(0.06 * 0.1)], rel=1e-12
    )
    assert math.isnan(_num(pt["geomean_1ms"])) and pt["rank_1ms"] == ""
    assert float(pt["geomean_4ms"]) == pytest.approx(0.4) and pt["views_4ms"] == "1" and pt["rank_4ms"] == ""
    assert float(pt["geomean_16ms"]) == pytest.approx(math.sqrt(0.2 * 0.5)) and pt["rank_16ms"] == "1"
    assert [fast[f"rank_{b}ms"] for b in BUDGETS] == ["1", "1", "1"]
    assert float(partial["geomean_1ms"]) == pytest.approx(0.02) and partial["views_1ms"] == "1"
    assert partial["rank_1ms"] == "" and partial["views"] == "1"
    alpha_fast = _area_by_columns([(0.5, 0.11), (3.0, 0.07), (6.0, 0.06)], (64.0, 1.0))
    beta_fast = _area_by_columns([(0.8, 0.2), (5.0, 0.1), (20.0, 0.08)], (128.0, 1.0))
    assert float(fast["hypervolume"]) == pytest.approx((alpha_fast + beta_fast) / 2, rel=1e-12)
    alpha_table = _by_method(run_dir / "report" / "tables" / f"equal_time__{_view_id('alpha')}.csv")
    assert float(alpha_table["fast"]["hypervolume"]) == pytest.approx(alpha_fast, rel=1e-12)
    md = (run_dir / "report.md").read_text()
    assert md.index("## Leaderboard") < md.index("## AO definition")  # at the top
    assert "(64 ms, 1)" in md and "(128 ms, 1)" in md


def test_default_budgets_without_a_report_key(tmp_path):
    run_dir = _write_run(tmp_path / "run")
    write_report(run_dir)
    header = _csv(run_dir / "report" / "tables" / "leaderboard.csv")[0].keys()
    assert [k for k in header if k.startswith("geomean_")] == [f"geomean_{b}ms" for b in (1, 2, 4, 8, 16)]


@pytest.mark.parametrize(
    ("report", "message"),
    [
        ({"budgets_ms": [1, -2]}, "report.budgets_ms: -2 is not a number > 0"),
        ({"budgets_ms": "fast"}, "report.budgets_ms: expected a list of numbers > 0"),
        ({"errors": [0.1, "x"]}, "report.errors: 'x' is not a number > 0"),
    ],
)
def test_a_bad_report_key_is_one_message(tmp_path, capsys, report, message):
    run_dir = _write_run(tmp_path / "run", report=report)
    assert main([str(run_dir)]) == 1
    err = capsys.readouterr().err
    assert message in err and "Traceback" not in err


# ---------------------------------------------------------------- flags


def test_a_busy_run_and_every_wide_interval_are_flagged(synthetic):
    """The manifest says unreliable (spread 50%, load 3.5 then 4.25); beta's fast samples=16 seed 0 has
    an interval of +-50%, above the experiment's rel_ci of 15%; every other row's is +-10%."""
    run_dir, _files = synthetic
    md = (run_dir / "report.md").read_text()
    assert "timings unreliable: the machine was busy" in md
    assert "spread 50% over 19 tasks (3 ms to 5 ms, median 4 ms" in md and "3.50 before" in md and "4.25 after" in md
    wide = _csv(run_dir / "report" / "tables" / "wide_intervals.csv")
    assert [(r["scene"], r["method"], json.loads(r["params"])) for r in wide] == [
        ("beta", "fast", {"samples": 16, "seed": 0})
    ]
    assert float(wide[0]["half_width"]) == pytest.approx(0.5)
    assert "±15%" in md
    beta = _by_method(run_dir / "report" / "tables" / f"summary__{_view_id('beta')}.csv")
    assert beta["fast"]["best_setting"] == "samples=16 (2 seeds)"  # 0.08: its interval is the union, +-50%
    assert "±50.0% (wide)" in md


def test_times_from_different_renderers_carry_the_warning(synthetic):
    run_dir, _files = synthetic
    md = (run_dir / "report.md").read_text()
    warning = "these times compare renderers, not algorithms: fast, partial on " + FAST_RENDERER
    assert warning in md and f"pathtraced on {PT_RENDERER}" in md and "CPU-only machine" in md
    # per view, at the summary and the time-against-error plot (the leaderboard holds the GL methods only)
    assert md.count("these times compare renderers, not algorithms") == 2 * 2


# ---------------------------------------------------------------- LaTeX, HTML, figures


def test_latex_aligns_numbers_with_siunitx_and_sets_times(synthetic):
    run_dir, _files = synthetic
    tex = (run_dir / "report" / "tables" / f"pareto__{_view_id('alpha')}.tex").read_text()
    assert "\\usepackage{siunitx}" in tex
    spec = tex.split("\\begin{tabular}{")[1].split("}\n")[0]
    assert "S[table-format=" in spec and "|" not in spec
    # 0.32 / 0.11^2 / 0.5 = 52.89...: the speed-up as \num{52.9}$\times$ with its interval
    assert "\\num{52.9}$\\times$ [" in tex
    assert "$\\geq$ \\num{10.7}$\\times$" in tex  # samples=8: >= 32 / 3


def test_html_links_its_files_and_wraps_tables(synthetic):
    _run_dir, files = synthetic
    html = files.html.read_text()
    assert f'<a href="report/tables/summary__{_view_id("alpha")}.csv">' in html
    assert f'<a href="report/tables/summary__{_view_id("alpha")}.tex">' in html
    assert f'<a href="report/figures/grid__{_view_id("alpha")}.svg">' in html
    assert html.count('<div class="scroll"><table>') == html.count("<table>") > 0


def test_svg_by_default_and_png_pdf_on_request(synthetic, tmp_path, capsys):
    """PNG and PDF are converted from the SVG: the PNG has the SVG's size in pixels, the PDF its
    size at 130 dpi (14-px text is 8 pt)."""
    import xml.etree.ElementTree as ET

    import imageio.v3 as iio

    run_dir, files = synthetic
    figures = files.figures_dir
    assert sorted({p.suffix for p in figures.iterdir()}) == [".csv", ".svg"]
    out = tmp_path / "all"
    assert main([str(run_dir), "--out", str(out), "--formats", "png,svg,pdf"]) == 0
    assert "as PDF, PNG, SVG" in capsys.readouterr().out
    folder = out / "report" / "figures"
    names = {p.name for p in folder.iterdir()}
    for stem in (f"grid__{_view_id('alpha')}", f"time_error__{_view_id('beta')}"):
        assert {f"{stem}.png", f"{stem}.svg", f"{stem}.pdf"} <= names
        svg = ET.parse(folder / f"{stem}.svg").getroot()
        assert iio.imread(folder / f"{stem}.png").shape[:2] == (int(svg.get("height")), int(svg.get("width")))
        pdf = (folder / f"{stem}.pdf").read_bytes()
        assert pdf[:5] == b"%PDF-"
        box = re.search(rb"/MediaBox \[ ?0 0 ([0-9.]+) ([0-9.]+) ?\]", pdf)
        assert box and float(box[1]) == pytest.approx(int(svg.get("width")) * 72 / 130, abs=1.0)
    assert main([str(run_dir), "--out", str(tmp_path / "x"), "--formats", "png,tiff"]) == 1
    assert "--formats: 'png,tiff'" in capsys.readouterr().err


def test_the_error_colour_bar_is_shared_across_views_or_per_view(synthetic, tmp_path):
    """Every image is the reference (0.5 everywhere) plus a constant, so each error map is constant and
    the 99th percentile of |error| over a grid's maps is their largest offset (each map holds a fifth
    or more of the pixels). The grid columns: fast's best (samples=16, offset 0.03 on alpha, 0.02 on
    beta) and default (samples=8 seed 0: 0.10, 0.30), partial (0.01, alpha only), the path tracer's best
    (0.04). Shared: max over both views, 0.3; per view: alpha 0.1, beta 0.3."""
    run_dir, files = synthetic
    md = files.markdown.read_text()
    for scene in ("alpha", "beta"):
        caption = md.split(f"![image grid, {scene}/main]")[1].split("\n\n")[1]
        assert "±0.3, shared by every view of this report" in caption
    out = tmp_path / "per_view"
    assert main([str(run_dir), "--out", str(out), "--error-scale", "per-view"]) == 0
    md = (out / "report.md").read_text()
    alpha = md.split("![image grid, alpha/main]")[1].split("\n\n")[1]
    beta = md.split("![image grid, beta/main]")[1].split("\n\n")[1]
    assert "±0.1, this view's own" in alpha and "±0.3, this view's own" in beta


def test_the_zoom_window_is_the_worst_region():
    """A 4 x 4 block of error 1 at row 5, column 12 of a zero map: the 4-px window is that block; a
    6-px window holds it whole from rows 3..5 and columns 10..12, the first of which is (3, 10)."""
    error = np.zeros((20, 30))
    error[5:9, 12:16] = -1.0  # |error| counts: a darkening error is as bad as a brightening one
    error[0, 0] = np.nan  # background adds nothing
    assert zoom_window(error, 4) == (5, 12, 4)
    assert zoom_window(error, 6) == (3, 10, 6)
    assert zoom_window(error, 64) == (0, 0, 20)  # never larger than the image


def test_the_report_says_each_step(synthetic, tmp_path):
    """write_report's progress lines, in order: what it read, the views, the figures, the documents."""
    run_dir, _files = synthetic
    lines: list[str] = []
    files = write_report(run_dir, tmp_path / "out", progress=lines.append)
    assert [line.split(" ")[0] for line in lines] == ["read", "tables", "drawing", "writing"], lines
    assert lines[1] == "tables and image maps of 2 views"
    assert lines[2].startswith(f"drawing {len(files.figures)} figures on ")


def test_a_run_report_draws_its_figures_without_matplotlib(synthetic, tmp_path):
    """The run report's plots and grids are SVG written by aobench.report.chart (docs/reports.md,
    "Speed"): writing one imports no matplotlib (only the tuning and temporal sections still do)."""
    run_dir, _files = synthetic
    script = (
        "import sys; from aobench.report import write_report; "
        f"files = write_report({str(run_dir)!r}, {str(tmp_path / 'out')!r}); "
        "print(len(files.figures), sorted({m.split('.')[0] for m in sys.modules if m.startswith('matplotlib')}))"
    )
    out = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True, check=True)
    count, modules = out.stdout.strip().split(" ", 1)
    assert int(count) > 0 and modules == "[]", out.stdout


def test_building_the_cli_parser_imports_no_report_or_plotting_module():
    """`aobench --help` and `aobench run` build the whole parser; the report and the stress suite
    load only when their verb runs (matplotlib and pandas only when a report is written)."""
    script = (
        "import sys; from aobench.cli import build_parser; build_parser(); "
        "print(sorted(m for m in sys.modules if m.split('.')[0] in ('matplotlib', 'pandas') "
        "or m in ('aobench.report.run_report', 'aobench.report.compare', 'aobench.stress.runner', "
        "'aobench.stress.stressors')))"
    )
    out = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "[]", out.stdout


def test_time_error_plot_is_log_log_with_a_marker_per_method_and_interval_bars(synthetic):
    """The figure itself: both axes logarithmic, one marker shape per method, each setting's 95% time
    interval drawn as a horizontal bar from its low to its high end (fast samples=16 on alpha: the
    union of its seeds' intervals, 5.4 to 6.6 ms), the noise floor (0.01) as a line, the legend outside
    the axes."""
    from aobench.report import load_run
    from aobench.report.plots import time_error_figure

    run_dir, _files = synthetic
    run = load_run(run_dir)
    rows = run.table[run.table["view"] == _view_id("alpha")]
    fig = time_error_figure(rows, "rmse", "alpha", "Test CPU", 0.01)
    svg = fig.svg()  # fits the scales
    (ax,) = fig.axes
    assert ax.x.log and ax.y.log and ax.x.base == ax.y.base == 10
    labels = [e.label for e in ax.legend_entries]
    assert [label.split(" ")[0] for label in labels] == ["fast", "partial", "pathtraced", "reference"]
    assert len({e.marker for e in ax.legend_entries[:3]}) == 3  # three shapes, not one shape in three colours
    x0, _y0, width, _ = ax.box
    legend_x = float(re.search(r'<rect x="([0-9.]+)" y="([0-9.]+)" width="[0-9.]+" height="[0-9.]+" fill="white" fill-opacity', svg)[1])
    assert legend_x >= x0 + width  # right of the axes
    spans = {
        (round(float(lo), 9), round(float(hi), 9), round(float(y), 9))
        for kind, _x, ys, kw in ax.items
        if kind == "xerr"
        for lo, hi, y in zip(kw["low"], kw["high"], ys, strict=True)
    }
    assert (5.4, 6.6, 0.06) in spans and (0.45, 0.55, 0.11) in spans
    assert any(kind == "hline" and list(ys) == [0.01] for kind, _x, ys, _kw in ax.items)
    # The bar's ends on the page: the log scale's pixel positions (x0 + w * log(t / lo) / log(hi / lo)).
    expected = [x0 + width * math.log(t / ax.x.lo) / math.log(ax.x.hi / ax.x.lo) for t in (5.4, 6.6)]
    assert [float(v) for v in ax.px(np.array([5.4, 6.6]))] == pytest.approx(expected, abs=1e-9)
    assert f"M{expected[0]:.2f}".rstrip("0").rstrip(".") in svg


# ---------------------------------------------------------------- navigation and figures for a paper


def test_the_report_opens_with_contents_and_the_answer_and_folds_the_long_tables(synthetic):
    """docs/reports.md, "Layout": a contents list whose links are the headings' anchors (GitHub's
    rule, the same in report.md and report.html), the leaderboard and every view's time against
    error first, then the set-up (AO definition, timing) and the views, the wide-interval rows (one here: beta's
    fast samples=16 seed 0) and every Pareto setting folded in <details>, and the Files list as links."""
    _run_dir, files = synthetic
    md, html = files.markdown.read_text(), files.html.read_text()
    assert "**Contents**" in md and '<nav class="toc">' in html
    # anchors by GitHub's rule: lower case, punctuation dropped, spaces as hyphens, -1 for a repeat
    assert "- [Leaderboard](#leaderboard)" in md
    assert f"[alpha / main ({SIZE}x{SIZE})](#alpha--main-{SIZE}x{SIZE})" in md
    assert "[Summary](#summary)" in md and "[Summary](#summary-1)" in md  # alpha's, then beta's
    ids = set(re.findall(r'<h[1-3] id="([^"]+)"', html))
    links = set(re.findall(r'<a href="#([^"]+)"', html))
    assert links and links <= ids and {"leaderboard", "summary", "summary-1"} <= ids
    order = [md.index(h) for h in ("## Leaderboard", "### Time against rmse, every view", "## AO definition", "## Timing",
                                   "## alpha / main", "## beta / main", "## Files")]  # fmt: skip
    assert order == sorted(order)
    assert "overview__time_error.svg" in md
    # folded: the wide intervals (after the warning that names them) and every Pareto setting
    assert "<details><summary>The 1 row(s) with a wide interval</summary>" in md
    wide_table = html.index('<div class="tabletitle">1 row(s) whose 95% time interval is wider')
    assert html.rfind("<details>", 0, wide_table) > html.rfind("</details>", 0, wide_table)
    assert md.count("<details><summary>Speed-up of every Pareto setting") == 2
    # the Files list: every file a link relative to the report
    files_part = md[md.index("## Files") :]
    assert f"[report/tables/summary__{_view_id('alpha')}.csv](report/tables/summary__{_view_id('alpha')}.csv)" in files_part
    assert f'<a href="report/figures/grid_full__{_view_id("alpha")}.svg">' in html


def test_figure_titles_carry_no_machine_and_captions_carry_machine_and_load(synthetic):
    """The machine string of the synthetic manifest is the captions', never a figure's text; the load
    averages 3.5 and 4.25 of its manifest follow it."""
    run_dir, files = synthetic
    machine = json.loads((run_dir / "manifest.json").read_text())["machine"]
    figures = files.figures_dir
    cpu = machine.get("cpu") or machine.get("processor")
    assert cpu
    for svg in figures.glob("*.svg"):
        assert cpu not in svg.read_text(), svg.name
    md = files.markdown.read_text()
    caption = md.split("![time against rmse, alpha/main]")[1].split("\n\n")[1]
    assert cpu in caption and "load average 3.50 before the run, 4.25 after" in caption


def test_paper_writes_each_figure_for_one_and_two_columns_with_the_tables(synthetic, tmp_path, capsys):
    """--paper: each figure as <name>.1col and .2col, SVG and PDF, 3.33 in and 7 in wide (the PDF's
    MediaBox in points: 72 a inch), plots drawn anew at that width (the SVG's viewBox is 3.33 x 130 =
    433 px wide: text stays 14 px at 130 dpi); every table's LaTeX beside them, and figures.tex."""
    import xml.etree.ElementTree as ET

    run_dir, _files = synthetic
    out = tmp_path / "paper"
    assert main([str(run_dir), "--out", str(out), "--paper"]) == 0
    assert "for a paper:" in capsys.readouterr().out
    folder = out / "report" / "paper"
    names = {p.name for p in folder.iterdir()}
    stems = [f"time_error__{_view_id('alpha')}", f"grid__{_view_id('beta')}", "overview__time_error"]
    stems += [f"sweep__{_view_id('alpha')}__fast"]
    for stem in stems:
        for size, inches in (("1col", 3.33), ("2col", 7.0)):
            assert {f"{stem}.{size}.svg", f"{stem}.{size}.pdf"} <= names, (stem, size)
            root = ET.parse(folder / f"{stem}.{size}.svg").getroot()
            assert root.get("width") == f"{inches:.3f}in"
            pdf = (folder / f"{stem}.{size}.pdf").read_bytes()
            box = re.search(rb"/MediaBox \[ ?0 0 ([0-9.]+) ([0-9.]+) ?\]", pdf)
            assert pdf[:5] == b"%PDF-" and box and float(box[1]) == pytest.approx(inches * 72, abs=1.0)
    plot = ET.parse(folder / f"time_error__{_view_id('alpha')}.1col.svg").getroot()
    assert plot.get("viewBox").split()[2] == "433"  # drawn 433 px wide, not the page's 1118 px scaled down
    texts = [t.text for t in plot.iter("{http://www.w3.org/2000/svg}text")]
    assert "alpha / main: time against rmse" not in texts  # no title: the caption is LaTeX's
    assert {f"summary__{_view_id('alpha')}.tex", "leaderboard.tex", "figures.tex"} <= names
    index = (folder / "figures.tex").read_text()
    assert f"\\includegraphics[width=\\columnwidth]{{time_error__{_view_id('alpha')}.1col.pdf}}" in index
    assert f"\\includegraphics[width=\\textwidth]{{time_error__{_view_id('alpha')}.2col.pdf}}" in index
    assert index.count("\\begin{figure*}") == index.count("\\begin{figure}") > 0
    # without --paper there is no paper folder
    assert not (run_dir / "report" / "paper").exists()
