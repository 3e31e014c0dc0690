"""Plots written straight as SVG: log and linear axes, lines, markers, error bars, bands, bars,
images and legends, laid out in pixels with the figures' own font metrics.

The report's plots are a few hundred lines and markers each. Drawn through matplotlib (artists,
transforms, text shaping, layout, rasterising, PNG encoding) they took about 0.3 s apiece, most of
a report's time; written here as SVG they take a few milliseconds, stay sharp at every zoom, and
their text stays text in the HTML. PNG and PDF copies are converted from the same SVG on request
(aobench.report.figures). Sizes are pixels: text is FONT_PX (14 px, 8 pt at the 130 dpi the figures
were designed for), so labels read at 100% zoom in report.html (docs/reports.md, "Reports").
"""

from __future__ import annotations

import base64
import io
import itertools
import math
from dataclasses import dataclass, field
from xml.sax.saxutils import escape, quoteattr

import numpy as np

from aobench.report.raster import FONT_PX, LINE_PX, PNG_COMPRESS_LEVEL, text_size

FONT_FAMILY = "DejaVu Sans, Bitstream Vera Sans, Verdana, sans-serif"  # the metrics text_size measures
NOTE_PX = 12  # annotations beside points, smaller than labels
GRID = "#d9d9d9"
AXIS = "#000000"

# Unit outlines of the markers (radius 1, y down), one shape per method so no plot tells methods
# apart by colour alone; "o" is a circle.
_STAR = [(math.sin(k * math.pi / 5) * (1 if k % 2 == 0 else 0.45), -math.cos(k * math.pi / 5) * (1 if k % 2 == 0 else 0.45)) for k in range(10)]
_PLUS = [(-0.35, -1), (0.35, -1), (0.35, -0.35), (1, -0.35), (1, 0.35), (0.35, 0.35), (0.35, 1), (-0.35, 1),
         (-0.35, 0.35), (-1, 0.35), (-1, -0.35), (-0.35, -0.35)]  # fmt: skip
MARKER_SHAPES: dict[str, list[tuple[float, float]]] = {
    "s": [(-0.85, -0.85), (0.85, -0.85), (0.85, 0.85), (-0.85, 0.85)],
    "^": [(0, -1.1), (1, 0.75), (-1, 0.75)],
    "D": [(0, -1.15), (0.8, 0), (0, 1.15), (-0.8, 0)],
    "v": [(0, 1.1), (1, -0.75), (-1, -0.75)],
    "P": _PLUS,
    "X": [(x * 0.7071 - y * 0.7071, x * 0.7071 + y * 0.7071) for x, y in _PLUS],
    "*": [(1.3 * x, 1.3 * y) for x, y in _STAR],
    "h": [(math.sin(k * math.pi / 3), -math.cos(k * math.pi / 3)) for k in range(6)],
    "<": [(-1.1, 0), (0.75, -1), (0.75, 1)],
    ">": [(1.1, 0), (-0.75, -1), (-0.75, 1)],
    "p": [(math.sin(k * 2 * math.pi / 5), -math.cos(k * 2 * math.pi / 5)) for k in range(5)],
}
MARKERS = ("o", "s", "^", "D", "v", "P", "X", "*", "h", "<", ">", "p")


def text_width(text: str) -> float:
    return text_size(text)[0]


def wrap_px(text: str, width: float, size: int = FONT_PX) -> list[str]:
    """``text`` in lines of at most ``width`` pixels in the figures' font, broken at spaces (a word
    wider than that stands alone on its line); "\\n" breaks a line too."""
    lines: list[str] = []
    for part in text.split("\n"):
        line = ""
        for word in part.split(" "):
            trial = f"{line} {word}" if line else word
            if line and text_size(trial, size)[0] > width:
                lines.append(line)
                line = word
            else:
                line = trial
        lines.append(line)
    return lines


def _n(v: float) -> str:
    return f"{v:.2f}".rstrip("0").rstrip(".")


def marker_svg(marker: str, x: float, y: float, radius: float, colour: str, face: str | None, alpha: float = 1.0,
               width: float = 1.0) -> str:  # fmt: skip
    fill = face if face is not None else colour
    style = f'fill="{fill}" stroke="{colour}" stroke-width="{_n(width)}"' + (f' opacity="{_n(alpha)}"' if alpha < 1 else "")
    if marker not in MARKER_SHAPES:
        return f'<circle cx="{_n(x)}" cy="{_n(y)}" r="{_n(radius)}" {style}/>'
    points = " ".join(f"{_n(x + radius * dx)},{_n(y + radius * dy)}" for dx, dy in MARKER_SHAPES[marker])
    return f'<polygon points="{points}" {style}/>'


def text_svg(x: float, y: float, text: str, anchor: str = "start", size: int = FONT_PX, rotate: float = 0.0,
             weight: str | None = None) -> str:  # fmt: skip
    """One line of text with its baseline at y (``anchor``: start, middle or end)."""
    turn = f' transform="rotate({_n(rotate)} {_n(x)} {_n(y)})"' if rotate else ""
    bold = f' font-weight="{weight}"' if weight else ""
    size_attr = f' font-size="{size}"' if size != FONT_PX else ""
    return f'<text x="{_n(x)}" y="{_n(y)}" text-anchor="{anchor}"{size_attr}{bold}{turn}>{escape(text)}</text>'


def lines_svg(x: float, y: float, lines: list[str], anchor: str = "middle") -> str:
    """Lines of text, the first one's top at y."""
    return "".join(text_svg(x, y + FONT_PX + i * LINE_PX, line, anchor) for i, line in enumerate(lines))


def png_data_uri(pixels) -> str:
    """An RGB array (H x W x 3 uint8) or an aobench.report.raster.Indexed image as a PNG data: URI
    (the indexed one as a palette PNG)."""
    from PIL import Image

    from aobench.report.raster import Indexed

    buf = io.BytesIO()
    if isinstance(pixels, Indexed):
        h, w = pixels.shape
        image = Image.frombytes("P", (w, h), np.ascontiguousarray(pixels.indices, dtype=np.uint8).tobytes())
        image.putpalette(np.ascontiguousarray(pixels.palette, dtype=np.uint8).tobytes())
    else:
        image = Image.fromarray(np.ascontiguousarray(pixels, dtype=np.uint8))
    image.save(buf, format="PNG", compress_level=PNG_COMPRESS_LEVEL)
    return "data:image/png;base64," + base64.b64encode(buf.getvalue()).decode("ascii")


# ---------------------------------------------------------------------------------------------------
# Scales and ticks
# ---------------------------------------------------------------------------------------------------


def nice_step(span: float, count: int = 5) -> float:
    raw = span / max(count, 1)
    mag = 10 ** math.floor(math.log10(raw))
    return next(m * mag for m in (1, 2, 2.5, 5, 10) if m * mag >= raw * (1 - 1e-9))


def linear_ticks(lo: float, hi: float, count: int = 5) -> list[float]:
    step = nice_step(hi - lo, count)
    first = math.ceil(lo / step - 1e-9)
    return [round(k * step, 12) for k in range(first, math.floor(hi / step + 1e-9) + 1)]


def log_ticks(lo: float, hi: float, base: float = 10) -> list[float]:
    """1-2-5 ticks a decade (powers of two for base 2), thinned to powers of ten over a wide range;
    plain linear ticks when the range holds fewer than two."""
    subs = (1.0, 2.0, 5.0) if base == 10 else (1.0,)
    e0, e1 = math.floor(math.log(lo, base)) - 1, math.ceil(math.log(hi, base)) + 1
    ticks = [s * base**e for e in range(e0, e1 + 1) for s in subs if lo * (1 - 1e-9) <= s * base**e <= hi * (1 + 1e-9)]
    if len(ticks) > 9:
        ticks = [t for t in ticks if abs(math.log(t, base) - round(math.log(t, base))) < 1e-9]
    if len(ticks) < 2:
        ticks = [t for t in linear_ticks(lo, hi, 3) if t > 0]
    return ticks


def tick_text(v: float) -> str:
    return f"{v:.6g}"


# A scale that may be logarithmic turns so when its positive values span at least this ratio: a
# decade or more of time or error reads only on a log axis (docs/reports.md, "Figures").
DECADE = 10.0


@dataclass
class Scale:
    log: bool = False
    base: float = 10
    auto: bool = False  # log when every value is > 0 and they span DECADE or more (fit decides)
    lo: float = 0.0
    hi: float = 1.0
    ticks: list[float] = field(default_factory=list)
    labels: list[str] | None = None  # categorical ticks: labels at 0, 1, ...

    def t(self, v):
        return np.log(v) if self.log else np.asarray(v, dtype=np.float64)

    def fit(self, values: np.ndarray, pad: float = 0.05, include: tuple[float, ...] = ()) -> None:
        v = np.asarray([*np.ravel(values), *include], dtype=np.float64)
        if self.auto and self.labels is None:
            finite = v[np.isfinite(v)]
            self.log = bool(len(finite)) and bool(finite.min() > 0) and bool(finite.max() / finite.min() >= DECADE)
        v = v[np.isfinite(v) & ((v > 0) if self.log else True)]
        if self.labels is not None:
            self.lo, self.hi, self.ticks = -0.6, len(self.labels) - 0.4, list(range(len(self.labels)))
            return
        if not len(v):
            self.lo, self.hi = (1.0, 10.0) if self.log else (0.0, 1.0)
        elif self.log:
            lo, hi = math.log(v.min()), math.log(v.max())
            lo, hi = (lo - 0.4, hi + 0.4) if hi - lo < 1e-9 else (lo - pad * (hi - lo), hi + pad * (hi - lo))
            self.lo, self.hi = math.exp(lo), math.exp(hi)
        else:
            lo, hi = float(v.min()), float(v.max())
            if hi - lo < 1e-12:
                lo, hi = lo - max(abs(lo) * 0.1, 1e-3), hi + max(abs(hi) * 0.1, 1e-3)
            self.lo, self.hi = lo - pad * (hi - lo), hi + pad * (hi - lo)
        self.ticks = log_ticks(self.lo, self.hi, self.base) if self.log else linear_ticks(self.lo, self.hi)

    def tick_labels(self) -> list[str]:
        return list(self.labels) if self.labels is not None else [tick_text(t) for t in self.ticks]


# ---------------------------------------------------------------------------------------------------
# Axes and figure
# ---------------------------------------------------------------------------------------------------


@dataclass
class LegendEntry:
    label: str
    colour: str
    marker: str | None = None
    face: str | None = None  # marker fill (None: the colour; "white": hollow)
    dash: str | None = None  # SVG stroke-dasharray of a line sample; None: no line
    patch: bool = False  # a filled square (bars)


class Axes:
    """A plot panel at (x, y, width, height) pixels of its figure; data drawn in call order, clipped
    to the panel."""

    def __init__(self, x: float, y: float, width: float, height: float) -> None:
        self.box = (x, y, width, height)
        self.x, self.y = Scale(), Scale()
        self.items: list = []  # (kind, args) drawn once the scales are fitted
        self.xlabel = self.ylabel = ""
        self.rotate_xticks = False
        self.legend_entries: list[LegendEntry] = []
        self.thinned = 0  # notes left out by svg() where they had no free place
        self.y_include: tuple[float, ...] = ()  # values the y scale covers beside the data (a shared range)

    def set_xscale(self, log: bool, base: float = 10) -> None:
        self.x.log, self.x.base = log, base

    def set_yscale(self, log: bool, base: float = 10) -> None:
        self.y.log, self.y.base = log, base

    def auto_log(self, x: bool = True, y: bool = True) -> None:
        """Log axes where the data span a decade or more (Scale.auto), decided when the plot is drawn."""
        self.x.auto, self.y.auto = x, y

    def categories(self, labels: list[str]) -> None:
        self.x.labels = list(labels)

    def _add(self, kind: str, xs, ys, **kw) -> None:
        self.items.append((kind, np.asarray(xs, dtype=np.float64), np.asarray(ys, dtype=np.float64), kw))

    def line(self, x, y, colour: str, width: float = 1.4, dash: str | None = None, marker: str | None = None,
             radius: float = 3.5, label: str | None = None) -> None:  # fmt: skip
        self._add("line", x, y, colour=colour, width=width, dash=dash, marker=marker, radius=radius)
        if label:
            self.legend_entries.append(LegendEntry(label, colour, marker, None, dash or ""))

    def scatter(self, x, y, colour: str, marker: str = "o", radius: float = 3.5, face: str | None = None,
                alpha: float = 1.0, label: str | None = None, edge: float = 1.0) -> None:  # fmt: skip
        self._add("scatter", x, y, colour=colour, marker=marker, radius=radius, face=face, alpha=alpha, edge=edge)
        if label:
            self.legend_entries.append(LegendEntry(label, colour, marker, face))

    def xerrorbar(self, x, y, low, high, colour: str, alpha: float = 0.8, cap: float = 3.0) -> None:
        """Horizontal bars from ``low`` to ``high`` at each (x, y), with caps."""
        self._add("xerr", x, y, low=np.asarray(low, float), high=np.asarray(high, float), colour=colour, alpha=alpha, cap=cap)

    def band(self, x, low, high, colour: str, alpha: float = 0.18) -> None:
        self._add("band", x, low, high=np.asarray(high, float), colour=colour, alpha=alpha)

    def note(self, x: float, y: float, text: str) -> None:
        """A small label beside the point (x, y)."""
        self._add("note", [x], [y], colour=AXIS, text=text)

    def vline(self, x: float, colour: str, dash: str | None = "5 3", width: float = 1.0) -> None:
        self._add("vline", [x], [], colour=colour, dash=dash, width=width)

    def hline(self, y: float, colour: str, dash: str | None = "2 3", width: float = 1.4, label: str | None = None) -> None:
        self._add("hline", [], [y], colour=colour, dash=dash, width=width)
        if label:
            self.legend_entries.append(LegendEntry(label, colour, None, None, dash or ""))

    def bars(self, x, heights, width: float, colour: str, label: str | None = None) -> None:
        self._add("bars", x, heights, width=width, colour=colour)
        if label:
            self.legend_entries.append(LegendEntry(label, colour, patch=True))

    def _fit(self) -> None:
        xs, ys = [], []
        for kind, x, y, kw in self.items:
            if kind == "xerr":
                xs += [kw["low"], kw["high"]]
            elif kind == "band":
                ys.append(kw["high"])
            elif kind == "bars":
                xs += [x - kw["width"] / 2, x + kw["width"] / 2]
            xs.append(x)
            ys.append(y)
        ys += [np.asarray(self.y_include, dtype=np.float64)] if self.y_include else []
        bars = any(kind == "bars" for kind, *_ in self.items)  # their scale reaches down to 0
        self.x.fit(np.concatenate([np.ravel(a) for a in xs]) if xs else np.array([]))
        self.y.fit(np.concatenate([np.ravel(a) for a in ys]) if ys else np.array([]), include=(0.0,) if bars else ())
        if bars and not self.y.log and self.y.lo < 0 <= min(np.nanmin(np.ravel(y)) for y in ys):
            self.y.lo = 0.0  # bars stand on the panel's floor
            self.y.ticks = linear_ticks(self.y.lo, self.y.hi)

    def px(self, x) -> np.ndarray:
        bx, _, bw, _ = self.box
        lo, hi = self.x.t(self.x.lo), self.x.t(self.x.hi)
        return bx + (self.x.t(x) - lo) / (hi - lo) * bw

    def py(self, y) -> np.ndarray:
        _, by, _, bh = self.box
        lo, hi = self.y.t(self.y.lo), self.y.t(self.y.hi)
        return by + bh - (self.y.t(y) - lo) / (hi - lo) * bh

    def _ok(self, x, y) -> np.ndarray:
        ok = np.isfinite(x) & np.isfinite(y)
        if self.x.log:
            ok &= x > 0
        if self.y.log:
            ok &= y > 0
        return ok

    def svg(self, clip_id: str) -> str:
        self._fit()
        bx, by, bw, bh = self.box
        out = [f'<clipPath id="{clip_id}"><rect x="{_n(bx)}" y="{_n(by)}" width="{_n(bw)}" height="{_n(bh)}"/></clipPath>']
        ticks_x = [(float(self.px(t)), s) for t, s in zip(self.x.ticks, self.x.tick_labels(), strict=True)]
        ticks_y = [(float(self.py(t)), s) for t, s in zip(self.y.ticks, self.y.tick_labels(), strict=True)]
        ticks_x = [(p, s) for p, s in ticks_x if bx - 0.5 <= p <= bx + bw + 0.5]
        ticks_y = [(p, s) for p, s in ticks_y if by - 0.5 <= p <= by + bh + 0.5]
        if self.x.labels is None and not self.rotate_xticks:
            ticks_x = thin_ticks(ticks_x, self.x, lambda s: text_width(s) + 8)
        ticks_y = thin_ticks(ticks_y, self.y, lambda s: FONT_PX + 4.0)
        grid = "".join(f"M{_n(p)} {_n(by)}V{_n(by + bh)}" for p, _ in ticks_x if self.x.labels is None)
        grid += "".join(f"M{_n(bx)} {_n(p)}H{_n(bx + bw)}" for p, _ in ticks_y)
        if grid:
            out.append(f'<path d="{grid}" stroke="{GRID}" stroke-width="1" fill="none"/>')
        out.append(f'<g clip-path="url(#{clip_id})">')
        for kind, x, y, kw in self.items:
            if kind != "note":
                out.append(self._item_svg(kind, x, y, kw))
        out.append("</g>")
        out += self._notes_svg()
        out.append(f'<rect x="{_n(bx)}" y="{_n(by)}" width="{_n(bw)}" height="{_n(bh)}" fill="none" stroke="{AXIS}" stroke-width="1"/>')
        tick = "".join(f"M{_n(p)} {_n(by + bh)}v4" for p, _ in ticks_x) + "".join(f"M{_n(bx)} {_n(p)}h-4" for p, _ in ticks_y)
        out.append(f'<path d="{tick}" stroke="{AXIS}" stroke-width="1" fill="none"/>')
        for p, s in ticks_x:
            if self.rotate_xticks:
                out.append(text_svg(p + 4, by + bh + 10, s, "end", rotate=-45))
            else:
                out.append(text_svg(p, by + bh + 6 + FONT_PX, s, "middle"))
        for p, s in ticks_y:
            out.append(text_svg(bx - 7, p + FONT_PX * 0.35, s, "end"))
        if self.xlabel:
            drop = self.xtick_depth() + 6 + FONT_PX
            out.append(text_svg(bx + bw / 2, by + bh + drop, self.xlabel, "middle"))
        if self.ylabel:
            left = max((text_width(s) for _, s in ticks_y), default=0) + 14
            out.append(text_svg(bx - left, by + bh / 2, self.ylabel, "middle", rotate=-90))
        return "".join(out)

    def _notes_svg(self) -> list[str]:
        """The notes, each beside its point where its box overlaps no other note and no point and
        stays inside the panel; a note with no such place is left out (``self.thinned`` counts them),
        so no label is drawn over another or cut at the edge."""
        notes = [(float(self.px(x)[0]), float(self.py(y)[0]), kw["text"]) for kind, x, y, kw in self.items
                 if kind == "note" and self._ok(x, y).all()]  # fmt: skip
        points = []
        for kind, x, y, kw in self.items:
            if kind in ("scatter", "line") and (kind == "scatter" or kw.get("marker")):
                ok = self._ok(x, y)
                r = kw.get("radius", 3.5) + 1
                points += [(a - r, b - r, a + r, b + r) for a, b in zip(self.px(x[ok]), self.py(y[ok]), strict=True)]
        self.thinned, out = 0, []
        placed = place_labels(notes, self.box, points)
        for (_x, _y, text), where in zip(notes, placed, strict=True):
            if where is None:
                self.thinned += 1
                continue
            out.append(text_svg(where[0], where[3] - 2, text, size=NOTE_PX))
        return out

    def ylabel_room(self) -> float:
        """The margin left of the panel its y tick labels and y label need (fits the scales)."""
        self._fit()
        return max((text_width(t) for t in self.y.tick_labels()), default=0) + 14 + FONT_PX + 4

    def xtick_depth(self) -> float:
        """How far below the panel the x tick labels reach."""
        if self.rotate_xticks:
            return 10 + max((text_width(s) for s in self.x.tick_labels()), default=0) * 0.7071 + FONT_PX * 0.7
        return 6 + FONT_PX

    def _item_svg(self, kind: str, x, y, kw) -> str:
        colour = kw["colour"]
        if kind in ("vline", "hline"):  # a rule across the whole panel
            bx, by, bw, bh = self.box
            vertical = kind == "vline"
            if not self._ok(x if vertical else np.ones(1), np.ones(1) if vertical else y).all():
                return ""
            d = (f"M{_n(float(self.px(x[0])))} {_n(by)}V{_n(by + bh)}" if vertical
                 else f"M{_n(bx)} {_n(float(self.py(y[0])))}H{_n(bx + bw)}")  # fmt: skip
            return f'<path d="{d}" stroke="{colour}" stroke-width="{_n(kw["width"])}"{_dash(kw["dash"])} fill="none"/>'
        if kind == "band":
            ok = self._ok(x, y) & self._ok(x, kw["high"])
            if ok.sum() < 2:
                return ""
            xs, lo, hi = self.px(x[ok]), self.py(y[ok]), self.py(kw["high"][ok])
            pts = [*zip(xs, hi, strict=True), *reversed(list(zip(xs, lo, strict=True)))]
            return f'<polygon points="{_points(pts)}" fill="{colour}" fill-opacity="{_n(kw["alpha"])}" stroke="none"/>'
        if kind == "bars":
            ok = np.isfinite(x) & np.isfinite(y)
            out = []
            for xi, yi in zip(x[ok], y[ok], strict=True):
                x0, x1 = float(self.px(xi - kw["width"] / 2)), float(self.px(xi + kw["width"] / 2))
                y0, y1 = float(self.py(max(yi, 0.0))), float(self.py(0.0))
                out.append(f'<rect x="{_n(x0)}" y="{_n(y0)}" width="{_n(x1 - x0)}" height="{_n(y1 - y0)}" fill="{colour}"/>')
            return "".join(out)
        ok = self._ok(x, y)
        if kind == "note":
            if not ok.all():
                return ""
            return text_svg(float(self.px(x)[0]) + 5, float(self.py(y)[0]) - 5, kw["text"], size=NOTE_PX)
        if kind == "xerr":
            ok &= self._ok(kw["low"], y) & self._ok(kw["high"], y)
            px, py = self.px(x[ok]), self.py(y[ok])
            lo, hi, c = self.px(kw["low"][ok]), self.px(kw["high"][ok]), kw["cap"]
            d = "".join(f"M{_n(a)} {_n(b)}H{_n(e)}M{_n(a)} {_n(b - c)}v{_n(2 * c)}M{_n(e)} {_n(b - c)}v{_n(2 * c)}"
                        for a, e, b in zip(lo, hi, py, strict=True))  # fmt: skip
            return f'<path d="{d}" stroke="{colour}" stroke-width="1" opacity="{_n(kw["alpha"])}" fill="none"/>' if d else ""
        px, py = self.px(x[ok]), self.py(y[ok])
        if kind == "scatter":
            return "".join(marker_svg(kw["marker"], a, b, kw["radius"], colour, kw["face"], kw["alpha"], kw["edge"])
                           for a, b in zip(px, py, strict=True))  # fmt: skip
        out = []
        if len(px) >= 2:
            out.append(f'<polyline points="{_points(zip(px, py, strict=True))}" fill="none" stroke="{colour}" '
                       f'stroke-width="{_n(kw["width"])}"{_dash(kw["dash"])} stroke-linejoin="round"/>')  # fmt: skip
        if kw["marker"]:
            out += [marker_svg(kw["marker"], a, b, kw["radius"], colour, None) for a, b in zip(px, py, strict=True)]
        return "".join(out)


def thin_ticks(ticks: list[tuple[float, str]], scale: Scale, size) -> list[tuple[float, str]]:
    """Tick (position, label) pairs thinned until no two labels overlap (``size``: the room a label
    takes along the axis, centred on its tick): on a log axis the powers of the base first, then
    every other tick, as often as needed (never fewer than two)."""

    def crowded(ts) -> bool:
        ts = sorted(ts)
        return any(abs(b[0] - a[0]) < (size(a[1]) + size(b[1])) / 2 for a, b in itertools.pairwise(ts))

    if not crowded(ticks):
        return ticks
    if scale.log and scale.labels is None:
        powers = [(p, s) for (p, s), t in zip(ticks, _tick_values(scale, ticks), strict=True)
                  if t > 0 and abs(math.log(t, scale.base) - round(math.log(t, scale.base))) < 1e-9]  # fmt: skip
        if len(powers) >= 2:
            ticks = powers
    while crowded(ticks) and len(ticks) > 2:
        ticks = ticks[::2]
    return ticks


def _tick_values(scale: Scale, ticks: list[tuple[float, str]]) -> list[float]:
    """The values of ticks whose labels are tick_text's (numbers)."""
    out = []
    for _p, s in ticks:
        try:
            out.append(float(s))
        except ValueError:
            out.append(math.nan)
    return out


def place_labels(
    notes: list[tuple[float, float, str]], panel: tuple[float, float, float, float], obstacles: list[tuple]
) -> list[tuple[float, float, float, float] | None]:
    """Boxes (x0, y0, x1, y1) for the labels ``notes`` (x, y, text in pixels), each at the first of
    eight places around its point (right above, right below, left above, left below, right, left,
    above, below) whose box lies inside ``panel`` (x, y, width, height) and overlaps neither an
    obstacle box (the markers) nor a label placed before it; None where there is none. Greedy, in
    the order given: Imhof's rule of thumb for point labels (upper right first), without search."""
    bx, by, bw, bh = panel
    gap, height = 4.0, NOTE_PX + 2.0
    placed: list[tuple[float, float, float, float]] = []
    out: list[tuple[float, float, float, float] | None] = []

    def free(box, others) -> bool:
        x0, y0, x1, y1 = box
        if x0 < bx + 1 or y0 < by + 1 or x1 > bx + bw - 1 or y1 > by + bh - 1:
            return False
        return not any(x0 < c and a < x1 and y0 < d and b < y1 for a, b, c, d in [*placed, *others])

    for x, y, text in notes:
        w = text_size(text, NOTE_PX)[0] + 2.0
        candidates = [
            (x + gap, y - gap - height), (x + gap, y + gap), (x - gap - w, y - gap - height), (x - gap - w, y + gap),
            (x + 2 * gap, y - height / 2), (x - 2 * gap - w, y - height / 2), (x - w / 2, y - 2 * gap - height),
            (x - w / 2, y + 2 * gap),
        ]  # fmt: skip
        others = [o for o in obstacles if not (o[0] <= x <= o[2] and o[1] <= y <= o[3])]  # not its own marker
        chosen = next(
            ((cx, cy, cx + w, cy + height) for cx, cy in candidates if free((cx, cy, cx + w, cy + height), others)), None
        )
        if chosen is not None:
            placed.append(chosen)
        out.append(chosen)
    return out


BAR_PX = 14


def colour_bar_width(vmin: float, vmax: float, label: str) -> float:
    """The width Figure.colour_bar takes with its ticks and label."""
    widest = max(text_width(f"{vmin + (vmax - vmin) * f:.3g}") for f in (0.0, 0.5, 1.0))
    return BAR_PX + 10 + widest + len(label.split("\n")) * LINE_PX + 4


def _hex(rgb) -> str:
    return "#" + "".join(f"{int(c):02x}" for c in rgb[:3])


def _dash(dash: str | None) -> str:
    return f' stroke-dasharray="{dash}"' if dash else ""


def _points(pts) -> str:
    return " ".join(f"{_n(a)},{_n(b)}" for a, b in pts)


SAMPLE_PX = 26  # a legend entry's sample (line and marker) before its text


def legend_size(entries: list[LegendEntry]) -> tuple[float, float]:
    """(width, height) of a legend; a label may hold several lines ("\\n")."""
    width = max((text_width(line) for e in entries for line in e.label.split("\n")), default=0) + SAMPLE_PX + 18
    return width, sum(len(e.label.split("\n")) for e in entries) * LINE_PX + 10


def legend_svg(x: float, y: float, entries: list[LegendEntry]) -> str:
    """A framed legend, its top-left corner at (x, y)."""
    w, h = legend_size(entries)
    out = [f'<rect x="{_n(x)}" y="{_n(y)}" width="{_n(w)}" height="{_n(h)}" fill="white" fill-opacity="0.9" stroke="#cccccc"/>']
    row = 0
    for e in entries:
        lines = e.label.split("\n")
        cy = y + 5 + LINE_PX * (row + 0.5)
        row += len(lines)
        sx = x + 6
        if e.patch:
            out.append(f'<rect x="{_n(sx + 6)}" y="{_n(cy - 5)}" width="14" height="10" fill="{e.colour}"/>')
        if e.dash is not None:
            out.append(f'<path d="M{_n(sx)} {_n(cy)}h{SAMPLE_PX - 4}" stroke="{e.colour}" stroke-width="1.4"{_dash(e.dash)}/>')
        if e.marker:
            out.append(marker_svg(e.marker, sx + (SAMPLE_PX - 4) / 2, cy, 3.5, e.colour, e.face))
        for k, line in enumerate(lines):
            out.append(text_svg(sx + SAMPLE_PX + 4, cy + FONT_PX * 0.35 + k * LINE_PX, line))
    return "".join(out)


def panels(width: float, height: float, count: int = 1, title: str = "") -> tuple[Figure, list[Axes]]:
    """A figure ``width`` x ``height`` pixels with ``count`` panels side by side, margins for tick
    labels and axis labels, and the title wrapped above; :meth:`Figure.legend_below` adds the legend."""
    import textwrap

    lines = textwrap.wrap(title, int(width / 8)) if title else []
    top, left, right, bottom, gap = 12 + LINE_PX * len(lines), 80.0, 16.0, 2 * FONT_PX + 30, 90.0
    panel = (width - left - right - gap * (count - 1)) / count
    fig = Figure(width, height)
    if lines:
        fig.text_lines(width / 2, 6, lines)
    axes = [fig.add_axes(left + k * (panel + gap), top, panel, height - top - bottom) for k in range(count)]
    return fig, axes


class Figure:
    """An SVG figure ``width`` x ``height`` pixels: panels, free text, legends and images."""

    def __init__(self, width: float, height: float) -> None:
        self.width, self.height = math.ceil(width), math.ceil(height)
        self.axes: list[Axes] = []
        self.extra: list[str] = []

    def add_axes(self, x: float, y: float, width: float, height: float) -> Axes:
        ax = Axes(x, y, width, height)
        self.axes.append(ax)
        return ax

    def text_lines(self, x: float, y: float, lines: list[str], anchor: str = "middle") -> None:
        self.extra.append(lines_svg(x, y, lines, anchor))

    def text(self, x: float, y: float, text: str, anchor: str = "start", rotate: float = 0.0) -> None:
        self.extra.append(text_svg(x, y, text, anchor, rotate=rotate))

    def legend_below(self) -> None:
        """One legend of every panel's labelled series (each label once), centred under the figure,
        which grows to hold it."""
        entries = list({e.label: e for ax in self.axes for e in ax.legend_entries}.values())
        if not entries:
            return
        w, h = legend_size(entries)
        self.legend(max((self.width - w) / 2, 4), self.height, entries)
        self.height = math.ceil(self.height + h + 8)

    def legend(self, x: float, y: float, entries: list[LegendEntry]) -> None:
        if entries:
            self.extra.append(legend_svg(x, y, entries))

    def image(self, pixels, x: float, y: float, width: float, height: float, uri: str | None = None) -> None:
        """An RGB (or raster.Indexed) image stretched to the box, pixels kept square and sharp
        (nearest neighbour); ``uri``: its PNG data: URI, made already (png_data_uri)."""
        self.extra.append(
            f'<image x="{_n(x)}" y="{_n(y)}" width="{_n(width)}" height="{_n(height)}" preserveAspectRatio="none" '
            f'image-rendering="optimizeSpeed" xlink:href={quoteattr(uri or png_data_uri(pixels))}/>'
        )

    def colour_bar_across(self, x: float, y: float, width: float, lut: np.ndarray, vmin: float, vmax: float,
                          extend: str = "neither") -> float:  # fmt: skip
        """A horizontal colour bar BAR_PX high across ``width`` (vmin at the left), three ticks
        with their values under it, triangles at the ends that ``extend`` ("both", "max"); the height
        it takes. Marked class="colourbar" with its box, so a test finds every bar."""
        tip = BAR_PX if extend != "neither" else 0
        left, right = x + (tip if extend == "both" else 0), x + width - tip
        ramp = np.ascontiguousarray(lut[None, :, :].repeat(2, axis=0))
        out = [f'<g class="colourbar" data-box="{_n(x)} {_n(y)} {_n(width)} {BAR_PX}">']
        out.append(
            f'<image x="{_n(left)}" y="{_n(y)}" width="{_n(right - left)}" height="{BAR_PX}" preserveAspectRatio="none" '
            f'xlink:href={quoteattr(png_data_uri(ramp))}/>'
        )
        if extend in ("both", "max"):
            out.append(f'<polygon points="{_points([(right, y), (right, y + BAR_PX), (x + width, y + BAR_PX / 2)])}" fill="{_hex(lut[-1])}"/>')
        if extend == "both":
            out.append(f'<polygon points="{_points([(left, y), (left, y + BAR_PX), (x, y + BAR_PX / 2)])}" fill="{_hex(lut[0])}"/>')
        out.append(f'<rect x="{_n(left)}" y="{_n(y)}" width="{_n(right - left)}" height="{BAR_PX}" fill="none" stroke="{AXIS}" stroke-width="1"/>')
        ticks = [(0.0, "start"), (0.5, "middle"), (1.0, "end")]
        texts = [f"{vmin + (vmax - vmin) * frac:.3g}" for frac, _ in ticks]
        if sum(text_width(t) for t in texts) + 16 > right - left:
            ticks, texts = [ticks[0], ticks[2]], [texts[0], texts[2]]  # a narrow bar: its ends only, never overlapping
        for (frac, anchor), tick in zip(ticks, texts, strict=True):
            tx = left + frac * (right - left)
            out.append(f'<path d="M{_n(tx)} {_n(y + BAR_PX)}v4" stroke="{AXIS}"/>')
            out.append(text_svg(tx, y + BAR_PX + 4 + FONT_PX, tick, anchor))
        out.append("</g>")
        self.extra.append("".join(out))
        return BAR_PX + 6 + FONT_PX

    def box(self, x: float, y: float, width: float, height: float, fill: str) -> None:
        self.extra.append(f'<rect x="{_n(x)}" y="{_n(y)}" width="{_n(width)}" height="{_n(height)}" fill="{fill}"/>')

    def rectangle(self, x: float, y: float, width: float, height: float, colour: str, line: float = 2.0) -> None:
        self.extra.append(f'<rect x="{_n(x)}" y="{_n(y)}" width="{_n(width)}" height="{_n(height)}" fill="none" '
                          f'stroke="{colour}" stroke-width="{_n(line)}"/>')  # fmt: skip

    def colour_bar(self, x: float, y: float, height: float, lut: np.ndarray, vmin: float, vmax: float, label: str,
                   extend: str = "neither") -> None:  # fmt: skip
        """A vertical colour bar BAR_PX wide (``lut``: 256 x 3 uint8, vmin first), vmax at the top,
        three ticks with their values, the label (lines) turned beside them; triangles at the ends
        that ``extend`` ("both", "max") past the range, where values saturate."""
        tip = BAR_PX if extend != "neither" else 0
        top, bottom = y + tip, y + height - (tip if extend == "both" else 0)
        ramp = np.ascontiguousarray(lut[::-1][:, None, :].repeat(2, axis=1))
        self.extra.append(f'<g class="colourbar" data-box="{_n(x)} {_n(y)} {_n(colour_bar_width(vmin, vmax, label))} {_n(height)}"></g>')
        self.extra.append(
            f'<image x="{_n(x)}" y="{_n(top)}" width="{BAR_PX}" height="{_n(bottom - top)}" preserveAspectRatio="none" '
            f'xlink:href={quoteattr(png_data_uri(ramp))}/>'
        )
        if extend in ("both", "max"):
            self.extra.append(f'<polygon points="{_points([(x, top), (x + BAR_PX, top), (x + BAR_PX / 2, y)])}" fill="{_hex(lut[-1])}"/>')
        if extend == "both":
            tri = [(x, bottom), (x + BAR_PX, bottom), (x + BAR_PX / 2, y + height)]
            self.extra.append(f'<polygon points="{_points(tri)}" fill="{_hex(lut[0])}"/>')
        self.rectangle(x, top, BAR_PX, bottom - top, AXIS, 1.0)
        widest = 0.0
        for frac in (0.0, 0.5, 1.0):
            ty = bottom - frac * (bottom - top)
            tick = f"{vmin + (vmax - vmin) * frac:.3g}"
            self.extra.append(f'<path d="M{_n(x + BAR_PX)} {_n(ty)}h4" stroke="{AXIS}"/>')
            self.text(x + BAR_PX + 6, ty + FONT_PX * 0.35, tick)
            widest = max(widest, text_width(tick))
        for i, line in enumerate(label.split("\n")):
            self.text(x + BAR_PX + 10 + widest + FONT_PX + i * LINE_PX, y + height / 2, line, "middle", rotate=-90)

    def svg(self) -> str:
        body = "".join(ax.svg(f"clip{i}") for i, ax in enumerate(self.axes)) + "".join(self.extra)
        return (
            f'<svg xmlns="http://www.w3.org/2000/svg" xmlns:xlink="http://www.w3.org/1999/xlink" width="{self.width}" height="{self.height}" '
            f'viewBox="0 0 {self.width} {self.height}" font-family="{FONT_FAMILY}" font-size="{FONT_PX}">'
            f'<rect width="100%" height="100%" fill="white"/>{body}</svg>\n'
        )
