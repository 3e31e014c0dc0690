"""The plugin contract every method must pass, built-in or external.

`aobench check-method NAME` and :func:`aobench.testing.assert_method_contract` run it:
the declaration is well formed, the defaults and the declared bounds validate, values
outside them are refused with a clear message, and a render on two tiny scenes gives
H x W float32, finite in [0, 1] on hit pixels, NaN on background, the same bits twice
for a fixed seed.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from aobench.definition import AODefinition
from aobench.errors import ParamError
from aobench.methods.api import Method, check_declaration, make_frame, render
from aobench.methods.params import Param
from aobench.scene import Scene, scene_from_dict

# Two tiny scenes with background, contact creases and a wide depth range; small enough
# that the contract takes a second.
TINY_SCENES = {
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
}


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
    if p.range is not None:
        lo, hi = p.range
        step = 1 if p.kind is int else max(abs(hi - lo) * 1e-3, 1e-6)
        if hi != float("inf"):
            bad.append(p.kind(hi + step))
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
        vals = [] if p.exclusive_min else [p.kind(lo)]
        if hi != float("inf"):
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
    definition = definition or AODefinition(radius=1.0, falloff="linear", weighting="uniform")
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
    return checks


def check_method(cls: type[Method], ctx=None) -> list[Check]:
    """Run the whole contract on a method class; every check, passed or not."""
    try:
        check_declaration(cls)
    except Exception as exc:
        return [Check("declaration", False, str(exc))]
    checks = [Check("declaration", True), *check_parameters(cls)]
    if ctx is None:
        from aobench.runtime.gl import shared_gl_context

        ctx = shared_gl_context()
    return checks + check_output(cls, ctx)
