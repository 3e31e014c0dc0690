"""Saving a report's figures: each in its own format, others on request
(``aobench report --formats png,svg,pdf``).

A plot or an image grid (aobench.report.chart) is SVG: vector, its text searchable, embedded in
report.html as it is. A figure of pixels alone (the temporal frame strips) is PNG. ``--formats``
adds copies: a plot's PNG and PDF are converted from its SVG by CairoSVG, an image's SVG wraps its
PNG (and its PDF is converted from that).

``aobench report --paper`` writes every figure again for a paper (report/paper/): SVG and PDF one
column (COLUMNS["1col"], 3.33 in: ACM's and close to IEEE's 3.5 in) and two columns (7 in) wide,
at PAPER_DPI so the figures' 14-px text is 7.75 pt; plots are drawn anew at those widths (legends
below the axes, no title: the caption is LaTeX's), other figures scaled; each table's LaTeX
beside them, and figures.tex with a figure environment for each (docs/reports.md, "Figures for a
paper").
"""

from __future__ import annotations

import re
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
PAPER_DPI = PNG_DPI  # a paper figure's pixels per inch: 14-px text is 7.75 pt
COLUMNS = {"1col": 3.33, "2col": 7.0}  # --paper widths in inches (ACM's column and text width)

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


def image_figure(pixels):
    """An RGB array as a chart.Figure holding it 1:1 (for an image's paper copies)."""
    import numpy as np

    from aobench.report.chart import Figure as Chart

    pixels = np.ascontiguousarray(pixels, dtype=np.uint8)
    h, w = pixels.shape[:2]
    fig = Chart(w, h)
    fig.image(pixels, 0, 0, w, h)
    return fig


def paper_path(folder: Path, name: str, size: str, fmt: str) -> Path:
    return folder / f"{name}.{size}.{fmt}"


_SIZE = re.compile(r'<svg ([^>]*?)width="([0-9.]+)" height="([0-9.]+)"')


def paper_svg(svg: str, width_in: float) -> str:
    """``svg`` (a chart.Figure's, sized in pixels with a viewBox) sized ``width_in`` inches wide,
    its height in proportion: drawn that wide (PAPER_DPI pixels an inch) it is the same picture;
    a wider one is scaled down to the column."""
    m = _SIZE.search(svg)
    if m is None:
        raise ValueError("not an aobench figure's SVG: no width and height on its root")
    w, h = float(m[2]), float(m[3])
    return svg[: m.start()] + f'<svg {m[1]}width="{width_in:.3f}in" height="{width_in * h / w:.3f}in"' + svg[m.end() :]


def save_paper(fig, folder: Path, name: str, size: str, width_in: float) -> list[Path]:
    """One paper copy of a figure: <name>.<size>.svg and .pdf, ``width_in`` inches wide."""
    folder.mkdir(parents=True, exist_ok=True)
    svg = paper_svg(fig.svg(), width_in).encode()
    paths = [paper_path(folder, name, size, "svg"), paper_path(folder, name, size, "pdf")]
    atomic_write(paths[0], _svg_writer(svg, "svg"))
    atomic_write(paths[1], _svg_writer(svg, "pdf"))
    return paths


def write_paper_index(folder: Path, figures: list, tables: list[Path]) -> list[Path]:
    """Beside the paper figures: each table's LaTeX (copied) and figures.tex, a figure environment
    per figure (``figure`` at one column, ``figure*`` at two); every file of ``folder``, sorted."""
    import shutil

    from aobench.report.tables import latex_escape

    folder.mkdir(parents=True, exist_ok=True)
    for t in tables:
        if t.suffix == ".tex":
            shutil.copyfile(t, folder / t.name)
    lines = [
        "% aobench report figures for a paper; needs \\usepackage{graphicx}. One column: figure;",
        "% two columns: figure*. The tables beside this file need booktabs and siunitx.",
    ]
    for name, caption, size, pdf in figures:
        env = "figure" if size == "1col" else "figure*"
        label = "fig:" + "".join(ch if ch.isalnum() else "-" for ch in name) + ("" if size == "1col" else "-wide")
        width = "\\columnwidth" if size == "1col" else "\\textwidth"
        lines += [
            f"\\begin{{{env}}}[htbp]",
            "  \\centering",
            f"  \\includegraphics[width={width}]{{{pdf.name}}}",
            f"  \\caption{{{latex_escape(caption)}}}",
            f"  \\label{{{label}}}",
            f"\\end{{{env}}}",
            "",
        ]
    index = folder / "figures.tex"
    text = "\n".join(lines)
    atomic_write(index, lambda fh: fh.write(text.encode()))
    return sorted(p for p in folder.iterdir() if p.is_file())
