"""The report's temporal section: camera paths, from paths.parquet and the frames' images.

Per path (docs/reports.md, "Reports"; docs/metrics.md, "Per-path metrics"): a table of every setting's error over the frames,
flicker and temporal standard deviation; the table the seed report's claim needs (spatial-only against
spatiotemporal jitter, with and without a temporal post pass) with its answer in numbers; flicker against
time and the error against time (the convergence of accumulation), flicker against error; a strip of
frames (reference, method, signed error) and an animated GIF of the method beside the reference. Read
through aobench/results and the run folder's images only.
"""

from __future__ import annotations

import functools
import json
import math
from pathlib import Path

import numpy as np

from aobench.report import chart
from aobench.report import document as doc
from aobench.report.build import Files, slug
from aobench.report.document import TEXT_PX
from aobench.report.figures import SavedFigure
from aobench.report.images import load_accessibility, load_reference, srgb_encode, symmetric_range
from aobench.report.load import RunFolder
from aobench.report.plots import DPI, MARKERS, PALETTE
from aobench.report.tables import Column, Table
from aobench.results import layout, read_paths

STRIP_FRAMES = 6  # frames shown in a path's strip, evenly spaced
ZOOM = 2  # pixels per image pixel in the strip and the animation
GIF_FRAME_MS = 120

SPATIAL_ONLY = "spatial-only"


def section_views(run: RunFolder, analyses: list) -> list:
    """The views that get a per-view section: fixed cameras and each path's first planned frame."""
    firsts: dict[tuple, str] = {}
    for v in run.manifest.get("views", []):
        if v.get("path") is not None:
            firsts.setdefault((v["scene"], v["path"], v["width"], v["height"]), v["view"])
    keep = set(firsts.values())
    by_id = {v["view"]: v for v in run.manifest.get("views", [])}
    return [a for a in analyses if by_id.get(a.view.id, {}).get("path") is None or a.view.id in keep]


def _jitter(row) -> str:
    jitter = row.get("param_jitter")
    if jitter is None or (isinstance(jitter, float) and math.isnan(jitter)):
        return "-"
    return "spatiotemporal" if jitter == "spatiotemporal" else f"{SPATIAL_ONLY} ({jitter})"


def _accumulated(row) -> bool:
    return any(p.get("name") == "temporal" for p in json.loads(row.get("post") or "[]"))


def _label(row) -> str:
    return f"{row['method']}, {_jitter(row)}"


# The columns of paths.parquet this section reads (docs/metrics.md, "Per-path metrics").
PATHS_COLUMNS = (
    "scene", "path", "method", "base_method", "params", "ao_radius", "ao_falloff", "ao_weighting", "first_frame",
    "rmse_frames", "rmse_mean", "flicker_frames", "flicker",
)  # fmt: skip


def read_path_table(run: RunFolder):
    """paths.parquet, or None when the run has none or it is damaged (recorded in ``run.damaged``: a
    folder in its place is recorded when the run folder is loaded)."""
    file = run.path / layout.PATHS
    lost = "the temporal stability section"
    if not file.is_file():
        return None
    try:
        paths = read_paths(run.path)
    except Exception as exc:  # pyarrow raises several types for a truncated or foreign file
        run.damage(file, f"not a readable Parquet file ({type(exc).__name__}: {exc})", lost)
        return None
    absent = [c for c in PATHS_COLUMNS if paths is not None and c not in paths.columns]
    if absent:
        run.damage(file, f"lacks the columns {', '.join(absent)}", lost)
        return None
    return paths


def temporal_blocks(run: RunFolder, files: Files) -> list:
    paths = read_path_table(run)
    if paths is None or paths.empty:
        return []
    d = run.definition
    paths = paths[
        (paths["ao_radius"] == d["radius"])
        & (paths["ao_falloff"] == d["falloff"])
        & (paths["ao_weighting"] == d["weighting"])
    ]
    rows = paths.to_dict("records")
    blocks: list = [
        doc.Heading(2, "Temporal stability"),
        doc.Text(
            'Per camera path (docs/metrics.md, "Per-path metrics"): the RMSE over its frames (mean, worst frame, last), '
            "flicker (the mean absolute frame-to-frame change of the error image after reprojection, over pixels "
            "visible in both frames), the reference's own flicker (its noise, a floor under every method's) and, "
            "on a static path, temporal_std (the per-pixel standard deviation of the output over the frames). "
            "Per-frame sections above show each path's first frame only."
        ),
        files.table(summary_table(rows)),
    ]
    claim = claim_table(rows)
    if claim is not None:
        blocks += [files.table(claim), doc.Items(claim_answer(rows))]
    flicker = flicker_error_figure(rows)
    flicker.svg()  # places the labels, counting those left out
    thinned = sum(ax.thinned for ax in flicker.axes)
    blocks.append(
        files.figure(
            flicker,
            "temporal_flicker_error",
            "Flicker against the mean RMSE over each path, one marker per setting (log axes where the values span "
            "a decade), each labelled with its path where the label has room"
            + (f" ({thinned} label(s) left out where they would cover another; the table above has every value)." if thinned else "."),
            "flicker against error",
            paper=lambda width: flicker_error_figure(rows, width),
        )
    )
    for (scene, path), group in _by_path(rows).items():
        name = slug(scene, path)
        blocks.append(doc.Heading(3, f"{scene} / {path}"))
        blocks.append(
            files.figure(
                over_frames_figure(group),
                f"temporal__{name}",
                f"{scene}/{path}: RMSE per frame (left; with a temporal pass, the error after k frames of "
                "accumulation) and flicker per pair of frames (right; dotted: the reference's own); log axes where "
                "the values span a decade.",
                f"error and flicker against frame, {scene}/{path}",
                paper=functools.partial(over_frames_figure, group),
            )
        )
        pick = _shown_setting(group)
        frames = _frames(run, pick)
        if frames:
            blocks.append(
                files.image(
                    strip_pixels(frames),
                    f"temporal_strip__{name}",
                    f"{scene}/{path}, {_label(pick)}: frames {', '.join(str(f) for f, *_ in _spaced(frames))} left to "
                    "right; rows: the reference, the method, the signed error method - reference (red: darker "
                    "than the reference, blue: lighter; scale +-the 99th percentile of |error|).",
                    f"frame strip, {scene}/{path}",
                )
            )
            blocks.append(animation_block(files, frames, name, f"{scene}/{path}, {_label(pick)}"))
    return blocks


def _by_path(rows: list[dict]) -> dict[tuple[str, str], list[dict]]:
    out: dict[tuple[str, str], list[dict]] = {}
    for r in rows:
        out.setdefault((r["scene"], r["path"]), []).append(r)
    return out


SUMMARY_COLUMNS = [
    Column("scene", "scene"),
    Column("path", "path"),
    Column("method", "method"),
    Column("jitter", "jitter"),
    Column("accumulation", "temporal pass"),
    Column("frames_ok", "frames", True),
    Column("rmse_mean", "RMSE mean", True),
    Column("rmse_worst", "RMSE worst", True),
    Column("worst_frame", "worst frame", True),
    Column("rmse_last", "RMSE last", True),
    Column("flicker", "flicker", True),
    Column("reference_flicker", "ref. flicker", True),
    Column("temporal_std", "temporal std", True),
]


def _raw(r: dict) -> dict:
    return {
        **{c.key: r.get(c.key) for c in SUMMARY_COLUMNS},
        "jitter": _jitter(r),
        "accumulation": "yes" if _accumulated(r) else "no",
        "params": r.get("params"),
    }


def summary_table(rows: list[dict]) -> Table:
    t = Table(
        "temporal_paths",
        "Every setting over each camera path",
        [*SUMMARY_COLUMNS, Column("params", "params")],
        caption="From paths.parquet; flicker and temporal std are means over pixels and frames.",
        hidden={"params"},
    )
    for r in rows:
        t.add(_raw(r))
    return t


def _claim_cells(rows: list[dict]) -> dict[tuple, dict]:
    """(scene, path, base method, jitter kind, accumulated) -> the row; jitter kind spatial-only or spatiotemporal."""
    out: dict[tuple, dict] = {}
    for r in rows:
        kind = "spatiotemporal" if r.get("param_jitter") == "spatiotemporal" else SPATIAL_ONLY
        if r.get("param_jitter") in (None, "none"):
            continue
        out.setdefault((r["scene"], r["path"], r["base_method"], kind, _accumulated(r)), r)
    return out


def claim_table(rows: list[dict]) -> Table | None:
    """Spatial-only against spatiotemporal jitter, with and without accumulation (the seed report's claim)."""
    cells = _claim_cells(rows)
    groups = sorted({k[:3] for k in cells})
    t = Table(
        "temporal_jitter",
        "Spatial-only against spatiotemporal jitter, without and with the temporal pass",
        [
            Column("scene", "scene"),
            Column("path", "path"),
            Column("method", "method"),
            *[
                Column(
                    f"{m}_{kind}_{acc}",
                    f"{m.split('_')[0].replace('rmse', 'RMSE')} {kind}{' + temporal' if acc else ''}",
                    True,
                )
                for m in ("rmse_mean", "flicker")
                for acc in (False, True)
                for kind in (SPATIAL_ONLY, "spatiotemporal")
            ],
        ],
        caption="RMSE mean over the frames and flicker; the first setting of each kind found (e.g. jitter hash).",
    )
    for scene, path, method in groups:
        raw = {"scene": scene, "path": path, "method": method}
        for m in ("rmse_mean", "flicker"):
            for acc in (False, True):
                for kind in (SPATIAL_ONLY, "spatiotemporal"):
                    r = cells.get((scene, path, method, kind, acc))
                    raw[f"{m}_{kind}_{acc}"] = float(r[m]) if r is not None else None
        t.add(raw)
    return t if len(t) else None


def claim_answer(rows: list[dict]) -> list[str]:
    """The seed report's claim ("spatiotemporal jitter worsened the noise"), measured, one line per path."""
    cells = _claim_cells(rows)
    out = []
    for scene, path, method in sorted({k[:3] for k in cells}):

        def get(kind, acc, m, scene=scene, path=path, method=method):
            r = cells.get((scene, path, method, kind, acc))
            return float(r[m]) if r is not None else math.nan

        s_f, t_f = get(SPATIAL_ONLY, False, "flicker"), get("spatiotemporal", False, "flicker")
        s_e, t_e = get(SPATIAL_ONLY, False, "rmse_mean"), get("spatiotemporal", False, "rmse_mean")
        line = (
            f"{scene}/{path}, {method}: without accumulation spatiotemporal jitter flickers "
            f"{_compare(t_f, s_f)}, RMSE {t_e:.4g} against {s_e:.4g}"
        )
        sa_f, ta_f = get(SPATIAL_ONLY, True, "flicker"), get("spatiotemporal", True, "flicker")
        sa_e, ta_e = get(SPATIAL_ONLY, True, "rmse_mean"), get("spatiotemporal", True, "rmse_mean")
        if not (math.isnan(ta_f) and math.isnan(sa_f)):
            line += (
                f"; with the temporal pass flicker {ta_f:.4g} (spatiotemporal) and {sa_f:.4g} (spatial-only), "
                f"RMSE {ta_e:.4g} and {sa_e:.4g}"
            )
        out.append(line + ".")
    return out


def _compare(a: float, b: float) -> str:
    if b < 1e-9:  # a spatial-only pattern on a static path: the same image every frame
        return f"{a:.4g} where spatial-only gives {b:.2g} (the same image every frame)"
    return f"{a:.4g} against spatial-only's {b:.4g} ({a / b:.2f} times)"


# ---------------------------------------------------------------------------------------------------
# Plots
# ---------------------------------------------------------------------------------------------------


def over_frames_figure(group: list[dict], width: float | None = None):
    width = width or 8.6 * DPI
    fig, (left, right) = chart.panels(width, min(3.4 * DPI, 0.5 * width), 2)
    left.auto_log(x=False, y=True)
    right.auto_log(x=False, y=True)
    for i, r in enumerate(group):
        colour, marker = PALETTE[i % len(PALETTE)], MARKERS[i % len(MARKERS)]
        start = int(r["first_frame"])
        rmse = list(r["rmse_frames"])
        left.line(range(start, start + len(rmse)), rmse, colour, marker=marker, radius=2.5, label=_label(r))
        flicker = list(r["flicker_frames"])
        right.line(range(start + 1, start + 1 + len(flicker)), flicker, colour, marker=marker, radius=2.5)
    ref = group[0].get("reference_flicker")
    if ref is not None and math.isfinite(ref):
        right.hline(ref, "#000000", dash="1.5 3", width=1.0, label="the reference's flicker")
    left.xlabel, left.ylabel, right.xlabel, right.ylabel = "frame", "RMSE", "frame", "flicker"
    fig.legend_below()
    return fig


def flicker_error_figure(rows: list[dict], width: float | None = None):
    """Flicker against the mean RMSE, one marker per setting and path; each point labelled with its
    path where the label fits beside it without covering another label or point and inside the axes
    (aobench.report.chart.place_labels; ``ax.thinned`` counts those left out); log axes where the
    values span a decade."""
    width = width or 6.4 * DPI
    fig, (ax,) = chart.panels(width, min(4.2 * DPI, 0.7 * width))
    ax.auto_log()
    labels = list(dict.fromkeys(_label(r) for r in rows))
    for r in rows:
        i = labels.index(_label(r))
        ax.scatter([r["rmse_mean"]], [r["flicker"]], PALETTE[i % len(PALETTE)], MARKERS[i % len(MARKERS)], 4.0)
    # Labels after every marker, so none is placed over a point drawn later.
    for r in rows:
        ax.note(r["rmse_mean"], r["flicker"], f"{r['scene']}/{r['path']}")
    for i, label in enumerate(labels):
        ax.legend_entries.append(chart.LegendEntry(label, PALETTE[i % len(PALETTE)], MARKERS[i % len(MARKERS)]))
    ax.xlabel, ax.ylabel = "RMSE, mean over the frames", "flicker"
    fig.legend_below()
    return fig


# ---------------------------------------------------------------------------------------------------
# Images
# ---------------------------------------------------------------------------------------------------


def _shown_setting(group: list[dict]) -> dict:
    """The setting whose frames are shown: spatiotemporal jitter through a temporal pass where there is
    one, else the lowest mean RMSE."""
    for r in group:
        if r.get("param_jitter") == "spatiotemporal" and _accumulated(r):
            return r
    return min(group, key=lambda r: r["rmse_mean"] if math.isfinite(r["rmse_mean"]) else math.inf)


def _frames(run: RunFolder, setting: dict) -> list[tuple[int, np.ndarray, np.ndarray, np.ndarray]]:
    """(frame, method, reference, hit mask) of every ok frame of ``setting``, in order."""
    t = run.table
    d = run.definition
    rows = t[
        (t["scene"] == setting["scene"])
        & (t["path"] == setting["path"])
        & (t["method"] == setting["method"])
        & (t["params"] == setting["params"])
        & (t["status"] == "ok")
        & (t["ao_radius"] == d["radius"])
        & (t["ao_falloff"] == d["falloff"])
        & (t["ao_weighting"] == d["weighting"])
    ].sort_values("frame")
    out = []
    for r in rows.to_dict("records"):
        lost = f"frame {r['frame']} of the frame strip and animation of {r['scene']}/{r['path']}"
        image = run.path / r["image"] if r.get("image") else None
        a = load_accessibility(image, on_damage=run.on_damage(image, lost)) if image is not None else None
        primary = layout.reference_stem(layout.REFERENCE, r["view"], d["radius"], d["falloff"], d["weighting"], True)
        ref_file = run.path / layout.npz(primary)
        ref = load_reference(ref_file, run.on_damage(ref_file, lost))
        if a is None or ref is None:
            continue
        out.append((int(r["frame"]), a, ref["accessibility"].astype(np.float64), ref["mask"] & np.isfinite(a)))
    return out


def _spaced(frames: list) -> list:
    if len(frames) <= STRIP_FRAMES:
        return frames
    picks = np.linspace(0, len(frames) - 1, STRIP_FRAMES).round().astype(int)
    return [frames[i] for i in dict.fromkeys(picks.tolist())]


def _grey(a: np.ndarray, zoom: int = ZOOM) -> np.ndarray:
    """Accessibility as sRGB grey (linear light), background black, zoom x zoom pixels each."""
    v = np.where(np.isfinite(a), np.clip(a, 0, 1), 0.0)
    g = np.round(srgb_encode(v) * 255).astype(np.uint8)
    return np.repeat(np.repeat(np.stack([g] * 3, axis=-1), zoom, axis=0), zoom, axis=1)


def _error_rgb(error: np.ndarray, scale: float, zoom: int = ZOOM) -> np.ndarray:
    from aobench.report.raster import colour_mapped

    rgb = colour_mapped(error, "RdBu", -scale, scale, "#000000")
    return np.repeat(np.repeat(rgb, zoom, axis=0), zoom, axis=1)


def strip_pixels(frames: list) -> np.ndarray:
    """Columns: the spaced frames; rows: reference, method, signed error (one scale for the strip)."""
    shown = _spaced(frames)
    errors = [np.where(m, a - ref, np.nan) for _, a, ref, m in shown]
    scale = symmetric_range(errors) or 1e-3
    gap = 4
    h, w = shown[0][1].shape
    # ZOOM where the strip fits the page's text column (docs/reports.md, "Layout"), else one pixel a pixel
    zoom = ZOOM if len(shown) * (w * ZOOM + gap) - gap <= TEXT_PX else 1
    tiles_h, tiles_w = h * zoom, w * zoom
    out = np.full((3 * tiles_h + 2 * gap, len(shown) * tiles_w + (len(shown) - 1) * gap, 3), 255, np.uint8)
    for j, ((_, a, ref, _m), e) in enumerate(zip(shown, errors, strict=True)):
        x = j * (tiles_w + gap)
        for i, tile in enumerate((_grey(ref, zoom), _grey(a, zoom), _error_rgb(e, scale, zoom))):
            y = i * (tiles_h + gap)
            out[y : y + tiles_h, x : x + tiles_w] = tile
    return out


def animation_block(files: Files, frames: list, name: str, title: str) -> doc.FigureBlock:
    """An animated GIF of every frame: the method beside the reference (Pillow), embedded in report.html."""
    from PIL import Image

    from aobench.fileio import atomic_write

    pictures = [
        Image.fromarray(
            np.concatenate([_grey(a), np.full((a.shape[0] * ZOOM, 4, 3), 255, np.uint8), _grey(ref)], axis=1)
        )
        for _, a, ref, _m in frames
    ]
    files.figures_dir.mkdir(parents=True, exist_ok=True)
    path = files.figures_dir / f"temporal_animation__{name}.gif"

    def write(fh) -> None:
        pictures[0].save(fh, format="GIF", save_all=True, append_images=pictures[1:], duration=GIF_FRAME_MS, loop=0)

    atomic_write(path, write)
    saved = SavedFigure(
        f"temporal_animation__{name}",
        {"gif": Path(path)},
        f"{title}: every frame, the method (left) beside the reference (right), {GIF_FRAME_MS} ms a frame.",
        f"animation of the method and the reference, {title}",
    )
    files.figures.append(saved)
    return doc.FigureBlock(saved)
