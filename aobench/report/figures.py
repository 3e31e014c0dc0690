"""Saving a report's figures: each in its own format, others on request
(``aobench report --formats png,svg,pdf``).

A plot (aobench.report.chart) is SVG: vector, its text searchable, embedded in report.html as it is.
A figure of pixels (the image grids) is PNG. ``--formats`` adds copies: a plot's PNG and PDF are
converted from its SVG by CairoSVG, an image's SVG wraps its PNG (and its PDF is converted from
that). The tuning and temporal reports still draw with matplotlib (``matplotlib.figure.Figure`` on
an Agg canvas, never pyplot, so no global backend state changes): PNG, with SVG and PDF on request.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

from aobench.fileio import atomic_write

FORMATS = ("png", "svg", "pdf")
# Each figure in its own format alone by default: the copies cost most of a report's time when
# matplotlib made them (PDF's TrueType subsetting alone took 5.7 s of a default run's 16 s).
DEFAULT_FORMATS: tuple[str, ...] = ()
PNG_DPI = 130

# Reproducible files: no dates in the PDF and SVG, fixed SVG ids, fonts embedded as TrueType (Type 42)
# so the PDF's text stays text in a paper's toolchain.
# Sizes in points at PNG_DPI: 8 pt is 14 px in report.html at 100% zoom, the smallest text any figure uses.
RC = {
    "svg.hashsalt": "aobench",
    "pdf.fonttype": 42,
    "font.size": 9,
    "axes.titlesize": 9,
    "axes.labelsize": 9,
    "xtick.labelsize": 8,
    "ytick.labelsize": 8,
    "legend.fontsize": 8,
    # DejaVu Sans alone, without matplotlib's last-resort fallback font: matplotlib 3.11 shapes
    # every string with libraqm over each font of the fallback list, and the second font tripled
    # the cost of every label (README "Reports", "Speed"); every glyph the report writes is in DejaVu Sans.
    "font.enable_last_resort": False,
}
MIN_FONT_PT = 8
METADATA = {"svg": {"Date": None}, "pdf": {"CreationDate": None, "ModDate": None}, "png": {}}
# zlib level 1 for PNG: encoding a grid at level 6 (PIL's default) took longer than drawing it; the
# files are somewhat larger, the pixels the same.
PIL_KWARGS = {"png": {"compress_level": 1}}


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


def new_figure(width_in: float, height_in: float, layout: str | None = "constrained"):
    """A figure on an Agg canvas; ``layout=None`` for a figure laid out by :func:`margins` (the
    constrained layout measures every label's extent, a third of a small plot's time)."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=(width_in, height_in), layout=layout)
    FigureCanvasAgg(fig)
    return fig


def margins(fig, left: float, right: float, bottom: float, top: float, wspace: float = 0.0, panels: int = 1) -> None:
    """Place a figure's axes by margins in inches (and ``wspace`` inches between ``panels`` panels)."""
    w, h = fig.get_size_inches()
    panel = (w - left - right - wspace * (panels - 1)) / panels
    fig.subplots_adjust(
        left=left / w, right=1 - right / w, bottom=bottom / h, top=1 - top / h, wspace=wspace / panel if panel > 0 else 0
    )


def text_width_in(text: str, size_pt: float = MIN_FONT_PT) -> float:
    """The width in inches of one line of text in the figures' font (DejaVu Sans) at ``size_pt``."""
    from aobench.report.raster import font

    return font(round(size_pt * PNG_DPI / 72)).getlength(text) / PNG_DPI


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
    """A plot (aobench.report.chart.Figure) or a matplotlib figure, saved in its own format and ``formats``."""
    from aobench.report.chart import Figure as Chart

    if isinstance(fig, Chart):
        return save_chart(fig, folder, name, caption, alt, formats)
    import matplotlib

    folder.mkdir(parents=True, exist_ok=True)
    paths = {}
    formats = tuple(figure_paths(folder, name, "png", formats))
    with matplotlib.rc_context(RC):
        if len(formats) > 1:
            # Lay the figure out once, then freeze it: the constrained layout would otherwise be solved
            # again for every format, and every file gets the same layout. One format: savefig's own draw.
            fig.canvas.draw()
            fig.set_layout_engine("none")
        for fmt in formats:
            path = folder / f"{name}.{fmt}"
            atomic_write(path, lambda fh, fmt=fmt: fig.savefig(fh, format=fmt, dpi=PNG_DPI, metadata=METADATA[fmt], **_pil(fmt)))
            paths[fmt] = path
    return SavedFigure(name, paths, caption, alt)


def save_chart(
    fig, folder: Path, name: str, caption: str, alt: str, formats: tuple[str, ...] = DEFAULT_FORMATS
) -> SavedFigure:
    """A plot as SVG, with PNG (1:1 in pixels) and PDF (at PNG_DPI, so 14-px text is 8 pt) converted from it on request."""
    folder.mkdir(parents=True, exist_ok=True)
    paths = figure_paths(folder, name, "svg", formats)
    svg = fig.svg().encode()
    for fmt, path in paths.items():
        atomic_write(path, lambda fh, fmt=fmt: fh.write(svg if fmt == "svg" else _converted(svg, fmt)))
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
    atomic_write(paths["png"], lambda fh: Image.fromarray(pixels).save(fh, format="PNG", **PIL_KWARGS["png"]))
    if len(paths) > 1:
        from aobench.report.chart import Figure as Chart

        h, w = pixels.shape[:2]
        wrapper = Chart(w, h)
        wrapper.image(pixels, 0, 0, w, h)
        svg = wrapper.svg().encode()
        for fmt in ("svg", "pdf"):
            if fmt in paths:
                atomic_write(paths[fmt], lambda fh, fmt=fmt: fh.write(svg if fmt == "svg" else _converted(svg, fmt)))
    return SavedFigure(name, paths, caption, alt)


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


def matplotlib_rc():
    import matplotlib

    return matplotlib.rc_context(RC)


def _pil(fmt: str) -> dict:
    return {"pil_kwargs": PIL_KWARGS[fmt]} if fmt in PIL_KWARGS else {}


def styled():
    """The rc settings of every report figure (use as a context manager while drawing)."""
    import matplotlib

    return matplotlib.rc_context(RC)
