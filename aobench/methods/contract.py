"""The plugin contract every method must pass, built-in or external.

`aobench check-method NAME` and :func:`aobench.testing.assert_method_contract` run it:
the declaration is well formed, the defaults and the declared bounds validate, values
outside them are refused with a clear message, and a render on two tiny scenes gives
H x W float32, finite in [0, 1] on hit pixels, NaN on background, the same bits twice
for a fixed seed; and the image shows occlusion where there is some and none where there is
none: an open plane reads 1 and a groove is darker near its crease.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from aobench.definition import AODefinition
from aobench.errors import ParamError
from aobench.methods.api import Method, check_declaration, make_frame, render
from aobench.methods.params import Param
from aobench.scene import Scene, scene_from_dict

# Tiny scenes with background, contact creases and a wide depth range, and an open plane; small
# enough that the contract takes a second or two.
TINY_SCENES: dict[str, dict[str, Any]] = {
    "sphere_on_plane": {
        "objects": [
            {"shape": "plane", "size": [6, 6]},
            {
                "shape": "sphere",
                "radius": 1.0,
                "subdivisions": 3,
                "normals": "vertex",
                "transform": {"translate": [0, 1, 0]},
            },
        ],
        "cameras": [
            {"name": "tiny", "eye": [0, 2.5, 5], "target": [0, 0.8, 0], "resolution": [48, 32], "near": 0.1, "far": 30}
        ],
    },
    "groove": {
        "objects": [{"shape": "groove", "opening_deg": 70, "width": 1.2, "length": 3}],
        "cameras": [
            {
                "name": "tiny",
                "eye": [2.0, 1.6, 0.9],
                "target": [0, 0.4, 0],
                "resolution": [40, 30],
                "near": 0.1,
                "far": 30,
            }
        ],
    },
    # seen 20 degrees off the vertical, with its edges and background in view: steep enough that
    # the depth step between texels (about 0.02) stays below SSAO's default bias, so a naive
    # estimator has no excuse to darken it
    "open_plane": {
        "objects": [{"shape": "plane", "size": [2.5, 2.5]}],
        "cameras": [
            {"name": "tiny", "eye": [0, 2.35, 0.86], "target": [0, 0, 0], "resolution": [40, 30], "near": 0.1, "far": 30}
        ],
    },
}

OPEN_MIN = 0.95
"""Every hit pixel of ``open_plane`` reads at least this: the closed form is 1 (nothing occludes an
open plane); the margin is for rounding and noisy estimators. HBAO, SSAO and pathtraced read 1."""
CREASE_HEIGHT = 0.15
CREASE_MAX = 0.95
"""The hit pixels of ``groove`` below CREASE_HEIGHT (scene units above the crease) read at most this
on average, so at least as much darker than the open plane as OPEN_MIN allows noise. The reference
(`trace_reference`, target standard error 0.002, the contract's AO definition) reads 0.55 there,
HBAO 0.80, SSAO 0.78, the `aobench new-method` skeleton 0.91: an image without occlusion fails."""


@dataclass(frozen=True)
class Check:
    name: str
    passed: bool
    detail: str = ""


def tiny_scenes() -> list[Scene]:
    return [scene_from_dict({"name": name, **spec}) for name, spec in TINY_SCENES.items()]


def _invalid_values(p: Param) -> list[object]:
    """Values the declaration must refuse."""
    bad: list[object] = ["not a number"] if p.kind in (int, float) else [12345]
    if p.kind is float:
        bad.append(float("nan"))
        if not p.allow_inf:
            bad += [float("inf"), float("-inf")]
    if p.range is not None:
        lo, hi = p.range
        step = 1 if p.kind is int else max(abs(hi - lo) * 1e-3, 1e-6)
        if hi != float("inf"):
            bad.append(p.kind(hi + step))
        if lo != float("-inf"):
            bad.append(p.kind(lo) if p.exclusive_min else p.kind(lo - step))
    if p.choices is not None:
        bad.append("no such choice")
    return bad


def _bound_values(p: Param) -> list[object]:
    """Values the declaration must accept: the bounds of its range and every choice."""
    if p.choices:
        return list(p.choices)
    if p.kind is bool:
        return [False, True]
    if p.range is not None:
        lo, hi = p.range
        vals = [] if p.exclusive_min or (lo == float("-inf") and not p.allow_inf) else [p.kind(lo)]
        if hi != float("inf") or p.allow_inf:
            vals.append(p.kind(hi))
        return vals
    return []


def check_parameters(cls: type[Method]) -> list[Check]:
    """Defaults validate; per parameter, its bounds and choices validate and values outside are refused."""
    checks = []
    try:
        cls.resolve({})
        checks.append(Check("defaults validate", True))
    except ParamError as exc:
        checks.append(Check("defaults validate", False, str(exc)))
    for p in cls.params:
        problems = []
        for value in _bound_values(p):
            try:
                cls.resolve({p.name: value})
            except ParamError as exc:
                problems.append(f"{value!r} refused: {exc}")
        for value in _invalid_values(p):
            try:
                cls.resolve({p.name: value})
                problems.append(f"{value!r} accepted")
            except ParamError as exc:
                if p.name not in str(exc):
                    problems.append(f"{value!r} refused without naming the parameter: {exc}")
        checks.append(
            Check(f"parameter {p.name}: bounds accepted, values outside refused", not problems, "; ".join(problems))
        )
    try:
        cls.resolve({"no_such_parameter": 1})
        checks.append(Check("an unknown parameter is refused", False, "accepted"))
    except ParamError:
        checks.append(Check("an unknown parameter is refused", True))
    return checks


def check_output(cls: type[Method], ctx, definition: AODefinition | None = None) -> list[Check]:
    definition = definition or AODefinition()  # the default definition (aobench/definition.py)
    checks = []
    method = cls()
    params = {"seed": 7} if any(p.name == "seed" for p in cls.params) else {}
    from aobench.gbuffer import GBufferRenderer

    renderer = GBufferRenderer(ctx)
    for scene in tiny_scenes():
        cam = scene.camera()
        label = f"{scene.name} {cam.width}x{cam.height}"
        frame = make_frame(scene, cam, definition, tuple(cls.channels), ctx, renderer)
        try:
            first = render(method, frame, params)
            second = render(method, frame, params)
        except Exception as exc:
            checks.append(Check(f"renders {label}", False, f"{type(exc).__name__}: {exc}"))
            continue
        finally:
            frame.release()
        mask = frame.gbuffer.mask
        ok_type = isinstance(first, np.ndarray) and first.dtype == np.float32 and first.shape == (cam.height, cam.width)
        checks.append(
            Check(
                f"{label}: H x W float32",
                ok_type,
                ""
                if ok_type
                else f"got {type(first).__name__} {getattr(first, 'dtype', '')} {getattr(first, 'shape', '')}",
            )
        )
        if not ok_type:
            continue
        hit = first[mask]
        bad = int((~np.isfinite(hit) | (hit < 0) | (hit > 1)).sum())
        checks.append(
            Check(
                f"{label}: finite in [0, 1] on {mask.sum()} hit pixels",
                bad == 0,
                f"{bad} hit pixels are NaN, infinite or outside [0, 1]" if bad else "",
            )
        )
        not_nan = int((~np.isnan(first[~mask])).sum())
        checks.append(
            Check(
                f"{label}: NaN on {(~mask).sum()} background pixels",
                not_nan == 0,
                f"{not_nan} background pixels are not NaN" if not_nan else "",
            )
        )
        same = np.array_equal(first, second, equal_nan=True)
        checks.append(
            Check(
                f"{label}: deterministic for a fixed seed",
                same,
                "" if same else f"max difference {np.nanmax(np.abs(first - second))}",
            )
        )
        if scene.name == "open_plane":
            low = float(first[mask].min())
            checks.append(Check(f"{label}: reads >= {OPEN_MIN} everywhere", low >= OPEN_MIN, f"reads {low:.3f}"))
        elif scene.name == "groove":
            # the method's own G-buffer may lack depth, so the heights come from one of their own
            crease = mask & (_world_height(cam, renderer.render(scene, cam, ("view_depth",))) < CREASE_HEIGHT)
            mean = float(first[crease].mean())
            checks.append(
                Check(
                    f"{label}: darker near the crease, <= {CREASE_MAX} on average on {crease.sum()} pixels",
                    mean <= CREASE_MAX,
                    f"reads {mean:.3f}",
                )
            )
    return checks


def _world_height(cam, gbuffer) -> np.ndarray:
    """World y of every pixel's surface point (NaN on background), from the view depth."""
    view = cam.pixel_rays() * gbuffer.view_depth[..., None]  # pixel_rays has z = -1
    return (view @ cam.view_matrix[:3, :3])[..., 1] + cam.eye[1]


def check_post_output(cls: type[Method], ctx, definition: AODefinition | None = None) -> list[Check]:
    """A post pass's contract on the tiny scenes: a constant image comes back unchanged (a filter's
    weights are normalised) and a noisy one comes back finite, in [0, 1], NaN on background."""
    from aobench.gbuffer import GBufferRenderer
    from aobench.methods.post import apply_post

    definition = definition or AODefinition()  # the default definition (aobench/definition.py)
    renderer = GBufferRenderer(ctx)
    post = cls()
    checks = []
    rng = np.random.default_rng(7)
    for scene in tiny_scenes():
        cam = scene.camera()
        label = f"{scene.name} {cam.width}x{cam.height}"
        frame = make_frame(scene, cam, definition, tuple(cls.channels), ctx, renderer)
        mask = frame.gbuffer.mask
        try:
            constant = apply_post(post, frame, {}, np.where(mask, np.float32(0.37), np.nan).astype(np.float32))
            noisy_in = np.where(mask, rng.uniform(0, 1, mask.shape), np.nan).astype(np.float32)
            noisy = apply_post(post, frame, {}, noisy_in)
        except Exception as exc:
            checks.append(Check(f"filters {label}", False, f"{type(exc).__name__}: {exc}"))
            continue
        finally:
            frame.release()
        drift = float(np.max(np.abs(constant[mask] - 0.37))) if mask.any() else 0.0
        checks.append(Check(f"{label}: a constant image passes unchanged", drift <= 1e-5, f"max change {drift:.3g}"))
        hit = noisy[mask]
        bad = int((~np.isfinite(hit) | (hit < 0) | (hit > 1)).sum()) + int((~np.isnan(noisy[~mask])).sum())
        checks.append(Check(f"{label}: finite in [0, 1], NaN on background", bad == 0, f"{bad} pixels wrong"))
    return checks


def check_method(cls: type[Method], ctx=None) -> list[Check]:
    """Run the whole contract on a method class (or a post pass); every check, passed or not."""
    try:
        check_declaration(cls)
    except Exception as exc:
        return [Check("declaration", False, str(exc))]
    checks = [Check("declaration", True), *check_parameters(cls)]
    if ctx is None:
        from aobench.runtime.gl import shared_gl_context

        ctx = shared_gl_context()
    return checks + (check_post_output(cls, ctx) if cls.kind == "post" else check_output(cls, ctx))
