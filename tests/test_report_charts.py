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
