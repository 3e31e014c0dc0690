"""Error metrics of one method's accessibility image against the path-traced reference (docs/metrics.md).

Every metric is one entry of the registry ``METRICS`` (name -> :class:`Metric`): its column name, its
dtype, a one-line meaning with the formula or source, the region it is restricted to (if any), and
the function that computes it from one family's inputs. The results table's score columns and their
dtypes (``aobench.results.contract``), the lists ``METRIC_COLUMNS``, ``NATIVE_COLUMNS``,
``CALIBRATED_COLUMNS``, ``HEIGHTFIELD_COLUMNS``, ``SPLIT_COLUMNS`` and ``INTEGER_COLUMNS``, and the table of
docs/metrics.md (``metrics_table``) are all derived from it. Adding a metric is one decorated
function below.

The five families, each computed by one function over the registry:

- ``compute_metrics``: every row, over **hit pixels only**: the caller passes ``mask``, the pixels hit
  in both the G-buffer and the reference. Background never enters a score, not even through a filter
  window (see ``_filled_images``). A method that writes NaN, inf or values outside [0, 1] on hit
  pixels is counted (``nan_count``, ``out_of_range_count``) and its finite pixels are still scored,
  so a broken method is a row of data, not an exception. Counts, whole-view errors, then per region
  (``edges_``, ``far_``, ``border_``): ``pixels``, ``rmse``, ``mae``, ``bias``. An empty mask or region
  gives NaN metrics and zero counts.
- ``native_metrics``: against the reference of the definition a method declares it estimates.
- ``calibrated_metrics``: an obscurance method's error after the best global power remap.
- ``heightfield_metrics``: against the height-field reference, the bound of depth-buffer methods.
- ``split_metrics``: the error split against the setting's converged limit, which adds up to ``mse``.
"""

from __future__ import annotations

import hashlib
import math
import warnings
from collections.abc import Callable, Collection, Mapping
from dataclasses import dataclass, field
from functools import cache, cached_property
from pathlib import Path
from types import MappingProxyType
from typing import Any, TypeVar

import numpy as np

# ---------------------------------------------------------------------------------------------------
# Region definitions (docs/metrics.md: per-region error shows where a method fails)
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

REGION_MEANINGS = {
    "edges": f"the depth edges (a 3x3 neighbour is background or its view depth differs by more than "
    f"{EDGE_RELATIVE_DEPTH_JUMP:.0%} of the nearer depth; 0 pixels without view depth)",
    "far": f"the far region (view depth above the {FAR_DEPTH_PERCENTILE:g}th percentile of the hit pixels'; "
    "0 pixels without view depth)",
    "border": f"the screen border (within {BORDER_WIDTH_PX} px of the image's edge; at most "
    f"1/{round(1 / BORDER_MAX_FRACTION)} of the shorter side, at least 1 px)",
}
"""One line per region of REGIONS, for the metric table."""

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

# The error decomposition's representation mask: pixels where the height-field reference and the
# path-traced one differ by more than this (docs/metrics.md, "Error decomposition").
REPRESENTATION_THRESHOLD = 0.05

# the power of the calibration remap is searched over [1/64, 64], on a log scale
CALIBRATION_POWER_RANGE = (2.0**-6, 2.0**6)

# ---------------------------------------------------------------------------------------------------
# The registry
# ---------------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class Family:
    """A set of metrics computed together, from the same inputs, by one function of this module."""

    name: str
    function: str  # the function of aobench.metrics that computes them
    rows: str  # which rows of the results table have them (NaN elsewhere): one line


FAMILIES: Mapping[str, Family] = MappingProxyType(
    {
        f.name: f
        for f in (
            Family("image", "compute_metrics", "every row"),
            Family(
                "native",
                "native_metrics",
                "rows of a method that estimates another AO definition than the experiment's, r being that "
                "definition's reference; NaN elsewhere",
            ),
            Family(
                "calibrated", "calibrated_metrics", "rows of obscurance methods (no exact AO definition); NaN elsewhere"
            ),
            Family(
                "heightfield",
                "heightfield_metrics",
                "rows of GL methods where the view has a height-field reference, over the pixels hit in the "
                "G-buffer and in both references; NaN elsewhere",
            ),
            Family(
                "split",
                "split_metrics",
                "rows of GL methods that declare sample parameters, l being the setting's converged limit, over "
                "exactly the pixels of mse; NaN elsewhere (Mitsuba methods, temporal pipelines)",
            ),
        )
    }
)
"""The families, in the order of their columns in the results table."""


@dataclass(frozen=True)
class Metric:
    """One score column of the results table."""

    name: str  # the column
    dtype: type  # int (a count: pandas Int64) or float (float64)
    meaning: str  # one line: what it measures, with the formula or source
    family: str  # a key of FAMILIES: which function computes it, from which inputs
    compute: Callable[[Any], float | int] = field(repr=False, compare=False)  # the family's inputs -> value
    region: str | None = None  # the region of REGIONS it is restricted to, if any

    @property
    def pandas_dtype(self) -> str:
        """The column's dtype in results.parquet."""
        return "Int64" if self.dtype is int else "float64"


@dataclass(frozen=True)
class _RegionStat:
    """A per-region metric before it is expanded to one Metric per region (``<region>_<stat>``)."""

    stat: str
    dtype: type
    meaning: str  # may hold "{region}": the region's line of REGION_MEANINGS
    family: str
    compute: Callable[[Any, str], float | int]


_DECLARED: list[Metric] = []
_REGION_STATS: list[_RegionStat] = []
_SEALED: list[bool] = []  # non-empty once METRICS is built: a later declaration would not reach it

_Compute = TypeVar("_Compute", bound=Callable[..., float | int])


def _check(name: str, dtype: type, family: str) -> None:
    if _SEALED:
        raise RuntimeError(f"metric {name!r}: declare metrics in aobench/metrics.py, before METRICS is built")
    if dtype not in (int, float) or family not in FAMILIES:
        raise ValueError(f"metric {name!r}: dtype must be int or float, family one of {', '.join(FAMILIES)}")


def metric(name: str, dtype: type, meaning: str, family: str = "image") -> Callable[[_Compute], _Compute]:
    """Declares the decorated function (the family's inputs -> value) as the metric ``name``."""
    _check(name, dtype, family)

    def register(compute: _Compute) -> _Compute:
        _DECLARED.append(Metric(name, dtype, meaning, family, compute))
        return compute

    return register


def region_metric(stat: str, dtype: type, meaning: str, family: str = "image") -> Callable[[_Compute], _Compute]:
    """Declares the decorated function (the family's inputs, a region -> value) as the metric
    ``<region>_<stat>`` of every region of REGIONS."""
    _check(stat, dtype, family)

    def register(compute: _Compute) -> _Compute:
        _REGION_STATS.append(_RegionStat(stat, dtype, meaning, family, compute))
        return compute

    return register


def _for_region(compute: Callable[[Any, str], float | int], region: str) -> Callable[[Any], float | int]:
    return lambda inputs: compute(inputs, region)


def _build_registry() -> Mapping[str, Metric]:
    """Every declared metric in column order: family by family (FAMILIES' order); within a family its
    whole-view metrics in declaration order, then region by region (REGIONS' order) its per-region ones."""
    ordered: list[Metric] = []
    for family in FAMILIES:
        ordered += [m for m in _DECLARED if m.family == family]
        for region in REGIONS:
            ordered += [
                Metric(
                    f"{region}_{s.stat}",
                    s.dtype,
                    s.meaning.format(region=REGION_MEANINGS[region]),
                    family,
                    _for_region(s.compute, region),
                    region,
                )
                for s in _REGION_STATS
                if s.family == family
            ]
    registry = {m.name: m for m in ordered}
    if len(registry) != len(ordered):
        raise RuntimeError("aobench.metrics: a metric name is declared twice")
    _SEALED.append(True)
    return MappingProxyType(registry)


# ---------------------------------------------------------------------------------------------------
# compute_metrics: every row, over the hit pixels
# ---------------------------------------------------------------------------------------------------


class _Image:
    """compute_metrics' validated inputs, and what several of its metrics share (each computed once)."""

    def __init__(self, estimate, reference, reference_stderr, mask, view_depth, maps) -> None:
        self.estimate: np.ndarray = estimate
        self.reference: np.ndarray = reference
        self.reference_stderr: np.ndarray = reference_stderr
        self.mask: np.ndarray = mask
        self.view_depth: np.ndarray | None = view_depth
        self.maps: dict[str, np.ndarray] | None = maps

    @cached_property
    def finite(self) -> np.ndarray:
        return np.isfinite(self.estimate)

    @cached_property
    def scored(self) -> np.ndarray:
        """The scored pixels: hit pixels whose estimate is a number. Non-finite ones are only counted."""
        return self.mask & self.finite

    @cached_property
    def r(self) -> np.ndarray:
        return self.reference[self.scored]

    @cached_property
    def error(self) -> np.ndarray:
        return self.estimate[self.scored] - self.r

    @cached_property
    def mse(self) -> float:
        return _mean(self.error**2)

    @cached_property
    def filled(self) -> tuple[np.ndarray, np.ndarray] | None:
        """The filled estimate and reference of the windowed metrics; None when nothing is scored."""
        if not np.any(self.scored):
            return None
        return _filled_images(self.estimate, self.reference, self.mask, self.finite)

    @cached_property
    def regions(self) -> dict[str, np.ndarray | None]:
        return region_masks(self.mask, self.view_depth)

    def region_error(self, region: str) -> np.ndarray:
        """e - r over the region's hit pixels whose estimate is finite (empty without the region)."""
        region_mask = self.regions[region]
        if region_mask is None:
            return np.empty(0)
        return self.estimate[region_mask & self.finite] - self.reference[region_mask & self.finite]


@metric("pixels", int, "hit pixels: the mask (hit in both the G-buffer and the reference)")
def _pixels(s: _Image) -> int:
    return int(np.count_nonzero(s.mask))


@metric("nan_count", int, "hit pixels whose estimate is not finite (NaN or inf): counted, not scored")
def _nan_count(s: _Image) -> int:
    return int(np.count_nonzero(s.mask & ~s.finite))


@metric("out_of_range_count", int, "scored pixels whose estimate is outside [0, 1] (still scored)")
def _out_of_range_count(s: _Image) -> int:
    return int(np.count_nonzero(s.scored & ((s.estimate < 0.0) | (s.estimate > 1.0))))


@metric("rmse", float, "sqrt(mean((e - r)^2)) over the scored pixels (hit, estimate finite)")
def _rmse_metric(s: _Image) -> float:
    return math.sqrt(s.mse) if math.isfinite(s.mse) else math.nan


@metric("mae", float, "mean(abs(e - r)) over the scored pixels")
def _mae(s: _Image) -> float:
    return _mean(np.abs(s.error))


@metric("bias", float, "mean(e - r) over the scored pixels: negative means the method over-darkens")
def _bias(s: _Image) -> float:
    return _mean(s.error)


@metric("mse", float, "mean((e - r)^2) over the scored pixels")
def _mse(s: _Image) -> float:
    return s.mse


@metric(
    "mse_debiased",
    float,
    "mse - mean(stderr^2) over the scored pixels: the MSE against the true AO, less the reference's "
    "variance (negative: below what the reference resolves)",
)
def _mse_debiased(s: _Image) -> float:
    # The reference is r_hat = r + noise with Var(noise) = stderr^2, independent of the method, so
    # E[(e - r_hat)^2] = (e - r)^2 + stderr^2: the measured MSE is inflated by the reference's variance.
    # Subtracting the mean stderr^2 over the same pixels estimates the MSE against the true AO. Nothing is
    # clipped: for a method closer to the truth than the reference's noise the difference is a small
    # number of either sign (the sampling error of both means), and a negative value says exactly that:
    # the error is below what this reference can resolve. (The reference's stderr carries a 1/N^2 floor
    # term, so it slightly overstates the variance; and an estimate that shares the reference's random
    # numbers, e.g. `pathtraced` with the reference's seed, breaks the independence assumption.)
    return s.mse - _mean(s.reference_stderr[s.scored] ** 2)


@metric("noise_floor", float, "sqrt(mean(stderr^2)) over the hit pixels: RMSEs below it cannot be resolved")
def _noise_floor(s: _Image) -> float:
    # over all hit pixels, whatever the method: the reference's own
    return math.sqrt(_mean(s.reference_stderr[s.mask] ** 2)) if np.any(s.mask) else math.nan


@metric("relmse", float, f"mean((e - r)^2 / (r^2 + {RELMSE_EPSILON:g})) over the scored pixels: relative MSE")
def _relmse(s: _Image) -> float:
    return _mean(s.error**2 / (s.r**2 + RELMSE_EPSILON))


@metric("psnr", float, f"10 log10(R^2 / mse) in dB, data range R = {DATA_RANGE:g} (inf for a perfect estimate)")
def _psnr_metric(s: _Image) -> float:
    return _psnr(s.mse)


@metric(
    "ssim",
    float,
    f"mean of scikit-image's SSIM map (Wang et al. 2004; {SSIM_WIN_SIZE}x{SSIM_WIN_SIZE} window, data range "
    f"{DATA_RANGE:g}) over the scored pixels, background filled from the nearest hit pixel",
)
def _ssim_metric(s: _Image) -> float:
    return math.nan if s.filled is None else _ssim(*s.filled, s.scored)


@metric(
    "flip",
    float,
    "mean LDR-FLIP (Andersson et al. 2020, flip-evaluator) of the grey images over the scored pixels; "
    "computed only where the experiment's metrics: names it (or is all), NaN elsewhere and without flip-evaluator",
)
def _flip_metric(s: _Image) -> float:
    return math.nan if s.filled is None else _flip(*s.filled, s.scored, s.maps)


@region_metric("pixels", int, "hit pixels in {region}")
def _region_pixels(s: _Image, region: str) -> int:
    region_mask = s.regions[region]
    return 0 if region_mask is None else int(np.count_nonzero(region_mask))


@region_metric("rmse", float, "sqrt(mean((e - r)^2)) over the region's scored pixels")
def _region_rmse(s: _Image, region: str) -> float:
    return _rmse(s.region_error(region))


@region_metric("mae", float, "mean(abs(e - r)) over the region's scored pixels")
def _region_mae(s: _Image, region: str) -> float:
    return _mean(np.abs(s.region_error(region)))


@region_metric("bias", float, "mean(e - r) over the region's scored pixels")
def _region_bias(s: _Image, region: str) -> float:
    return _mean(s.region_error(region))


@metric(
    "rmse_flat",
    float,
    "the RMSE of the best flat image (the reference's mean) over the scored pixels: the baseline an estimate must "
    "beat to say where the occlusion is",
)
def _rmse_flat(s: _Image) -> float:
    # The best constant image's RMSE is the reference's standard deviation over the pixels. On a view that
    # is nearly flat (an open floor) every light image scores a small RMSE, and a power remap A^p reaches an
    # almost flat image as p -> 0 (rmse_calibrated): an error compares with this baseline, not with 0
    # (docs/metrics.md, "Scoring against the right reference").
    r = s.r.astype(np.float64)
    return math.nan if r.size == 0 else math.sqrt(_mean((r - r.mean()) ** 2))


# ---------------------------------------------------------------------------------------------------
# native_metrics: against the reference of the method's own AO definition
# ---------------------------------------------------------------------------------------------------


class _Native:
    """native_metrics' inputs: e - r_native over the pixels hit in both whose estimate is finite."""

    def __init__(self, estimate: np.ndarray, reference: np.ndarray, mask: np.ndarray) -> None:
        scored = mask & np.isfinite(estimate)
        self.error: np.ndarray = estimate[scored].astype(np.float64) - reference[scored]


_NATIVE = "against the reference of the definition the method estimates"


@metric("rmse_native", float, f"sqrt(mean((e - r)^2)) {_NATIVE}", "native")
def _rmse_native(s: _Native) -> float:
    return _rmse(s.error)


@metric("mae_native", float, f"mean(abs(e - r)) {_NATIVE}", "native")
def _mae_native(s: _Native) -> float:
    return _mean(np.abs(s.error))


@metric("bias_native", float, f"mean(e - r) {_NATIVE}", "native")
def _bias_native(s: _Native) -> float:
    return _mean(s.error)


# ---------------------------------------------------------------------------------------------------
# calibrated_metrics: an obscurance after the best global power
# ---------------------------------------------------------------------------------------------------


class _Calibration:
    """calibrated_metrics' inputs and the best power of the remap A' = A^p (A clipped to [0, 1]).

    Practitioners ship such ad-hoc powers, so the remap separates how well a method ranks occlusion
    from how it is scaled (docs/metrics.md, "Scoring against the right reference"). p is found on a
    grid of 97 powers over CALIBRATION_POWER_RANGE (log scale), refined by golden-section search
    around the best grid point."""

    def __init__(self, estimate: np.ndarray, reference: np.ndarray, mask: np.ndarray) -> None:
        scored = mask & np.isfinite(estimate)
        self.a: np.ndarray = np.clip(estimate[scored].astype(np.float64), 0.0, 1.0)
        self.r: np.ndarray = reference[scored].astype(np.float64)
        # The search raises A to 177 powers. Many images hold few distinct values (under a hundred for
        # HBAO 4 x 4 over 11,000 pixels): there each power is taken of those and gathered back, the same
        # A^p element for element (power is elementwise), for a fraction of the pow calls. Where most
        # values are distinct the gather would cost more than it saves, and A itself is raised.
        values, where = np.unique(self.a, return_inverse=True)
        self._values: np.ndarray = values if 2 * values.size < self.a.size else self.a
        self._where: np.ndarray | None = where.ravel() if 2 * values.size < self.a.size else None

    def mse(self, log_p: float) -> float:
        # np.mean's own steps (the pairwise sum, then one division by the count) without its checks,
        # which cost as much as the arithmetic over a small view; in place, the same values
        d = self._values ** (2.0**log_p)
        if self._where is not None:
            d = np.take(d, self._where)
        elif d is self._values:  # never written to in place
            d = d.copy()
        np.subtract(d, self.r, out=d)
        np.multiply(d, d, out=d)
        return float(np.add.reduce(d)) / d.size if d.size else math.nan

    @cached_property
    def log_p(self) -> float | None:
        """log2 of the best power; None when nothing is scored."""
        if self.a.size == 0:
            return None
        lo, hi = (math.log2(x) for x in CALIBRATION_POWER_RANGE)
        grid = np.linspace(lo, hi, 97)
        best = int(np.argmin([self.mse(x) for x in grid]))
        left, right = grid[max(best - 1, 0)], grid[min(best + 1, len(grid) - 1)]
        ratio = (math.sqrt(5.0) - 1.0) / 2.0
        for _ in range(40):  # golden-section search: the bracket shrinks to 0.618^40 of a grid step
            x1, x2 = right - ratio * (right - left), left + ratio * (right - left)
            if self.mse(x1) <= self.mse(x2):
                right = x2
            else:
                left = x1
        return (left + right) / 2.0


_POWERS = (
    f"p in [1/{1 / CALIBRATION_POWER_RANGE[0]:g}, {CALIBRATION_POWER_RANGE[1]:g}]: a log grid, then golden section"
)


@metric("rmse_calibrated", float, f"the RMSE after the best global remap A' = A^p ({_POWERS})", "calibrated")
def _rmse_calibrated(s: _Calibration) -> float:
    return math.nan if s.log_p is None else math.sqrt(s.mse(s.log_p))


@metric("calibration_power", float, "that best power p", "calibrated")
def _calibration_power(s: _Calibration) -> float:
    return math.nan if s.log_p is None else 2.0**s.log_p


# ---------------------------------------------------------------------------------------------------
# heightfield_metrics: against the height-field reference, the bound of depth-buffer methods
# ---------------------------------------------------------------------------------------------------


class _Heightfield:
    """heightfield_metrics' inputs over ``mask`` (hit in the G-buffer and in both references): the error
    against the height-field reference, the AO definition traced against the depth buffer with the
    reference's thickness assumption: the best answer any depth-buffer method making that assumption
    could reach. It is not a part of the method's error: a method need not make that assumption (a
    horizon method's falloff is evaluated at the sample's 3-D distance, so it never counts the halo an
    infinitely thick height field puts behind a silhouette), and ``rmse_hf`` can exceed ``rmse``. The
    parts that add up to ``mse`` are the split's (``split_metrics``; docs/metrics.md, "The error split").
    Also the view's height-field gap (height-field reference against the path-traced one) and the pixels
    where the two references differ by more than REPRESENTATION_THRESHOLD."""

    def __init__(self, estimate: np.ndarray, heightfield: np.ndarray, reference: np.ndarray, mask: np.ndarray):
        self.finite: np.ndarray = mask & np.isfinite(estimate)
        self.to_hf: np.ndarray = estimate[self.finite].astype(np.float64) - heightfield[self.finite]
        self.repr_error: np.ndarray = (heightfield - reference)[mask]
        self.representation: np.ndarray = mask & (np.abs(heightfield - reference) > REPRESENTATION_THRESHOLD)
        self.error: np.ndarray = estimate.astype(np.float64) - reference  # against the path-traced reference


@metric(
    "rmse_hf",
    float,
    "sqrt(mean((e - r_hf)^2)) against the height-field reference (the bound of depth-buffer methods with its "
    "thickness assumption; not a part of the error split)",
    "heightfield",
)
def _rmse_hf(s: _Heightfield) -> float:
    return _rmse(s.to_hf)


@metric("mae_hf", float, "mean(abs(e - r_hf))", "heightfield")
def _mae_hf(s: _Heightfield) -> float:
    return _mean(np.abs(s.to_hf))


@metric("bias_hf", float, "mean(e - r_hf)", "heightfield")
def _bias_hf(s: _Heightfield) -> float:
    return _mean(s.to_hf)


@metric(
    "repr_rmse",
    float,
    "sqrt(mean((r_hf - r)^2)): how far that bound is from the mesh; no depth-buffer method with the "
    "height field's thickness assumption gets closer on average (not a part of the error split)",
    "heightfield",
)
def _repr_rmse(s: _Heightfield) -> float:
    return _rmse(s.repr_error)


@metric(
    "repr_pixels",
    int,
    f"pixels where abs(r_hf - r) > {REPRESENTATION_THRESHOLD:g}: the representation mask",
    "heightfield",
)
def _repr_pixels(s: _Heightfield) -> int:
    return int(np.count_nonzero(s.representation))


@metric(
    "rmse_repr_in",
    float,
    "sqrt(mean((e - r)^2)) over the representation mask's pixels whose estimate is finite",
    "heightfield",
)
def _rmse_repr_in(s: _Heightfield) -> float:
    return _rmse(s.error[s.representation & s.finite])


@metric("rmse_repr_out", float, "sqrt(mean((e - r)^2)) over the other pixels whose estimate is finite", "heightfield")
def _rmse_repr_out(s: _Heightfield) -> float:
    return _rmse(s.error[~s.representation & s.finite])


# ---------------------------------------------------------------------------------------------------
# split_metrics: the error split against the setting's converged limit
# ---------------------------------------------------------------------------------------------------


class _Split:
    """split_metrics' inputs over the scored pixels of compute_metrics (``mask`` & finite estimate),
    so that mse = rmse_sampling^2 + rmse_model^2 + mse_cross exactly: with e - r = (e - l) + (l - r),
    mean((e - r)^2) = mean((e - l)^2) + mean((l - r)^2) + 2 mean((e - l)(l - r)) (docs/metrics.md,
    "The error split"). A limit that is not finite on a scored pixel gives NaN parts (the identity
    could not hold); ``info`` is the limit's record (aobench/experiment/execute/limit.py)."""

    def __init__(self, estimate, limit, reference, mask, info: Mapping[str, Any]) -> None:
        estimate = np.asarray(estimate, dtype=np.float64)  # float64 as compute_metrics reads it
        scored = np.asarray(mask, dtype=bool) & np.isfinite(estimate)
        e = estimate[scored]
        lim = np.asarray(limit, dtype=np.float64)[scored]
        r = np.asarray(reference, dtype=np.float64)[scored]
        self.valid: bool = bool(np.all(np.isfinite(lim)))
        self.sampling: np.ndarray = e - lim
        self.model: np.ndarray = lim - r
        self.info = info

    def mean(self, values: np.ndarray) -> float:
        return _mean(values) if self.valid else math.nan


@metric(
    "rmse_sampling",
    float,
    "sqrt(mean((e - l)^2)) against the setting's converged limit l (the same method at converged sample "
    "counts): what more samples would buy",
    "split",
)
def _rmse_sampling(s: _Split) -> float:
    mse = s.mean(s.sampling**2)
    return math.sqrt(mse) if math.isfinite(mse) else math.nan


@metric(
    "rmse_model",
    float,
    "sqrt(mean((l - r)^2)): the limit against the mesh reference, what no sample count fixes",
    "split",
)
def _rmse_model(s: _Split) -> float:
    mse = s.mean(s.model**2)
    return math.sqrt(mse) if math.isfinite(mse) else math.nan


@metric(
    "mse_cross",
    float,
    "2 mean((e - l)(l - r)), so that mse = rmse_sampling^2 + rmse_model^2 + mse_cross exactly",
    "split",
)
def _mse_cross(s: _Split) -> float:
    return 2.0 * s.mean(s.sampling * s.model)


@metric(
    "limit_change",
    float,
    "RMS change of the limit's last doubling of samples over the scored pixels: below noise_floor when it converged",
    "split",
)
def _limit_change(s: _Split) -> float:
    return float(s.info.get("change", math.nan))


@metric(
    "limit_converged",
    int,
    "1 when the last doubling changed the limit by less than noise_floor; 0 when the sample counts reached "
    "their range maximum and the seeds their cap first (the last rung is the limit)",
    "split",
)
def _limit_converged(s: _Split) -> int:
    return int(bool(s.info.get("converged", False)))


@metric(
    "limit_scale",
    int,
    "the limit's sample counts as a factor of the method's declared defaults, before clamping to their "
    "ranges (the counts themselves: the limit's store entry, params)",
    "split",
)
def _limit_scale(s: _Split) -> int:
    return int(s.info.get("scale", 1))


@metric("limit_seeds", int, "renders with consecutive seeds averaged into the limit (1: one seed)", "split")
def _limit_seeds(s: _Split) -> int:
    return int(s.info.get("seeds", 1))


METRICS: Mapping[str, Metric] = _build_registry()
"""Every metric by column name, in the order of the results table's score columns."""


def columns(family: str) -> tuple[str, ...]:
    """The columns of one family of FAMILIES, in order."""
    if family not in FAMILIES:
        raise KeyError(f"unknown metric family {family!r} (known: {', '.join(FAMILIES)})")
    return tuple(name for name, m in METRICS.items() if m.family == family)


METRIC_COLUMNS: tuple[str, ...] = columns("image")
"""Every key ``compute_metrics`` returns, in a stable order: the metrics an experiment's ``metrics:`` chooses from."""

NATIVE_COLUMNS: tuple[str, ...] = columns("native")
CALIBRATED_COLUMNS: tuple[str, ...] = columns("calibrated")
HEIGHTFIELD_COLUMNS: tuple[str, ...] = columns("heightfield")
SPLIT_COLUMNS: tuple[str, ...] = columns("split")

INTEGER_COLUMNS: frozenset[str] = frozenset(name for name, m in METRICS.items() if m.dtype is int)
"""The columns that hold counts (Python ints); every other column is a Python float."""


def score_columns(chosen: tuple[str, ...] | None = None) -> tuple[str, ...]:
    """The results table's score columns in order: the ``compute_metrics`` ones in ``chosen`` (default
    every one), then every column of the other families (NaN where they do not apply)."""
    return tuple(name for name, m in METRICS.items() if m.family != "image" or chosen is None or name in chosen)


ON_REQUEST: tuple[str, ...] = ("flip",)
"""The ``compute_metrics`` columns computed only where an experiment's ``metrics:`` names them (or is
``all``), NaN elsewhere: FLIP costs more per row than every other metric together (docs/measurements.md,
"FLIP only where it is read (2026-12-24)"), and the report computes it for the rows it shows (aobench/report/flip.py)."""


def _score(family: str, inputs: Any, without: Collection[str] = ()) -> dict[str, float | int]:
    """Every metric of ``family`` over ``inputs``, in column order; those in ``without`` NaN, not computed."""
    out: dict[str, float | int] = {}
    for name in columns(family):  # a loop, not a comprehension: _warn_no_flip's stacklevel counts frames
        out[name] = math.nan if name in without else METRICS[name].compute(inputs)
    return out


# ---------------------------------------------------------------------------------------------------
# The family functions
# ---------------------------------------------------------------------------------------------------


def compute_metrics(
    estimate: np.ndarray,
    reference: np.ndarray,
    reference_stderr: np.ndarray,
    mask: np.ndarray,
    view_depth: np.ndarray | None = None,
    maps: dict[str, np.ndarray] | None = None,
    without: Collection[str] = (),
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
    ``without``: columns of ``METRIC_COLUMNS`` left NaN, not computed (the worker passes the
    ``ON_REQUEST`` metrics the experiment did not ask for; docs/metrics.md, "Metrics").
    """
    unknown = sorted(set(without) - set(METRIC_COLUMNS))
    if unknown:
        raise ValueError(f"without: unknown metrics {unknown} (known: {list(METRIC_COLUMNS)})")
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
    return _score("image", _Image(estimate, reference, reference_stderr, mask, depth, maps), without)


def native_metrics(estimate: np.ndarray, reference: np.ndarray, mask: np.ndarray) -> dict[str, float | int]:
    """``NATIVE_COLUMNS`` of ``estimate`` against another definition's ``reference`` over the ``mask``
    pixels (hit in both) whose estimate is finite."""
    return _score("native", _Native(estimate, reference, mask))


def calibrated_metrics(estimate: np.ndarray, reference: np.ndarray, mask: np.ndarray) -> dict[str, float | int]:
    """``CALIBRATED_COLUMNS``: the shape error of an obscurance estimate, the RMSE after the best global
    remap A' = A^p (A clipped to [0, 1]) over the view, and that p (``_Calibration``)."""
    return _score("calibrated", _Calibration(estimate, reference, mask))


def heightfield_metrics(
    estimate: np.ndarray, heightfield: np.ndarray, reference: np.ndarray, mask: np.ndarray
) -> dict[str, float | int]:
    """The error decomposition (HEIGHTFIELD_COLUMNS) over ``mask``: pixels hit in the G-buffer and
    in both references (``_Heightfield``)."""
    return _score("heightfield", _Heightfield(estimate, heightfield, reference, mask))


def split_metrics(
    estimate: np.ndarray, limit: np.ndarray, reference: np.ndarray, mask: np.ndarray, info: Mapping[str, Any]
) -> dict[str, float | int]:
    """SPLIT_COLUMNS: ``estimate`` against its converged ``limit`` and the limit against ``reference``,
    over the ``mask`` pixels (the mask compute_metrics was given) whose estimate is finite, so that the
    parts add up to compute_metrics' ``mse`` (``_Split``); ``info``: the limit's record (converged,
    change, scale, seeds)."""
    return _score("split", _Split(estimate, limit, reference, mask, info))


# ---------------------------------------------------------------------------------------------------
# The metric table of docs/metrics.md
# ---------------------------------------------------------------------------------------------------

TABLE_START = "<!-- metrics-table:start -->"
TABLE_END = "<!-- metrics-table:end -->"
TABLE_NOTE = (
    "<!-- Generated from the registry aobench.metrics.METRICS (tests/test_metrics.py checks it): edit the "
    "registry, then run .venv/bin/python -c 'import aobench.metrics as m; m.write_metrics_table()' -->"
)
TABLE_LEGEND = (
    "e: the method's accessibility; r: the path-traced reference's, of the experiment's AO definition; "
    "stderr: the reference's per-pixel standard error; r_hf: the height-field reference's; l: the setting's "
    "converged limit's (docs/metrics.md, 'The error split'). Hit pixels: hit "
    "in both the G-buffer and the reference; scored pixels: the hit pixels whose estimate is finite. A "
    "column with no pixels to score is NaN (a count is 0). Which rows have each function's columns:"
)


def metrics_table() -> str:
    """The registry as Markdown: one row per metric (column, dtype, family function, region, meaning),
    then one line per family saying which rows have its columns."""

    def cell(text: str) -> str:
        return text.replace("|", "\\|")

    lines = ["| column | dtype | computed by | region | meaning |", "| --- | --- | --- | --- | --- |"]
    for m in METRICS.values():
        region = f"`{m.region}`" if m.region else ""
        lines.append(
            f"| `{m.name}` | {m.pandas_dtype} | `{FAMILIES[m.family].function}` | {region} | {cell(m.meaning)} |"
        )
    lines += ["", TABLE_LEGEND, ""]
    lines += [f"- `{f.function}`: {cell(f.rows)}." for f in FAMILIES.values()]
    return "\n".join(lines)


def replace_metrics_table(text: str) -> str:
    """``text`` with what lies between TABLE_START and TABLE_END replaced by ``metrics_table()``."""
    start, end = text.find(TABLE_START), text.find(TABLE_END)
    if start < 0 or end < start:
        raise ValueError(f"no {TABLE_START} ... {TABLE_END} block")
    return f"{text[: start + len(TABLE_START)]}\n{TABLE_NOTE}\n\n{metrics_table()}\n{text[end:]}"


def write_metrics_table(path: str | Path = "docs/metrics.md") -> None:
    """Regenerates the table between the markers of ``path`` (docs/metrics.md) from the registry."""
    path = Path(path)
    path.write_text(replace_metrics_table(path.read_text(encoding="utf-8")), encoding="utf-8")


# ---------------------------------------------------------------------------------------------------
# Regions and FLIP
# ---------------------------------------------------------------------------------------------------


def region_masks(mask: np.ndarray, view_depth: np.ndarray | None) -> dict[str, np.ndarray | None]:
    """The pixel sets of the regions (subsets of ``mask``), by name in ``REGIONS``; the depth regions
    (``edges``, ``far``) are None when ``view_depth`` is None."""
    mask = np.asarray(mask, dtype=bool)
    depth = None if view_depth is None else np.asarray(view_depth, dtype=np.float64)
    regions = _per_view("regions", _region_masks, mask, depth)
    return {name: None if region is None else region.copy() for name, region in regions.items()}


def _region_masks(mask: np.ndarray, depth: np.ndarray | None) -> dict[str, np.ndarray | None]:
    regions: dict[str, np.ndarray | None] = {"edges": None, "far": None, "border": _border(mask.shape) & mask}
    if depth is not None:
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


def _rmse(error: np.ndarray) -> float:
    mse = _mean(error**2)
    return math.sqrt(mse) if math.isfinite(mse) else math.nan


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
    filled_reference = _per_view("filled reference", _filled_reference, reference, mask).copy()
    filled_estimate = np.where(mask & finite, estimate, filled_reference)
    return filled_estimate, filled_reference


def _filled_reference(reference: np.ndarray, mask: np.ndarray) -> np.ndarray:
    """The reference with every pixel off ``mask`` given the value of the nearest hit pixel."""
    from scipy import ndimage  # scipy is a dependency of scikit-image

    # For every pixel, the index of the nearest hit pixel (itself for a hit pixel).
    nearest = ndimage.distance_transform_edt(~mask, return_distances=False, return_indices=True)
    return reference[nearest[0], nearest[1]]


# What every row of a view computes again from the same arrays (its mask, reference and depth: the
# regions, the filled reference), kept by a digest of those arrays' bytes, dtypes and shapes, so a row
# gets exactly what computing it again would give. A run scores its rows view by view; a few views'
# worth is kept, the oldest dropped first.
_VIEW_CACHE: dict[bytes, Any] = {}
_VIEW_CACHE_SIZE = 16


def _per_view(what: str, compute: Callable[..., Any], *arrays: np.ndarray | None) -> Any:
    """``compute(*arrays)``, from _VIEW_CACHE when the same arrays were seen (callers copy what they
    hand on: the cached value is never written to)."""
    digest = hashlib.blake2b(what.encode(), digest_size=20)
    for a in arrays:
        if a is None:
            digest.update(b"\0none")
            continue
        a = np.ascontiguousarray(a)
        digest.update(f"\0{a.dtype.str}{a.shape}".encode())
        digest.update(a.data)
    key = digest.digest()
    value = _VIEW_CACHE.get(key)
    if value is None:
        value = compute(*arrays)
        while len(_VIEW_CACHE) >= _VIEW_CACHE_SIZE:
            _VIEW_CACHE.pop(next(iter(_VIEW_CACHE)))
        _VIEW_CACHE[key] = value
    return value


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
        stacklevel=5,  # compute_metrics: _warn_no_flip < _flip < _flip_metric < _score < compute_metrics
    )
