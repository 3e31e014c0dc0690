"""Error metrics of one method's accessibility image against the path-traced reference (README "Metrics").

Every metric is computed over **hit pixels only**: the caller passes ``mask``, the pixels hit in both the
G-buffer and the reference. Background never enters a score, not even through a filter window (see
``_filled_images``). A method that writes NaN, inf or values outside [0, 1] on hit pixels is counted
(``nan_count``, ``out_of_range_count``) and its finite pixels are still scored, so a broken method is a
row of data, not an exception.

``compute_metrics`` returns one flat dict whose keys, in the order of ``METRIC_COLUMNS``, are the
columns of the results table:

- counts: ``pixels`` (mask pixels), ``nan_count`` (non-finite estimates on the mask),
  ``out_of_range_count`` (finite estimates outside [0, 1] on the mask);
- over the mask pixels whose estimate is finite: ``rmse``, ``mae``, ``bias`` (mean of estimate minus
  reference: negative means the method over-darkens), ``mse``, ``mse_debiased`` (the MSE less the
  reference's own variance), ``noise_floor`` (RMS standard error of the reference), ``relmse``,
  ``psnr`` (dB, data range 1), ``ssim``, ``flip``;
- per region (``edges_``, ``far_``, ``border_``): ``pixels``, ``rmse``, ``mae``, ``bias``.

An empty mask or region gives NaN metrics and zero counts.
"""

from __future__ import annotations

import math
import warnings
from functools import cache
from typing import Any

import numpy as np

# ---------------------------------------------------------------------------------------------------
# Region definitions (README "Metrics": per-region error shows where a method fails)
# ---------------------------------------------------------------------------------------------------

# Depth edges: a hit pixel whose 3x3 neighbourhood holds a neighbour whose view depth differs from its
# own by more than this fraction of the nearer of the two depths, or a background neighbour. Relative,
# so the same silhouette counts as an edge at any distance; measured against the nearer depth, so the
# two sides of an edge are marked alike. 10%: a screen-space method reads a height field, and across a
# jump of that size it sees a wall that is not there (or misses one that is).
EDGE_RELATIVE_DEPTH_JUMP = 0.10

# Far pixels: view depth strictly above this percentile of the hit pixels' view depths. Far away the
# projected radius shrinks towards a pixel and the depth buffer's precision drops, both of which a
# screen-space method suffers from and the reference does not.
FAR_DEPTH_PERCENTILE = 80.0

# Screen border: pixels within this many pixels of the image border, where a screen-space method's
# samples leave the screen and it must guess (HBAO counts the outside as open).
BORDER_WIDTH_PX = 8

# For tiny images the border is at most this fraction of the shorter side (floored, at least one
# pixel), so a 32 x 32 image has a 4-pixel border and the border does not swallow the whole image.
BORDER_MAX_FRACTION = 1.0 / 8.0

REGIONS = ("edges", "far", "border")

# ---------------------------------------------------------------------------------------------------
# Metric settings
# ---------------------------------------------------------------------------------------------------

# relmse = mean((e - r)^2 / (r^2 + epsilon)): the usual relative MSE of rendering papers. The epsilon
# keeps fully occluded pixels (r = 0) from dividing by zero; 1e-2 means errors on pixels darker than
# about r = 0.1 are weighed as absolute errors scaled by 100 rather than blowing up.
RELMSE_EPSILON = 1e-2

# Accessibility is in [0, 1]: PSNR and SSIM are given this data range explicitly, never inferred from
# the data (scikit-image would infer it from the dtype, or from the image's own min and max).
DATA_RANGE = 1.0

# scikit-image's default SSIM window: 7 x 7 uniform (Wang et al. 2004 use an 11 x 11 Gaussian; the
# default is what "scikit-image SSIM" means to a reader). Smaller images use the largest odd window
# that fits; below 3 x 3 SSIM is NaN (a 1-pixel window has no variance).
SSIM_WIN_SIZE = 7
SSIM_MIN_WIN_SIZE = 3

_SCALAR_METRICS = ("rmse", "mae", "bias", "mse", "mse_debiased", "noise_floor", "relmse", "psnr", "ssim", "flip")
_REGION_METRICS = ("pixels", "rmse", "mae", "bias")

METRIC_COLUMNS: tuple[str, ...] = (
    "pixels",
    "nan_count",
    "out_of_range_count",
    *_SCALAR_METRICS,
    *(f"{region}_{name}" for region in REGIONS for name in _REGION_METRICS),
)
"""Every key ``compute_metrics`` returns, in a stable order (the columns of the results table)."""

NATIVE_COLUMNS: tuple[str, ...] = ("rmse_native", "mae_native", "bias_native")
"""Errors against the reference of the definition a method declares it estimates, where that differs
from the experiment's (README, "Scoring against the right reference"); NaN otherwise."""

CALIBRATED_COLUMNS: tuple[str, ...] = ("rmse_calibrated", "calibration_power")
"""For obscurance methods: the RMSE after the best global power A' = A^p over the view, and p; NaN
otherwise."""

HEIGHTFIELD_COLUMNS: tuple[str, ...] = (
    "rmse_hf",
    "mae_hf",
    "bias_hf",
    "repr_rmse",
    "repr_pixels",
    "rmse_repr_in",
    "rmse_repr_out",
)
"""The error decomposition of a screen-space method (README, "Error decomposition"): against the
height-field reference (the estimator error: what the method makes of the depth buffer); the view's
representation error (height-field reference against the path-traced one: what no depth buffer
holds); the pixels where the two references differ by more than REPRESENTATION_THRESHOLD and the
method's error (against the path-traced reference) inside and outside them."""

REPRESENTATION_THRESHOLD = 0.05

# the power of the calibration remap is searched over [1/64, 64], on a log scale
CALIBRATION_POWER_RANGE = (2.0**-6, 2.0**6)

INTEGER_COLUMNS = frozenset(
    {"pixels", "nan_count", "out_of_range_count", "repr_pixels", *(f"{r}_pixels" for r in REGIONS)}
)
"""The columns that hold counts (Python ints); every other column is a Python float."""


def compute_metrics(
    estimate: np.ndarray,
    reference: np.ndarray,
    reference_stderr: np.ndarray,
    mask: np.ndarray,
    view_depth: np.ndarray | None = None,
    maps: dict[str, np.ndarray] | None = None,
) -> dict[str, float | int]:
    """Error metrics of ``estimate`` against ``reference`` over the ``mask`` pixels.

    All arrays are H x W, rows top-first. ``estimate``: the method's accessibility (anything on
    background; NaN, inf or out-of-range values on hit pixels are counted, not raised). ``reference``
    and ``reference_stderr``: the path-traced accessibility and its per-pixel standard error, finite
    on the mask. ``mask``: bool, the pixels hit in both the G-buffer and the reference. ``view_depth``:
    the G-buffer's view depth, needed for the ``edges_`` and ``far_`` regions (NaN metrics and 0
    pixels without it). Returns the keys of ``METRIC_COLUMNS``, in that order. ``maps``: a dict
    that receives ``flip``, the per-pixel map whose mean is the ``flip`` metric (``flip_map``'s,
    NaN off the scored pixels), where FLIP was computed: the worker stores it for the report.
    """
    mask = np.asarray(mask)
    if mask.ndim != 2 or mask.dtype != np.bool_:
        raise ValueError(f"mask must be a 2-D bool array, got {mask.dtype} with shape {mask.shape}")
    estimate = _image("estimate", estimate, mask.shape)
    reference = _image("reference", reference, mask.shape)
    reference_stderr = _image("reference_stderr", reference_stderr, mask.shape)
    depth = None if view_depth is None else _image("view_depth", view_depth, mask.shape)
    # The reference is ours, not a method's: a non-finite reference on a hit pixel is a caller's bug
    # (a mask that is not the intersection), and scoring against it would silently give NaN rows.
    for name, array in (("reference", reference), ("reference_stderr", reference_stderr)):
        bad = int(np.count_nonzero(mask & ~np.isfinite(array)))
        if bad:
            raise ValueError(f"{name} is not finite on {bad} mask pixels: pass the intersection of the hit masks")

    finite = np.isfinite(estimate)
    # The scored pixels: hit pixels whose estimate is a number. Non-finite ones are only counted.
    scored = mask & finite
    out: dict[str, float | int] = {
        "pixels": int(np.count_nonzero(mask)),
        "nan_count": int(np.count_nonzero(mask & ~finite)),
        "out_of_range_count": int(np.count_nonzero(scored & ((estimate < 0.0) | (estimate > 1.0)))),
    }

    e = estimate[scored]
    r = reference[scored]
    error = e - r
    mse = _mean(error**2)
    out["rmse"] = math.sqrt(mse) if math.isfinite(mse) else math.nan
    out["mae"] = _mean(np.abs(error))
    out["bias"] = _mean(error)
    out["mse"] = mse
    # The reference is r_hat = r + noise with Var(noise) = stderr^2, independent of the method, so
    # E[(e - r_hat)^2] = (e - r)^2 + stderr^2: the measured MSE is inflated by the reference's variance.
    # Subtracting the mean stderr^2 over the same pixels estimates the MSE against the true AO. Nothing is
    # clipped: for a method closer to the truth than the reference's noise the difference is a small
    # number of either sign (the sampling error of both means), and a negative value says exactly that:
    # the error is below what this reference can resolve. (The reference's stderr carries a 1/N^2 floor
    # term, so it slightly overstates the variance; and an estimate that shares the reference's random
    # numbers, e.g. `pathtraced` with the reference's seed, breaks the independence assumption.)
    out["mse_debiased"] = mse - _mean(reference_stderr[scored] ** 2)
    # The RMS standard error of the reference over all hit pixels: RMSEs below it cannot be resolved.
    out["noise_floor"] = math.sqrt(_mean(reference_stderr[mask] ** 2)) if out["pixels"] else math.nan
    out["relmse"] = _mean(error**2 / (r**2 + RELMSE_EPSILON))
    out["psnr"] = _psnr(mse)

    if np.any(scored):
        filled_estimate, filled_reference = _filled_images(estimate, reference, mask, finite)
        out["ssim"] = _ssim(filled_estimate, filled_reference, scored)
        out["flip"] = _flip(filled_estimate, filled_reference, scored, maps)
    else:
        out["ssim"] = math.nan
        out["flip"] = math.nan

    for region, region_mask in region_masks(mask, depth).items():
        out[f"{region}_pixels"] = 0 if region_mask is None else int(np.count_nonzero(region_mask))
        if region_mask is None:
            region_error = np.empty(0)
        else:
            region_error = estimate[region_mask & finite] - reference[region_mask & finite]
        region_mse = _mean(region_error**2)
        out[f"{region}_rmse"] = math.sqrt(region_mse) if math.isfinite(region_mse) else math.nan
        out[f"{region}_mae"] = _mean(np.abs(region_error))
        out[f"{region}_bias"] = _mean(region_error)

    return {key: out[key] for key in METRIC_COLUMNS}


def region_masks(mask: np.ndarray, view_depth: np.ndarray | None) -> dict[str, np.ndarray | None]:
    """The pixel sets of the regions (subsets of ``mask``), by name in ``REGIONS``; the depth regions
    (``edges``, ``far``) are None when ``view_depth`` is None."""
    mask = np.asarray(mask, dtype=bool)
    regions: dict[str, np.ndarray | None] = {"edges": None, "far": None, "border": _border(mask.shape) & mask}
    if view_depth is not None:
        depth = np.asarray(view_depth, dtype=np.float64)
        # A hit pixel without a usable depth (non-finite or not in front of the camera) is neither
        # scored as far nor used as a neighbour's depth: it counts as background for the edge test.
        valid = mask & np.isfinite(depth) & (depth > 0.0)
        regions["edges"] = _depth_edges(depth, valid)
        far = np.zeros(mask.shape, bool)
        if np.any(valid):
            threshold = np.percentile(depth[valid], FAR_DEPTH_PERCENTILE)
            far = valid & (depth > threshold)
        regions["far"] = far
    return {name: regions[name] for name in REGIONS}


def border_width_px(shape: tuple[int, int]) -> int:
    """The border width used for an image of this shape (``BORDER_WIDTH_PX``, less for tiny images)."""
    return max(1, min(BORDER_WIDTH_PX, math.floor(min(shape) * BORDER_MAX_FRACTION)))


def flip_available() -> bool:
    """Whether NVIDIA's FLIP (the ``flip-evaluator`` package) can be imported; without it ``flip`` is NaN."""
    return _flip_module() is not None


# ---------------------------------------------------------------------------------------------------
# Internals
# ---------------------------------------------------------------------------------------------------


def _image(name: str, array: Any, shape: tuple[int, ...]) -> np.ndarray:
    array = np.asarray(array, dtype=np.float64)  # float64: sums over a megapixel keep their digits
    if array.shape != shape:
        raise ValueError(f"{name} has shape {array.shape}, the mask has {shape}")
    return array


def _mean(values: np.ndarray) -> float:
    """The mean, NaN (without a warning) for no values: an empty region is data, not an error."""
    return float(np.mean(values)) if values.size else math.nan


def _psnr(mse: float) -> float:
    """10 log10(DATA_RANGE^2 / mse) in dB (the closed form scikit-image's peak_signal_noise_ratio uses,
    here over the scored pixels only); inf for a perfect estimate, NaN when nothing was scored."""
    if not math.isfinite(mse):
        return math.nan
    if mse == 0.0:
        return math.inf
    return 10.0 * math.log10(DATA_RANGE**2 / mse)


def _border(shape: tuple[int, int]) -> np.ndarray:
    width = border_width_px(shape)
    inner = np.zeros(shape, bool)
    inner[width : shape[0] - width, width : shape[1] - width] = True
    return ~inner


def _depth_edges(depth: np.ndarray, valid: np.ndarray) -> np.ndarray:
    """Valid pixels with a 3x3 neighbour that is background, or whose depth jumps by more than
    EDGE_RELATIVE_DEPTH_JUMP relative to the nearer of the two. Outside the image is not background
    (the screen border is its own region)."""
    height, width = depth.shape
    # Pad with 'valid' so pixels beyond the image never mark an edge.
    padded_valid = np.pad(valid, 1, constant_values=True)
    # Edge-replicated depth: a padded cell repeats a pixel that is already a real neighbour of (or
    # is) the centre, so it adds no jump that is not there.
    padded_depth = np.pad(np.where(valid, depth, np.nan), 1, mode="edge")
    centre = np.where(valid, depth, 1.0)
    edges = np.zeros(depth.shape, bool)
    for dy in (-1, 0, 1):
        for dx in (-1, 0, 1):
            if dy == 0 and dx == 0:
                continue
            window = (slice(1 + dy, 1 + dy + height), slice(1 + dx, 1 + dx + width))
            neighbour_valid = padded_valid[window]
            neighbour_depth = padded_depth[window]
            with np.errstate(invalid="ignore"):
                jump = np.abs(neighbour_depth - centre) > EDGE_RELATIVE_DEPTH_JUMP * np.minimum(neighbour_depth, centre)
            # NaN comparisons are False: a background neighbour is caught by ~neighbour_valid instead.
            edges |= ~neighbour_valid | jump
    return edges & valid


def _filled_images(
    estimate: np.ndarray, reference: np.ndarray, mask: np.ndarray, finite: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """Full images for the windowed metrics (SSIM, FLIP), in which background cannot score.

    Background pixels of both images get the reference value of the nearest hit pixel: the same value
    in both, and a smooth continuation of the reference, so a window straddling a silhouette sees no
    artificial edge (a constant fill would put the same strong edge into both images and pull their
    local correlation towards 1) and nothing taken from the background's own values. Non-finite
    estimates on hit pixels get the reference value; those pixels are left out of the averages
    anyway, and are reported by ``nan_count``.
    """
    from scipy import ndimage  # scipy is a dependency of scikit-image

    # For every pixel, the index of the nearest hit pixel (itself for a hit pixel).
    nearest = ndimage.distance_transform_edt(~mask, return_distances=False, return_indices=True)
    filled_reference = reference[nearest[0], nearest[1]]
    filled_estimate = np.where(mask & finite, estimate, filled_reference)
    return filled_estimate, filled_reference


def _ssim(filled_estimate: np.ndarray, filled_reference: np.ndarray, scored: np.ndarray) -> float:
    """Mean of scikit-image's SSIM map (Wang et al. 2004) over the scored pixels, data range 1.

    The map is averaged over hit pixels, not over the whole image (scikit-image's own mean would
    include background and crop the image border)."""
    from skimage.metrics import structural_similarity

    win_size = min(SSIM_WIN_SIZE, *filled_reference.shape)
    win_size -= 1 - win_size % 2  # the window must be odd
    if win_size < SSIM_MIN_WIN_SIZE:
        return math.nan
    _, ssim_map = structural_similarity(
        filled_estimate, filled_reference, win_size=win_size, data_range=DATA_RANGE, full=True
    )
    return float(np.mean(ssim_map[scored]))


@cache
def _flip_module() -> Any:
    try:
        import flip_evaluator
    except ImportError:
        return None
    return flip_evaluator


def _flip(filled_estimate: np.ndarray, filled_reference: np.ndarray, scored: np.ndarray, maps=None) -> float:
    """Mean LDR-FLIP (Andersson et al., "FLIP: A Difference Evaluator for Alternating Images", HPG 2020)
    of the grey images over the scored pixels; NaN (with one warning) without flip-evaluator.

    Accessibility is taken as sRGB-encoded grey, the way aobench's PNGs show it (grey level = A), and
    clipped to [0, 1] as a display would (LDR-FLIP requires it). FLIP's default viewing condition:
    0.7 m from a 0.7 m wide, 3840-pixel monitor, about 67 pixels per degree."""
    flip_evaluator = _flip_module()
    if flip_evaluator is None:
        _warn_no_flip()
        return math.nan

    # The per-pixel map, averaged over hit pixels only; FLIP's own mean covers the image.
    error_map = _flip_error_map(flip_evaluator, filled_estimate, filled_reference)
    if maps is not None:
        maps["flip"] = np.where(scored, error_map, np.nan)
    return float(np.mean(error_map[scored]))


def _flip_error_map(flip_evaluator: Any, filled_estimate: np.ndarray, filled_reference: np.ndarray) -> np.ndarray:
    """FLIP's per-pixel error (H x W, float64) of two filled grey images, as ``_flip`` describes."""

    def rgb(image: np.ndarray) -> np.ndarray:
        grey = np.clip(image, 0.0, 1.0).astype(np.float32)
        return np.ascontiguousarray(np.repeat(grey[..., None], 3, axis=-1))

    error_map, _, _ = flip_evaluator.evaluate(
        rgb(filled_reference), rgb(filled_estimate), "LDR", inputsRGB=True, applyMagma=False, computeMeanError=False
    )
    return np.asarray(error_map, dtype=np.float64)[..., 0]


def flip_map(estimate: np.ndarray, reference: np.ndarray, mask: np.ndarray) -> np.ndarray | None:
    """The per-pixel FLIP error whose mean over the scored pixels is the ``flip`` metric (the same
    filled images, ``_filled_images``); NaN off the scored pixels; None without flip-evaluator."""
    flip_evaluator = _flip_module()
    if flip_evaluator is None:
        return None
    estimate = np.asarray(estimate, dtype=np.float64)
    reference = np.asarray(reference, dtype=np.float64)
    mask = np.asarray(mask, dtype=bool) & np.isfinite(reference)
    finite = np.isfinite(estimate)
    scored = mask & finite
    if not np.any(scored):
        return np.full(mask.shape, np.nan)
    filled_estimate, filled_reference = _filled_images(estimate, reference, mask, finite)
    return np.where(scored, _flip_error_map(flip_evaluator, filled_estimate, filled_reference), np.nan)


@cache
def _warn_no_flip() -> None:
    warnings.warn(
        "flip-evaluator is not installed: the flip metric is NaN (pip install flip-evaluator)",
        RuntimeWarning,
        stacklevel=3,
    )


def native_metrics(estimate: np.ndarray, reference: np.ndarray, mask: np.ndarray) -> dict[str, float]:
    """``rmse_native``, ``mae_native``, ``bias_native`` of ``estimate`` against another definition's
    ``reference`` over the ``mask`` pixels (hit in both) whose estimate is finite."""
    scored = mask & np.isfinite(estimate)
    error = estimate[scored].astype(np.float64) - reference[scored]
    mse = _mean(error**2)
    return {
        "rmse_native": math.sqrt(mse) if math.isfinite(mse) else math.nan,
        "mae_native": _mean(np.abs(error)),
        "bias_native": _mean(error),
    }


def calibrated_metrics(estimate: np.ndarray, reference: np.ndarray, mask: np.ndarray) -> dict[str, float]:
    """The shape error of an obscurance estimate: the RMSE after the best global remap A' = A^p
    (A clipped to [0, 1]) over the view, and that p. Practitioners ship such ad-hoc powers, so the
    remap separates how well a method ranks occlusion from how it is scaled (README, "Scoring
    against the right reference"). p is found on a grid of 97 powers over CALIBRATION_POWER_RANGE
    (log scale), refined by golden-section search around the best grid point."""
    scored = mask & np.isfinite(estimate)
    a = np.clip(estimate[scored].astype(np.float64), 0.0, 1.0)
    r = reference[scored].astype(np.float64)
    if a.size == 0:
        return {"rmse_calibrated": math.nan, "calibration_power": math.nan}

    def mse(log_p: float) -> float:
        return float(np.mean((a ** (2.0**log_p) - r) ** 2))

    lo, hi = (math.log2(x) for x in CALIBRATION_POWER_RANGE)
    grid = np.linspace(lo, hi, 97)
    best = int(np.argmin([mse(x) for x in grid]))
    left, right = grid[max(best - 1, 0)], grid[min(best + 1, len(grid) - 1)]
    ratio = (math.sqrt(5.0) - 1.0) / 2.0
    for _ in range(40):  # golden-section search: the bracket shrinks to 0.618^40 of a grid step
        x1, x2 = right - ratio * (right - left), left + ratio * (right - left)
        if mse(x1) <= mse(x2):
            right = x2
        else:
            left = x1
    log_p = (left + right) / 2.0
    return {"rmse_calibrated": math.sqrt(mse(log_p)), "calibration_power": 2.0**log_p}


def _rmse(error: np.ndarray) -> float:
    mse = _mean(error**2)
    return math.sqrt(mse) if math.isfinite(mse) else math.nan


def heightfield_metrics(
    estimate: np.ndarray, heightfield: np.ndarray, reference: np.ndarray, mask: np.ndarray
) -> dict[str, float | int]:
    """The error decomposition (HEIGHTFIELD_COLUMNS) over ``mask``: pixels hit in the G-buffer and
    in both references."""
    finite = mask & np.isfinite(estimate)
    to_hf = estimate[finite].astype(np.float64) - heightfield[finite]
    representation = mask & (np.abs(heightfield - reference) > REPRESENTATION_THRESHOLD)
    error = estimate.astype(np.float64) - reference
    return {
        "rmse_hf": _rmse(to_hf),
        "mae_hf": _mean(np.abs(to_hf)),
        "bias_hf": _mean(to_hf),
        "repr_rmse": _rmse((heightfield - reference)[mask]),
        "repr_pixels": int(np.count_nonzero(representation)),
        "rmse_repr_in": _rmse(error[representation & finite]),
        "rmse_repr_out": _rmse(error[~representation & finite]),
    }

