"""The error decomposition of a run's report: each screen-space method's error split into what it
makes of the depth buffer and what no depth buffer holds (docs/metrics.md, "Error decomposition").

Per view, the height-field reference (images/<view>/heightfield.npz) traces the AO definition
against the G-buffer's depth, so a row's ``rmse_hf`` (the method against it) is its estimator
error, and the view's ``repr_rmse`` (the height-field reference against the path-traced one) its
representation error; ``rmse`` is the total against the path-traced reference. Per method the
setting with the least mean ``rmse`` over seeds stands for it. One table, and one figure for the
whole report (an SVG of two rows of small panels): per view the |HF - mesh| image (where the
depth buffer misses the scene) over paired columns of total and estimator RMSE per method, with the
view's representation RMSE as a line (the part no method working from this depth buffer can remove).
"""

from __future__ import annotations

import json
import math

import numpy as np

from aobench.report import document as doc
from aobench.report.build import Files
from aobench.report.images import load_reference
from aobench.report.load import RunFolder, View
from aobench.report.tables import Column, Table, format_value

COLUMNS = ("rmse", "rmse_hf", "repr_rmse", "repr_pixels", "rmse_repr_in", "rmse_repr_out")


def method_picks(run: RunFolder, view: View) -> list[dict]:
    """Per method with a height-field score on ``view``: its setting of least mean ``rmse`` over
    seeds, with the mean of each decomposition column over those seeds."""
    rows = run.view_rows(view)
    if rows.empty or not set(COLUMNS) <= set(rows.columns):
        return []
    rows = rows[rows["status"].eq("ok") & np.isfinite(rows["rmse_hf"].astype(float))]
    rows = rows.assign(setting=rows["params"].map(_without_seed))
    picks = []
    for method, m_rows in rows.groupby("method", sort=False):
        means = m_rows.groupby("setting", sort=False)[list(COLUMNS)].mean(numeric_only=True)
        means = means[np.isfinite(means["rmse"])]
        if means.empty:
            continue
        params = means["rmse"].idxmin()
        picks.append({"method": method, "params": params, **{c: _number(means.loc[params, c]) for c in COLUMNS}})
    return picks


def _number(value) -> float:
    """A mean as a float; NaN for pandas' missing value (a row without that score: NA in an Int64 column)."""
    try:
        return float(value)
    except (TypeError, ValueError):
        return math.nan


def _without_seed(params: str) -> str:
    """A row's parameters (JSON) less its seed: the rows of one setting over seeds."""
    try:
        values = json.loads(params)
    except (TypeError, ValueError):
        return str(params)
    return (
        json.dumps({k: v for k, v in values.items() if k != "seed"}, sort_keys=True)
        if isinstance(values, dict)
        else str(params)
    )


def representation_image(run: RunFolder, view: View) -> np.ndarray | None:
    """|height-field reference - path-traced reference| on the pixels both hit (NaN elsewhere);
    None when either file is missing."""
    lost = f"the representation image of {view.title} in the error decomposition"
    hf_file, ref_file = run.heightfield_file(view), run.reference_file(view)
    hf = load_reference(hf_file, run.on_damage(hf_file, lost))
    ref = load_reference(ref_file, run.on_damage(ref_file, lost))
    if hf is None or ref is None or hf["accessibility"].shape != ref["accessibility"].shape:
        return None
    both = np.asarray(hf["mask"], bool) & np.asarray(ref["mask"], bool)
    return np.where(both, np.abs(hf["accessibility"].astype(np.float64) - ref["accessibility"]), np.nan)


def decomposition_blocks(run: RunFolder, files: Files) -> list:
    """The report's section: a table per method and view, and one figure for every view."""
    views = [(v, method_picks(run, v)) for v in run.views()]
    views = [(v, p) for v, p in views if p]
    if not views:
        return []
    t = Table(
        "decomposition",
        "Error decomposition: each method's best setting per view",
        [
            Column("view", "view"),
            Column("method", "method"),
            Column("rmse", "total RMSE (vs mesh)", True),
            Column("rmse_hf", "estimator RMSE (vs HF)", True),
            Column("repr_rmse", "representation RMSE (HF vs mesh)", True),
            Column("rmse_repr_in", "RMSE in repr. mask", True),
            Column("rmse_repr_out", "RMSE outside", True),
            Column("repr_pixels", "repr. mask pixels", True),
            Column("params", "parameters"),
        ],
        caption=(
            "Per method its setting of least mean RMSE over seeds (the means over seeds). Estimator: the method "
            "against the height-field reference (the AO definition traced against the G-buffer's depth: what the "
            "method makes of the depth buffer). Representation: the height-field reference against the path-traced "
            "one (hidden, thin and off-screen occluders: what no method working from this depth buffer can see). "
            "The representation mask holds the pixels where the two references differ by more than 0.05."
        ),
    )
    t.hidden = {"params"}
    for view, picks in views:
        for p in picks:
            pixels = p["repr_pixels"]
            t.add({"view": view.title, **p}, {"repr_pixels": format_value(int(pixels)) if math.isfinite(pixels) else "-"})
    images = [representation_image(run, v) for v, _ in views]
    name = "decomposition"
    figure = files.later(
        lambda: decomposition_figure([v.title for v, _ in views], [p for _, p in views], images),
        name,
        "Error decomposition per view. Top: |HF - mesh|, where the depth buffer misses the scene. Bottom: per "
        "method (its best setting) the total RMSE against the path-traced reference and the estimator RMSE against "
        "the height-field reference; the dashed line is the view's representation RMSE.",
        "error decomposition per view: representation error images and per-method paired RMSE columns",
    )
    return [
        doc.Heading(2, "Error decomposition"),
        doc.Text(
            "Each screen-space method's error split into its estimator error (against the height-field reference, "
            "which sees only the depth buffer) and the representation error (the height-field reference against the "
            "path-traced one), per view (docs/metrics.md, 'Error decomposition')."
        ),
        files.table(t),
        figure,
    ]


def decomposition_figure(titles: list[str], picks: list[list[dict]], images: list[np.ndarray | None]):
    """Per view a column: the |HF - mesh| image (one colour scale for all, its bar at the right) over
    paired bars of total and estimator RMSE per method, the representation RMSE as a dashed line."""
    from aobench.report.chart import FONT_PX, LINE_PX, Figure, LegendEntry, colour_bar_width, legend_size, text_width
    from aobench.report.raster import colour_mapped, lut

    n, panel, gap, left = len(titles), 300, 52, 78
    finite = [np.nanmax(a) for a in images if a is not None and np.isfinite(a).any()]
    top = max(max(finite, default=0.0), 1e-3)
    bar_w = colour_bar_width(0.0, top, "|HF - mesh|") + 12
    methods = [q["method"] for p in picks for q in p]
    tick_drop = 16 + max((text_width(m) for m in methods), default=0) * 0.7071 + FONT_PX
    title_h = 8 + LINE_PX * max(len(_wrapped(t)) for t in titles)
    entries = [
        LegendEntry("total (vs mesh)", "#0072B2", patch=True),
        LegendEntry("estimator (vs HF)", "#E69F00", patch=True),
        LegendEntry("representation (HF vs mesh)", "#000000", dash="5 3"),
    ]
    legend_w, legend_h = legend_size(entries)
    width = left + n * panel + (n - 1) * gap + bar_w
    image_h = max((panel * min(1.0, a.shape[0] / a.shape[1]) for a in images if a is not None), default=panel / 2)
    bars_top = title_h + image_h + 24
    fig = Figure(max(width, legend_w + 20), bars_top + 0.55 * panel + tick_drop + legend_h + 10)
    for k, (title, p, image) in enumerate(zip(titles, picks, images, strict=True)):
        x = left + k * (panel + gap)
        fig.text_lines(x + panel / 2, 0, _wrapped(title))
        h, w = (image.shape if image is not None else (3, 4))
        iw, ih = (panel, panel * h / w) if w >= h else (panel * w / h, panel)
        if image is None:
            fig.text_lines(x + panel / 2, title_h + image_h / 2 - LINE_PX, ["no height-field", "reference"])
        else:
            fig.image(colour_mapped(image, "magma", 0.0, top, "#ffffff"), x + (panel - iw) / 2, title_h, iw, ih)
        ax = fig.add_axes(x, bars_top, panel, 0.55 * panel)
        ax.categories([q["method"] for q in p])
        ax.rotate_xticks = True
        at = np.arange(len(p))
        ax.bars(at - 0.2, [q["rmse"] for q in p], 0.4, entries[0].colour)
        ax.bars(at + 0.2, [q["rmse_hf"] for q in p], 0.4, entries[1].colour)
        representation = p[0]["repr_rmse"]
        if math.isfinite(representation):
            ax.hline(representation, "#000000", dash="5 3")
        ax.ylabel = "RMSE" if k == 0 else ""
    if finite:
        fig.colour_bar(left + n * panel + (n - 1) * gap + 12, title_h, image_h, lut("magma"), 0.0, top, "|HF - mesh|")
    fig.legend((fig.width - legend_w) / 2, fig.height - legend_h - 6, entries)
    return fig


def _wrapped(title: str) -> list[str]:
    import textwrap

    return textwrap.wrap(title, 38) or [""]
