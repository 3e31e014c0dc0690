"""The error split (docs/metrics.md, "The error split"): each GL row's error against the mesh reference
split into its sampling error (against the setting's converged limit, the same method at converged
sample counts, rendered in GLSL) and its model error (the limit against the mesh reference), with the
cross term, so that mse = rmse_sampling^2 + rmse_model^2 + mse_cross holds on every row."""

from __future__ import annotations

import math

import numpy as np
import pytest

from aobench.experiment import run
from aobench.experiment.execute import limit as limit_module
from aobench.methods import discover
from aobench.metrics import SPLIT_COLUMNS, compute_metrics, split_metrics
from tests.conftest import SCENES

# Every built-in GL method with sample parameters, swept over sample counts from few to many (each
# sweep ends below the method's range maximum, so its limit lies beyond it), at the defaults otherwise.
SWEEPS = {
    "hbao": {"params": {"directions": [2, 8, 32], "steps": [2, 8, 32]}, "zip": [["directions", "steps"]]},
    "hbao_plus": {"params": {"directions": [2, 8, 32], "steps": [2, 8, 32]}, "zip": [["directions", "steps"]]},
    "gtao": {"params": {"slices": [1, 4, 16], "steps": [2, 8, 32]}, "zip": [["slices", "steps"]]},
    "vbao": {"params": {"slices": [1, 4, 16], "steps": [2, 8, 32]}, "zip": [["slices", "steps"]]},
    "ssao": {"params": {"samples": [4, 32, 128]}},
    "sao": {"params": {"samples": [4, 32, 128]}},
    "alchemy": {"params": {"samples": [4, 32, 128]}},
}
COUNT = {"hbao": "directions", "hbao+bilateral": "directions", "hbao_plus": "directions", "gtao": "slices"}
COUNT["vbao"] = "slices"

# Floating slabs 0.5 R to 0.9 R above a floor and 0.5 R above each other (R = 1): the depth buffer holds
# their tops and the floor beyond their edges, depth gaps of about R that a height field fills solid,
# while the mesh leaves the gap under each slab open.
GAP_SCENE = """
name: gaps
description: slabs floating 0.5 R to 0.9 R above a floor and above each other
objects:
  - {name: floor, shape: plane, size: [20, 20]}
  - {name: low, shape: box, size: [2.0, 0.05, 2.0], transform: {translate: [-0.9, 0.525, 0.0]}}
  - {name: high, shape: box, size: [1.2, 0.05, 1.2], transform: {translate: [-0.6, 1.075, -0.3]}}
  - {name: side, shape: box, size: [1.4, 0.05, 1.4], transform: {translate: [1.3, 0.925, -0.8]}}
cameras:
  - {name: main, eye: [0.5, 2.4, 5.5], target: [0.0, 0.5, -0.5], fov_y: 45, resolution: [48, 36], near: 0.1, far: 50}
"""


def _experiment(tmp_path, scene_entry: dict, methods: list[dict], name: str) -> dict:
    return {
        "name": name,
        "scenes": [scene_entry],
        "ao": {"radius": 1.0, "falloff": "linear", "weighting": "uniform"},
        "reference": {"target_stderr": 0.01, "max_spp": 1024},
        "methods": methods,
        "timing": {"warmup": 0, "repeats": 1, "max_repeats": 1},
        "output": str(tmp_path / "out"),
    }


def _sweeps() -> list[dict]:
    """SWEEPS, and HBAO's through the bilateral post pass: a pipeline's limit is its post pass applied to
    the method's own limit, so its sampling error too falls with the method's samples."""
    pipeline = {"name": "hbao", **SWEEPS["hbao"], "post": [{"name": "bilateral"}]}
    return [*({"name": name, **sweep} for name, sweep in SWEEPS.items()), pipeline]


def _check_identity(table) -> None:
    """mse = rmse_sampling^2 + rmse_model^2 + mse_cross on every row with a split (closed form: the
    expansion of mean(((e - l) + (l - r))^2); float64 sums over a few thousand pixels agree to ~1e-16)."""
    split = table[np.isfinite(table["rmse_sampling"].astype(float))]
    assert len(split) == len(table), "every row of a GL method with sample parameters has a split"
    recombined = split["rmse_sampling"] ** 2 + split["rmse_model"] ** 2 + split["mse_cross"]
    np.testing.assert_allclose(recombined.to_numpy(float), split["mse"].to_numpy(float), rtol=1e-10, atol=1e-15)


def _check_falls_and_stable(table) -> None:
    """Per method, over its sweep: rmse_sampling falls monotonically, by at least 2.5x from the fewest to
    the most samples (the jittered estimators' noise falls about as 1/sqrt(samples), here 16x to 64x
    more samples, their discretisation bias faster), and every limit converged; rmse_model is
    the same for every setting of the sweep, to 1e-12: the settings differ only in sample parameters, so
    they share one limit (one store entry), and over the same pixels its error against the one mesh
    reference is one number."""
    for method, rows in table.groupby("method"):
        count = COUNT.get(method, "samples")
        rows = rows.sort_values(f"param_{count}")
        sampling = rows["rmse_sampling"].to_numpy(float)
        assert np.all(np.diff(sampling) < 0), (method, sampling)
        assert sampling[-1] < sampling[0] / 2.5, (method, sampling)
        assert (rows["limit_converged"] == 1).all(), method
        model = rows["rmse_model"].to_numpy(float)
        np.testing.assert_allclose(model, model[0], rtol=0, atol=1e-12, err_msg=method)
        assert (rows["limit_scale"] >= 2).all(), method  # the ladder went beyond the declared defaults


def test_the_split_adds_up_falls_with_samples_and_its_model_part_is_stable_on_a_shipped_scene(tmp_path):
    spec = _experiment(
        tmp_path,
        {"path": str(SCENES / "sphere_on_plane.yaml"), "cameras": ["main"], "resolution": [48, 36]},
        _sweeps(),
        "split_sphere",
    )
    table, _ = run(spec, progress=False)
    assert (table["status"] == "ok").all()
    assert set(table["method"]) == {*SWEEPS, "hbao+bilateral"}
    _check_identity(table)
    _check_falls_and_stable(table)


def test_the_split_behaves_the_same_with_depth_gaps_of_about_r(tmp_path):
    scene = tmp_path / "gaps.yaml"
    scene.write_text(GAP_SCENE)
    spec = _experiment(tmp_path, {"path": str(scene)}, _sweeps(), "split_gaps")
    table, _ = run(spec, progress=False)
    assert (table["status"] == "ok").all()
    _check_identity(table)
    _check_falls_and_stable(table)
    # the height-field bound is not a part of the split: the height field fills each gap solid, so the
    # converged HBAO, whose falloff is at the sample's 3-D distance, is nearer the mesh than that bound is
    # (docs/measurements.md, "The error split": 0.019 against about 0.18 on this scene)
    hbao = table[table["method"] == "hbao"]
    assert (hbao["rmse_model"] < hbao["repr_rmse"]).all() and (hbao["rmse"] < hbao["rmse_hf"]).all()


def test_settings_that_differ_only_in_sample_parameters_share_one_limit_and_a_seed_is_one(tmp_path):
    """Planned, not rendered: the limit's key leaves the sample parameters out (the seed and the jitter
    pattern included), keeps every other parameter and the post passes; a pipeline's limit is planned
    beside the method's own, which it is computed from."""
    from aobench.experiment.plan import make_plan

    methods = [
        {"name": "hbao", "params": {"directions": [4, 16], "steps": [4, 16], "seed": [0, 3]}},
        {"name": "hbao", "params": {"jitter": "none"}},
        {"name": "hbao", "params": {"max_radius_px": 32.0}},
        {"name": "hbao", "params": {"directions": 8}, "post": [{"name": "bilateral"}]},
        {"name": "pathtraced", "params": {"spp": 1}},
    ]
    spec = _experiment(tmp_path, {"path": str(SCENES / "groove.yaml"), "resolution": [16, 12]}, methods, "keys")
    plan = make_plan(spec, renderer="test renderer")
    limits: dict = {}
    for job in plan.runs:
        key = (job.method, job.params.get("max_radius_px"))
        limits.setdefault(key, set()).add(job.limit["key"] if job.limit else None)
    assert len(limits[("hbao", 128.0)]) == 1  # 9 settings: directions x steps x seed, and jitter none
    (own,) = limits[("hbao", 128.0)]
    (clamped,) = limits[("hbao", 32.0)]  # another radius clamp: another limit
    pipeline = next(job.limit for job in plan.runs if job.method == "hbao+bilateral")
    assert pipeline["method_key"] == own and len({own, clamped, pipeline["key"]}) == 3
    assert limits[("pathtraced", None)] == {None}  # none for Mitsuba
    assert len(plan.limits) == 3 and plan.counts()["converged limits"] == (3, 0)
    # a thickness sweep: the mesh references and the limits are the same entries, only the height field's differ
    thick = make_plan(
        {**spec, "reference": {**spec["reference"], "heightfield": {"thickness": 0.5}}}, renderer="test renderer"
    )
    assert [r.key for r in thick.references] == [r.key for r in plan.references]
    assert set(thick.limits) == set(plan.limits) and set(thick.heightfields) == set(plan.heightfields)
    assert [h["key"] for h in thick.heightfields.values()] != [h["key"] for h in plan.heightfields.values()]
    # a tuning study's trial (its methods given) plans none: its objective is one column
    trial = make_plan(spec, renderer="test renderer", methods=[{"name": "hbao", "params": {"directions": 4}}])
    assert trial.runs and all(job.limit is None for job in trial.runs) and not trial.limits


def test_limit_parameters_keep_the_methods_constraints():
    """at_sample_scale: counts scale from the declared defaults and clamp at their range maximum; the seed
    is the default's; SAO's turns stay co-prime to samples (the paper's rule)."""
    registry = discover([])
    hbao = registry.get("hbao")
    a = hbao.at_sample_scale(hbao.resolve({"directions": 4, "steps": 32, "seed": 9}), 4)
    b = hbao.at_sample_scale(hbao.resolve({"directions": 16, "steps": 2, "seed": 1}), 4)
    assert a == b and (a["directions"], a["steps"], a["seed"]) == (32, 32, 0)
    assert hbao.at_sample_scale(hbao.resolve({}), 1024)["directions"] == 64  # Param range maximum
    assert hbao.at_sample_scale(hbao.resolve({"jitter": "none"}), 1)["jitter"] == "hash"  # the declared default
    sao = registry.get("sao")
    for scale in (1, 2, 4, 8, 16, 32):
        p = sao.at_sample_scale(sao.resolve({"turns": 2}), scale)
        assert math.gcd(p["samples"], p["turns"]) == 1 and p["samples"] <= 256 and p["turns"] <= 256
    assert sao.at_sample_scale(sao.resolve({}), 1)["turns"] == 7  # the paper's 7 turns for 11 samples
    for name in ("hbao", "hbao_plus", "gtao", "vbao", "ssao", "sao", "alchemy"):
        cls = registry.get(name)
        assert cls.sample_counts(), name
        assert "seed" in cls.sample_params, name


def test_the_split_is_an_identity_over_the_pixels_of_mse():
    """Random images with non-finite estimates on some hit pixels (counted, not scored, by compute_metrics):
    the split is over exactly the scored pixels, so it recombines into compute_metrics' mse."""
    rng = np.random.default_rng(7)
    shape = (24, 32)
    mask = rng.uniform(size=shape) > 0.2
    reference = np.where(mask, rng.uniform(0.2, 1.0, shape), np.nan)
    stderr = np.where(mask, 0.01, np.nan)
    limit = np.clip(reference + rng.normal(0, 0.05, shape), 0, 1)
    estimate = limit + rng.normal(0, 0.03, shape)
    estimate[3, :10] = np.nan
    mse = compute_metrics(estimate, reference, stderr, mask)["mse"]
    s = split_metrics(estimate, limit, reference, mask, {"converged": True, "change": 0.001, "scale": 4, "seeds": 2})
    assert s["rmse_sampling"] ** 2 + s["rmse_model"] ** 2 + s["mse_cross"] == pytest.approx(mse, rel=1e-12)
    assert (s["limit_converged"], s["limit_scale"], s["limit_seeds"]) == (1, 4, 2)
    # a limit that is not finite where the estimate is scored: the parts would not add up, so NaN
    bad = limit.copy()
    y, x = np.argwhere(mask & np.isfinite(estimate))[0]
    bad[y, x] = np.nan
    assert all(math.isnan(split_metrics(estimate, bad, reference, mask, {})[c]) for c in SPLIT_COLUMNS[:3])


class _Fake:
    """A method whose image at scale s and seed k is the truth plus noise / sqrt(s) (a Monte Carlo
    estimator with s times the samples), with one count of range [1, 8] (default 1)."""

    sample_params = ("n", "seed")

    @staticmethod
    def sample_seeds(params):
        return ("seed",)

    @staticmethod
    def at_sample_scale(params, scale, seed=0):
        return {"n": min(scale, 8), "seed": seed}


def test_the_ladder_stops_below_the_noise_floor_or_at_the_range_maximum():
    truth = np.linspace(0, 1, 400).reshape(20, 20)
    mask = np.ones_like(truth, bool)

    def render(params):
        noise = np.random.default_rng(1000 * params["n"] + params["seed"]).normal(0, 0.1, truth.shape)
        return (truth + noise / math.sqrt(params["n"])).astype(np.float32)

    # the change of a doubling from n to 2n is about 0.1 * sqrt(1/n + 1/(2n)): 0.087 from 2 to 4, then
    # 0.061 from 4 to 8, the first under 0.07
    lim = limit_module.converged_limit(_Fake, {}, render, mask, 0.07)
    assert lim.converged and lim.params["n"] == 8 and lim.seeds == 1 and lim.change < 0.07
    # a floor no ladder reaches: the counts at their maximum, then MAX_SEEDS seeds averaged, not converged
    lim = limit_module.converged_limit(_Fake, {}, render, mask, 1e-6)
    assert not lim.converged and lim.params["n"] == 8 and lim.seeds == limit_module.MAX_SEEDS
    # an empty view (no pixel, noise floor NaN): one rung, not converged, no ladder climbed in vain
    lim_empty = limit_module.converged_limit(_Fake, {}, render, np.zeros_like(mask), math.nan)
    assert not lim_empty.converged and len(lim_empty.rungs) == 1
    # the average over seeds is the estimator with more samples: its error falls as 1/sqrt(seeds)
    err = float(np.sqrt(np.mean((lim.accessibility - truth) ** 2)))
    assert err == pytest.approx(0.1 / math.sqrt(8 * limit_module.MAX_SEEDS), rel=0.2)
