"""The SVG plots of aobench.report.chart: ticks, the log scale's mapping, the marker shapes, and the
colour tables the report colours images with (stored so that a report need not import matplotlib)."""

from __future__ import annotations

import math
import xml.etree.ElementTree as ET

import numpy as np
import pytest

from aobench.report import chart
from aobench.report.raster import colour_mapped, lut


def test_the_stored_colour_tables_are_matplotlibs():
    """colourmaps.npz against matplotlib's own maps, sampled as tools/colourmaps.py samples them."""
    from matplotlib import colormaps

    for name in ("gray", "RdBu", "magma"):
        expected = np.round(colormaps[name](np.linspace(0.0, 1.0, 256))[:, :3] * 255).astype(np.uint8)
        assert np.array_equal(lut(name), expected), name
    # the ends of the range and a value past it map to the table's ends; NaN to the "bad" colour
    out = colour_mapped(np.array([0.0, 1.0, 7.0, np.nan]), "magma", 0.0, 1.0, "#102030")
    assert out.tolist() == [lut("magma")[0].tolist(), lut("magma")[255].tolist(), lut("magma")[255].tolist(), [16, 32, 48]]


def test_ticks_are_1_2_5_a_decade_powers_of_two_or_nice_linear_steps():
    assert chart.log_ticks(0.4, 30.0) == pytest.approx([0.5, 1, 2, 5, 10, 20])
    assert chart.log_ticks(3.0, 20.0, base=2) == [4, 8, 16]
    # eight decades: only the powers of ten
    assert chart.log_ticks(1e-3, 1e5) == pytest.approx([10.0**k for k in range(-3, 6)])
    # a range narrower than one 1-2-5 step gets linear ticks instead of a single tick
    assert chart.log_ticks(0.055, 0.085) == pytest.approx([0.06, 0.07, 0.08])
    assert chart.linear_ticks(0.0, 1.0) == pytest.approx([0.0, 0.2, 0.4, 0.6, 0.8, 1.0])
    # span 0.074: a fifth of it is 0.0148, rounded up to the nice step 0.02
    assert chart.linear_ticks(-0.013, 0.061) == pytest.approx([0.0, 0.02, 0.04, 0.06])


def test_a_log_axis_places_values_by_their_logarithm():
    """x = x0 + w * log(v / lo) / log(hi / lo), y from the bottom of the panel up."""
    fig = chart.Figure(400, 300)
    ax = fig.add_axes(50, 20, 300, 200)
    ax.set_xscale(True)
    ax.set_yscale(True)
    ax.scatter([1.0, 100.0], [0.01, 1.0], "#000000")
    root = ET.fromstring(fig.svg())
    lo, hi = ax.x.lo, ax.x.hi
    assert lo < 1.0 and hi > 100.0 and math.log(hi / 100.0) == pytest.approx(math.log(1.0 / lo))  # 5% padding each side
    expected_x = [50 + 300 * math.log(v / lo) / math.log(hi / lo) for v in (1.0, 100.0)]
    expected_y = [20 + 200 - 200 * math.log(v / ax.y.lo) / math.log(ax.y.hi / ax.y.lo) for v in (0.01, 1.0)]
    circles = [c for c in root.iter("{http://www.w3.org/2000/svg}circle")]
    assert [float(c.get("cx")) for c in circles] == pytest.approx(expected_x, abs=0.006)
    assert [float(c.get("cy")) for c in circles] == pytest.approx(expected_y, abs=0.006)
    # values a log axis cannot show (0, negative, NaN) are left out, not drawn at an edge
    ax.scatter([0.0, -1.0, np.nan], [1.0, 1.0, 1.0], "#000000")
    assert len(list(ET.fromstring(fig.svg()).iter("{http://www.w3.org/2000/svg}circle"))) == 2


def test_every_marker_has_its_own_shape():
    outlines = {m: tuple(chart.MARKER_SHAPES.get(m, [("circle",)])) for m in chart.MARKERS}
    assert len(set(outlines.values())) == len(chart.MARKERS)


def test_text_is_escaped_and_the_figure_is_well_formed_xml():
    fig = chart.Figure(200, 100)
    fig.text(10, 20, 'a < b & "c"')
    root = ET.fromstring(fig.svg())
    assert [t.text for t in root.iter("{http://www.w3.org/2000/svg}text")] == ['a < b & "c"']
    assert (root.get("width"), root.get("height")) == ("200", "100")


def _note_boxes(svg: str) -> list[tuple[float, float, float, float]]:
    """The boxes of the small (12 px) labels of an SVG, from their text, anchor and baseline, measured
    with the figures' font (aobench.report.raster.text_size)."""
    from aobench.report.raster import text_size

    root = ET.fromstring(svg)
    out = []
    for t in root.iter("{http://www.w3.org/2000/svg}text"):
        if t.get("font-size") != str(chart.NOTE_PX):
            continue
        w = text_size(t.text, chart.NOTE_PX)[0]
        x, y = float(t.get("x")), float(t.get("y"))
        x0 = {"start": x, "middle": x - w / 2, "end": x - w}[t.get("text-anchor")]
        out.append((x0, y - chart.NOTE_PX, x0 + w, y + 3))
    return out


def test_the_flicker_plot_labels_never_overlap_nor_leave_the_axes():
    """Twelve settings of three paths, bunched near one another and against the axes' edges: every
    label drawn lies inside the panel and overlaps no other (boxes from the SVG's own text); those
    that find no free place are left out and counted, never drawn over another."""
    from aobench.report.temporal import flicker_error_figure

    rows = []
    for i in range(12):
        path = ("orbit", "dolly", "pan")[i % 3]
        rows.append({"scene": "bunny", "path": path, "method": f"m{i % 4}", "param_jitter": "hash", "post": "[]",
                     "rmse_mean": 0.05 + 0.001 * i, "flicker": 0.01 + 0.0002 * (i % 5)})  # fmt: skip
    fig = flicker_error_figure(rows)
    svg = fig.svg()
    (ax,) = fig.axes
    boxes = _note_boxes(svg)
    bx, by, bw, bh = ax.box
    assert len(boxes) + ax.thinned == len(rows) and boxes
    assert all(bx <= x0 and x1 <= bx + bw and by <= y0 and y1 <= by + bh for x0, y0, x1, y1 in boxes), boxes
    overlaps = [(a, b) for i, a in enumerate(boxes) for b in boxes[i + 1 :]
                if a[0] < b[2] and b[0] < a[2] and a[1] < b[3] and b[1] < a[3]]  # fmt: skip
    assert overlaps == []


def test_place_labels_prefers_the_upper_right_and_refuses_what_has_no_room():
    """A label 40 px wide at a point with room everywhere goes above right (4 px off); a second label
    at the same point takes the next free place (below right); at a point in a panel too small for
    any box, none."""
    first, second = chart.place_labels([(100.0, 100.0, "abc"), (100.0, 100.0, "abc")], (0, 0, 400, 300), [])
    assert first is not None and second is not None
    assert first[0] == pytest.approx(104.0) and first[3] == pytest.approx(96.0)  # right of x, above y
    assert second[0] == pytest.approx(104.0) and second[1] == pytest.approx(104.0)  # right of x, below y
    assert chart.place_labels([(5.0, 5.0, "a long label")], (0, 0, 10, 10), []) == [None]


def test_a_scale_turns_logarithmic_where_its_values_span_a_decade():
    """Scale.auto: log for 0.01 to 0.1 (a ratio of 10), linear for 0.02 to 0.1 (5) and for values
    that reach 0 (no log axis holds them)."""
    for values, log in (([0.01, 0.05, 0.1], True), ([0.02, 0.1], False), ([0.0, 0.5, 10.0], False)):
        scale = chart.Scale(auto=True)
        scale.fit(np.array(values))
        assert scale.log is log, values


def test_crowded_ticks_are_thinned_to_powers_of_ten_then_every_other():
    """1-2-5 ticks from 0.5 to 50 on a 120-px axis: their labels would overlap, so the powers of ten
    (1, 10) are kept; on a wide axis every tick stays."""
    scale = chart.Scale(log=True)
    scale.fit(np.array([0.5, 50.0]), pad=0.0)
    ticks = [(120 * math.log(t / 0.5) / math.log(100), chart.tick_text(t)) for t in scale.ticks]
    thinned = chart.thin_ticks(ticks, scale, lambda s: chart.text_width(s) + 8)
    assert [s for _p, s in thinned] == ["1", "10"]
    wide = [(p * 10, s) for p, s in ticks]
    assert chart.thin_ticks(wide, scale, lambda s: chart.text_width(s) + 8) == wide


def test_a_narrow_colour_bar_labels_its_ends_only_and_is_marked():
    """Three values fit a 300-px bar; on an 80-px one the middle value would touch its neighbours, so
    only the ends are written. Each bar's box is in its data-box (what the browser test reads)."""
    from aobench.report.raster import lut

    fig = chart.Figure(400, 200)
    fig.colour_bar_across(10, 10, 300, lut("RdBu"), -0.401, 0.401, "both")
    fig.colour_bar_across(10, 100, 80, lut("RdBu"), -0.401, 0.401, "both")
    root = ET.fromstring(fig.svg())
    bars = [g for g in root.iter("{http://www.w3.org/2000/svg}g") if g.get("class") == "colourbar"]
    assert [g.get("data-box") for g in bars] == ["10 10 300 14", "10 100 80 14"]
    assert [t.text for t in bars[0].iter("{http://www.w3.org/2000/svg}text")] == ["-0.401", "0", "0.401"]
    assert [t.text for t in bars[1].iter("{http://www.w3.org/2000/svg}text")] == ["-0.401", "0.401"]


def test_an_axis_covers_the_values_it_is_told_to_include():
    """Axes.y_include: a shared error scale (a time figure and a count figure side by side) reaches
    values the panel's own data do not: 0.01 to 0.5 around data at 0.1 and 0.2 on a log axis."""
    own, shared = chart.Axes(0, 0, 200, 100), chart.Axes(0, 0, 200, 100)
    for ax in (own, shared):
        ax.set_xscale(True)
        ax.set_yscale(True)
        ax.scatter([1.0, 2.0], [0.1, 0.2], "#000000", "o", 3.0)
    shared.y_include = (0.01, 0.5)
    own._fit()
    shared._fit()
    assert own.y.lo > 0.01 and own.y.hi < 0.5
    assert shared.y.lo <= 0.01 and shared.y.hi >= 0.5
