"""Scoring against the right reference (docs/metrics.md): a method that estimates another AO definition is
also scored against that definition's reference; an obscurance method also after the best power
remap A' = A^p."""

from __future__ import annotations

import numpy as np
import pytest

from aobench.experiment import run
from aobench.metrics import calibrated_metrics
from tests.conftest import SCENES


def test_the_calibration_recovers_a_known_power():
    """Closed form: an estimate A = r^(1/2.5) is calibrated exactly by p = 2.5 (RMSE 0)."""
    rng = np.random.default_rng(1)
    r = rng.uniform(0.05, 1.0, (30, 40))
    mask = np.ones_like(r, bool)
    mask[0, :5] = False
    out = calibrated_metrics(r ** (1 / 2.5), r, mask)
    assert out["calibration_power"] == pytest.approx(2.5, rel=1e-5)
    assert out["rmse_calibrated"] < 1e-6


def _spec(tmp_path, weighting: str) -> dict:
    return {
        "name": f"score_{weighting}",
        "scenes": [{"path": str(SCENES / "groove.yaml"), "resolution": [32, 24]}],
        "ao": {"radius": 1.0, "falloff": "none", "weighting": weighting},
        "reference": {"target_stderr": 0.02, "max_spp": 64},
        "methods": [
            {"name": "hbao", "params": {"directions": 4, "steps": 4}},
            {"name": "ssao", "params": {"samples": 8}},
        ],
        "timing": {"warmup": 0, "repeats": 1},
        "output": str(tmp_path / "out"),
    }


def test_native_and_calibrated_scores(tmp_path):
    """HBAO estimates the uniform weighting: in a cosine experiment its rmse_native is its RMSE
    against the uniform reference, which is exactly the rmse of the same image in a uniform
    experiment (independent scoring of the same arrays: the same reference entry, the same image).
    SSAO is an obscurance: only it gets a calibrated error, never above its raw RMSE (p = 1 is one
    of the searched powers)."""
    cosine, run_dir = run(_spec(tmp_path, "cosine"), progress=False)
    uniform, _ = run(_spec(tmp_path, "uniform"), progress=False)
    hbao_c = cosine[cosine["method"] == "hbao"].iloc[0]
    hbao_u = uniform[uniform["method"] == "hbao"].iloc[0]
    assert hbao_c["task_key"] != hbao_u["task_key"]
    assert hbao_c["rmse_native"] == pytest.approx(hbao_u["rmse"], rel=1e-12)
    assert hbao_c["bias_native"] == pytest.approx(hbao_u["bias"], rel=1e-12, abs=1e-15)
    assert np.isnan(hbao_u["rmse_native"])  # its own definition is the experiment's
    assert np.isnan(hbao_c["rmse_calibrated"])
    for table in (cosine, uniform):
        ssao = table[table["method"] == "ssao"].iloc[0]
        assert np.isnan(ssao["rmse_native"])
        assert 0 < ssao["rmse_calibrated"] <= ssao["rmse"] and 2**-6 <= ssao["calibration_power"] <= 2**6
    assert (run_dir / "images" / "groove__main__32x24" / "reference-r1-none-uniform.npz").is_file()
    assert (run_dir / "images" / "groove__main__32x24" / "reference.npz").is_file()


def test_the_error_decomposition_is_that_of_the_stored_images(tmp_path):
    """Every GL row is also scored against the view's height-field reference (docs/metrics.md, "Error
    decomposition"); recomputed here from the run folder's own images (the method's, the path-traced
    reference, images/<view>/heightfield.npz), the numbers agree; the path tracer gets none."""
    from aobench.metrics import HEIGHTFIELD_COLUMNS, heightfield_metrics

    spec = _spec(tmp_path, "uniform")
    spec["methods"].append({"name": "pathtraced", "params": {"spp": 4}})
    table, run_dir = run(spec, progress=False)
    folder = run_dir / "images" / "groove__main__32x24"
    ref, hf = np.load(folder / "reference.npz"), np.load(folder / "heightfield.npz")
    for _, row in table.iterrows():
        if row["method"] == "pathtraced":
            assert all(np.isnan(row[c]) for c in HEIGHTFIELD_COLUMNS if c != "repr_pixels")
            continue
        estimate = np.load(run_dir / row["image"])["accessibility"]
        mask = np.isfinite(estimate) & ref["mask"] & hf["mask"]
        want = heightfield_metrics(estimate, hf["accessibility"], ref["accessibility"], mask)
        for column, value in want.items():
            assert row[column] == pytest.approx(value, rel=1e-12), column
        assert row["repr_pixels"] > 0 and row["rmse_repr_in"] > row["rmse_repr_out"]


def test_a_sweep_of_definitions_scores_each_against_its_own_reference(tmp_path):
    """ao: {radius: [0.5, 1], weighting: [uniform, cosine]} is four definitions: one reference per
    view and definition, each row scored against its own (recomputed here from the run folder's
    files as the report finds them), and a report section per view and definition."""
    from aobench.metrics import compute_metrics
    from aobench.report import load_run, report_run

    spec = _spec(tmp_path, "uniform")
    spec["ao"] = {"radius": [0.5, 1.0], "falloff": "none", "weighting": ["uniform", "cosine"]}
    spec["methods"] = [{"name": "hbao", "params": {"directions": 4, "steps": 4}}]
    table, run_dir = run(spec, progress=False)
    assert len(table) == 4 and (table["status"] == "ok").all()
    assert set(zip(table["ao_radius"], table["ao_weighting"], strict=True)) == {
        (0.5, "uniform"),
        (0.5, "cosine"),
        (1.0, "uniform"),
        (1.0, "cosine"),
    }
    folder = load_run(run_dir)
    views = folder.views()
    assert len(views) == 4 and len({v.key for v in views}) == 4
    for view in views:
        rows = folder.view_rows(view)
        assert len(rows) == 1
        row = rows.iloc[0]
        ref = np.load(folder.reference_file(view))
        estimate = np.load(run_dir / row["image"])["accessibility"]
        mask = np.isfinite(estimate) & ref["mask"]
        want = compute_metrics(estimate, ref["accessibility"], ref["stderr"], mask)
        assert row["rmse"] == pytest.approx(want["rmse"], rel=1e-12)
    assert len({float(r) for r in table["rmse"]}) == 4  # four references, four different errors
    md = report_run(run_dir).with_suffix(".md").read_text()
    assert md.count("## groove / main (32x24), R = ") == 4
