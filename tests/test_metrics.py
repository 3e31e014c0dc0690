"""Tests of aobench.metrics (docs/metrics.md). Each expected value names where it comes from: a closed
form, a hand computation, or an invariance that must hold exactly."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from aobench import metrics
from aobench.metrics import METRIC_COLUMNS, compute_metrics, region_masks


def _disk_scene(height: int = 48, width: int = 64, seed: int = 0):
    """A smooth reference on a disk of hit pixels, NaN background; stderr 0.01; a depth ramp."""
    rng = np.random.default_rng(seed)
    yy, xx = np.mgrid[0:height, 0:width]
    mask = (yy - height / 2) ** 2 + (xx - width / 2) ** 2 < (0.45 * min(height, width)) ** 2
    reference = (0.5 + 0.3 * np.sin(xx / 5.0) * np.cos(yy / 7.0)).astype(np.float32)
    reference[~mask] = np.nan
    stderr = np.where(mask, 0.01, np.nan).astype(np.float32)
    view_depth = np.where(mask, 2.0 + 0.05 * yy + 0.3 * (xx > width / 2), np.nan).astype(np.float32)
    noise = rng.normal(0.0, 0.05, size=(height, width)).astype(np.float32)
    estimate = np.where(mask, reference + noise, np.nan).astype(np.float32)
    return estimate, reference, stderr, mask, view_depth


def _same(a: dict, b: dict) -> bool:
    """Equal dicts, NaN equal to NaN (an empty region's metrics are NaN in both)."""
    return a.keys() == b.keys() and all(a[k] == b[k] or (math.isnan(a[k]) and math.isnan(b[k])) for k in a)


def test_columns_are_the_keys_in_order_with_stable_types():
    estimate, reference, stderr, mask, depth = _disk_scene()
    result = compute_metrics(estimate, reference, stderr, mask, depth)
    assert tuple(result) == METRIC_COLUMNS
    assert len(set(METRIC_COLUMNS)) == len(METRIC_COLUMNS)
    for key, value in result.items():
        assert type(value) is (int if key in metrics.INTEGER_COLUMNS else float), key
        assert key == key.lower() and " " not in key


def test_identical_images_score_perfectly():
    _, reference, stderr, mask, depth = _disk_scene()
    result = compute_metrics(reference.copy(), reference, stderr, mask, depth)
    # Closed forms: e = r gives zero error everywhere, PSNR = 10 log10(1/0) = inf, and SSIM(x, x) = 1
    # (Wang et al. 2004: both luminance-contrast and structure terms are 1 for equal windows).
    assert result["rmse"] == result["mae"] == result["bias"] == result["mse"] == result["relmse"] == 0.0
    assert result["psnr"] == math.inf
    assert result["ssim"] == pytest.approx(1.0, abs=1e-12)
    for region in metrics.REGIONS:
        assert result[f"{region}_rmse"] == 0.0, region
    assert result["nan_count"] == result["out_of_range_count"] == 0
    assert result["pixels"] == int(mask.sum())


@pytest.mark.parametrize("offset", [0.125, -0.125, 0.25, -0.03125])
def test_constant_offset(offset):
    # Reference values are multiples of 1/64 in [0.25, 0.75] and the offsets powers of two, so
    # reference + offset is exact in float32 and the closed forms hold to rounding of the means.
    rng = np.random.default_rng(1)
    reference = (rng.integers(16, 49, size=(20, 24)) / 64.0).astype(np.float32)
    mask = np.ones(reference.shape, bool)
    mask[:3, :5] = False
    reference[~mask] = np.nan
    stderr = np.where(mask, 0.0, np.nan).astype(np.float32)
    estimate = (reference + np.float32(offset)).astype(np.float32)
    result = compute_metrics(estimate, reference, stderr, mask)
    # Closed form: every error is c, so rmse = mae = |c|, bias = c, mse = c^2, psnr = -20 log10 |c|.
    assert result["rmse"] == pytest.approx(abs(offset), rel=1e-12)
    assert result["mae"] == pytest.approx(abs(offset), rel=1e-12)
    assert result["bias"] == pytest.approx(offset, rel=1e-12)
    assert result["mse"] == pytest.approx(offset**2, rel=1e-12)
    assert result["psnr"] == pytest.approx(-20.0 * math.log10(abs(offset)), rel=1e-12)
    assert result["border_bias"] == pytest.approx(offset, rel=1e-12)
    # Without view_depth the depth regions are NaN with 0 pixels (the module's documented behaviour).
    for region in ("edges", "far"):
        assert result[f"{region}_pixels"] == 0
        assert math.isnan(result[f"{region}_rmse"]) and math.isnan(result[f"{region}_bias"])


def test_relmse_hand_computed():
    reference = np.array([[0.5, 0.0], [1.0, 0.1]], np.float32)
    estimate = np.array([[0.6, 0.1], [0.8, 0.1]], np.float32)
    mask = np.ones((2, 2), bool)
    stderr = np.zeros((2, 2), np.float32)
    result = compute_metrics(estimate, reference, stderr, mask)
    # By hand, relmse = mean((e - r)^2 / (r^2 + 1e-2)) over the four pixels:
    #   0.1^2 / (0.25 + 0.01) + 0.1^2 / (0 + 0.01) + 0.2^2 / (1 + 0.01) + 0 / (0.01 + 0.01), over 4
    expected = (0.01 / 0.26 + 0.01 / 0.01 + 0.04 / 1.01 + 0.0) / 4.0
    assert metrics.RELMSE_EPSILON == 1e-2
    # float32 inputs: 0.6 - 0.5 is 0.1 to about 1e-8, hence the tolerance.
    assert result["relmse"] == pytest.approx(expected, rel=1e-5)
    # By hand, mse = (0.01 + 0.01 + 0.04 + 0) / 4 = 0.015, mae = (0.1 + 0.1 + 0.2) / 4 = 0.1,
    # bias = (0.1 + 0.1 - 0.2 + 0) / 4 = 0.
    assert result["mse"] == pytest.approx(0.015, rel=1e-5)
    assert result["mae"] == pytest.approx(0.1, rel=1e-5)
    assert result["bias"] == pytest.approx(0.0, abs=1e-7)


def test_mse_debiased_and_noise_floor_hand_computed():
    reference = np.array([[0.5, 0.5, 0.5]], np.float32)
    estimate = np.array([[0.5, 0.5, 0.5625]], np.float32)  # exact in float32
    stderr = np.array([[0.0625, 0.0, 0.125]], np.float32)
    mask = np.ones((1, 3), bool)
    result = compute_metrics(estimate, reference, stderr, mask)
    # By hand: mse = 0.0625^2 / 3; mean stderr^2 = (0.0625^2 + 0.125^2) / 3, larger than the mse, so
    # the debiased MSE is negative: the error is below what this reference resolves (not clipped).
    mse = 0.0625**2 / 3
    mean_var = (0.0625**2 + 0.125**2) / 3
    assert result["mse"] == pytest.approx(mse, rel=1e-12)
    assert result["mse_debiased"] == pytest.approx(mse - mean_var, rel=1e-12)
    assert result["mse_debiased"] < 0
    assert result["noise_floor"] == pytest.approx(math.sqrt(mean_var), rel=1e-12)


def test_mse_debiased_removes_the_reference_variance():
    # Synthetic: reference = truth + N(0, sigma^2), stderr = sigma, estimate = truth. The measured MSE is
    # the mean of n^2 over N pixels: expectation sigma^2, standard deviation sqrt(Var(n^2) / N) =
    # sigma^2 sqrt(2 / N) (Var(n^2) = 2 sigma^4 for a normal n). The debiased MSE must sit within a few of
    # those standard deviations of 0, the raw MSE within as many of sigma^2.
    rng = np.random.default_rng(7)
    sigma = 0.02
    shape = (128, 128)
    truth = rng.uniform(0.2, 0.8, size=shape)
    reference = (truth + rng.normal(0.0, sigma, size=shape)).astype(np.float32)
    estimate = truth.astype(np.float32)
    stderr = np.full(shape, sigma, np.float32)
    mask = np.ones(shape, bool)
    result = compute_metrics(estimate, reference, stderr, mask)
    n = mask.sum()
    sampling_sd = sigma**2 * math.sqrt(2.0 / n)
    # float32 storage of reference and stderr adds errors of order 1e-8 * sigma, far below sampling_sd.
    assert abs(result["mse_debiased"]) < 5 * sampling_sd
    assert abs(result["mse"] - sigma**2) < 5 * sampling_sd
    assert result["noise_floor"] == pytest.approx(sigma, rel=1e-6)


def test_non_finite_and_out_of_range_are_counted_and_finite_pixels_still_scored():
    reference = np.full((4, 5), 0.5, np.float32)
    mask = np.ones((4, 5), bool)
    mask[3, 4] = False  # background
    reference[3, 4] = np.nan
    stderr = np.where(mask, 0.0, np.nan).astype(np.float32)
    estimate = np.full((4, 5), 0.625, np.float32)
    estimate[0, 0], estimate[0, 1], estimate[0, 2] = np.nan, np.inf, -np.inf
    estimate[1, 0], estimate[1, 1] = -0.375, 1.625  # out of [0, 1], errors -0.875 and +1.125
    estimate[3, 4] = np.inf  # on background: not counted
    result = compute_metrics(estimate, reference, stderr, mask)
    assert result["pixels"] == 19
    assert result["nan_count"] == 3
    assert result["out_of_range_count"] == 2
    # By hand over the 16 finite mask pixels: 14 errors of 0.125, one -0.875 and one +1.125.
    errors = np.array([0.125] * 14 + [-0.875, 1.125])
    assert result["bias"] == pytest.approx(errors.mean(), rel=1e-12)
    assert result["mae"] == pytest.approx(np.abs(errors).mean(), rel=1e-12)
    assert result["rmse"] == pytest.approx(math.sqrt((errors**2).mean()), rel=1e-12)
    assert math.isfinite(result["ssim"])
    if metrics.flip_available():
        assert math.isfinite(result["flip"])


@pytest.mark.parametrize("with_depth", [True, False])
def test_background_never_affects_any_metric(with_depth):
    estimate, reference, stderr, mask, depth = _disk_scene(seed=3)
    before = compute_metrics(estimate, reference, stderr, mask, depth if with_depth else None)
    rng = np.random.default_rng(11)
    background = ~mask
    changed = []
    for array, junk in ((estimate, np.inf), (reference, 0.0), (stderr, 1e6), (depth, 1e-3)):
        array = array.copy()
        array[background] = rng.uniform(-5, 5, size=background.sum())
        array[background & (rng.random(array.shape) < 0.3)] = junk
        changed.append(array)
    after = compute_metrics(*changed[:3], mask, changed[3] if with_depth else None)
    # Invariance: the metrics read hit pixels only, so they must be bit-identical.
    assert _same(before, after)


def _step_depth_scene():
    """64 x 80 view depth: depth 2.0 in columns 0-39 and 2.5 in columns 40-79 (a 25% step), the top 10
    rows at depth 10 (the far region), and a 4 x 4 background hole at rows 30-33, columns 10-13."""
    height, width = 64, 80
    depth = np.full((height, width), 2.0, np.float32)
    depth[:, 40:] = 2.5
    depth[:10, :] = 10.0
    mask = np.ones((height, width), bool)
    mask[30:34, 10:14] = False
    depth[~mask] = np.nan
    return depth, mask


def test_region_pixel_counts_on_a_step_edge_a_far_block_and_the_border():
    depth, mask = _step_depth_scene()
    regions = region_masks(mask, depth)
    # Edges, counted by hand: rows 9 and 10 (the far block's lower edge, 10 vs 2 or 2.5) over all 80
    # columns = 160; columns 39 and 40 (2.0 vs 2.5, a jump of 25% of 2.0) in rows 11-63 = 2 * 53 = 106;
    # the 6 x 6 ring around the 4 x 4 hole = 36 - 16 = 20. The ring (rows 29-34, columns 9-14) touches
    # neither of the others. Total 286.
    assert metrics.EDGE_RELATIVE_DEPTH_JUMP == 0.10
    assert int(regions["edges"].sum()) == 160 + 106 + 20
    assert regions["edges"][9, 0] and regions["edges"][10, 79] and regions["edges"][40, 39]
    assert not regions["edges"][40, 38] and not regions["edges"][11, 0]
    # Far: 5104 hit pixels, 2144 at depth 2.0, 2160 at 2.5, 800 at 10. The 80th percentile sits at
    # rank 0.8 * 5103 = 4082.4, inside the 2.5 group (ranks 2144-4303), so it is 2.5 and far = depth > 2.5.
    assert mask.sum() == 5104
    assert int(regions["far"].sum()) == 800
    assert regions["far"][:10].all()
    # Border: 8 pixels on every side of a 64 x 80 image: 64 * 80 - 48 * 64 = 2048 (the hole is inside).
    assert metrics.border_width_px(mask.shape) == 8
    assert int(regions["border"].sum()) == 64 * 80 - 48 * 64
    for region in regions.values():
        assert not (region & ~mask).any()


def test_region_metrics_on_the_step_scene():
    depth, mask = _step_depth_scene()
    reference = np.where(mask, 0.5, np.nan).astype(np.float32)
    stderr = np.where(mask, 0.0, np.nan).astype(np.float32)
    edges = region_masks(mask, depth)["edges"]
    # An error of +0.125 on edge pixels only.
    estimate = np.where(edges, 0.625, reference).astype(np.float32)
    result = compute_metrics(estimate, reference, stderr, mask, depth)
    assert result["edges_pixels"] == 286
    assert result["far_pixels"] == 800
    assert result["border_pixels"] == 2048
    assert result["edges_bias"] == pytest.approx(0.125, rel=1e-12)
    assert result["edges_rmse"] == pytest.approx(0.125, rel=1e-12)
    # By hand: of the 800 far pixels, the 80 of row 9 are edges: far_bias = 0.125 * 80 / 800.
    assert result["far_bias"] == pytest.approx(0.125 * 80 / 800, rel=1e-12)
    # Border edge pixels by hand: rows 9-10 in columns 0-7 and 72-79 (2 * 16 = 32), and columns 39-40 in
    # rows 56-63 (2 * 8 = 16): 48 of the 2048 border pixels.
    assert result["border_bias"] == pytest.approx(0.125 * 48 / 2048, rel=1e-12)
    # Overall: 286 of 5104 pixels in error.
    assert result["bias"] == pytest.approx(0.125 * 286 / 5104, rel=1e-12)


@pytest.mark.parametrize(("shape", "width"), [((64, 80), 8), ((200, 40), 5), ((32, 32), 4), ((7, 9), 1), ((1, 1), 1)])
def test_border_width_shrinks_for_tiny_images(shape, width):
    # The documented rule: min(8, floor(shorter side / 8)), at least 1.
    assert metrics.border_width_px(shape) == width
    border = region_masks(np.ones(shape, bool), None)["border"]
    inner = max(shape[0] - 2 * width, 0) * max(shape[1] - 2 * width, 0)
    assert int(border.sum()) == shape[0] * shape[1] - inner


def test_empty_mask_gives_nan_metrics_and_zero_counts():
    estimate, reference, stderr, mask, depth = _disk_scene()
    empty = np.zeros_like(mask)
    result = compute_metrics(estimate, np.full_like(reference, np.nan), stderr, empty, depth)
    for key, value in result.items():
        if key in metrics.INTEGER_COLUMNS:
            assert value == 0, key
        else:
            assert math.isnan(value), key


def test_all_non_finite_estimate_gives_nan_metrics_and_counts_every_pixel():
    _, reference, stderr, mask, depth = _disk_scene()
    estimate = np.full(mask.shape, np.nan, np.float32)
    result = compute_metrics(estimate, reference, stderr, mask, depth)
    assert result["nan_count"] == result["pixels"] == int(mask.sum())
    assert result["edges_pixels"] > 0  # the region exists; its metrics have nothing finite to score
    for key in ("rmse", "mae", "bias", "mse", "mse_debiased", "relmse", "psnr", "ssim", "flip", "edges_rmse"):
        assert math.isnan(result[key]), key
    assert result["noise_floor"] == pytest.approx(0.01, rel=1e-6)  # the reference's, whatever the method


@pytest.mark.parametrize("shape", [(1, 1), (2, 2), (3, 5)])
def test_tiny_images_do_not_raise(shape):
    reference = np.full(shape, 0.5, np.float32)
    estimate = np.full(shape, 0.75, np.float32)
    mask = np.ones(shape, bool)
    result = compute_metrics(estimate, reference, np.zeros(shape, np.float32), mask, np.ones(shape, np.float32))
    assert result["rmse"] == pytest.approx(0.25)
    # SSIM needs at least a 3 x 3 window (the documented rule); smaller images give NaN.
    assert math.isnan(result["ssim"]) == (min(shape) < 3)


def test_ssim_is_lower_for_a_noisier_estimate():
    _, reference, stderr, mask, depth = _disk_scene()
    rng = np.random.default_rng(5)
    scores = []
    for sigma in (0.01, 0.1):
        estimate = np.where(mask, reference + rng.normal(0, sigma, mask.shape), np.nan).astype(np.float32)
        scores.append(compute_metrics(estimate, reference, stderr, mask, depth)["ssim"])
    assert 1.0 > scores[0] > scores[1]


def test_flip_is_zero_for_identical_images_and_grows_with_the_error():
    _, reference, stderr, mask, depth = _disk_scene()
    # FLIP of an image against itself is 0 (Andersson et al. 2020: the difference is zero everywhere).
    assert compute_metrics(reference.copy(), reference, stderr, mask, depth)["flip"] == 0.0
    rng = np.random.default_rng(9)
    noise = rng.normal(0.0, 1.0, mask.shape)
    flips = []
    for sigma in (0.02, 0.1, 0.3):
        estimate = np.where(mask, reference + sigma * noise, np.nan).astype(np.float32)
        flips.append(compute_metrics(estimate, reference, stderr, mask, depth)["flip"])
    assert 0.0 < flips[0] < flips[1] < flips[2] <= 1.0


def test_flip_is_nan_with_a_warning_without_flip_evaluator(monkeypatch):
    estimate, reference, stderr, mask, depth = _disk_scene()
    monkeypatch.setattr(metrics, "_flip_module", lambda: None)
    metrics._warn_no_flip.cache_clear()
    with pytest.warns(RuntimeWarning, match="flip-evaluator"):
        result = compute_metrics(estimate, reference, stderr, mask, depth)
    metrics._warn_no_flip.cache_clear()
    assert math.isnan(result["flip"])
    assert math.isfinite(result["ssim"])


def test_bad_inputs_are_refused():
    estimate, reference, stderr, mask, _ = _disk_scene()
    with pytest.raises(ValueError, match="shape"):
        compute_metrics(estimate[:-1], reference, stderr, mask)
    with pytest.raises(ValueError, match="bool"):
        compute_metrics(estimate, reference, stderr, mask.astype(np.uint8))
    broken = reference.copy()
    broken[mask.nonzero()[0][0], mask.nonzero()[1][0]] = np.nan
    with pytest.raises(ValueError, match="reference is not finite on 1 mask pixels"):
        compute_metrics(estimate, broken, stderr, mask)



def test_the_flat_baseline_is_the_references_spread_over_the_scored_pixels():
    """rmse_flat: the RMSE of the best constant image, the reference's mean, over the scored pixels.
    Closed form: references 0.5 and 1.0 on equal halves of the scored pixels have mean 0.75 and
    standard deviation 0.25, exactly in binary; the pixel whose estimate is NaN (reference 0) is left
    out, as rmse leaves it out. The mean image itself scores rmse = rmse_flat, and any other constant
    image more (constant 1: sqrt(0.25^2 + 0.25^2))."""
    reference = np.array([[0.5, 1.0, 0.5, 1.0, 0.0]], np.float32)
    stderr = np.zeros_like(reference)
    mask = np.ones(reference.shape, bool)
    estimate = np.array([[0.9, 0.1, 0.3, 0.7, np.nan]], np.float32)
    assert compute_metrics(estimate, reference, stderr, mask)["rmse_flat"] == 0.25
    mean_image = np.where(np.isnan(estimate), np.nan, 0.75).astype(np.float32)
    assert compute_metrics(mean_image, reference, stderr, mask)["rmse"] == 0.25
    white = np.where(np.isnan(estimate), np.nan, 1.0).astype(np.float32)
    assert compute_metrics(white, reference, stderr, mask)["rmse"] == pytest.approx(math.sqrt(2 * 0.25**2), rel=1e-12)
    assert math.isnan(compute_metrics(estimate, reference, stderr, np.zeros_like(mask))["rmse_flat"])

# The score columns of results.parquet before the registry existed, in order: the registry must derive
# exactly these (a results table is a contract: aobench/results/contract.py, SCHEMA_VERSION).
_COLUMNS = (
    "pixels nan_count out_of_range_count rmse mae bias mse mse_debiased noise_floor relmse psnr ssim flip rmse_flat "
    "edges_pixels edges_rmse edges_mae edges_bias far_pixels far_rmse far_mae far_bias "
    "border_pixels border_rmse border_mae border_bias "
    "rmse_native mae_native bias_native rmse_calibrated calibration_power "
    "rmse_hf mae_hf bias_hf repr_rmse repr_pixels rmse_repr_in rmse_repr_out "
    "rmse_sampling rmse_model mse_cross limit_change limit_converged limit_scale limit_seeds"
).split()
_COUNTS = {"pixels", "nan_count", "out_of_range_count", "edges_pixels", "far_pixels", "border_pixels", "repr_pixels"}
_COUNTS |= {"limit_converged", "limit_scale", "limit_seeds"}


def test_the_registry_declares_every_column_once_in_the_contracts_order():
    from aobench.results.contract import column_dtypes

    assert list(metrics.METRICS) == _COLUMNS
    assert metrics.score_columns() == tuple(_COLUMNS)
    assert metrics.METRIC_COLUMNS == tuple(_COLUMNS[:26])
    assert metrics.NATIVE_COLUMNS == ("rmse_native", "mae_native", "bias_native")
    assert metrics.CALIBRATED_COLUMNS == ("rmse_calibrated", "calibration_power")
    assert metrics.HEIGHTFIELD_COLUMNS == tuple(_COLUMNS[31:38])
    assert metrics.SPLIT_COLUMNS == tuple(_COLUMNS[38:])
    assert metrics.INTEGER_COLUMNS == _COUNTS
    dtypes = column_dtypes()
    assert [c for c in dtypes if c in metrics.METRICS] == _COLUMNS
    for name in _COLUMNS:
        assert dtypes[name] == ("Int64" if name in _COUNTS else "float64"), name
    # a run that chose some metrics keeps their registry order, then every other family's columns
    chosen = metrics.score_columns(("flip", "rmse", "far_pixels"))
    assert chosen == ("rmse", "flip", "far_pixels", *_COLUMNS[26:])


def test_every_metric_declares_its_dtype_meaning_family_and_region():
    for name, m in metrics.METRICS.items():
        assert m.name == name and name == name.lower() and " " not in name
        assert m.dtype in (int, float), name
        assert m.meaning and "\n" not in m.meaning and "{" not in m.meaning, name
        assert m.family in metrics.FAMILIES, name
        assert m.region is None or (m.region in metrics.REGIONS and name.startswith(f"{m.region}_")), name
    assert {m.region for m in metrics.METRICS.values()} == {None, *metrics.REGIONS}


def test_each_family_function_returns_its_columns_with_their_declared_types():
    estimate, reference, stderr, mask, depth = _disk_scene(seed=4)
    other = np.where(mask, np.clip(reference + 0.05, 0.0, 1.0), np.nan)
    results = {
        "image": compute_metrics(estimate, reference, stderr, mask, depth),
        "native": metrics.native_metrics(estimate, other, mask),
        "calibrated": metrics.calibrated_metrics(estimate, reference, mask),
        "heightfield": metrics.heightfield_metrics(estimate, other, reference, mask),
        "split": metrics.split_metrics(estimate, other, reference, mask, {"converged": True, "change": 0.001}),
    }
    assert list(results) == list(metrics.FAMILIES)
    for family, result in results.items():
        assert tuple(result) == metrics.columns(family), family
        for key, value in result.items():
            # isinstance: calibration_power is a numpy float64 (a float subclass), as it always was
            assert isinstance(value, metrics.METRICS[key].dtype) and not isinstance(value, bool), key


def test_the_docs_metric_table_is_the_registrys():
    """docs/metrics.md holds metrics_table() between its markers; regenerate it with
    metrics.write_metrics_table() after changing the registry."""
    page = Path(__file__).resolve().parents[1] / "docs" / "metrics.md"
    text = page.read_text(encoding="utf-8")
    assert text.count(metrics.TABLE_START) == text.count(metrics.TABLE_END) == 1
    assert metrics.replace_metrics_table(text) == text, (
        "docs/metrics.md: stale table, run metrics.write_metrics_table()"
    )
    for name in metrics.METRICS:
        assert f"| `{name}` |" in text, name


def test_a_metric_declared_after_the_registry_is_built_is_refused():
    # METRICS is built once at import: a later declaration would silently be no column at all
    with pytest.raises(RuntimeError, match=r"declare metrics in aobench/metrics\.py"):
        metrics.metric("late", float, "a metric declared too late")
