"""The error decomposition of a run's report: each screen-space method's error split into what more
samples would buy and what no sample count fixes (docs/metrics.md, "The error split"), and apart from
it the height-field bound (docs/metrics.md, "The height-field bound").

The split: a row's ``rmse_sampling`` (the method against its setting's converged limit, the same method
at converged sample counts), ``rmse_model`` (the limit against the path-traced reference) and
``mse_cross`` add up to its ``mse``: mse = rmse_sampling^2 + rmse_model^2 + mse_cross. Per method the
setting with the least mean ``rmse`` over seeds stands for it, its parts averaged over seeds in MSE
units, so the shares of the MSE add up to 100% for the means too.

The height-field bound is not a part of the split: the height-field reference (images/<view>/
heightfield.npz) traces the AO definition against the G-buffer's depth with one thickness assumption,
the best any depth-buffer method making that assumption could reach; a method need not make it, so
``rmse_hf`` can exceed the total. Its table is apart, and so is the |HF - mesh| image above the split's
bars in the one figure (an SVG of two rows of small panels).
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

SPLIT = ("rmse", "mse", "rmse_sampling", "rmse_model", "mse_cross", "limit_converged", "limit_scale", "limit_seeds")
BOUND = ("rmse_hf", "repr_rmse", "repr_pixels", "rmse_repr_in", "rmse_repr_out")
COLUMNS = (*SPLIT, *BOUND)


def _setting_means(rows, columns: list[str]) -> dict[str, np.ndarray]:
    """Per setting (first-seen order) the mean of each of ``columns`` over its rows, NaN left out (NaN
    where all are): pandas' Series.mean, computed as it is (the non-NaN values summed in row order,
    divided by their count), over one float array instead of a Series per setting and column."""
    values = rows[columns].to_numpy(dtype=float)
    missing = np.isnan(values)
    filled = np.where(missing, 0.0, values)
    out: dict[str, np.ndarray] = {}
    groups = rows.groupby("setting", sort=False).indices
    for setting, index in sorted(groups.items(), key=lambda item: item[1][0]):  # first-seen order
        count = (~missing[index]).sum(axis=0)
        # each column's values contiguous, summed along the last axis: the order of a Series' sum
        sums = np.ascontiguousarray(filled[index].T).sum(axis=1)
        with np.errstate(invalid="ignore", divide="ignore"):
            out[setting] = np.where(count > 0, sums / count, np.nan)
    return out


def method_picks(run: RunFolder, view: View) -> list[dict]:
    """Per method with a split or a height-field score on ``view``: its setting of least mean ``rmse``
    over seeds, with the means over those seeds (the split's parts in MSE units: ``rmse_sampling`` and
    ``rmse_model`` are root mean squares over seeds, so they add up with ``mse_cross`` to the mean
    ``mse``; ``split`` says whether the setting has one, ``bound`` whether it has a height-field score)."""
    rows = run.view_rows(view)
    present = [c for c in COLUMNS if c in rows.columns]
    if rows.empty or "rmse" not in rows.columns or not ({"rmse_sampling", "rmse_hf"} & set(present)):
        return []
    rows = rows.assign(**{c: np.nan for c in COLUMNS if c not in rows.columns})
    ok = rows["status"].eq("ok")
    has_split = np.isfinite(rows["rmse_sampling"].astype(float))
    has_bound = np.isfinite(rows["rmse_hf"].astype(float))
    rows = rows[ok & (has_split | has_bound)]
    rows = rows.assign(
        setting=rows["params"].map(_without_seed),
        sampling_mse=rows["rmse_sampling"].astype(float) ** 2,
        model_mse=rows["rmse_model"].astype(float) ** 2,
    )
    numeric = [*COLUMNS, "sampling_mse", "model_mse"]
    picks = []
    for method, m_rows in rows.groupby("method", sort=False):
        means = _setting_means(m_rows, numeric)
        finite = {k: v for k, v in means.items() if np.isfinite(v[numeric.index("rmse")])}
        if not finite:
            continue
        params = min(finite, key=lambda k: finite[k][numeric.index("rmse")])  # the first of equal ones
        row = {c: _number(finite[params][i]) for i, c in enumerate(numeric)}
        row["rmse_sampling"] = math.sqrt(row["sampling_mse"]) if math.isfinite(row["sampling_mse"]) else math.nan
        row["rmse_model"] = math.sqrt(row["model_mse"]) if math.isfinite(row["model_mse"]) else math.nan
        mse = row["mse"]
        for part, value in (
            ("sampling", row["sampling_mse"]),
            ("model", row["model_mse"]),
            ("cross", row["mse_cross"]),
        ):
            row[f"share_{part}"] = value / mse if math.isfinite(value) and mse > 0 else math.nan
        row["split"] = math.isfinite(row["rmse_sampling"])
        row["bound"] = math.isfinite(row["rmse_hf"])
        picks.append({"method": method, "params": params, **row})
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


def _percent(value: float) -> str:
    return f"{100 * value:.0f}%" if math.isfinite(value) else "-"


def _limit_text(p: dict) -> str:
    """How the limit was reached: its scale over the method's declared sample counts and the seeds
    averaged, and whether the last doubling changed it by less than the reference's noise floor."""
    if not math.isfinite(p["limit_scale"]):
        return "-"
    seeds = f", {int(p['limit_seeds'])} seeds" if math.isfinite(p["limit_seeds"]) and p["limit_seeds"] > 1 else ""
    verdict = "converged" if p["limit_converged"] == 1 else "range maximum"
    return f"{int(p['limit_scale'])}x samples{seeds}, {verdict}"


def decomposition_blocks(run: RunFolder, files: Files) -> list:
    """The report's section: the split's table, the height-field bound's table, and one figure."""
    views = [(v, method_picks(run, v)) for v in run.views()]
    views = [(v, p) for v, p in views if p]
    if not views:
        return []
    split = Table(
        "decomposition",
        "Error split: each method's best setting per view",
        [
            Column("view", "view"),
            Column("method", "method"),
            Column("rmse", "total RMSE (vs mesh)", True),
            Column("rmse_sampling", "sampling RMSE (vs limit)", True),
            Column("rmse_model", "model RMSE (limit vs mesh)", True),
            Column("mse_cross", "cross term (MSE)", True),
            Column("share_sampling", "sampling share", True),
            Column("share_model", "model share", True),
            Column("share_cross", "cross share", True),
            Column("limit", "converged limit"),
            Column("mse", "MSE", True),
            Column("params", "parameters"),
            # the height-field bound's columns, for scripts: shown in their own table, not a part of the split
            Column("rmse_hf", "RMSE vs height field", True),
            Column("repr_rmse", "height field vs mesh", True),
        ],
        caption=(
            "Per method its setting of least mean RMSE over seeds. Sampling: the method against its setting's "
            "converged limit (the same method, every other parameter fixed, at sample counts where doubling them "
            "changes the image by less than the reference's noise): what more samples would buy. Model: the limit "
            "against the path-traced reference: what no sample count fixes. The parts add up: sampling RMSE^2 + "
            "model RMSE^2 + cross term = MSE (means over seeds in MSE units), so the three shares sum to 100%."
        ),
    )
    split.hidden = {"params", "mse", "rmse_hf", "repr_rmse"}
    bound = Table(
        "heightfield_bound",
        "Height-field bound: each method's best setting per view (not a part of the split)",
        [
            Column("view", "view"),
            Column("method", "method"),
            Column("rmse", "total RMSE (vs mesh)", True),
            Column("rmse_hf", "RMSE vs height field", True),
            Column("repr_rmse", "height field vs mesh", True),
            Column("rmse_repr_in", "RMSE where they differ", True),
            Column("rmse_repr_out", "RMSE elsewhere", True),
            Column("repr_pixels", "pixels where they differ", True),
            Column("params", "parameters"),
        ],
        caption=(
            "The height-field reference traces the AO definition against the G-buffer's depth with the experiment's "
            "thickness assumption (reference.heightfield.thickness; infinite by default): the best answer any "
            "depth-buffer method making that assumption could reach, how far that is from the mesh (height field "
            "vs mesh), and the method against it. It is not a part of the error split: a method need not make the "
            "assumption (a horizon method's falloff is evaluated at the sample's 3-D distance, so it never counts "
            "the halo an infinitely thick height field puts behind a silhouette), so its RMSE against the height "
            "field can exceed its total. 'Where they differ': the pixels where the two references differ by more "
            "than 0.05."
        ),
    )
    bound.hidden = {"params"}
    for view, picks in views:
        for p in picks:
            if p["split"]:
                split.add(
                    {"view": view.title, **p, "limit": _limit_text(p)},
                    {f"share_{k}": _percent(p[f"share_{k}"]) for k in ("sampling", "model", "cross")},
                )
            if p["bound"]:
                pixels = p["repr_pixels"]
                bound.add(
                    {"view": view.title, **p},
                    {"repr_pixels": format_value(int(pixels)) if math.isfinite(pixels) else "-"},
                )
    split_views = [(v, [q for q in p if q["split"]]) for v, p in views]
    split_views = [(v, p) for v, p in split_views if p]
    blocks: list = [
        doc.Heading(2, "Error decomposition"),
        doc.Text(
            "Each screen-space method's error split into its sampling error (against its setting's converged limit: "
            "what more samples would buy) and its model error (the limit against the path-traced reference: what no "
            "sample count fixes), with their cross term; the three add up to the MSE (docs/metrics.md, 'The error "
            "split')."
        ),
    ]
    if len(split):
        blocks.append(files.table(split))
    if split_views:
        images = [representation_image(run, v) for v, _ in split_views]
        blocks.append(
            files.later(
                lambda: decomposition_figure([v.title for v, _ in split_views], [p for _, p in split_views], images),
                "decomposition",
                "Error split per view. Bottom: per method (its best setting) the total RMSE against the path-traced "
                "reference, its sampling RMSE (against its converged limit) and its model RMSE (the limit against the "
                "mesh); sampling^2 + model^2 + cross term = total^2. Top, apart from the split: |HF - mesh|, where "
                "the height-field bound of depth-buffer methods misses the scene (not a part of the split).",
                "error split per view: height-field gap images and per-method total, sampling and model RMSE columns",
            )
        )
    if len(bound):
        blocks += [
            doc.Text(
                "Apart from the split, the height-field bound: the best any depth-buffer method with the experiment's "
                "thickness assumption could reach. It is not a part of the split, and a method can be nearer the mesh "
                "than it (docs/metrics.md, 'The height-field bound')."
            ),
            files.table(bound),
        ]
    return blocks


def decomposition_figure(titles: list[str], picks: list[list[dict]], images: list[np.ndarray | None]):
    """Per view a column: the |HF - mesh| image (one colour scale for all, its bar at the right; the
    height-field bound, apart from the split) over triples of bars per method: total, sampling and
    model RMSE."""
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
        LegendEntry("sampling (vs converged limit)", "#E69F00", patch=True),
        LegendEntry("model (limit vs mesh)", "#009E73", patch=True),
    ]
    legend_w, legend_h = legend_size(entries)
    width = left + n * panel + (n - 1) * gap + bar_w
    image_h = max((panel * min(1.0, a.shape[0] / a.shape[1]) for a in images if a is not None), default=panel / 2)
    bars_top = title_h + image_h + 24
    fig = Figure(max(width, legend_w + 20), bars_top + 0.55 * panel + tick_drop + legend_h + 10)
    for k, (title, p, image) in enumerate(zip(titles, picks, images, strict=True)):
        x = left + k * (panel + gap)
        fig.text_lines(x + panel / 2, 0, _wrapped(title))
        h, w = image.shape if image is not None else (3, 4)
        iw, ih = (panel, panel * h / w) if w >= h else (panel * w / h, panel)
        if image is None:
            fig.text_lines(x + panel / 2, title_h + image_h / 2 - LINE_PX, ["no height-field", "reference"])
        else:
            fig.image(colour_mapped(image, "magma", 0.0, top, "#ffffff"), x + (panel - iw) / 2, title_h, iw, ih)
        ax = fig.add_axes(x, bars_top, panel, 0.55 * panel)
        ax.categories([q["method"] for q in p])
        ax.rotate_xticks = True
        at = np.arange(len(p))
        for offset, key, entry in zip(
            (-0.27, 0.0, 0.27), ("rmse", "rmse_sampling", "rmse_model"), entries, strict=True
        ):
            ax.bars(at + offset, [q[key] for q in p], 0.26, entry.colour)
        ax.ylabel = "RMSE" if k == 0 else ""
    if finite:
        fig.colour_bar(left + n * panel + (n - 1) * gap + 12, title_h, image_h, lut("magma"), 0.0, top, "|HF - mesh|")
    fig.legend((fig.width - legend_w) / 2, fig.height - legend_h - 6, entries)
    return fig


def _wrapped(title: str) -> list[str]:
    import textwrap

    return textwrap.wrap(title, 38) or [""]
