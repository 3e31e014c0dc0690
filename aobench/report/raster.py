"""Pixels and text metrics for the report's figures: maps coloured through a colour map's table
(images in the image grids and the decomposition), and the width of text in the figures' font.

Text is matplotlib's own DejaVu Sans at FONT_PX (14 px: 8 pt at the 130 dpi the figures were designed
at), measured by Pillow, so the SVG figures (aobench.report.chart) lay out labels to their width.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass

import numpy as np

FONT_PX = 14  # 8 pt at 130 dpi (aobench.report.figures.PNG_DPI), the smallest text of any figure
LINE_PX = FONT_PX + 3
# zlib level 1 for the PNGs of figures and of their cells: level 6 (PIL's default) took longer than
# drawing; the files are somewhat larger, the pixels the same.
PNG_COMPRESS_LEVEL = 1


@functools.cache
def font(size: int = FONT_PX):
    """DejaVu Sans as matplotlib ships it, found without importing matplotlib (a third of a second)."""
    import importlib.util
    from pathlib import Path

    from PIL import ImageFont

    spec = importlib.util.find_spec("matplotlib")
    if spec is None or spec.origin is None:
        raise ModuleNotFoundError("matplotlib (whose DejaVu Sans the report's text is set in) is not installed")
    package = Path(spec.origin).parent
    return ImageFont.truetype(str(package / "mpl-data" / "fonts" / "ttf" / "DejaVuSans.ttf"), size)


@functools.cache
def lut(cmap_name: str) -> np.ndarray:
    """A colour map's 256 entries as uint8 RGB: matplotlib's tables, stored in colourmaps.npz by
    tools/colourmaps.py so that colouring an image does not import matplotlib."""
    from pathlib import Path

    with np.load(Path(__file__).with_name("colourmaps.npz")) as tables:
        return tables[cmap_name]


def hex_rgb(colour: str) -> tuple[int, int, int]:
    colour = colour.lstrip("#")
    r, g, b = (int(colour[i : i + 2], 16) for i in (0, 2, 4))
    return r, g, b


def colour_mapped(values: np.ndarray, cmap_name: str, vmin: float, vmax: float, bad: str) -> np.ndarray:
    """values mapped through a matplotlib colour map's 256 entries on [vmin, vmax] (clipped), as
    uint8 RGB; non-finite values in ``bad``."""
    span = vmax - vmin if vmax > vmin else 1.0
    v = np.nan_to_num((np.asarray(values, dtype=np.float64) - vmin) / span, nan=0.0, posinf=1.0, neginf=0.0)
    out = lut(cmap_name)[np.clip((v * 256.0).astype(np.int64), 0, 255)]
    out[~np.isfinite(values)] = hex_rgb(bad)
    return out


def text_size(text: str, size: int = FONT_PX) -> tuple[int, int]:
    """(width, height) in pixels of a possibly multi-line text."""
    lines = text.split("\n")
    return max(int(np.ceil(font(size).getlength(line))) for line in lines), len(lines) * (size + 3)


# An indexed image: 255 steps of a colour map and one "bad" colour (index BAD_INDEX), one byte a
# pixel. PNG stores it as a palette image, a third of the RGB image's bytes before compression and
# about half after on the report's noisy error maps, and faster to encode (docs/reports.md, "Speed").
STEPS = 255
BAD_INDEX = 255


@dataclass(frozen=True)
class Indexed:
    """Pixels as palette indices (H x W uint8) and the palette (256 x 3 uint8)."""

    indices: np.ndarray
    palette: np.ndarray

    @property
    def shape(self) -> tuple[int, int]:
        return self.indices.shape[0], self.indices.shape[1]


def palette(cmap_name: str, bad: str) -> np.ndarray:
    """STEPS entries of a colour map's table, evenly spaced from its first to its last, then ``bad``."""
    table = lut(cmap_name)
    out = np.empty((256, 3), np.uint8)
    out[:STEPS] = table[np.round(np.linspace(0, 255, STEPS)).astype(np.int64)]
    out[BAD_INDEX] = hex_rgb(bad)
    return out


def colour_indexed(values: np.ndarray, cmap_name: str, vmin: float, vmax: float, bad: str) -> Indexed:
    """``values`` on [vmin, vmax] (clipped) as one of STEPS steps of the colour map; non-finite ones
    as ``bad``. Within one step (1/255 of the range) of :func:`colour_mapped`."""
    return Indexed(steps(values, vmin, vmax), palette(cmap_name, bad))


def steps(values: np.ndarray, vmin: float, vmax: float) -> np.ndarray:
    """The palette index of each value: round((v - vmin) / (vmax - vmin) x (STEPS - 1)), clipped;
    BAD_INDEX where it is not finite."""
    span = vmax - vmin if vmax > vmin else 1.0
    v = np.asarray(values, dtype=np.float64)
    finite = np.isfinite(v)
    k = np.clip(np.round((np.where(finite, v, vmin) - vmin) / span * (STEPS - 1)), 0, STEPS - 1).astype(np.uint8)
    k[~finite] = BAD_INDEX
    return k
