"""The report: tables equal to the stored results, plots and their data, image grids, the
comparison of two runs, incomplete and foreign run folders, and report.html in a real browser.

Every run folder here is a real one, written by aobench.run on a tiny experiment (two small
views, HBAO, SSAO, the path tracer, a method that raises); the killed run is a real run killed
with SIGKILL while a method hangs. Expected values come from the stored results.parquet (or
rows.jsonl), from closed forms, or from a brute-force recomputation named where it is used.
"""

from __future__ import annotations

import csv
import json
import math
import os
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
import yaml

from aobench.experiment import run
from aobench.methods.skeleton import new_method
from aobench.report import analysis as an
from aobench.report import load_run, report_run, write_comparison, write_report
from aobench.report.cli import main
from aobench.report.images import ALBEDO_SRGB, composite_srgb, delta_e_2000, delta_e_2000_lab, signed_error
from aobench.report.tables import Column, Table, latex_escape
from tests.test_runner import _experiment as runner_experiment

ROOT = Path(__file__).resolve().parent.parent

RAISING = """
from aobench.methods import GLScreenMethod, Param, register_method

class Broken(GLScreenMethod):
    name = "broken"
    description = "raises on demand, or hangs, to make failure rows and killed runs"
    channels = ("view_depth",)
    shader = "broken.frag.glsl"
    params = (Param("mode", str, "raise", "what goes wrong", choices=("raise", "hang")),)

    def prepare(self, frame, params):
        if params["mode"] == "hang":
            import pathlib, time
            pathlib.Path(__file__).with_name("hanging").write_text("")  # tells the test it is stuck here
            time.sleep(600)
        raise RuntimeError("this method is broken on purpose")

register_method(Broken)
"""

SHADER = """#version 430
#include "screen_pass.glsl"
void main() { out_accessibility = 1.0; }
"""

HBAO = {
    "name": "hbao",
    "params": {"directions": [4, 8], "steps": [4, 8], "jitter": ["none", "hash"], "seed": [0, 1]},
    "zip": [["directions", "steps"]],
}


def _experiment(tmp: Path, **overrides) -> dict:
    """tests/test_runner.py's tiny experiment, with seeds for the sweep spread, three path tracer
    sample counts for its curve, and a method that raises."""
    methods = [
        HBAO,
        {"name": "ssao", "params": {"samples": [4, 8], "noise": ["none", "4x4"]}},
        {"name": "pathtraced", "params": {"spp": [1, 4, 16]}},
        {"name": "broken", "params": {"mode": "raise"}},
    ]
    return runner_experiment(tmp, **{"methods": methods, "plugin_paths": [str(tmp / "plugins")], **overrides})


@pytest.fixture(scope="module")
def tiny(tmp_path_factory):
    """A real run folder and its report (written once for the module)."""
    tmp = tmp_path_factory.mktemp("report")
    plugin = tmp / "plugins" / "broken"
    plugin.mkdir(parents=True)
    (plugin / "__init__.py").write_text(RAISING)
    (plugin / "broken.frag.glsl").write_text(SHADER)
    # metrics: all: the worker's FLIP and its maps in every row (the default's report-side FLIP:
    # tests/test_flip_on_demand.py)
    spec = _experiment(tmp, metrics="all")
    table, run_dir = run(spec, progress=False)
    html = report_run(run_dir)
    return tmp, spec, table, run_dir, html


def _csv(path: Path) -> list[dict[str, str]]:
    with path.open(newline="") as fh:
        return list(csv.DictReader(fh))


def _stored(run_dir: Path) -> pd.DataFrame:
    return pd.read_parquet(run_dir / "results.parquet")


# (scene, camera, view folder): the runner tests' tiny experiment renders groove at 40x30, sphere_on_plane at 32x24
VIEWS = (("groove", "main", "groove__main__40x30"), ("sphere_on_plane", "main", "sphere_on_plane__main__32x24"))
VIEW_OF = {scene: view for scene, _camera, view in VIEWS}


# ---------------------------------------------------------------- tables


def test_report_run_writes_both_documents_into_the_run_folder(tiny):
    _tmp, _spec, _table, run_dir, html = tiny
    assert html == run_dir / "report.html" and html.is_file()
    assert (run_dir / "report.md").is_file()
    md = (run_dir / "report.md").read_text()
    assert md.startswith("# aobench report: tiny/") and "INCOMPLETE" not in md


def _best_setting(method_rows: pd.DataFrame) -> pd.DataFrame:
    """The rows (one per seed) of the setting with the lowest mean RMSE over seeds (ties: the lower
    worst seed), grouped here with pandas by the parameters less the seed."""
    keys = method_rows["params"].map(lambda p: json.dumps({k: v for k, v in json.loads(p).items() if k != "seed"}))
    stats = method_rows.groupby(keys, sort=False)["rmse"].agg(["mean", "max"])
    best = stats.sort_values(["mean", "max"], kind="stable").index[0]
    return method_rows[keys == best]


def test_summary_tables_equal_the_stored_results(tiny):
    """Expected: per view and method, the setting with the lowest mean RMSE over its seeds (status ok),
    its stored metrics averaged over the seeds, the median of its seeds' times, the union of their
    intervals, renderer and clock, read back at full precision from the CSV."""
    _tmp, _spec, _table, run_dir, _html = tiny
    stored = _stored(run_dir)
    for scene, camera, view_id in VIEWS:
        rows = _csv(run_dir / "report" / "tables" / f"summary__{view_id}.csv")
        view = stored[(stored["scene"] == scene) & (stored["camera"] == camera)]
        assert [r["method"] for r in rows] == list(dict.fromkeys(view["method"]))
        for r in rows:
            m = view[(view["method"] == r["method"]) & (view["status"] == "ok")]
            if m.empty:
                assert r["method"] == "broken" and r["best_setting"] == "no scored run"
                continue
            best = _best_setting(m)
            assert r["task_key"] in set(best["task_key"]) and int(r["seeds"]) == len(best)
            for col in ("rmse", "mae", "bias", "psnr", "ssim", "mse_debiased"):
                assert float(r[col]) == pytest.approx(best[col].mean(), rel=1e-12, abs=1e-15), (scene, r["method"], col)
            assert float(r["time_ms_median"]) == pytest.approx(best["time_ms_median"].median(), rel=1e-12)
            assert float(r["time_ms_ci_low"]) == best["time_ms_ci_low"].min()
            assert float(r["time_ms_ci_high"]) == best["time_ms_ci_high"].max()
            assert r["renderer"] == best["renderer"].iloc[0] and r["clock"] == best["clock"].iloc[0]
            assert int(r["runs"]) == int((view["method"] == r["method"]).sum())


def test_markdown_and_latex_show_the_stored_values(tiny):
    """Expected: the mean over seeds of the stored results.parquet RMSE of each view's best HBAO
    setting, to 4 significant digits, in the Markdown table and the LaTeX file; the LaTeX is a
    booktabs table with siunitx S columns for the numbers."""
    _tmp, _spec, _table, run_dir, _html = tiny
    stored = _stored(run_dir)
    md = (run_dir / "report.md").read_text()
    for scene, camera, view_id in VIEWS:
        hbao = stored[
            (stored["scene"] == scene) & (stored["camera"] == camera) & (stored["method"] == "hbao") & stored["status"].eq("ok")
        ]
        shown = f"{_best_setting(hbao)['rmse'].mean():.4g}"
        tex = (run_dir / "report" / "tables" / f"summary__{view_id}.tex").read_text()
        assert "| hbao | " in md and shown in md
        assert shown in tex
        assert tex.index("\\toprule") < tex.index("\\midrule") < tex.index("\\bottomrule")
        spec = tex.split("\\begin{tabular}{")[1].split("}\n")[0]
        assert "|" not in spec and "S[table-format=" in spec, spec  # booktabs: no vertical rules
        assert latex_escape(scene) in tex and ("_" not in scene or "\\_" in tex)


def test_latex_escapes_specials_and_sets_a_math_minus():
    t = Table("t", "50% of a_b & c", [Column("name", "name"), Column("bias", "bias", True)])
    t.add({"name": "x_1 {#} ~^", "bias": -0.5})
    t.add({"name": "none", "bias": None})
    tex = t.latex_text()
    assert r"50\% of a\_b \& c" in tex
    assert r"x\_1 \{\#\} \textasciitilde{}\textasciicircum{}" in tex
    # an siunitx S column wide enough for a sign, one digit and one decimal; it sets the minus sign
    assert "\\begin{tabular}{lS[table-format=-1.1]}" in tex and "& -0.5 \\\\" in tex
    assert "& {-} \\\\" in tex and "& {bias} \\\\" in tex  # text in an S column is braced
    # the CSV keeps the raw value, the shortest text that reads back as the same float
    assert t.csv_text().splitlines()[1] == "x_1 {#} ~^,-0.5"


def test_definition_and_noise_floor_are_at_the_top(tiny):
    """Expected: the experiment's AO definition, and per view the stored noise_floor of results.parquet."""
    _tmp, _spec, _table, run_dir, _html = tiny
    md = (run_dir / "report.md").read_text()
    top = md.split("## groove / main")[0]
    assert "Radius R = 1 " in top and "falloff linear" in top and "weighting uniform" in top
    assert "A(x) = 1 - (1/Z)" in top and "noise floor" in top
    stored = _stored(run_dir)
    rows = {(r["scene"], r["camera"]): r for r in _csv(run_dir / "report" / "tables" / "reference.csv")}
    for scene, camera, view_id in VIEWS:
        floor = stored.loc[(stored["scene"] == scene) & (stored["camera"] == camera), "noise_floor"].dropna().unique()
        assert len(floor) == 1 and float(rows[(scene, camera)]["noise_floor"]) == float(floor[0])
        ref = np.load(run_dir / "images" / view_id / "reference.npz")
        assert int(rows[(scene, camera)]["hit_pixels"]) == int(ref["mask"].sum())
    assert "AMD" in top or "cores" in top  # the machine is named beside the timing protocol


def test_every_failure_is_listed_with_its_error_text(tiny):
    """Expected: the rows of results.parquet whose status is not ok (the raising method, once per view)."""
    _tmp, _spec, _table, run_dir, _html = tiny
    stored = _stored(run_dir)
    failed = stored[stored["status"] != "ok"]
    assert len(failed) == 2
    rows = _csv(run_dir / "report" / "tables" / "failures.csv")
    assert sorted((r["scene"], r["status"]) for r in rows) == sorted(
        zip(failed["scene"], failed["status"], strict=True)
    )
    assert all("broken on purpose" in r["error"] for r in rows)
    assert (run_dir / "report.md").read_text().count("this method is broken on purpose") >= 2


# ---------------------------------------------------------------- speed-up, fronts, sweeps


def test_speedup_interpolates_the_monte_carlo_law_exactly():
    """Reference: a Monte Carlo estimator with time = 2 ms x spp and RMSE = 0.4 / sqrt(spp) (the
    1/sqrt(N) law); a method at RMSE 0.4 / sqrt(8) matches the path tracer at spp = 8, 16 ms."""
    spp = np.array([1.0, 4.0, 16.0])
    curve = an.Curve(2.0 * spp, 0.4 / np.sqrt(spp))
    s = an.speedup_at_equal_error(4.0, 0.4 / math.sqrt(8), curve)
    assert s.kind == "interpolated"
    assert s.path_tracer_time_ms == pytest.approx(16.0, rel=1e-12) and s.speedup == pytest.approx(4.0, rel=1e-12)
    # below the curve's lowest error: at least the slowest measured time over the method's
    below = an.speedup_at_equal_error(4.0, 0.05, curve)
    assert below.kind == "lower_bound" and below.speedup == pytest.approx(32.0 / 4.0)
    # above the curve's highest error: at most the cheapest measured time over the method's
    above = an.speedup_at_equal_error(4.0, 0.9, curve)
    assert above.kind == "upper_bound" and above.speedup == pytest.approx(2.0 / 4.0)
    assert "below the path tracer's curve" in below.text() and "above" in above.text()
    assert an.speedup_at_equal_error(4.0, 0.1, None).kind == "none"


def test_the_reports_speedups_lie_on_the_stored_path_tracer_curve(tiny):
    """Expected, from the stored pathtraced rows of results.parquet: an interpolated time lies between
    the path tracer's runs that bracket the method's RMSE; a bound is given exactly when the RMSE is
    outside their range; the path tracer's own best run gives its own stored time."""
    _tmp, _spec, _table, run_dir, _html = tiny
    stored = _stored(run_dir)
    for scene, camera, view_id in VIEWS:
        view = stored[(stored["scene"] == scene) & (stored["camera"] == camera) & (stored["status"] == "ok")]
        pt = view[view["method"] == "pathtraced"]
        # the non-dominated path tracer runs, by brute force
        front = pt[
            [
                not ((pt["time_ms_median"] <= t) & (pt["rmse"] < e)).any()
                for t, e in zip(pt["time_ms_median"], pt["rmse"], strict=True)
            ]
        ]
        lo, hi = front["rmse"].min(), front["rmse"].max()
        for r in _csv(run_dir / "report" / "tables" / f"summary__{view_id}.csv"):
            if r["method"] == "broken":
                continue
            e = float(r["rmse"])
            if r["method"] == "pathtraced":
                assert float(r["path_tracer_time_ms"]) == pytest.approx(float(r["time_ms_median"]), rel=1e-12)
                assert float(r["speedup"]) == pytest.approx(1.0, rel=1e-12)
            elif lo <= e <= hi:
                assert r["speedup_kind"] == "interpolated"
                slower = front[front["rmse"] <= e]["time_ms_median"].min()
                faster = front[front["rmse"] >= e]["time_ms_median"].max()
                assert faster <= float(r["path_tracer_time_ms"]) <= slower
                assert float(r["speedup"]) == pytest.approx(
                    float(r["path_tracer_time_ms"]) / float(r["time_ms_median"])
                )
            else:
                assert r["speedup_kind"] == ("lower_bound" if e < lo else "upper_bound")


def test_pareto_front_of_hand_made_points():
    """Reference: worked by hand. (1, 0.5) (2, 0.3) (4, 0.1) are non-dominated; (3, 0.4) is beaten
    by (2, 0.3); (5, 0.1) ties the error of (4, 0.1) and is slower; the duplicate (2, 0.3) counts once."""
    t = np.array([3.0, 1.0, 2.0, 5.0, 4.0, 2.0])
    e = np.array([0.4, 0.5, 0.3, 0.1, 0.1, 0.3])
    assert an.pareto_front(t, e).tolist() == [1, 2, 4]


def test_time_error_plot_data_marks_each_methods_pareto_front(tiny):
    """Expected: the stored time and RMSE of every scored row; the front found by brute force over the
    settings (seeds averaged with pandas: mean RMSE, median time): no other setting of the same method
    is at most as slow and strictly better, or as good and faster."""
    _tmp, _spec, _table, run_dir, _html = tiny
    stored = _stored(run_dir)
    for scene, camera, view_id in VIEWS:
        rows = _csv(run_dir / "report" / "figures" / f"time_error__{view_id}.csv")
        view = stored[(stored["scene"] == scene) & (stored["camera"] == camera) & (stored["status"] == "ok")].copy()
        view["setting"] = view["params"].map(lambda p: json.dumps({k: v for k, v in json.loads(p).items() if k != "seed"}))
        means = view.groupby(["method", "setting"]).agg(t=("time_ms_median", "median"), e=("rmse", "mean"))
        assert len(rows) == len(view)
        by_key = {(r["method"], r["params"]): r for r in rows}
        for _, s in view.iterrows():
            r = by_key[(s["method"], s["params"])]
            assert float(r["time_ms_median"]) == s["time_ms_median"] and float(r["rmse"]) == s["rmse"]
            t, e = means.loc[(s["method"], s["setting"])]
            assert float(r["setting_rmse_mean"]) == pytest.approx(e, rel=1e-12)
            same = means.loc[s["method"]]
            dominated = (((same["t"] <= t) & (same["e"] < e)) | ((same["t"] < t) & (same["e"] <= e))).any()
            assert (r["on_pareto_front"] == "True") == (not dominated), (s["method"], s["params"])


def test_sweep_data_is_the_mean_and_spread_over_seeds(tiny):
    """Expected: for HBAO, per jitter mode and directions (zipped with steps), the mean, min and max of
    the stored RMSE over the two seeds, computed here from results.parquet."""
    _tmp, _spec, _table, run_dir, _html = tiny
    stored = _stored(run_dir)
    for scene, camera, view_id in VIEWS:
        rows = _csv(run_dir / "report" / "figures" / f"sweep__{view_id}__hbao.csv")
        hbao = stored[(stored["scene"] == scene) & (stored["camera"] == camera) & (stored["method"] == "hbao")]
        assert {r["parameter"] for r in rows} == {"directions"}  # steps is zipped with it
        assert {r["line"] for r in rows} == {"jitter=none", "jitter=hash"}
        assert len(rows) == 4
        for r in rows:
            jitter = r["line"].split("=")[1]
            sel = hbao[(hbao["param_jitter"] == jitter) & (hbao["param_directions"] == float(r["x"]))]["rmse"]
            # the seed has no effect without jitter, so it is planned once there (docs/timing.md, "Timing")
            assert int(r["seeds"]) == len(sel) == (1 if jitter == "none" else 2)
            assert float(r["rmse_mean"]) == pytest.approx(sel.mean(), rel=1e-12)
            assert float(r["rmse_min"]) == sel.min() and float(r["rmse_max"]) == sel.max()
    # SSAO sweeps samples with one line per noise mode (it has a single seed: no band)
    ssao = _csv(run_dir / "report" / "figures" / f"sweep__{VIEW_OF['groove']}__ssao.csv")
    assert {r["line"] for r in ssao} == {"noise=none", "noise=4x4"} and {r["seeds"] for r in ssao} == {"1"}


def test_figures_are_written_as_svg_by_default(tiny):
    """aobench run's report writes each figure as SVG only (PNG and PDF on request:
    tests/test_report_paper.py): well-formed, sized, with its labels as text."""
    import xml.etree.ElementTree as ET

    _tmp, _spec, _table, run_dir, _html = tiny
    figures = run_dir / "report" / "figures"
    names = sorted({p.stem for p in figures.glob("*.svg")})
    for _scene, _camera, view_id in VIEWS:
        for kind in ("time_error", "grid", "sweep"):
            assert any(n.startswith(f"{kind}__{view_id}") for n in names), (kind, view_id)
    ns = "{http://www.w3.org/2000/svg}"
    for name in names:
        root = ET.parse(figures / f"{name}.svg").getroot()
        assert root.tag == f"{ns}svg" and int(root.get("height")) > 100 and int(root.get("width")) > 100
        texts = " ".join(t.text or "" for t in root.iter(f"{ns}text"))
        if name.startswith("time_error"):
            assert "time per frame, median (ms, log scale)" in texts
        if name.startswith("grid"):
            assert "accessibility" in texts and "reference" in texts
    assert not list(figures.glob("*.png")) and not list(figures.glob("*.pdf"))


def test_the_flip_map_averages_to_the_stored_flip(tiny):
    """Expected: the worker's stored flip of each view's HBAO rows (its own scoring, with the G-buffer's
    mask) equals the mean over hit pixels of the map the image grid draws, from the run folder's images."""
    from aobench.metrics import flip_map

    _tmp, _spec, _table, run_dir, _html = tiny
    stored = _stored(run_dir)
    for _scene, _camera, view_id in VIEWS:
        ref = np.load(run_dir / "images" / view_id / "reference.npz")
        rows = stored[(stored["view"] == view_id) & (stored["method"] == "hbao") & stored["status"].eq("ok")]
        for _, row in rows.iterrows():
            acc = np.load(run_dir / row["image"])["accessibility"].astype(np.float64)
            mapped = flip_map(acc, ref["accessibility"], ref["mask"] & np.isfinite(acc))
            assert float(np.nanmean(mapped)) == pytest.approx(row["flip"], rel=1e-9), row["params"]


def test_the_run_folder_holds_the_workers_flip_map_of_every_row(tiny):
    """Expected: the map recomputed by metrics.flip_map from the run folder's images (what the report
    computed itself before the worker stored it), to float32 precision, NaN on the same pixels; its
    mean over scored pixels is the row's stored flip."""
    from aobench.metrics import flip_map
    from aobench.results import flip_map_file

    _tmp, _spec, _table, run_dir, _html = tiny
    stored = _stored(run_dir)
    ok = stored[stored["status"].eq("ok")]
    assert len(ok) and set(ok["method"]) >= {"hbao", "ssao", "pathtraced"}
    for _, row in ok.iterrows():
        ref = np.load(run_dir / "images" / row["view"] / "reference.npz")
        acc = np.load(run_dir / row["image"])["accessibility"].astype(np.float64)
        kept = np.load(run_dir / flip_map_file(row["image"]))["flip"]
        assert kept.dtype == np.float32
        expected = flip_map(acc, ref["accessibility"], ref["mask"] & np.isfinite(acc))
        np.testing.assert_array_equal(np.isnan(kept), np.isnan(expected))
        np.testing.assert_allclose(kept, expected, rtol=1e-6, atol=1e-7, equal_nan=True)
        assert float(np.nanmean(kept.astype(np.float64))) == pytest.approx(row["flip"], rel=1e-6)


def test_the_grid_draws_a_stored_flip_map_and_computes_only_a_missing_one(tiny, monkeypatch):
    """A cell with the worker's map is drawn from it (FLIP is not called for it); a cell without one
    gets metrics.flip_map's map, as before the maps were stored."""
    import aobench.metrics
    from aobench.report.images import Cell, grid_maps, load_reference

    _tmp, _spec, _table, run_dir, _html = tiny
    view = VIEW_OF["groove"]
    reference = load_reference(run_dir / "images" / view / "reference.npz")
    row = _stored(run_dir).query("view == @view and method == 'hbao' and status == 'ok'").iloc[0]
    acc = np.load(run_dir / row["image"])["accessibility"].astype(np.float64)
    stored_map = np.full(acc.shape, 0.25)  # not FLIP's: shows which map the grid took
    maps = grid_maps(reference, [Cell("kept", acc, "", stored_map), Cell("missing", acc, "")])
    calls = []
    real = aobench.metrics.flip_map
    monkeypatch.setattr(aobench.metrics, "flip_map", lambda *a: calls.append(1) or real(*a))
    maps.add_flips()
    assert maps.flips[0] is None and maps.flips[1] is stored_map and len(calls) == 1
    expected = real(acc, reference["accessibility"], reference["mask"] & np.isfinite(acc))
    np.testing.assert_array_equal(maps.flips[2], expected)


# ---------------------------------------------------------------- images: errors, composite, CIEDE2000


def _srgb_decode(v: float) -> float:
    """IEC 61966-2-1's sRGB decoding, written out."""
    return v / 12.92 if v <= 0.04045 else ((v + 0.055) / 1.055) ** 2.4


def _lightness(y: float) -> float:
    """CIE 1976 L* of a relative luminance Y (white Y = 1)."""
    eps, kappa = 216 / 24389, 24389 / 27
    return 116 * y ** (1 / 3) - 16 if y > eps else kappa * y


def test_delta_e_2000_decodes_srgb_before_comparing():
    """Reference: for two greys CIEDE2000 reduces to |dL*| / S_L with S_L = 1 + 0.015 (L - 50)^2 /
    sqrt(20 + (L - 50)^2) at the mean lightness L (Sharma, Wu and Dalal 2005, eq. 16); white against
    black is exactly 100. Grey sRGB 0.5 has L* = 53.39 only once decoded (Y = 0.214), 76.07 if not."""
    white, black, grey = (np.full((1, 1, 3), v) for v in (1.0, 0.0, 0.5))
    assert delta_e_2000(white, black)[0, 0] == pytest.approx(100.0, abs=1e-4)
    lightness = _lightness(_srgb_decode(0.5))
    mean = lightness / 2
    s_l = 1 + 0.015 * (mean - 50) ** 2 / math.sqrt(20 + (mean - 50) ** 2)
    assert delta_e_2000(grey, black)[0, 0] == pytest.approx(lightness / s_l, abs=1e-3)
    assert delta_e_2000(grey, grey)[0, 0] == 0.0
    nan = np.full((1, 1, 3), np.nan)
    assert np.isnan(delta_e_2000(nan, grey)[0, 0])


@pytest.mark.parametrize(
    "lab1, lab2, expected",
    [
        # Sharma, Wu and Dalal (2005), Table 1, pairs 1, 2, 3 (hue), 7 (a zero chroma), 17 (large
        # difference), 25 and 34 (dark colours), to the table's four decimals
        ((50.0, 2.6772, -79.7751), (50.0, 0.0, -82.7485), 2.0425),
        ((50.0, 3.1571, -77.2803), (50.0, 0.0, -82.7485), 2.8615),
        ((50.0, 2.8361, -74.0200), (50.0, 0.0, -82.7485), 3.4412),
        ((50.0, 0.0, 0.0), (50.0, -1.0, 2.0), 2.3669),
        ((50.0, 2.5, 0.0), (73.0, 25.0, -18.0), 27.1492),
        ((60.2574, -34.0099, 36.2677), (60.4626, -34.1751, 39.4387), 1.2644),
        ((2.0776, 0.0795, -1.1350), (0.9033, -0.0636, -0.5514), 0.9082),
    ],
)
def test_delta_e_2000_matches_the_published_test_pairs(lab1, lab2, expected):
    assert float(delta_e_2000_lab(np.array(lab1), np.array(lab2))) == pytest.approx(expected, abs=5e-5)
    assert float(delta_e_2000_lab(np.array(lab2), np.array(lab1))) == pytest.approx(expected, abs=5e-5)


def test_composite_multiplies_the_albedo_in_linear_light():
    """Reference: sRGB encoding of decode(albedo) x A, with the IEC 61966-2-1 formulas written out."""
    acc = np.array([[1.0, 0.0, 0.5, np.nan]])
    out = composite_srgb(acc)
    assert out[0, 0] == pytest.approx(ALBEDO_SRGB, abs=1e-12)
    assert out[0, 1] == pytest.approx((0.0, 0.0, 0.0), abs=1e-12)
    for c in range(3):
        linear = 0.5 * _srgb_decode(ALBEDO_SRGB[c])
        encoded = 12.92 * linear if linear <= 0.0031308 else 1.055 * linear ** (1 / 2.4) - 0.055
        assert out[0, 2, c] == pytest.approx(encoded, abs=1e-9)
    assert np.isnan(out[0, 3]).all()


def test_signed_error_is_negative_where_the_method_is_darker():
    estimate = np.array([[0.2, 0.9, 0.5, np.nan]])
    reference = np.array([[0.5, 0.5, 0.5, 0.5]])
    mask = np.array([[True, True, False, True]])
    err = signed_error(estimate, reference, mask)
    assert err[0, 0] == pytest.approx(-0.3) and err[0, 1] == pytest.approx(0.4)
    assert np.isnan(err[0, 2]) and np.isnan(err[0, 3])  # background and a NaN estimate are not errors


def test_the_default_setting_is_the_declared_one_or_the_nearest(tiny):
    """Expected: HBAO's declared defaults (directions 8, steps 8, jitter hash, seed 0) are in the sweep;
    SSAO's (16 samples) are not, so its nearest setting (8 samples, the declared 4x4 noise) stands in.
    The defaults are those the manifest recorded at plan time (no plugin is imported to read a run)."""
    _tmp, _spec, _table, run_dir, _html = tiny
    stored = _stored(run_dir)
    view = stored[(stored["scene"] == "groove") & (stored["status"] == "ok")]
    run = load_run(run_dir)
    hbao = an.default_row(view[view["method"] == "hbao"], run.method_defaults("hbao"))
    assert hbao.kind == "default"
    p = json.loads(hbao.row["params"])
    assert (p["directions"], p["steps"], p["jitter"], p["seed"]) == (8, 8, "hash", 0)
    ssao = an.default_row(view[view["method"] == "ssao"], run.method_defaults("ssao"))
    assert ssao.kind == "nearest" and ssao.differs == ("samples",)
    assert json.loads(ssao.row["params"])["noise"] == "4x4"


# ---------------------------------------------------------------- the browser


def _assert_loads_cleanly(html: Path, figures: Path, shot: Path):
    """``html`` in a real headless Chromium: no console errors, every image decoded, no request but
    the page itself and its data: URIs; the screenshot kept at ``shot``. What the browser measured
    is returned for the caller's own checks."""
    from tests.browser import check_page

    page = check_page(html, shot)
    print(f"screenshot: {shot}; page {page.scroll_width} x {page.scroll_height} px")
    assert page.console_errors == []
    # The page fits the 1280-px window (docs/reports.md, "Layout"): no sideways scrolling, and no
    # table scrolls inside its wrapper either (they wrap their text); every figure is shown whole at
    # its own pixel size, and every colour bar inside it lies inside the window.
    assert page.viewport_width == 1280 and page.scroll_width == 1280, (page.scroll_width, page.viewport_width)
    assert page.tables and all(t["box_right"] <= 1280 for t in page.tables), page.tables
    assert all(t["width"] <= t["box_width"] for t in page.tables), [t for t in page.tables if t["width"] > t["box_width"]]
    assert all(i["width"] == i["naturalWidth"] for i in page.images), [(i["width"], i["naturalWidth"]) for i in page.images]
    assert all(b["right"] <= b["visible_right"] + 0.5 for b in page.image_boxes), page.image_boxes
    bars = [bar for b in page.image_boxes for bar in b["bars"]]
    assert all(0 <= bar["left"] and bar["right"] <= 1280 for bar in bars), bars
    linked = {html.parent / link for link in page.links if not link.startswith("#")}
    assert linked and all(p.is_file() for p in linked), sorted(p for p in linked if not p.is_file())
    # every anchor link of the contents leads to a heading of the page
    anchors = {h["id"] for h in page.headings}
    assert all(link[1:] in anchors for link in page.links if link.startswith("#")), sorted(set(page.links) - anchors)
    # one image per figure the page shows: the SVG plots and grids (the full grids are linked, not shown)
    assert len(page.images) == len([p for p in figures.glob("*.svg") if not p.name.startswith("grid_full__")]) > 0
    assert all(
        i["decoded"] and i["complete"] and i["naturalWidth"] > 0 and i["naturalHeight"] > 0 for i in page.images
    ), page.images
    assert all(i["src"].startswith("data:image/svg+xml;charset=utf-8,") for i in page.images)
    assert {u for u in page.requests if not u.startswith("data:")} == {html.resolve().as_uri()}
    assert shot.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and shot.stat().st_size > 10_000
    return page


def test_report_html_loads_in_headless_chromium(tiny, tmp_path):
    """The screenshot is kept in this test's tmp folder: pytest's basetemp, e.g.
    /tmp/pytest-of-<user>/pytest-current/test_report_html_loads_in_head0/report.png."""
    _tmp, _spec, _table, run_dir, html = tiny
    page = _assert_loads_cleanly(html, run_dir / "report" / "figures", tmp_path / "report.png")
    # The answer first: the leaderboard and every view's time against error, then the set-up (AO
    # definition, timing), then the views; each grid's colour bars are there.
    tops = {h["text"]: h["top"] for h in page.headings}
    first_view = min(h["top"] for h in page.headings if h["level"] == 2 and "(" in h["text"] and " / " in h["text"])
    assert tops["Leaderboard"] < tops["Time against rmse, every view"] < tops["AO definition"] < first_view
    grids = [b for b in page.image_boxes if b["alt"].startswith("image grid")]
    assert grids and all(len(b["bars"]) == 2 for b in grids), grids  # accessibility and signed error


def test_comparison_html_loads_in_headless_chromium(tiny, run_b, tmp_path):
    _tmp, _spec, _table, run_a, _html = tiny
    files = write_comparison(run_a, run_b, tmp_path / "comparison")
    _assert_loads_cleanly(files.html, files.figures_dir, tmp_path / "comparison.png")


# ---------------------------------------------------------------- incomplete, foreign and bad folders


@pytest.fixture(scope="module")
def killed(tiny):
    """A real run killed with SIGKILL while a method hangs: manifest status running, rows.jsonl with
    the rows finished before (HBAO, cached from the tiny run), no results.parquet, no references."""
    tmp, _spec, _table, _run_dir, _html = tiny
    spec = _experiment(tmp, name="killed", methods=[HBAO, {"name": "broken", "params": {"mode": "hang"}}])
    path = tmp / "killed.yaml"
    path.write_text(yaml.safe_dump(spec, sort_keys=False))
    marker = tmp / "plugins" / "broken" / "hanging"
    marker.unlink(missing_ok=True)
    proc = subprocess.Popen(
        [sys.executable, "-m", "aobench", "run", str(path), "--no-progress"],
        start_new_session=True,
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
    )
    deadline = time.time() + 120
    while time.time() < deadline and not marker.exists():
        time.sleep(0.1)
    time.sleep(1.0)  # rows finished before the hang are flushed by now
    os.killpg(proc.pid, signal.SIGKILL)  # the runner and its worker, mid-run
    proc.wait()
    assert marker.exists(), "the hanging method never started"
    (folder,) = (tmp / "out" / "killed").iterdir()
    return folder


def test_an_incomplete_run_reports_what_it_has_and_lists_what_is_missing(killed, capsys):
    """Expected: the manifest's planned count less the rows of rows.jsonl, listed by setting; the
    summary's values equal those rows' (the runner's order of tasks is not assumed)."""
    run_dir = killed
    manifest = json.loads((run_dir / "manifest.json").read_text())
    assert manifest["status"] == "running" and not (run_dir / "results.parquet").exists()
    rows = pd.DataFrame([json.loads(line) for line in (run_dir / "rows.jsonl").read_text().splitlines()])
    assert 0 < len(rows) < 14 and "broken" not in set(rows["method"])
    assert main([str(run_dir)]) == 0
    assert "incomplete run" in capsys.readouterr().err
    md = (run_dir / "report.md").read_text()
    assert "This run is incomplete" in md and "INCOMPLETE" in md
    assert "manifest status 'running'" in md and "results.parquet (written when a run ends)" in md
    total = manifest["counts"]["method runs"][0]
    # 2 views x (2 directions x (jitter none, whose seed has no effect and is planned once, + jitter hash x 2
    # seeds) of HBAO + 1 hanging)
    assert total == 14
    assert f"{total - len(rows)} of {total} planned method runs have no row" in md
    seen = list(dict.fromkeys(rows["scene"]))
    for scene in seen:
        assert f"no row: {VIEW_OF[scene]} broken (the only setting)" in md
        assert f"images/{VIEW_OF[scene]}/reference.npz" in md and "no error maps" in md
    if len(seen) < 2:
        assert f"{2 - len(seen)} of 2 views have no row at all" in md
    # what it has is reported: each view's HBAO summary is the best setting of its rows in rows.jsonl
    for scene in seen:
        summary = _csv(run_dir / "report" / "tables" / f"summary__{VIEW_OF[scene]}.csv")
        assert [r["method"] for r in summary] == ["hbao"]
        best = _best_setting(rows[(rows["scene"] == scene) & rows["status"].eq("ok")])
        assert float(summary[0]["rmse"]) == pytest.approx(best["rmse"].mean(), rel=1e-12)


def test_a_cut_off_last_line_of_rows_jsonl_is_skipped_and_said(killed, tmp_path):
    copy = tmp_path / "cut"
    shutil.copytree(killed, copy)
    # What a kill during a write would leave (the runner writes whole lines; this can only be made by hand).
    with (copy / "rows.jsonl").open("a") as fh:
        fh.write('{"scene": "groove", "camera": "ma')
    whole = len((killed / "rows.jsonl").read_text().splitlines())
    loaded = load_run(copy)
    assert len(loaded.table) == whole
    assert any("the last line is not whole JSON" in n for n in loaded.notes)


def test_a_run_killed_before_any_row_still_reports(killed, tmp_path):
    copy = tmp_path / "empty"
    shutil.copytree(killed, copy, ignore=shutil.ignore_patterns("report*"))
    (copy / "rows.jsonl").unlink()
    files = write_report(copy)
    md = files.markdown.read_text()
    assert "rows.jsonl: no method run finished before the run stopped" in md and "No rows." in md
    assert files.html.is_file() and not files.figures


def _with_manifest(src: Path, dst: Path, **changes) -> Path:
    shutil.copytree(src, dst, ignore=shutil.ignore_patterns("report*", "compare-*"))
    manifest = json.loads((dst / "manifest.json").read_text())
    manifest.update(changes)
    (dst / "manifest.json").write_text(json.dumps(manifest))
    return dst


@pytest.mark.parametrize(
    ("make", "message"),
    [
        (lambda tmp, run_dir: tmp / "nowhere", "no such run folder"),
        (lambda tmp, run_dir: run_dir / "results.parquet", "not a folder"),
        (lambda tmp, run_dir: run_dir / "images", "not an aobench run folder (no manifest.json)"),
        (  # an older version is migrated on read (tests/test_results_migrate.py); a newer one is refused
            lambda tmp, run_dir: _with_manifest(run_dir, tmp / "v3", schema_version=3),
            "schema version 3; this aobench reads versions up to 2",
        ),
        (
            lambda tmp, run_dir: _with_manifest(run_dir, tmp / "kind", kind="aobench.reference"),
            "not an aobench run manifest",
        ),
    ],
    ids=["missing", "a-file", "no-manifest", "schema-3", "wrong-kind"],
)
def test_bad_run_folders_are_one_clear_message(tiny, tmp_path, capsys, make, message):
    _tmp, _spec, _table, run_dir, _html = tiny
    target = make(tmp_path, run_dir)
    assert main([str(target)]) == 1
    err = capsys.readouterr().err
    assert err.startswith("aobench: error: ") and message in err and "Traceback" not in err


def test_a_corrupt_manifest_is_a_clear_message(tiny, tmp_path, capsys):
    _tmp, _spec, _table, run_dir, _html = tiny
    copy = _with_manifest(run_dir, tmp_path / "corrupt")
    (copy / "manifest.json").write_text('{"schema_version": 2, "kind"')
    assert main([str(copy)]) == 1
    assert "cannot read the manifest" in capsys.readouterr().err


def test_a_run_folder_reports_with_no_plugin_and_no_experiment_file(tmp_path):
    """The report reads a run folder through its contract only (docs/experiments.md, "The run folder"): a run
    made with a plugin that is then deleted, from an experiment file that is then deleted, still
    reports in a fresh interpreter, which imports no module of the planner or of the methods."""
    plugins = tmp_path / "plugins"
    plugins.mkdir()
    new_method("gone", plugins)
    spec = runner_experiment(
        tmp_path,
        plugin_paths=[str(plugins)],
        scenes=[{"path": runner_experiment(tmp_path)["scenes"][0]["path"], "resolution": [24, 18]}],
        methods=[{"name": "gone", "params": {}}, {"name": "hbao", "params": {"directions": [2, 4]}}],
    )
    experiment = tmp_path / "exp.yaml"
    experiment.write_text(yaml.safe_dump(spec))
    _table, run_dir = run(experiment, progress=False)
    shutil.rmtree(plugins)
    experiment.unlink()
    script = (
        "import sys; from aobench.report import report_run; report_run(sys.argv[1]); "
        "print(sorted(m for m in sys.modules if m.startswith(('aobench.experiment', 'aobench.methods', "
        "'aobench_methods'))))"
    )
    out = subprocess.run([sys.executable, "-c", script, str(run_dir)], capture_output=True, text=True, check=True)
    assert out.stdout.strip().splitlines()[-1] == "[]", out.stdout
    md = (run_dir / "report.md").read_text()
    assert "gone" in md and "This run finished, but" not in md


# ---------------------------------------------------------------- comparing runs


@pytest.fixture(scope="module")
def run_b(tiny):
    """A second real run: HBAO only (its renders cached from the tiny run) against a coarser
    reference, so the same settings have other errors."""
    tmp, _spec, _table, _run_dir, _html = tiny
    spec = _experiment(tmp, name="coarse", methods=[HBAO], reference={"target_stderr": 0.05, "max_spp": 16})
    _table_b, run_dir_b = run(spec, progress=False)
    return run_dir_b


def test_comparison_puts_errors_and_times_side_by_side(tiny, run_b):
    """Expected: A's values are its results.parquet's, B's are B's, matched by method and parameters."""
    _tmp, _spec, _table, run_a, _html = tiny
    files = write_comparison(run_a, run_b)
    assert files.out == run_a / f"compare-coarse__{run_b.name}" and files.html.is_file()
    a, b = _stored(run_a), _stored(run_b)
    rows = _csv(files.tables_dir / f"compare_runs__{VIEW_OF['groove']}.csv")
    matched = [r for r in rows if r["status_a"] == "ok" and r["status_b"] == "ok"]
    assert len(matched) == 6  # the HBAO settings of the view (2 directions x (none + hash x 2 seeds))
    changed = 0
    for r in matched:
        ra = a[(a["scene"] == "groove") & (a["method"] == r["method"]) & (a["params"] == r["params"])].iloc[0]
        rb = b[(b["scene"] == "groove") & (b["method"] == r["method"]) & (b["params"] == r["params"])].iloc[0]
        assert float(r["rmse_a"]) == ra["rmse"] and float(r["rmse_b"]) == rb["rmse"]
        assert (
            float(r["time_ms_median_a"]) == ra["time_ms_median"]
            and float(r["time_ms_median_b"]) == rb["time_ms_median"]
        )
        assert float(r["rmse_change"]) == pytest.approx(rb["rmse"] - ra["rmse"], abs=1e-15)
        changed += ra["rmse"] != rb["rmse"]
    assert changed > 0  # the coarser reference moved the errors: A and B are not the same numbers
    only_a = {r["method"] for r in rows if r["status_b"] == "absent"}
    assert only_a == {"ssao", "pathtraced", "broken"}
    md = files.markdown.read_text()
    # the calibration kernels of both runs and their ratio over the settings both timed are stated
    # (whether they agree depends on the load); B timed nothing itself when all its rows were cache hits
    assert "A: calibration kernel median" in md
    b_timed = not b["cache_hit"].astype(bool).all()
    assert ("B: calibration kernel median" if b_timed else "B: no task timed in this run") in md
    assert "median over the 12 settings both runs timed" in md  # 6 HBAO settings x 2 views


def test_comparison_with_a_cached_copy_of_itself_is_the_same_machine(tiny, tmp_path):
    """A copy of the tiny run whose rows read as cache hits: every calibration ratio is exactly 1, so
    the runs are the same machine; B's times are marked as cached measurements."""
    _tmp, _spec, _table, run_a, _html = tiny
    copy = _with_manifest(run_a, tmp_path / "copy")
    table = pd.read_parquet(copy / "results.parquet")
    table["cache_hit"] = True
    table.to_parquet(copy / "results.parquet", index=False)
    files = write_comparison(run_a, copy, tmp_path / "cmp")
    md = files.markdown.read_text()
    assert "the same machine and renderers)" in md and "Not the same machine speed" not in md
    assert "B's calibration kernel took 1x [1, 1] A's time" in md
    rows = _csv(files.tables_dir / f"compare_runs__{VIEW_OF['groove']}.csv")
    ok = [r for r in rows if r["status_b"] == "ok"]
    assert ok and all(r["cache_hit_b"] == "True" and r["cache_hit_a"] == "False" for r in ok)
    assert "(cached)" in md


def test_comparison_flags_a_machine_that_ran_at_another_speed(tiny, tmp_path):
    """A copy of the tiny run whose rows' calibration_ms and manifest calibration are doubled (its
    machine ran the calibration kernel at half the speed): the comparison says so, by 2x, and no
    longer calls it the same machine."""
    _tmp, _spec, _table, run_a, _html = tiny
    manifest = json.loads((run_a / "manifest.json").read_text())
    cal = manifest["calibration"]
    slow = _with_manifest(
        run_a,
        tmp_path / "slow",
        calibration={**cal, **{k: 2 * cal[k] for k in ("median_ms", "min_ms", "max_ms")}},
    )
    table = pd.read_parquet(slow / "results.parquet")
    table["calibration_ms"] = 2 * table["calibration_ms"]
    table.to_parquet(slow / "results.parquet", index=False)
    files = write_comparison(run_a, slow, tmp_path / "cmp")
    md = files.markdown.read_text()
    assert "Not the same machine speed: B's calibration kernel took 2x [2, 2] A's time" in md
    assert "the same machine and renderers)" not in md
    assert "but the calibration kernel ran 2x as long in B" in md
    assert f"median {cal['median_ms']:.3g} ms" in md and f"median {2 * cal['median_ms']:.3g} ms" in md


def test_comparison_refuses_timings_from_other_devices_unless_asked(tiny, run_b, tmp_path, capsys):
    _tmp, _spec, _table, run_a, _html = tiny
    manifest = json.loads((run_b / "manifest.json").read_text())
    other = _with_manifest(
        run_b,
        tmp_path / "other_device",
        machine={**manifest["machine"], "cpu": "Some Other CPU"},
        renderer="NVIDIA H100/PCIe/SSE2",
    )
    assert main([str(run_a), str(other)]) == 1
    err = capsys.readouterr().err
    assert "timed on different devices" in err and "Some Other CPU" in err and "NVIDIA H100" in err
    assert "--allow-mixed-devices" in err and "Traceback" not in err
    out = tmp_path / "mixed"
    assert main([str(run_a), str(other), "--allow-mixed-devices", "--out", str(out)]) == 0
    md = (out / "report.md").read_text()
    assert "Timings from different devices" in md and "Some Other CPU" in md and "NVIDIA H100" in md


def test_allow_mixed_devices_needs_two_runs(tiny, capsys):
    _tmp, _spec, _table, run_a, _html = tiny
    assert main([str(run_a), "--allow-mixed-devices"]) == 1
    assert "needs two run folders" in capsys.readouterr().err


def test_report_out_writes_elsewhere_and_leaves_the_run_folder_alone(tiny, tmp_path):
    _tmp, _spec, _table, run_dir, _html = tiny
    before = (run_dir / "report.md").stat().st_mtime_ns
    files = write_report(run_dir, tmp_path / "elsewhere")
    assert files.markdown == tmp_path / "elsewhere" / "report.md" and files.html.is_file()
    assert (run_dir / "report.md").stat().st_mtime_ns == before


# ---------------------------------------------------------------- error decomposition


def test_the_decomposition_is_each_methods_best_setting_split_by_the_stored_references(tiny):
    """report/tables/decomposition.csv against the stored results, recomputed here: per view and
    screen-space method, the setting (parameters less the seed) of least mean RMSE over seeds, with
    that setting's mean rmse_hf (the estimator error); the view's repr_rmse is the RMS of
    |HF - mesh| over the pixels both stored references hit (images/<view>/heightfield.npz and
    reference.npz), the image the report's one decomposition figure shows per view."""
    from aobench.report.decomposition import representation_image
    from aobench.report.load import load_run

    _tmp, _spec, _table, run_dir, _html = tiny
    stored = _stored(run_dir)
    stored = stored[stored["status"].eq("ok") & stored["rmse_hf"].notna()].copy()
    stored["setting"] = [json.dumps({k: v for k, v in json.loads(p).items() if k != "seed"}) for p in stored["params"]]
    rows = _csv(run_dir / "report" / "tables" / "decomposition.csv")
    assert {r["method"] for r in rows} == {"hbao", "ssao"}  # the path tracer and the broken method have none
    assert len(rows) == len(VIEWS) * 2
    run = load_run(run_dir)
    titles = {v.title: v for v in run.views()}
    for r in rows:
        view = titles[r["view"]]
        mine = stored[(stored["view"] == view.id) & (stored["method"] == r["method"])]
        means = mine.groupby("setting")[["rmse", "rmse_hf", "repr_rmse"]].mean()
        best = means.loc[means["rmse"].idxmin()]
        for column in ("rmse", "rmse_hf", "repr_rmse"):
            assert float(r[column]) == pytest.approx(best[column], rel=1e-12), (r["view"], r["method"], column)
        image = representation_image(run, view)
        assert np.sqrt(np.nanmean(image**2)) == pytest.approx(float(r["repr_rmse"]), rel=1e-6)
        assert float(r["rmse_hf"]) > 0 and float(r["repr_rmse"]) > 0
    figures = sorted(p.name for p in (run_dir / "report" / "figures").glob("decomposition*"))
    assert figures == ["decomposition.svg"]  # one figure for the report, not one per view
    md = (run_dir / "report.md").read_text()
    assert "## Error decomposition" in md and "figures/decomposition.svg" in md


def test_a_zip_that_repeats_a_value_keeps_every_setting_apart_and_counts_seeds_not_rows():
    """directions [4, 8, 8, 16] zipped with steps [4, 4, 8, 8]: 8 x 4 and 8 x 8 are two settings and two
    points (they were merged into one point labelled "2 seeds" with a band, though there is one seed);
    a second seed of one setting is what "2 seeds" counts. Errors are made up: the test reads grouping."""
    import pandas as pd

    from aobench.report.analysis import sweeps

    zipped = [(4, 4), (8, 4), (8, 8), (16, 8)]
    rows = [{"directions": d, "steps": s, "seed": 0} for d, s in zipped] + [{"directions": 16, "steps": 8, "seed": 1}]
    errors = [0.4, 0.3, 0.2, 0.1, 0.12]
    table = pd.DataFrame({"method": "hbao", "params": [json.dumps(r) for r in rows], "rmse": errors})
    spec = {"methods": [{"name": "hbao", "zip": [["directions", "steps"]]}]}
    (sweep,) = sweeps(table, "rmse", spec)
    assert sweep.parameter == "directions" and sweep.partners == ("steps",)
    points = {(line.label, float(x)): (int(n), float(m)) for line in sweep.lines for x, n, m in zip(line.x, line.seeds, line.mean, strict=True)}
    assert points == {
        ("steps=4", 4.0): (1, 0.4),
        ("steps=4", 8.0): (1, 0.3),
        ("steps=8", 8.0): (1, 0.2),
        ("steps=8", 16.0): (2, pytest.approx(0.11)),
    }
    # a zip without repeats keeps one line along the zipped pair, as before
    (plain,) = sweeps(table.iloc[[0, 2, 3]], "rmse", spec)
    assert [line.label for line in plain.lines] == ["hbao"] and list(plain.lines[0].seeds) == [1, 1, 1]
