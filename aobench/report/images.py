"""Image grids from the stored accessibility images: the reference, each method at its best and its
default setting, signed error maps, and the composite view with a perceptual difference map.

The composite is what the seed report shows: the rasterized colour multiplied by the ambient
occlusion. aobench's scenes declare no materials and a run stores no colour, so the albedo is one
constant colour (``ALBEDO_SRGB``), multiplied in linear light. The perceptual difference is
CIEDE2000 between the composite with the method's accessibility and the composite with the
reference's, each decoded from sRGB by colour-science (BRIEF section 1: colour-science for sRGB
transfer functions and perceptual colour difference).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

# A warm clay (sRGB-encoded), a mid-tone so that both darkening and brightening errors of the
# accessibility change the colour visibly; a white albedo would clip brightening at 1.
ALBEDO_SRGB = (0.80, 0.62, 0.48)

# The signed error's colour bar spans +-(this percentile of |error| over every map of the grid),
# shared by the row so the maps compare; larger errors saturate (the bar's arrows say so). The
# 99th, not the maximum: a few silhouette pixels with errors near 1 would otherwise wash the rest out.
ERROR_PERCENTILE = 99.0
MIN_ERROR_RANGE = 1e-3  # a perfect method still gets a readable bar
DELTA_E_PERCENTILE = 99.0
MIN_DELTA_E_RANGE = 1.0  # about one just-noticeable difference

# Background (no geometry) is never scored; it is drawn in a colour none of the maps uses.
# Pale green: not a grey (accessibility), and on none of RdBu (red, white, blue), magma (black, purple,
# orange, pale yellow) or the clay composite, so no pixel value can pass for background.
BACKGROUND = "#cfe8cf"
ERROR_CMAP = "RdBu"  # diverging: red where the method is darker than the reference, blue brighter
DELTA_E_CMAP = "magma"


@dataclass
class Cell:
    """One column of a grid: a label and an accessibility image (None when its file is missing)."""

    label: str
    accessibility: np.ndarray | None
    note: str = ""  # stored metric and time, shown under the label


def load_accessibility(path: Path) -> np.ndarray | None:
    if not path.is_file():
        return None
    try:
        with np.load(path, allow_pickle=False) as data:
            return np.asarray(data["accessibility"], dtype=np.float64)
    except (OSError, KeyError, ValueError):
        return None


def load_reference(path: Path) -> dict[str, np.ndarray] | None:
    if not path.is_file():
        return None
    try:
        with np.load(path, allow_pickle=False) as data:
            return {k: np.asarray(data[k]) for k in data.files if k != "metadata"}
    except (OSError, ValueError):
        return None


def signed_error(estimate: np.ndarray, reference: np.ndarray, mask: np.ndarray) -> np.ndarray:
    """estimate - reference on hit pixels with a finite estimate (negative: the method over-darkens);
    NaN elsewhere."""
    hit = mask & np.isfinite(estimate) & np.isfinite(reference)
    return np.where(hit, estimate - reference, np.nan)


def composite_srgb(accessibility: np.ndarray, albedo_srgb=ALBEDO_SRGB) -> np.ndarray:
    """albedo x accessibility, sRGB-encoded (H x W x 3 in [0, 1]); NaN on background.

    The albedo is decoded to linear light, scaled by the accessibility (clipped to [0, 1], as a
    display would show it) and encoded back: shading multiplies light, not sRGB code values."""
    import colour

    linear_albedo = colour.cctf_decoding(np.asarray(albedo_srgb, dtype=np.float64), function="sRGB")
    a = np.clip(accessibility, 0.0, 1.0)[..., None]
    out = colour.cctf_encoding(linear_albedo * a, function="sRGB")
    out[~np.isfinite(accessibility)] = np.nan
    return out


def delta_e_2000(srgb_a: np.ndarray, srgb_b: np.ndarray) -> np.ndarray:
    """Per-pixel CIEDE2000 colour difference of two sRGB-encoded images (H x W x 3 in [0, 1]).

    Each is decoded from sRGB (IEC 61966-2-1) to linear RGB, taken to CIE XYZ with the sRGB
    primaries and to CIELAB under sRGB's D65 white (L* in [0, 100]); NaN where either is NaN."""
    import colour

    space = colour.RGB_COLOURSPACES["sRGB"]

    def lab(srgb: np.ndarray) -> np.ndarray:
        linear = colour.cctf_decoding(np.nan_to_num(np.asarray(srgb, dtype=np.float64)), function="sRGB")
        xyz = colour.RGB_to_XYZ(linear, space, illuminant=space.whitepoint, apply_cctf_decoding=False)
        return colour.XYZ_to_Lab(xyz, illuminant=space.whitepoint)

    bad = ~(np.isfinite(srgb_a).all(axis=-1) & np.isfinite(srgb_b).all(axis=-1))
    out = np.asarray(colour.delta_E(lab(srgb_a), lab(srgb_b), method="CIE 2000"), dtype=np.float64)
    out[bad] = np.nan
    return out


def symmetric_range(maps: list[np.ndarray], percentile: float = ERROR_PERCENTILE) -> float:
    values = np.concatenate([np.abs(m[np.isfinite(m)]) for m in maps]) if maps else np.array([])
    if not values.size:
        return MIN_ERROR_RANGE
    return max(float(np.percentile(values, percentile)), MIN_ERROR_RANGE)


@dataclass(frozen=True)
class GridStats:
    """Per column (after the reference) the mean CIEDE2000 over hit pixels; the colour bars' ranges."""

    mean_delta_e: list[float]
    error_range: float
    delta_e_range: float


def grid_figure(reference: dict[str, np.ndarray] | None, cells: list[Cell], title: str, footer: str):
    """Rows: accessibility, signed error (method - reference), composite (albedo x accessibility),
    CIEDE2000 of the composite against the reference's. Column 0 is the reference."""
    from matplotlib import colormaps

    from aobench.report.figures import new_figure, styled

    ref_acc = None if reference is None else np.asarray(reference["accessibility"], dtype=np.float64)
    ref_mask = None if reference is None else np.asarray(reference["mask"], dtype=bool)
    columns = [Cell("reference", ref_acc, "path traced"), *cells]
    shape = next((c.accessibility.shape for c in columns if c.accessibility is not None), (3, 4))
    errors: list[np.ndarray | None] = []
    composites: list[np.ndarray | None] = []
    delta_es: list[np.ndarray | None] = []
    ref_composite = composite_srgb(ref_acc) if ref_acc is not None else None
    for i, cell in enumerate(columns):
        acc = cell.accessibility
        composites.append(composite_srgb(acc) if acc is not None else None)
        if i == 0 or acc is None or ref_acc is None or acc.shape != ref_acc.shape:
            errors.append(None)
            delta_es.append(None)
            continue
        err = signed_error(acc, ref_acc, ref_mask)
        errors.append(err)
        de = delta_e_2000(composites[-1], ref_composite)
        de[~np.isfinite(err)] = np.nan
        delta_es.append(de)
    error_range = symmetric_range([e for e in errors if e is not None])
    de_values = [d for d in delta_es if d is not None]
    de_range = (
        max(symmetric_range(de_values, DELTA_E_PERCENTILE), MIN_DELTA_E_RANGE) if de_values else MIN_DELTA_E_RANGE
    )
    mean_de = [float(np.nanmean(d)) if d is not None and np.isfinite(d).any() else math.nan for d in delta_es[1:]]

    grey = colormaps["gray"].with_extremes(bad=BACKGROUND)
    diverging = colormaps[ERROR_CMAP].with_extremes(bad=BACKGROUND)
    sequential = colormaps[DELTA_E_CMAP].with_extremes(bad=BACKGROUND)
    n = len(columns)
    h, w = shape
    cell_w = 1.75
    cell_h = cell_w * h / w
    with styled():
        fig = new_figure(cell_w * n + 1.1, (cell_h + 0.42) * 4 + 0.7)
        axes = fig.subplots(4, n, squeeze=False)
        row_names = (
            "accessibility",
            "signed error\n(method - reference)",
            "composite\n(albedo x A)",
            "CIEDE2000\nvs reference",
        )
        images = [None, None, None, None]
        for j, cell in enumerate(columns):
            for r in range(4):
                ax = axes[r][j]
                ax.set_xticks([])
                ax.set_yticks([])
                ax.set_facecolor(BACKGROUND)
                if j == 0:
                    ax.set_ylabel(row_names[r], fontsize=7)
            label = cell.label + (f"\n{cell.note}" if cell.note else "")
            axes[0][j].set_title(label, fontsize=6.5)
            if cell.accessibility is None:
                for r in range(4):
                    _blank(axes[r][j], shape, "image missing")
                continue
            images[0] = axes[0][j].imshow(cell.accessibility, cmap=grey, vmin=0.0, vmax=1.0, interpolation="nearest")
            if errors[j] is not None:
                images[1] = axes[1][j].imshow(
                    errors[j], cmap=diverging, vmin=-error_range, vmax=error_range, interpolation="nearest"
                )
                images[3] = axes[3][j].imshow(
                    delta_es[j], cmap=sequential, vmin=0.0, vmax=de_range, interpolation="nearest"
                )
                axes[3][j].set_xlabel(f"mean {mean_de[j - 1]:.3g}", fontsize=6.5)
            else:
                text = "the reference" if j == 0 else "no reference"
                for r in (1, 3):
                    _blank(axes[r][j], shape, text)
            comp = composites[j]
            rgba = np.concatenate([np.nan_to_num(comp), np.isfinite(comp).all(axis=-1, keepdims=True)], axis=-1)
            axes[2][j].imshow(np.clip(rgba, 0.0, 1.0), interpolation="nearest")
        bars = (
            (0, "accessibility", "neither"),
            (1, f"error, ±{error_range:.3g} ({ERROR_PERCENTILE:g}th pct of |error|)", "both"),
            (3, f"CIEDE2000 (0 to {de_range:.3g})", "max"),
        )
        for r, label, extend in bars:
            if images[r] is not None:
                bar = fig.colorbar(images[r], ax=list(axes[r]), shrink=0.9, extend=extend, pad=0.01)
                bar.set_label(label, fontsize=6)
                bar.ax.tick_params(labelsize=6)
        fig.suptitle(title, fontsize=9)
        # supxlabel, not fig.text: the constrained layout makes room for it below the grid.
        fig.supxlabel(footer, fontsize=6, x=0.01, ha="left")
    return fig, GridStats(mean_de, error_range, de_range)


def _blank(ax, shape: tuple[int, int], text: str) -> None:
    """A cell with nothing to show: the image's shape in the background colour (so the row keeps its
    aspect), and why it is empty."""
    from matplotlib.colors import ListedColormap

    ax.imshow(np.zeros(shape), cmap=ListedColormap([BACKGROUND]), vmin=0.0, vmax=1.0)
    ax.text(0.5, 0.5, text, ha="center", va="center", fontsize=7, transform=ax.transAxes)
