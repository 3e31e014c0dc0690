"""Pixels and text metrics for the report's figures: maps coloured through a colour map's table
(images in the image grids and the decomposition), and the width of text in the figures' font.

Text is matplotlib's own DejaVu Sans at FONT_PX (14 px: 8 pt at the 130 dpi the figures were designed
at), measured by Pillow, so the SVG figures (aobench.report.chart) lay out labels to their width.
"""

from __future__ import annotations

import functools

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
