"""Image grids from the stored accessibility images: the reference, each method at its best and its
default setting, signed error and FLIP maps, each method's worst region at native resolution, and the
composite view with a perceptual difference map. The signed error's and CIEDE2000's colour bars are
shared by every view of a report (``aobench report --error-scale per-view`` gives each its own).

The composite is what the seed report shows: the rasterized colour multiplied by the ambient
occlusion. aobench's scenes declare no materials and a run stores no colour, so the albedo is one
constant colour (``ALBEDO_SRGB``), multiplied in linear light. The perceptual difference is
CIEDE2000 between the composite with the method's accessibility and the composite with the
reference's, each decoded from sRGB (IEC 61966-2-1) to CIELAB, with the formula as Sharma, Wu and
Dalal (2005) write it out, in NumPy (docs/reports.md, "Reports").
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

if TYPE_CHECKING:
    from aobench.report.flip import FlipCache

# A warm clay (sRGB-encoded), a mid-tone so that both darkening and brightening errors of the
# accessibility change the colour visibly; a white albedo would clip brightening at 1.
ALBEDO_SRGB = (0.80, 0.62, 0.48)

# The signed error's colour bar spans +-(this percentile of |error| over every map of every grid),
# shared by every view so the maps compare; larger errors saturate (the bar's arrows say so). The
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
    flip: np.ndarray | None = None  # the worker's FLIP map of this run (results.flip_map_file), if stored


class DamagedFile(Exception):
    """A file of the run folder that is there but cannot be read whole (docs/reports.md, "Damaged run folders")."""

    def __init__(self, path: Path, why: str) -> None:
        super().__init__(f"{path}: {why}")
        self.path = path
        self.why = why


def read_npz(
    path: Path, arrays: tuple[str, ...], others: bool = False
) -> tuple[dict[str, np.ndarray], dict[str, str]] | None:
    """The arrays ``arrays`` of an .npz, each read whole (so zip checks its CRC-32), and with ``others``
    every other array but ``metadata``: (arrays, what is wrong with each of those others that could
    not be read, by name). None when there is no such file; DamagedFile when it is there but is no file, cannot be
    opened, or one of ``arrays`` is missing or unreadable or they are not images of one shape."""
    if not path.exists() and not path.is_symlink():
        return None
    if not path.is_file():
        raise DamagedFile(path, "a folder, not a file" if path.is_dir() else "not a regular file")
    out: dict[str, np.ndarray] = {}
    bad: dict[str, str] = {}
    try:
        with np.load(path, allow_pickle=False) as data:
            absent = [a for a in arrays if a not in data.files]
            if absent:
                raise DamagedFile(path, f"lacks the array(s) {', '.join(absent)}")
            for name in [*arrays, *(k for k in data.files if k not in arrays and k != "metadata" and others)]:
                try:
                    out[name] = np.asarray(data[name])
                except Exception as exc:  # one member's CRC-32, its zlib stream, its .npy header
                    if name in arrays:
                        raise
                    bad[name] = f"its array {name} is unreadable ({type(exc).__name__}: {exc})"
    except DamagedFile:
        raise
    except Exception as exc:  # np.load raises BadZipFile, EOFError, zlib.error, ValueError, OSError ...
        raise DamagedFile(path, f"not a readable .npz ({type(exc).__name__}: {exc})") from None
    shapes = {out[a].shape for a in arrays}
    if any(len(s) != 2 for s in shapes) or len(shapes) > 1:
        raise DamagedFile(path, f"arrays {', '.join(arrays)} are not images of one shape ({sorted(shapes)})")
    return out, bad


def load_accessibility(path: Path, array: str = "accessibility", on_damage=None) -> np.ndarray | None:
    """One image of an .npz as float64; None when missing or damaged (``on_damage`` is then called with
    what is wrong with it)."""
    try:
        read = read_npz(path, (array,))
    except DamagedFile as exc:
        if on_damage is not None:
            on_damage(exc.why)
        return None
    return None if read is None else np.asarray(read[0][array], dtype=np.float64)


def load_reference(path: Path, on_damage=None) -> dict[str, np.ndarray] | None:
    """A reference's (or height-field reference's) arrays; None when missing or when its accessibility
    or mask cannot be read (``on_damage`` is then called with what is wrong). Another array that cannot
    be read (spp, stderr) is left out of the dict, and ``on_damage`` called with what is wrong and
    that only it is left out."""
    try:
        read = read_npz(path, ("accessibility", "mask"), others=True)
    except DamagedFile as exc:
        if on_damage is not None:
            on_damage(exc.why)
        return None
    if read is None:
        return None
    arrays, bad = read
    if bad and on_damage is not None:
        on_damage("; ".join(bad.values()), f"its array(s) {', '.join(bad)} only (the rest of it is reported)")
    return arrays


def signed_error(estimate: np.ndarray, reference: np.ndarray, mask: np.ndarray) -> np.ndarray:
    """estimate - reference on hit pixels with a finite estimate (negative: the method over-darkens);
    NaN elsewhere."""
    hit = mask & np.isfinite(estimate) & np.isfinite(reference)
    return np.where(hit, estimate - reference, np.nan)


def srgb_decode(encoded: np.ndarray) -> np.ndarray:
    """sRGB code values in [0, 1] to linear light (IEC 61966-2-1)."""
    c = np.asarray(encoded, dtype=np.float64)
    return np.where(c <= 0.04045, c / 12.92, np.power((np.maximum(c, 0.04045) + 0.055) / 1.055, 2.4))


def srgb_encode(linear: np.ndarray) -> np.ndarray:
    """Linear light in [0, 1] to sRGB code values (IEC 61966-2-1)."""
    v = np.asarray(linear, dtype=np.float64)
    return np.where(v <= 0.0031308, 12.92 * v, 1.055 * np.power(np.maximum(v, 0.0031308), 1 / 2.4) - 0.055)


def composite_srgb(accessibility: np.ndarray, albedo_srgb=ALBEDO_SRGB) -> np.ndarray:
    """albedo x accessibility, sRGB-encoded (H x W x 3 in [0, 1]); NaN on background.

    The albedo is decoded to linear light, scaled by the accessibility (clipped to [0, 1], as a
    display would show it) and encoded back: shading multiplies light, not sRGB code values."""
    out = srgb_encode(composite_linear(accessibility, albedo_srgb))
    out[~np.isfinite(accessibility)] = np.nan
    return out


def composite_linear(accessibility: np.ndarray, albedo_srgb=ALBEDO_SRGB) -> np.ndarray:
    """albedo x accessibility in linear light (H x W x 3); NaN on background."""
    return srgb_decode(albedo_srgb) * np.clip(accessibility, 0.0, 1.0)[..., None]


# Linear sRGB to CIE XYZ as IEC 61966-2-1 publishes it; its rows sum to the D65 white, which is the
# reference white of CIELAB here, so sRGB white is L* = 100 and every grey has a* = b* = 0.
SRGB_TO_XYZ = np.array([[0.4124, 0.3576, 0.1805], [0.2126, 0.7152, 0.0722], [0.0193, 0.1192, 0.9505]])
D65_XYZ = SRGB_TO_XYZ.sum(axis=1)


def srgb_to_lab(srgb: np.ndarray) -> np.ndarray:
    """sRGB-encoded colours (... x 3) to CIELAB under D65 (CIE 15:2004: L* in [0, 100])."""
    return linear_to_lab(srgb_decode(srgb))


def linear_to_lab(linear: np.ndarray) -> np.ndarray:
    """Linear-light sRGB colours (... x 3) to CIELAB under D65."""
    xyz = linear @ SRGB_TO_XYZ.T / D65_XYZ
    eps = (6 / 29) ** 3
    f = np.where(xyz > eps, np.cbrt(np.maximum(xyz, eps)), xyz / (3 * (6 / 29) ** 2) + 4 / 29)
    return np.stack([116 * f[..., 1] - 16, 500 * (f[..., 0] - f[..., 1]), 200 * (f[..., 1] - f[..., 2])], axis=-1)


def delta_e_2000_lab(lab1: np.ndarray, lab2: np.ndarray) -> np.ndarray:
    """CIEDE2000 (kL = kC = kH = 1) of two CIELAB arrays (... x 3), as Sharma, Wu and Dalal (2005,
    "The CIEDE2000 color-difference formula: implementation notes", eqs. 1-22) write it out,
    including their rules for the mean hue and for a zero chroma."""
    L1, a1, b1 = np.moveaxis(np.asarray(lab1, dtype=np.float64), -1, 0)
    L2, a2, b2 = np.moveaxis(np.asarray(lab2, dtype=np.float64), -1, 0)
    c_bar7 = ((np.hypot(a1, b1) + np.hypot(a2, b2)) / 2) ** 7
    g = 0.5 * (1 - np.sqrt(c_bar7 / (c_bar7 + 25.0**7)))
    a1p, a2p = (1 + g) * a1, (1 + g) * a2
    c1p, c2p = np.hypot(a1p, b1), np.hypot(a2p, b2)
    h1p = np.degrees(np.arctan2(b1, a1p)) % 360
    h2p = np.degrees(np.arctan2(b2, a2p)) % 360
    zero = c1p * c2p == 0
    dh = h2p - h1p
    dh = np.where(dh > 180, dh - 360, np.where(dh < -180, dh + 360, dh))
    dh = np.where(zero, 0.0, dh)
    d_l, d_c = L2 - L1, c2p - c1p
    d_h = 2 * np.sqrt(c1p * c2p) * np.sin(np.radians(dh) / 2)
    l_bar, c_bar = (L1 + L2) / 2, (c1p + c2p) / 2
    h_sum = h1p + h2p
    h_bar = np.where(
        np.abs(h1p - h2p) <= 180, h_sum / 2, np.where(h_sum < 360, (h_sum + 360) / 2, (h_sum - 360) / 2)
    )
    h_bar = np.where(zero, h_sum, h_bar)
    t = (
        1
        - 0.17 * np.cos(np.radians(h_bar - 30))
        + 0.24 * np.cos(np.radians(2 * h_bar))
        + 0.32 * np.cos(np.radians(3 * h_bar + 6))
        - 0.20 * np.cos(np.radians(4 * h_bar - 63))
    )
    d_theta = 30 * np.exp(-(((h_bar - 275) / 25) ** 2))
    r_c = 2 * np.sqrt(c_bar**7 / (c_bar**7 + 25.0**7))
    s_l = 1 + 0.015 * (l_bar - 50) ** 2 / np.sqrt(20 + (l_bar - 50) ** 2)
    s_c = 1 + 0.045 * c_bar
    s_h = 1 + 0.015 * c_bar * t
    r_t = -np.sin(np.radians(2 * d_theta)) * r_c
    return np.sqrt((d_l / s_l) ** 2 + (d_c / s_c) ** 2 + (d_h / s_h) ** 2 + r_t * (d_c / s_c) * (d_h / s_h))


def delta_e_2000(srgb_a: np.ndarray, srgb_b: np.ndarray) -> np.ndarray:
    """Per-pixel CIEDE2000 colour difference of two sRGB-encoded images (H x W x 3 in [0, 1]).

    Each is decoded from sRGB (IEC 61966-2-1) to linear RGB, taken to CIE XYZ with the sRGB
    primaries and to CIELAB under sRGB's D65 white (L* in [0, 100]); NaN where either is NaN."""
    bad = ~(np.isfinite(srgb_a).all(axis=-1) & np.isfinite(srgb_b).all(axis=-1))
    out = delta_e_2000_lab(srgb_to_lab(np.nan_to_num(srgb_a)), srgb_to_lab(np.nan_to_num(srgb_b)))
    out[bad] = np.nan
    return out


def symmetric_range(maps: list[np.ndarray], percentile: float = ERROR_PERCENTILE) -> float:
    values = np.concatenate([np.abs(m[np.isfinite(m)]) for m in maps]) if maps else np.array([])
    if not values.size:
        return MIN_ERROR_RANGE
    return max(float(np.percentile(values, percentile)), MIN_ERROR_RANGE)


def zoom_window(error: np.ndarray, size: int) -> tuple[int, int, int]:
    """(row, column, size) of the size x size window with the largest mean |error| (NaN counts as
    0: background and unscored pixels add nothing), found with a summed-area table; the first of
    equal windows, in row-major order."""
    h, w = error.shape
    size = max(1, min(size, h, w))
    a = np.nan_to_num(np.abs(error), nan=0.0)
    table = np.zeros((h + 1, w + 1))
    table[1:, 1:] = a.cumsum(0).cumsum(1)
    sums = table[size:, size:] - table[:-size, size:] - table[size:, :-size] + table[:-size, :-size]
    r, c = np.unravel_index(int(np.argmax(sums)), sums.shape)
    return int(r), int(c), size


def zoom_size(shape: tuple[int, int]) -> int:
    """The worst-region window: a sixth of the shorter side, at least 8 px (a 256 x 192 view: 32 px),
    and never more than fits twice side by side (method and reference) in one cell."""
    h, w = shape
    return max(1, min(max(ZOOM_MIN_PX, min(shape) // ZOOM_FRACTION), h, (w - 1) // 2))


ZOOM_FRACTION = 6
ZOOM_MIN_PX = 8
FLIP_CMAP = "magma"  # FLIP's own colour map (Andersson et al. 2020), on FLIP's fixed [0, 1] scale


@dataclass
class GridMaps:
    """Everything a grid shows, computed once (the shared colour scale needs every view's maps
    before any grid is drawn). Column 0 is the reference."""

    columns: list[Cell]
    shape: tuple[int, int]
    errors: list[np.ndarray | None]
    flips: list[np.ndarray | None]
    composites: list[np.ndarray | None]
    delta_es: list[np.ndarray | None]
    windows: list[tuple[int, int, int] | None]
    reference: np.ndarray | None
    mask: np.ndarray | None = None  # the reference's hit pixels
    uris: dict = field(default_factory=dict)  # each cell's PNG data: URI, once drawn (grid_image)
    flip_cache: FlipCache | None = None  # where the maps computed here are kept (aobench/report/flip.py)
    flips_added: bool = False  # add_flips has run: the page's grid, the full one and --paper's share its maps

    def add_flips(self) -> None:
        """The FLIP maps: the worker's, stored with each score where the experiment computed FLIP;
        computed here (the costliest maps, and no colour scale needs them: by ``grid_image``, in the
        process that draws the grid), through ``flip_cache`` when set, for a row that has none. Once
        per grid: every drawing of it after the first reuses them."""
        if self.flips_added:
            return
        self.flips = [
            None if err is None else cell.flip if _same_shape(cell.flip, err) else self._flip(cell)
            for cell, err in zip(self.columns, self.errors, strict=True)
        ]
        self.flips_added = True

    def _flip(self, cell: Cell) -> np.ndarray | None:
        from aobench.metrics import flip_map

        # The scored pixels of the worker's metrics: hit in the reference and in the G-buffer (the
        # method's output is NaN exactly off the G-buffer), so the map's mean is the stored flip.
        assert cell.accessibility is not None and self.reference is not None and self.mask is not None  # an error map
        mask = self.mask & np.isfinite(cell.accessibility)
        if self.flip_cache is not None:
            return self.flip_cache.map(cell.accessibility, self.reference, mask)
        return flip_map(cell.accessibility, self.reference, mask)


def _same_shape(image: np.ndarray | None, like: np.ndarray) -> bool:
    return image is not None and image.shape == like.shape


@dataclass(frozen=True)
class GridScale:
    """The colour bars' ranges: shared by every grid of a report, or one grid's own."""

    error_range: float
    delta_e_range: float
    shared: bool


def grid_maps(reference: dict[str, np.ndarray] | None, cells: list[Cell]) -> GridMaps:
    """Every map but FLIP's (GridMaps.add_flips)."""
    ref_acc = None if reference is None else np.asarray(reference["accessibility"], dtype=np.float64)
    ref_mask = None if reference is None else np.asarray(reference["mask"], dtype=bool)
    columns = [Cell("reference", ref_acc, "path traced"), *cells]
    shape = next((c.accessibility.shape for c in columns if c.accessibility is not None), (3, 4))
    maps = GridMaps(columns, shape, [], [None] * len(columns), [], [], [], ref_acc, ref_mask)
    # CIELAB straight from the linear composites, the reference's once per view: the same colours
    # as decoding the sRGB composites (which the grid shows), without the round trip through sRGB.
    ref_lab = linear_to_lab(np.nan_to_num(composite_linear(ref_acc))) if ref_acc is not None else None
    for i, cell in enumerate(columns):
        acc = cell.accessibility
        maps.composites.append(composite_srgb(acc) if acc is not None else None)
        if i == 0 or acc is None or ref_acc is None or acc.shape != ref_acc.shape:
            maps.errors.append(None)
            maps.delta_es.append(None)
            maps.windows.append(None)
            continue
        assert ref_mask is not None and ref_lab is not None  # read with ref_acc
        err = signed_error(acc, ref_acc, ref_mask)
        maps.errors.append(err)
        de = delta_e_2000_lab(linear_to_lab(np.nan_to_num(composite_linear(acc))), ref_lab)
        de[~np.isfinite(err)] = np.nan
        maps.delta_es.append(de)
        maps.windows.append(zoom_window(err, zoom_size(acc.shape)))
    return maps


def grid_scale(all_maps: list[GridMaps], shared: bool = True) -> GridScale:
    """The colour bars' ranges over the signed-error and CIEDE2000 maps of ``all_maps``."""
    errors = [e for m in all_maps for e in m.errors if e is not None]
    delta_es = [d for m in all_maps for d in m.delta_es if d is not None]
    de_range = (
        max(symmetric_range(delta_es, DELTA_E_PERCENTILE), MIN_DELTA_E_RANGE) if delta_es else MIN_DELTA_E_RANGE
    )
    return GridScale(symmetric_range(errors), de_range, shared)


@dataclass(frozen=True)
class GridStats:
    """Per column (after the reference) the mean CIEDE2000 and FLIP over hit pixels; the colour bars' ranges."""

    mean_delta_e: list[float]
    error_range: float
    delta_e_range: float
    mean_flip: list[float]


# The panels of a method's row, left to right (docs/reports.md, "Figures"); a header names each,
# with its colour bar under the name.
PANEL_NAMES = (
    "accessibility",
    "signed error (method - ref.)",
    "FLIP vs reference",
    "worst region, native px: method | ref.",
    "composite (albedo x A)",
    "CIEDE2000 vs reference",
)
ROW_NAMES = PANEL_NAMES  # the name the panels had when they were the grid's rows
ALL_PANELS = tuple(range(len(PANEL_NAMES)))
# What report.html shows of each grid: accessibility, signed error and the worst region, for every
# image; FLIP, the composite and CIEDE2000 are in the full grid beside it (grid_full__<view>.svg),
# which the page links. Measured on the default experiment (docs/measurements.md, 2026-12-24): its
# six grids take 1.5 MB of the page with FLIP, about 1.0 MB without, within its 2 MB with the rest.
PAGE_PANELS = (0, 1, 3)
# The page's cells at most this wide: a 128-px view one pixel a pixel (its rows stay short: the
# default experiment's page is six such grids); the full grid enlarges them to CELL_PX.
PAGE_CELL_PX = 192


# Pixels between two cells of a grid row; a cell's width on screen (views are enlarged by whole
# pixels up to it, larger ones shown at about it).
CELL_GAP_PX = 4
CELL_PX = 256
ZOOM_COLOUR = "#E69F00"


def cell_size(shape: tuple[int, int], fit: float | None = None) -> tuple[int, int]:
    """(height, width) of a grid cell on screen for a view of ``shape``: enlarged by the largest
    whole factor that fits CELL_PX (and ``fit``, the width a cell may take), each image pixel a
    square block, or shrunk to that width when even one pixel a pixel is wider."""
    h, w = shape
    room = CELL_PX if fit is None else max(16, min(CELL_PX, int(fit)))
    if w <= room:
        k = max(1, room // w)
        return h * k, w * k
    return max(1, round(h * room / w)), room


def grid_image(
    maps: GridMaps,
    title: str,
    footer: str,
    scale: GridScale | None = None,
    panels: tuple[int, ...] = ALL_PANELS,
    fit_px: float | None = None,
    cell_px: int | None = None,
):
    """The image grid as an SVG figure (aobench.report.chart.Figure): one row per image (the
    reference first, then each method at its best and its default setting), its label at the left;
    columns, the ``panels`` of PANEL_NAMES: accessibility (a rectangle marks the method's worst
    region), signed error (method - reference), FLIP, the worst region at native resolution (each
    image pixel a square block, the method beside the reference), the composite (albedo x
    accessibility) and CIEDE2000 of the composite against the reference's. A header names each
    column with its colour bar under the name, so every bar is as wide as its maps and no wider
    than the grid. ``fit_px``: the widest the figure may be (cells shrink by whole pixel factors
    to fit it, and to ``cell_px`` each); ``scale``: the colour bars' ranges (default: this grid's own).

    Each cell is its map at the view's own resolution, a small palette PNG the SVG enlarges
    without smoothing (every image pixel a square block), encoded once per grid and shared by the
    page's grid and the full one; text, frames and colour bars are vector."""
    from aobench.report import raster
    from aobench.report.chart import LINE_PX, NOTE_PX, Figure, png_data_uri, text_width, wrap_px

    scale = scale or grid_scale([maps], shared=False)
    error_range, de_range = scale.error_range, scale.delta_e_range
    maps.add_flips()
    columns = maps.columns
    mean_de = [_mean(d) for d in maps.delta_es[1:]]
    mean_flip = [_mean(f) for f in maps.flips[1:]]
    h, w = maps.shape
    pad, line = 8, LINE_PX
    labels = [(cell.label + (f"\n{cell.note}" if cell.note else "")).split("\n") for cell in columns]
    left = max(text_width(part) for label in labels for part in label) + 2 * pad
    # In a narrow figure (a paper's column) each row's label goes above its cells, which get the width.
    above = fit_px is not None and left > LABELS_ABOVE * fit_px
    if above:
        assert fit_px is not None
        left = pad
        labels = [
            [*wrap_px(cell.label.replace("\n", " "), fit_px - 2 * pad), *(wrap_px(cell.note, fit_px - 2 * pad) if cell.note else [])]
            for cell in columns
        ]
    if fit_px is not None:
        room = min((fit_px - left - pad) / len(panels) - CELL_GAP_PX, cell_px or CELL_PX)
        ch, cw = cell_size(maps.shape, room)
    else:
        ch, cw = cell_size(maps.shape)
    sy, sx = ch / h, cw / w

    def indexed(values, cmap_name: str, vmin: float, vmax: float):
        return raster.colour_indexed(values, cmap_name, vmin, vmax, BACKGROUND)

    # cells[r][j]: (key, pixels, x offset, y offset, width, height) within the cell's ch x cw box
    cells: list[list[tuple | None]] = [[None] * len(columns) for _ in PANEL_NAMES]
    texts: dict[tuple[int, int], str] = {}
    notes: dict[tuple[int, int], str] = {}
    for j, cell in enumerate(columns):
        acc = cell.accessibility
        if acc is None:
            for r in ALL_PANELS:
                texts[(r, j)] = "image missing"
            continue
        cells[0][j] = (("acc", j), lambda acc=acc: indexed(acc, "gray", 0.0, 1.0), 0, 0, cw, ch)
        cells[4][j] = (("comp", j), lambda acc=acc: composite_indexed(acc), 0, 0, cw, ch)
        err, flip, window, de = maps.errors[j], maps.flips[j], maps.windows[j], maps.delta_es[j]
        if err is None:
            for r in (1, 2, 3, 5):
                texts[(r, j)] = "the reference" if j == 0 else "no reference"
            continue
        assert window is not None and de is not None and maps.reference is not None  # made with the error map
        cells[1][j] = (("err", j, error_range), lambda err=err: indexed(err, ERROR_CMAP, -error_range, error_range), 0, 0, cw, ch)
        if flip is not None:
            cells[2][j] = (("flip", j), lambda flip=flip: indexed(flip, FLIP_CMAP, 0.0, 1.0), 0, 0, cw, ch)
            notes[(2, j)] = f"mean {mean_flip[j - 1]:.3g}"
        else:
            texts[(2, j)] = "no flip-evaluator"
        row, col, size = window
        crop = np.concatenate(
            [acc[row : row + size, col : col + size], np.full((size, 1), np.nan), maps.reference[row : row + size, col : col + size]],
            axis=1,
        )
        k = max(1, min(ch // crop.shape[0], cw // crop.shape[1]))  # whole blocks: every pixel stays square
        zh, zw = crop.shape[0] * k, crop.shape[1] * k
        cells[3][j] = (("zoom", j), lambda crop=crop: indexed(crop, "gray", 0.0, 1.0), (cw - zw) // 2, (ch - zh) // 2, zw, zh)
        notes[(3, j)] = f"{size} px at ({col},{row}) x{k}"
        cells[5][j] = (("de", j, de_range), lambda de=de: indexed(de, DELTA_E_CMAP, 0.0, de_range), 0, 0, cw, ch)
        notes[(5, j)] = f"mean {mean_de[j - 1]:.3g}"

    which = "shared" if scale.shared else "this view's"
    bars = {
        0: ("gray", 0.0, 1.0, "neither"),
        1: (ERROR_CMAP, -error_range, error_range, "both"),
        2: (FLIP_CMAP, 0.0, 1.0, "neither"),
        5: (DELTA_E_CMAP, 0.0, de_range, "max"),
    }
    headers = {
        1: f"signed error (method - ref.), ±{error_range:.3g}: {ERROR_PERCENTILE:g}th pct |error|, {which}",
        5: f"CIEDE2000 vs reference, 0 to {de_range:.3g}: {DELTA_E_PERCENTILE:g}th pct, {which}",
    }
    bars = {r: b for r, b in bars.items() if r in panels and any(c is not None for c in cells[r][1 if r else 0 :])}
    head_lines = {r: wrap_px(headers.get(r, PANEL_NAMES[r]), cw) for r in panels}
    bar_h = BAR_HEIGHT if bars else 0
    names_h = max(len(v) for v in head_lines.values()) * line + 4
    head_h = names_h + (bar_h + pad if bars else 0)
    grid_w = len(panels) * cw + (len(panels) - 1) * CELL_GAP_PX
    width = left + grid_w + pad
    title_lines = wrap_px(title, width - 2 * pad)
    footer_lines = [part for text in footer.split("\n") for part in wrap_px(text, width - 2 * pad)] if footer else []
    label_h = max(len(t) for t in labels) * line
    # the cells, a line of notes under them; the label beside them, or above them
    row_h = (label_h + ch + line if above else max(ch + line, label_h)) + pad
    top = pad + len(title_lines) * line + pad
    height = top + head_h + len(columns) * row_h + len(footer_lines) * line + pad
    fig = Figure(width, height)
    fig.text_lines(width / 2, pad, title_lines)
    for i, r in enumerate(panels):
        x = left + i * (cw + CELL_GAP_PX)
        fig.text_lines(x + cw / 2, top, head_lines[r])
        if r in bars:
            cmap_name, vmin, vmax, extend = bars[r]
            fig.colour_bar_across(x, top + names_h, cw, raster.lut(cmap_name), vmin, vmax, extend)
    y0 = top + head_h
    for j, label in enumerate(labels):
        y = y0 + j * row_h
        fig.text_lines(pad, y, label, "start")
        if above:
            y += label_h
        for i, r in enumerate(panels):
            x = left + i * (cw + CELL_GAP_PX)
            fig.box(x, y, cw, ch, BACKGROUND)
            placed = cells[r][j]
            if placed is not None:
                key, pixels, dx, dy, iw, ih = placed
                if key not in maps.uris:
                    maps.uris[key] = png_data_uri(pixels())
                fig.image(None, x + dx, y + dy, iw, ih, uri=maps.uris[key])
            if (r, j) in texts:
                parts = wrap_px(texts[(r, j)], cw - 4)
                fig.text_lines(x + cw / 2, y + ch / 2 - len(parts) * line / 2, parts)
            if (r, j) in notes:
                fig.extra.append(_note(x + cw / 2, y + ch + NOTE_PX + 1, notes[(r, j)]))
            window = maps.windows[j]
            if r == 0 and window is not None:
                wr, wc, size = window
                fig.rectangle(x + wc * sx + 1, y + wr * sy + 1, size * sx - 2, size * sy - 2, ZOOM_COLOUR)
    if footer_lines:
        fig.text_lines(pad, y0 + len(columns) * row_h, footer_lines, "start")
    return fig, GridStats(mean_de, error_range, de_range, mean_flip)


LABELS_ABOVE = 0.3  # a label column wider than this share of the figure's width goes above the rows
BAR_HEIGHT = 14 + 6 + 14  # chart.Figure.colour_bar_across: the bar, its ticks and their values


def _note(x: float, y: float, text: str) -> str:
    from aobench.report.chart import NOTE_PX, text_svg

    return text_svg(x, y, text, "middle", size=NOTE_PX)


def composite_indexed(accessibility: np.ndarray):
    """The composite (albedo x accessibility, as composite_srgb) as an indexed image: it depends on
    the clipped accessibility alone, so 255 steps of it and the background colour."""
    from aobench.report import raster

    levels = np.linspace(0.0, 1.0, raster.STEPS)
    ramp = np.round(np.clip(srgb_encode(composite_linear(levels[None, :])[0]), 0.0, 1.0) * 255).astype(np.uint8)
    pal = np.empty((256, 3), np.uint8)
    pal[: raster.STEPS] = ramp
    pal[raster.BAD_INDEX] = raster.hex_rgb(BACKGROUND)
    return raster.Indexed(raster.steps(np.clip(accessibility, 0.0, 1.0), 0.0, 1.0), pal)


def _mean(values: np.ndarray | None) -> float:
    return float(np.nanmean(values)) if values is not None and np.isfinite(values).any() else math.nan
