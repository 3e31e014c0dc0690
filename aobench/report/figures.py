"""Saving a report's figures: each in its own format, others on request
(``aobench report --formats png,svg,pdf``).

A plot or an image grid (aobench.report.chart) is SVG: vector, its text searchable, embedded in
report.html as it is. A figure of pixels alone (the temporal frame strips) is PNG. ``--formats``
adds copies: a plot's PNG and PDF are converted from its SVG by CairoSVG, an image's SVG wraps its
PNG (and its PDF is converted from that).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import BinaryIO

from aobench.fileio import atomic_write
from aobench.report.raster import PNG_COMPRESS_LEVEL

FORMATS = ("png", "svg", "pdf")
# Each figure in its own format alone by default: converting copies costs more than drawing.
DEFAULT_FORMATS: tuple[str, ...] = ()
PNG_DPI = 130

@dataclass(frozen=True)
class SavedFigure:
    name: str
    paths: dict[str, Path]  # format -> file
    caption: str
    alt: str

    @property
    def shown(self) -> Path:
        """The file the documents show: the figure's own format (SVG for a plot, PNG for an image,
        GIF for an animation), the first of its paths."""
        return next(iter(self.paths.values()))


def parse_formats(text: str) -> tuple[str, ...]:
    """'png,svg,pdf' as a tuple of formats, written beside each figure's own."""
    from aobench.errors import UserError

    asked = [f.strip().lower() for f in str(text).split(",") if f.strip()]
    unknown = [f for f in asked if f not in FORMATS]
    if unknown or not asked:
        raise UserError(f"--formats: {text!r}: expected a comma-separated list of {', '.join(FORMATS)}")
    return tuple(f for f in FORMATS if f in asked)


def native_format(pixels: bool) -> str:
    return "png" if pixels else "svg"


def figure_paths(folder: Path, name: str, native: str, formats: tuple[str, ...]) -> dict[str, Path]:
    """Where a figure's files go: its own format first (the one the documents show), then the others asked."""
    return {f: folder / f"{name}.{f}" for f in (native, *(f for f in FORMATS if f in formats and f != native))}


def save_figure(
    fig, folder: Path, name: str, caption: str, alt: str, formats: tuple[str, ...] = DEFAULT_FORMATS
) -> SavedFigure:
    """A plot (aobench.report.chart.Figure) as SVG, with PNG (1:1 in pixels) and PDF (at PNG_DPI,
    so 14-px text is 8 pt) converted from it on request."""
    folder.mkdir(parents=True, exist_ok=True)
    paths = figure_paths(folder, name, "svg", formats)
    svg = fig.svg().encode()
    for fmt, path in paths.items():
        atomic_write(path, _svg_writer(svg, fmt))
    return SavedFigure(name, paths, caption, alt)


def save_image(
    pixels, folder: Path, name: str, caption: str, alt: str, formats: tuple[str, ...] = DEFAULT_FORMATS
) -> SavedFigure:
    """A figure drawn as pixels (aobench.report.raster): PNG written by Pillow; on request an SVG
    holding that PNG 1:1, and a PDF converted from it (a raster figure either way)."""
    import numpy as np
    from PIL import Image

    folder.mkdir(parents=True, exist_ok=True)
    pixels = np.ascontiguousarray(pixels, dtype=np.uint8)
    paths = figure_paths(folder, name, "png", formats)
    atomic_write(paths["png"], lambda fh: Image.fromarray(pixels).save(fh, format="PNG", compress_level=PNG_COMPRESS_LEVEL))
    if len(paths) > 1:
        from aobench.report.chart import Figure as Chart

        h, w = pixels.shape[:2]
        wrapper = Chart(w, h)
        wrapper.image(pixels, 0, 0, w, h)
        svg = wrapper.svg().encode()
        for fmt in ("svg", "pdf"):
            if fmt in paths:
                atomic_write(paths[fmt], _svg_writer(svg, fmt))
    return SavedFigure(name, paths, caption, alt)


def _svg_writer(svg: bytes, fmt: str) -> Callable[[BinaryIO], object]:
    """Writes ``svg`` as ``fmt``, converting it inside atomic_write (a failed conversion leaves no file)."""
    return lambda fh: fh.write(svg if fmt == "svg" else _converted(svg, fmt))


def _converted(svg: bytes, fmt: str) -> bytes:
    """An SVG as PNG or PDF through CairoSVG (which needs the cairo library: Debian's libcairo2)."""
    from aobench.errors import UserError

    try:
        import cairosvg
    except (ImportError, OSError) as exc:
        raise UserError(f"--formats {fmt}: converting the SVG plots needs CairoSVG and the cairo library ({exc})") from exc
    if fmt == "png":
        return cairosvg.svg2png(bytestring=svg)
    return cairosvg.svg2pdf(bytestring=svg, dpi=PNG_DPI)
