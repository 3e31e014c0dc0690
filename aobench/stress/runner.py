"""Run the stress suite: every case of every stressor against every chosen method, one row each.

The result is one self-describing JSON document (``kind: aobench.stress``, a schema version, the
machine, the renderer, the package versions, the thresholds, the stressors and the rows); see
:mod:`aobench.stress.output` for the files written from it and :func:`stability_summary`.
"""

from __future__ import annotations

import math
import sys
import time
import traceback
from collections.abc import Callable, Iterable
from datetime import datetime, timezone
from pathlib import Path
from typing import Any

import numpy as np

from aobench.definition import AODefinition
from aobench.errors import UserError
from aobench.gbuffer import CHANNELS, GBuffer, GBufferRenderer
from aobench.methods import Method, discover, render
from aobench.methods.api import Frame
from aobench.results.layout import STRESS_KIND, STRESS_SCHEMA_VERSION
from aobench.stress.scenes import View, plane_gbuffer_truth
from aobench.stress.stressors import (
    CLOSED_FORM,
    GBUFFER_DEPTH_RELATIVE,
    GBUFFER_MESH_DEPTH_RELATIVE,
    GBUFFER_TOLERANCE,
    REFERENCE,
    REFERENCE_STDERR,
    STABILITY_MARGIN,
    STRESSOR_NAMES,
    STRESSORS,
    THRESHOLDS,
    UNSTRESSED,
    Case,
    build_cases,
    radius_px,
)

# the stress document's kind and schema version: part of the results contract (aobench/results/layout.py)
KIND, SCHEMA_VERSION = STRESS_KIND, STRESS_SCHEMA_VERSION

GBUFFER_ROW = "gbuffer"
"""The method name of the rows that check the G-buffer itself (the input of every GL method)."""

GBUFFER_NORMAL_DEGREES = 0.1
"""A G-buffer normal further than this from the truth counts as a differing pixel (tests/test_gbuffer.py)."""

ROW_COLUMNS = (
    "stressor",
    "setting",
    "method",
    "backend",
    "scene",
    "resolution",
    "radius",
    "radius_px",
    "truth",
    "hit_pixels",
    "nan_count",
    "inf_count",
    "out_of_range_count",
    "error",
    "threshold",
    "sane",
    "passed",
    "status",
    "message",
    "time_s",
)


def _float(x) -> float | None:
    return None if x is None or not math.isfinite(float(x)) else float(x)


class _Runner:
    def __init__(self, ctx, classes: list[type[Method]], progress: Callable[[str], None] | None) -> None:
        self.ctx = ctx
        self.classes = classes
        self.instances = {cls.name: cls() for cls in classes}
        self.renderer = GBufferRenderer(ctx)
        self.progress = progress
        self.gbuffers: dict[int, GBuffer] = {}
        self.references: dict[tuple, Any] = {}
        self.outputs: dict[tuple[str, str, str], tuple[np.ndarray, np.ndarray]] = {}
        self.errors: dict[tuple[str, str, str], float | None] = {}
        self.needed: set[tuple[str, str]] = set()
        self.mitsuba_used = False
        self.offsets: list[tuple[str, float, float]] = []  # (scene, R, ray offset over R) of references past the bound

    # ---------------------------------------------------------------- shared inputs

    def gbuffer(self, view: View) -> GBuffer:
        key = id(view)
        if key not in self.gbuffers:
            self.gbuffers[key] = self.renderer.render(view.scene, view.camera, CHANNELS)
        return self.gbuffers[key]

    def reference(self, view: View, definition: AODefinition):
        import warnings

        from aobench.reference import trace_reference
        from aobench.reference.integrator import OFFSET_WARNING, RayOffsetWarning

        key = (view.scene.content_hash, view.camera, definition)
        if key not in self.references:
            self.mitsuba_used = True
            # The suite's own cameras and radii are chosen to stress: a reference whose ray offset is a
            # noticeable part of a tiny R is expected there, so it is said once in the suite's words,
            # not as the reference's advice to move a camera the user never placed.
            with warnings.catch_warnings():
                warnings.simplefilter("ignore", RayOffsetWarning)
                ref = trace_reference(view.scene, view.camera, definition, target_stderr=REFERENCE_STDERR)
            self.references[key] = ref
            if ref.max_offset_over_r > OFFSET_WARNING:
                self.offsets.append((view.scene.name, definition.radius, ref.max_offset_over_r))
        return self.references[key]

    def offset_note(self) -> str | None:
        """One line on the references whose AO ray offset exceeded OFFSET_WARNING of R (the smallest radii
        of the suite), or None (docs/stress.md, "Stress suite")."""
        from aobench.reference.integrator import OFFSET_WARNING

        if not self.offsets:
            return None
        worst = max(self.offsets, key=lambda o: o[2])
        radii = sorted({r for _, r, _ in self.offsets})
        return (
            f"aobench: warning: stress: at the {len(radii)} smallest radii (R = {radii[0]:.3g} to "
            f"{radii[-1]:.3g}) the reference's AO rays start up to {worst[2]:.2g} R off the surface "
            f"(above {OFFSET_WARNING:g} R), so it misses geometry that close; their rows are judged against it"
        )

    # ---------------------------------------------------------------- one case

    def run(self, cases: list[Case]) -> list[dict]:
        self.needed = {(c.stressor, c.unstressed) for c in cases if c.unstressed}
        rows: list[dict] = []
        # a G-buffer is kept while a later case shares its view, then dropped (4096 x 4096: 285 MB)
        last_use = {id(c.view): i for i, c in enumerate(cases)}
        current = None
        for i, case in enumerate(cases):
            if case.stressor != current:
                current = case.stressor
                if self.progress:
                    self.progress(case.stressor)
            for key in [k for k in self.gbuffers if last_use[k] < i]:
                del self.gbuffers[key]
            try:
                g = self.gbuffer(case.view)
            except Exception as exc:  # failures are data: one failed row per method, and the run goes on
                message = f"G-buffer failed: {type(exc).__name__}: {exc}"
                for name, backend in [(GBUFFER_ROW, "gl")] + [(c.name, c.backend) for c in self.classes]:
                    row = self._row(case, name, backend)
                    row.update(status="failed", sane=False, passed=False, message=message)
                    rows.append(row)
                continue
            if case.check_gbuffer:
                rows.append(self.gbuffer_row(case, g))
            for cls in self.classes:
                if cls.backend in case.backends:
                    rows.append(self.method_row(case, cls, g))
        return rows

    @staticmethod
    def _row(case: Case, method: str, backend: str) -> dict:
        cam = case.view.camera
        return {
            "stressor": case.stressor,
            "setting": case.setting,
            "method": method,
            "backend": backend,
            "scene": case.view.label,
            "resolution": f"{cam.width}x{cam.height}",
            "radius": case.definition.radius,
            "radius_px": _float(radius_px(case)),
            "truth": case.truth,
            "hit_pixels": 0,
            "nan_count": 0,
            "inf_count": 0,
            "out_of_range_count": 0,
            "error": None,
            "threshold": None,
            "sane": True,
            "passed": True,
            "status": "ok",
            "message": "",
            "time_s": 0.0,
        }

    def params(self, cls: type[Method], case: Case) -> dict:
        return scaled_params(cls, case.definition, case.length_scale)

    def method_row(self, case: Case, cls: type[Method], g: GBuffer) -> dict:
        row = self._row(case, cls.name, cls.backend)
        t0 = time.perf_counter()
        corrupted = None
        try:
            given = g
            if case.gbuffer_input is not None and cls.backend == "gl":
                given, corrupted = case.gbuffer_input(g)
            frame = Frame(case.view.scene, case.view.camera, given, case.definition, self.ctx)
            if cls.backend == "mitsuba":
                self.mitsuba_used = True
            try:
                a = render(self.instances[cls.name], frame, self.params(cls, case))
            finally:
                frame.release()
            a = np.asarray(a)
            if a.shape != g.mask.shape:
                raise ValueError(f"returned an image of shape {a.shape}, expected {g.mask.shape}")
        except Exception as exc:
            last = traceback.extract_tb(exc.__traceback__)[-1:]
            where = f" at {Path(last[0].filename).name}:{last[0].lineno}" if last else ""
            row.update(status="failed", sane=False, passed=False, message=f"{type(exc).__name__}: {exc}{where}")
            row["time_s"] = time.perf_counter() - t0
            self.errors[(case.stressor, case.setting, cls.name)] = None
            return row
        row["time_s"] = time.perf_counter() - t0
        mask = g.mask
        hit = a[mask].astype(np.float64)
        row["hit_pixels"] = int(mask.sum())
        row["nan_count"] = int(np.isnan(hit).sum())
        row["inf_count"] = int(np.isinf(hit).sum())
        # as aobench.metrics counts them: finite values outside [0, 1] (inf is counted apart)
        row["out_of_range_count"] = int((np.isfinite(hit) & ((hit < 0.0) | (hit > 1.0))).sum())
        row["sane"] = row["nan_count"] == row["inf_count"] == row["out_of_range_count"] == 0
        if (case.stressor, case.setting) in self.needed:
            self.outputs[(case.stressor, case.setting, cls.name)] = (a, mask)
        error, threshold, note = self.score(case, cls.name, a, mask, corrupted)
        self.errors[(case.stressor, case.setting, cls.name)] = error
        row["error"], row["threshold"] = error, threshold
        row["passed"] = bool(row["sane"] and (threshold is None or error is None or error <= threshold))
        if not row["sane"]:
            note = "; ".join(filter(None, ["NaN, inf or out-of-range values on hit pixels", note]))
        row["message"] = note
        return row

    def score(self, case: Case, method: str, a: np.ndarray, mask: np.ndarray, corrupted) -> tuple:
        """(error, threshold, note) of one output against the case's truth."""
        finite = mask & np.isfinite(a)
        if case.truth == CLOSED_FORM:
            if not finite.any():
                return None, case.threshold, "no finite hit pixels to score"
            return float(np.abs(a[finite] - case.view.closed_form).mean()), case.threshold, ""
        if case.truth == REFERENCE:
            try:
                ref = self.reference(case.reference_of, case.definition)
            except Exception as exc:
                return None, None, f"reference failed: {type(exc).__name__}: {exc}"
            m = finite & ref.mask
            error = float(np.abs(a[m] - ref.accessibility[m]).mean()) if m.any() else None
            threshold, note = None, ""
            if case.baseline is not None:
                base = self.errors.get((case.stressor, case.baseline, method))
                if base is not None:
                    threshold = base + STABILITY_MARGIN
                    note = f"threshold: the error at {case.baseline} ({base:.4f}) + {STABILITY_MARGIN}"
                else:
                    note = f"no error at the baseline ({case.baseline}) to compare with"
            return error, threshold, note
        if case.truth == UNSTRESSED:
            unstressed = case.unstressed
            stored = None if unstressed is None else self.outputs.get((case.stressor, unstressed, method))
            if stored is None:
                return None, None, f"no unstressed output ({case.unstressed}) to compare with"
            b, mask_b = stored
            union = mask | mask_b
            if corrupted is not None:
                union &= ~corrupted
            both = mask & mask_b & np.isfinite(a) & np.isfinite(b)
            # a pixel hit in one image only differs by 1; non-finite values are counted, not scored
            with np.errstate(invalid="ignore"):
                diff = np.where(both, np.abs(a - b), np.where(mask & mask_b, np.nan, 1.0))
            scored = union & ~np.isnan(diff)
            if not scored.any():
                return None, case.threshold, "no pixels left to compare"
            left_out = "" if corrupted is None else f" (the {int(corrupted.sum())} corrupted pixels left out)"
            return float(diff[scored].mean()), case.threshold, f"against {case.unstressed}{left_out}"
        return None, None, ""

    # ---------------------------------------------------------------- the G-buffer itself

    def gbuffer_row(self, case: Case, g: GBuffer) -> dict:
        row = self._row(case, GBUFFER_ROW, "gl")
        row["truth"] = "closed_form" if case.view.plane is not None else "mitsuba_primary_hits"
        t0 = time.perf_counter()
        try:
            if case.view.plane is not None:
                mask_t, depth_t = plane_gbuffer_truth(case.view)
                cam = case.view.camera
                # the plane's normal, turned to face the camera (the G-buffer's two-sided rule)
                side = 1.0 if cam.eye[1] >= case.view.plane.centre[1] else -1.0
                up = cam.view_matrix[:3, :3] @ np.array([0.0, side, 0.0])
                normal_t = np.broadcast_to(up, (*mask_t.shape, 3))
            else:
                from aobench.mitsuba import primary_hits

                self.mitsuba_used = True
                hits = primary_hits(case.view.scene, case.view.camera)
                mask_t, depth_t, normal_t = hits["mask"], hits["view_depth"], hits["view_normal"]
            depth_tolerance = GBUFFER_DEPTH_RELATIVE if case.view.plane is not None else GBUFFER_MESH_DEPTH_RELATIVE
        except Exception as exc:
            row.update(status="failed", sane=False, passed=False, message=f"truth failed: {type(exc).__name__}: {exc}")
            return row
        mask, view_depth, view_normal = g.mask, g.view_depth, g.view_normal
        assert view_depth is not None and view_normal is not None  # the stress suite renders every channel
        depth, normal = view_depth[mask].astype(np.float64), view_normal[mask].astype(np.float64)
        length = np.linalg.norm(normal, axis=1)
        row["hit_pixels"] = int(mask.sum())
        row["nan_count"] = int((np.isnan(depth) | np.isnan(normal).any(axis=1)).sum())
        row["inf_count"] = int((np.isinf(depth) | np.isinf(normal).any(axis=1)).sum())
        row["out_of_range_count"] = int(((depth <= 0.0) | (np.abs(length - 1.0) > 1e-3)).sum())
        row["sane"] = row["nan_count"] == row["inf_count"] == row["out_of_range_count"] == 0
        union = mask | mask_t
        both = mask & mask_t
        with np.errstate(invalid="ignore", divide="ignore"):
            rel = np.abs(view_depth.astype(np.float64) - depth_t) / depth_t
            cos = np.clip(np.sum(view_normal.astype(np.float64) * normal_t, axis=-1), -1.0, 1.0)
        angle = np.degrees(np.arccos(cos))
        differ = (mask != mask_t) | (both & ~((rel <= depth_tolerance) & (angle <= GBUFFER_NORMAL_DEGREES)))
        error = float(differ[union].mean()) if union.any() else 0.0
        row["error"], row["threshold"] = error, GBUFFER_TOLERANCE
        row["passed"] = bool(row["sane"] and error <= GBUFFER_TOLERANCE)
        worst = float(np.nanmax(rel[both])) if both.any() else math.nan
        row["message"] = (
            f"{int((mask != mask_t).sum())} pixels differ in the hit mask ({int(mask_t.sum())} expected); "
            f"largest relative depth error {worst:.1e}"
        )
        row["time_s"] = time.perf_counter() - t0
        return row


def scaled_params(cls: type[Method], definition: AODefinition, scale: float) -> dict:
    """The defaults of ``cls`` for a scene scaled by ``scale`` (``definition`` already scaled): each
    parameter declared ``scales_with_scene`` (a length in scene units) is multiplied by ``scale``,
    unless its default comes from the definition, which has scaled it already. Parameters in pixels
    or radians are not lengths and stay as they are."""
    params = cls.resolve({}, definition)
    for p in cls.params:
        if p.scales_with_scene and p.from_definition is None:
            params[p.name] = params[p.name] * scale
    return cls.resolve(params, definition)


# ---------------------------------------------------------------- entry point


def select_methods(names: Iterable[str] | None, plugin_paths: Iterable[str | Path] = ()) -> tuple[list, list]:
    """The method classes to stress (every registered one by default) and the broken plugins' errors."""
    reg = discover(plugin_paths)
    methods = reg.of_kind("method")  # post passes are stressed through the pipelines that use them
    if names is None:
        chosen = [methods[n] for n in sorted(methods)]
    else:
        names = list(dict.fromkeys(n.strip() for n in names if n.strip()))
        if not names:
            raise UserError("--methods names no method")
        chosen = [reg.get(n) for n in names]  # UserError for an unknown or broken one
        posts = [c.name for c in chosen if c.kind != "method"]
        if posts:
            raise UserError(f"--methods: {posts[0]!r} is a post pass, not a method")
    if not chosen:
        raise UserError("no methods are registered")
    return chosen, [str(e) for e in reg.errors]


def run_stress(
    methods: Iterable[str] | None = None,
    *,
    quick: bool = False,
    plugin_paths: Iterable[str | Path] = (),
    stressors: Iterable[str] | None = None,
    ctx=None,
    progress: Callable[[str], None] | None = None,
) -> dict:
    """Run the suite; the JSON document (a dict) of the run. ``methods``: names (default: every
    registered method, plugins included); ``stressors``: names (default: all); ``quick``: the small
    subset of settings that ``make test`` runs."""
    from aobench.runtime import gl_renderer, shared_gl_context

    if stressors is not None:
        stressors = tuple(stressors)
        unknown = sorted(set(stressors) - set(STRESSOR_NAMES))
        if unknown:
            from aobench.suggest import did_you_mean

            hint = did_you_mean(unknown[0], STRESSOR_NAMES, what="the stressors are")
            raise UserError(f"--stressors: unknown stressor {unknown[0]!r}{hint}")
    classes, broken = select_methods(methods, plugin_paths)
    ctx = ctx if ctx is not None else shared_gl_context()
    t0 = time.perf_counter()
    cases = build_cases(quick, stressors)
    runner = _Runner(ctx, classes, progress)
    rows = runner.run(cases)
    note = runner.offset_note()
    if note is not None:
        print(note, file=sys.stderr)
    variant = None
    if runner.mitsuba_used:
        from aobench.runtime import select_mitsuba_variant

        variant = select_mitsuba_variant()
    return _document(classes, broken, rows, quick, stressors, gl_renderer(ctx), variant, time.perf_counter() - t0)


def _document(classes, broken, rows, quick, stressors, renderer, variant, wall_s) -> dict:
    """The JSON document of a stress run (docs/stress.md, "Stress suite")."""
    from aobench.provenance import machine, versions

    for row in rows:
        row["error"], row["threshold"] = _float(row["error"]), _float(row["threshold"])
    return {
        "schema_version": SCHEMA_VERSION,
        "kind": KIND,
        "created": datetime.now(timezone.utc).isoformat(timespec="seconds"),
        "quick": bool(quick),
        "machine": machine(),
        "renderer": renderer,
        "mitsuba_variant": variant,
        "versions": versions(),
        "methods": [{"name": c.name, "backend": c.backend, "description": c.description} for c in classes],
        "broken_plugins": broken,
        "stressors": [
            {"name": s.name, "description": s.description}
            for s in STRESSORS
            if stressors is None or s.name in stressors
        ],
        "thresholds": dict(THRESHOLDS),
        "columns": list(ROW_COLUMNS),
        "rows": rows,
        "wall_s": wall_s,
    }


def _stress_one(name: str, quick: bool, plugin_paths: list, stressors, vetting) -> dict:
    """One method's stress document (run in its time-limited child by run_stress_limited)."""
    from aobench.methods import registry

    registry.adopt_vetting(vetting)
    return run_stress([name], quick=quick, plugin_paths=plugin_paths, stressors=stressors)


def run_stress_limited(
    methods: Iterable[str] | None,
    time_limit_s: float,
    *,
    quick: bool = False,
    plugin_paths: Iterable[str | Path] = (),
    stressors: Iterable[str] | None = None,
    progress: Callable[[str], None] | None = None,
) -> dict:
    """:func:`run_stress` with each method's rows in its own child process, stopped after
    ``time_limit_s`` (``aobench stress --time-limit``): a method that hangs, even inside a GL call,
    gets one failed row per case with status ``timeout`` and the other methods still run."""
    from aobench.methods import registry
    from aobench.timelimit import TimeLimitError, run_with_time_limit

    classes, broken = select_methods(methods, plugin_paths)
    stressors = tuple(stressors) if stressors is not None else None
    t0 = time.perf_counter()
    docs, rows = [], []
    for cls in classes:
        if progress:
            progress(cls.name)
        args = (cls.name, quick, list(plugin_paths), stressors, registry.vetting_state())
        try:
            doc = run_with_time_limit(_stress_one, args, time_limit_s, f"method {cls.name!r}")
        except TimeLimitError as exc:
            for case in build_cases(quick, stressors):
                if cls.backend in case.backends:
                    row = _Runner._row(case, cls.name, cls.backend)
                    row.update(status="timeout", sane=False, passed=False, message=str(exc))
                    rows.append(row)
            continue
        docs.append(doc)
        rows += doc["rows"]
    renderer = docs[0]["renderer"] if docs else None
    variant = next((d["mitsuba_variant"] for d in docs if d["mitsuba_variant"]), None)
    doc = _document(classes, broken, rows, quick, stressors, renderer, variant, time.perf_counter() - t0)
    doc["time_limit_s"] = time_limit_s
    return doc
