"""The stressors, their settings, what each row is scored against, and the thresholds.

A stressor is a named sweep of **cases**. A case is one setting: a view (scene and camera), an AO
definition, optionally a transform of the G-buffer that GL methods are handed instead of the
rasterizer's own, and the **truth** its rows are scored against:

- ``closed_form``: the open plane, A = 1 on every hit pixel (docs/definition.md, "The AO definition and the ground truth");
- ``reference``: a path-traced reference of the view (Mitsuba, :func:`aobench.reference.trace_reference`);
- ``unstressed``: the same method's output on another setting of the stressor (invariances, and
  corrupted texels, where the pixels that were corrupted are left out);
- none: only the sanity counts are checked (the quantity itself changes with the setting).

Every row counts NaN, inf and out-of-[0, 1] values on the hit pixels; a row is **sane** when all
three are 0 and the method ran. It **passes** when it is sane and its error is within the threshold.

Thresholds (all on the mean absolute error over hit pixels, in accessibility units):

- ``CLOSED_FORM_TOLERANCE`` 0.005, ``STABILITY_MARGIN`` 0.005: about 1.3 levels of an 8-bit grey
  image, and the target standard error of the suite's references (``REFERENCE_STDERR``), so a
  smaller change cannot be told from the references' own noise. A reference row with a baseline
  passes when its error is at most the baseline setting's error plus the margin: the stressor may
  not make the method worse than it is unstressed by more than that.
- ``CORRUPTION_TOLERANCE`` 0.005: the same margin for the pixels a corruption did not touch.
- ``INVARIANCE_TOLERANCE`` 1e-4: scaling or moving scene and camera together changes nothing
  mathematically, so only rounding may differ, and rounding can flip a discrete decision (the texel a
  sample lands in, a horizon-rise comparison, a Monte Carlo ray grazing an edge). One flipped sample of
  16 (pathtraced's default) moves a pixel by 0.0625, 2.3e-5 of the mean over the 2752 hit pixels of the
  64 x 48 base view; 1e-4 allows four such flips. Measured from 1e-3 to 1e3 and when moved by up to 1e7:
  every built-in within 2.5e-8 (hbao 4e-9, ssao 5e-10), pathtraced within 4.7e-8, since its AO rays
  start at an offset relative to the scene's size (aobench.reference.estimator.ray_offset; Mitsuba's
  spawn_ray, with its absolute floor of 8.9e-5, gave 3.8e-3 at 1e-3).
  A pixel hit in one image and background in the other counts as a difference of 1.
- ``GBUFFER_TOLERANCE`` 0.002: the G-buffer's own rows (method ``gbuffer``) count the hit pixels whose
  mask, view depth or normal (more than 0.1 degree) differ from the truth; at most 0.2% may (the
  alignment contract of tests/test_gbuffer.py). The truth is the closed-form plane where the view is
  one, with depth to ``GBUFFER_DEPTH_RELATIVE`` 1e-4 (the contract's interior tolerance); else
  Mitsuba's primary hits, with depth to ``GBUFFER_MESH_DEPTH_RELATIVE`` 1e-3: a pixel centre within the
  rasterizer's subpixel precision (1/256 px on llvmpipe) of an edge may go to the neighbouring
  triangle, whose plane differs there by the distance to the edge times the dihedral angle (measured
  1.4e-4 on two pixels of the 16 x 12 sphere, whose triangles are 0.15 px wide). 1e-3 still catches a
  wrong surface (a sphere and the floor under it swapped by the depth test: 3e-2 and more).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from aobench.definition import AODefinition
from aobench.gbuffer import GBuffer
from aobench.stress import inputs
from aobench.stress.scenes import BASE_RESOLUTION, View, inside_sphere, open_plane, sphere_on_plane, transformed

CLOSED_FORM_TOLERANCE = 0.005
STABILITY_MARGIN = 0.005
CORRUPTION_TOLERANCE = 0.005
INVARIANCE_TOLERANCE = 1e-4
GBUFFER_DEPTH_RELATIVE = 1e-4
GBUFFER_MESH_DEPTH_RELATIVE = 1e-3
GBUFFER_TOLERANCE = 0.002
REFERENCE_STDERR = 0.005
"""Target mean standard error of the suite's references: at 64 x 48 a reference takes about 0.1 s."""

THRESHOLDS = {
    "closed_form_tolerance": CLOSED_FORM_TOLERANCE,
    "stability_margin": STABILITY_MARGIN,
    "corruption_tolerance": CORRUPTION_TOLERANCE,
    "invariance_tolerance": INVARIANCE_TOLERANCE,
    "gbuffer_depth_relative": GBUFFER_DEPTH_RELATIVE,
    "gbuffer_mesh_depth_relative": GBUFFER_MESH_DEPTH_RELATIVE,
    "gbuffer_tolerance": GBUFFER_TOLERANCE,
    "reference_stderr": REFERENCE_STDERR,
}

BASE_DEFINITION = AODefinition(1.0, "linear", "uniform")  # the HBAO paper's definition, R = the sphere's radius

CLOSED_FORM, REFERENCE, UNSTRESSED = "closed_form", "reference", "unstressed"

GBufferInput = Callable[[GBuffer], tuple[GBuffer, np.ndarray | None]]


@dataclass(frozen=True, eq=False)
class Case:
    stressor: str
    setting: str
    view: View
    definition: AODefinition = BASE_DEFINITION
    truth: str | None = None
    threshold: float | None = None  # closed_form and unstressed rows: the tolerance
    baseline: str | None = None  # reference rows: the setting whose error + STABILITY_MARGIN is the threshold
    reference_view: View | None = None  # reference rows: whose reference (default: this view)
    unstressed: str | None = None  # unstressed rows: the setting whose output is the truth
    gbuffer_input: GBufferInput | None = None  # what GL methods read instead of the rasterizer's G-buffer
    backends: tuple[str, ...] = ("gl", "mitsuba")
    length_scale: float = 1.0  # scene-unit parameters are multiplied by this (scale invariance)
    check_gbuffer: bool = False  # add a row for the G-buffer itself against the truth

    @property
    def reference_of(self) -> View:
        return self.reference_view or self.view


@dataclass(frozen=True)
class Stressor:
    name: str
    description: str
    build: Callable[[bool], list[Case]] = field(repr=False)


def _radius_for_pixels(view: View, radius_px: float) -> float:
    """The AO radius that projects to ``radius_px`` pixels at the view's target (R_px = R focal / z)."""
    cam = view.camera
    z = float(np.linalg.norm(np.subtract(cam.target, cam.eye)))
    return radius_px * z / cam.focal_px


def _fmt(x: float) -> str:
    return f"{x:g}"


# ---------------------------------------------------------------- the stressors


def near_far(quick: bool) -> list[Case]:
    base = sphere_on_plane()
    # up to 1e7 (the range), and beyond: at 1e8 a projective 24-bit depth buffer lost 120 of
    # 2752 pixels to the floor behind the sphere, and at 1e16 every pixel
    ratios = (1e3, 1e4, 1e5, 1e6, 1e7, 1e8, 1e16)
    cases = []
    for r in ratios:
        view = base.with_camera(near=base.camera.far / r)
        cases.append(
            Case(
                "near_far",
                f"far/near = {_fmt(r)}",
                view,
                truth=REFERENCE,
                reference_view=base,
                baseline=None if r == ratios[0] else f"far/near = {_fmt(ratios[0])}",
                check_gbuffer=True,
            )
        )
    view = base.with_camera(far=base.camera.near * 1e7)
    cases.append(
        Case(
            "near_far",
            "far/near = 1e7 (far 1e6)",
            view,
            truth=REFERENCE,
            reference_view=base,
            baseline=f"far/near = {_fmt(ratios[0])}",
            check_gbuffer=True,
        )
    )
    return cases


def depth_storage(quick: bool) -> list[Case]:
    sphere, plane = sphere_on_plane(), open_plane(angle_deg=45.0)
    big = open_plane(angle_deg=45.0, resolution=(256, 192))  # 4x the texels per unit of depth change
    baseline = "r32f, sphere_on_plane"
    cases = []
    for fmt in inputs.DEPTH_FORMATS:
        store = _depth_format(fmt)
        cases.append(
            Case(
                "depth_storage",
                f"{fmt}, sphere_on_plane",
                sphere,
                truth=REFERENCE,
                gbuffer_input=store,
                baseline=None if fmt == "r32f" else baseline,
                backends=("gl",),
            )
        )
        for view, size in ((plane, ""), (big, ", 256 x 192")):
            cases.append(
                Case(
                    "depth_storage",
                    f"{fmt}, open plane at 45 deg{size}",
                    view,
                    truth=CLOSED_FORM,
                    threshold=CLOSED_FORM_TOLERANCE,
                    gbuffer_input=store,
                    backends=("gl",),
                )
            )
    # 24-bit projective depth loses precision as z^2 / near: the same scene with nearer near planes
    for near in (1e-3, 1e-4):
        cases.append(
            Case(
                "depth_storage",
                f"depth24, sphere_on_plane, near {_fmt(near)}",
                sphere.with_camera(near=near),
                truth=REFERENCE,
                reference_view=sphere,
                gbuffer_input=_depth_format("depth24"),
                baseline=baseline,
                backends=("gl",),
            )
        )
    return cases


def _depth_format(fmt: str) -> GBufferInput:
    def apply(g: GBuffer) -> tuple[GBuffer, None]:
        return inputs.with_depth_format(g, fmt), None

    return apply


def far_from_origin(quick: bool) -> list[Case]:
    base = sphere_on_plane()
    offsets = (0.0, 1e3, 1e5, 1e6, 1e7)
    return [
        Case(
            "far_from_origin",
            f"offset {_fmt(o)}",
            transformed(base, offset=(o, o, o)),
            truth=REFERENCE,
            reference_view=base,
            baseline=None if o == 0.0 else "offset 0",
            check_gbuffer=True,
        )
        for o in offsets
    ]


def radius(quick: bool) -> list[Case]:
    sphere, plane = sphere_on_plane(), open_plane(angle_deg=45.0)
    h = BASE_RESOLUTION[1]
    # from a tenth of a pixel (no neighbour within R) to sixteen screen heights (R beyond the screen)
    pixels = (0.1, 0.25, 1.0, 4.0, 16.0, 64.0, 4.0 * h, 16.0 * h)
    cases = []
    for px in pixels:
        r_plane = _radius_for_pixels(plane, px)
        cases.append(
            Case(
                "radius",
                f"{_fmt(px)} px, open plane",
                plane,
                AODefinition(r_plane),
                truth=CLOSED_FORM,
                threshold=CLOSED_FORM_TOLERANCE,
            )
        )
        # each radius has its own reference; there is no unstressed error to compare with, since the
        # quantity itself changes, so these rows report the error and check sanity only
        r_sphere = _radius_for_pixels(sphere, px)
        cases.append(Case("radius", f"{_fmt(px)} px, sphere_on_plane", sphere, AODefinition(r_sphere), truth=REFERENCE))
    return cases


def grazing(quick: bool) -> list[Case]:
    angles = (0.0, 45.0, 80.0, 85.0, 88.0, 89.0, 89.5, 89.9)
    cases = []
    for a in angles:
        # tessellated (64 x 64 cells of 31 units) so no triangle is huge: the huge-triangle stressor
        # is separate; a narrow field of view keeps most pixels near the grazing angle
        view = open_plane(2000.0, a, fov_y=20.0, far=2000.0, cells=(64, 64), label="tessellated_plane")
        cases.append(
            Case(
                "grazing",
                f"{_fmt(a)} deg",
                view,
                truth=CLOSED_FORM,
                threshold=CLOSED_FORM_TOLERANCE,
                check_gbuffer=True,
            )
        )
    return cases


def triangles(quick: bool) -> list[Case]:
    cases = [
        # 4 units in 512 x 512 cells, about 240 triangles per pixel at 64 x 48
        Case(
            "triangles",
            "sub-pixel (512 x 512 cells)",
            open_plane(4.0, cells=(512, 512), label="tessellated_plane"),
            truth=CLOSED_FORM,
            threshold=CLOSED_FORM_TOLERANCE,
            check_gbuffer=True,
        ),
        # 4096 strips 1e-3 wide and 4 long: aspect ratio 4096
        Case(
            "triangles",
            "slivers (4096 x 1 cells)",
            open_plane(4.0, cells=(4096, 1), label="tessellated_plane"),
            truth=CLOSED_FORM,
            threshold=CLOSED_FORM_TOLERANCE,
            check_gbuffer=True,
        ),
    ]
    if not quick:
        # Mitsuba's primary rays pass between triangles here (2 of 9 pixels), so pathtraced writes NaN
        # on hit pixels and the full run exits 1 until methods/pathtraced or the reference handles a
        # primary miss; the quick run (make test) leaves it out
        cases.append(Case("triangles", "rays along shared edges (inside a closed sphere)", inside_sphere()))
    sizes = (1e4, 1e5, 1e6, 1e7, 1e8, 1e9)
    for size in sizes:
        view = open_plane(size, 45.0)  # two triangles
        cases.append(
            Case(
                "triangles",
                f"huge (plane of {_fmt(size)})",
                view,
                truth=CLOSED_FORM,
                threshold=CLOSED_FORM_TOLERANCE,
                check_gbuffer=True,
            )
        )
    return cases


def _corruption_cases(stressor: str, kinds, corrupt) -> list[Case]:
    """A clean sphere-on-floor view and one case per kind of corrupt G-buffer texel, scored
    against the clean output (GL methods only: Mitsuba methods trace the geometry)."""
    base = sphere_on_plane()
    cases = [Case(stressor, "clean", base, backends=("gl",))]
    for kind in kinds:
        cases.append(
            Case(
                stressor,
                kind,
                base,
                truth=UNSTRESSED,
                unstressed="clean",
                threshold=CORRUPTION_TOLERANCE,
                gbuffer_input=_corrupt(corrupt, kind),
                backends=("gl",),
            )
        )
    return cases


def normals(quick: bool) -> list[Case]:
    return _corruption_cases("normals", inputs.NORMAL_CORRUPTIONS, inputs.corrupt_normals)


def depth_texels(quick: bool) -> list[Case]:
    return _corruption_cases("depth_texels", inputs.DEPTH_CORRUPTIONS, inputs.corrupt_depth)


def _corrupt(fn, kind: str) -> GBufferInput:
    def apply(g: GBuffer):
        return fn(g, kind)

    return apply


def resolution(quick: bool) -> list[Case]:
    sizes = [(1, 1), (2, 1), (1, 2), (3, 3), (16, 12), (64, 48), (512, 384)]
    if not quick:  # 4096 x 4096 peaks at 3.4 GB and takes 25 s with the three built-ins
        sizes += [(1024, 768), (2048, 1536), (4096, 4096)]
    # the quantity is the same scene at another sampling: sanity here, accuracy in pixel_size
    return [
        Case("resolution", f"{w} x {h}", sphere_on_plane(resolution=(w, h)), check_gbuffer=w * h <= 512 * 384)
        for w, h in sizes
    ]


def scale(quick: bool) -> list[Case]:
    base = sphere_on_plane()
    factors = (1e-3, 1e-2, 1e-1, 1e1, 1e2, 1e3)
    cases = [Case("scale", "x 1", base)]
    for s in factors:
        cases.append(
            Case(
                "scale",
                f"x {_fmt(s)}",
                transformed(base, scale=s),
                AODefinition(s * BASE_DEFINITION.radius),
                truth=UNSTRESSED,
                unstressed="x 1",
                threshold=INVARIANCE_TOLERANCE,
                length_scale=s,
            )
        )
    return cases


def translate(quick: bool) -> list[Case]:
    base = sphere_on_plane()
    offsets = (1e3, 1e5, 1e7)
    cases = [Case("translate", "offset 0", base)]
    for o in offsets:
        cases.append(
            Case(
                "translate",
                f"offset {_fmt(o)}",
                transformed(base, offset=(o, o, o)),
                truth=UNSTRESSED,
                unstressed="offset 0",
                threshold=INVARIANCE_TOLERANCE,
            )
        )
    return cases


def pixel_size(quick: bool) -> list[Case]:
    sizes = [(32, 24), (64, 48), (128, 96)] if quick else [(32, 24), (64, 48), (128, 96), (256, 192), (512, 384)]
    cases = []
    for i, (w, h) in enumerate(sizes):
        baseline = None if i == 0 else f"{sizes[i - 1][0]} x {sizes[i - 1][1]}"
        cases.append(
            Case("pixel_size", f"{w} x {h}", sphere_on_plane(resolution=(w, h)), truth=REFERENCE, baseline=baseline)
        )
    return cases


STRESSORS: tuple[Stressor, ...] = (
    Stressor("near_far", "far/near ratio from 1e3 to 1e16: the depth test's precision", near_far),
    Stressor(
        "depth_storage",
        "view depth stored as R32F, R16F or 24-bit non-linear depth, reconstructed (GL methods)",
        depth_storage,
    ),
    Stressor(
        "far_from_origin",
        "scene and camera moved together by up to 1e7, scored against the reference at the origin",
        far_from_origin,
    ),
    Stressor("radius", "AO radius from 0.1 pixel to 16 screen heights", radius),
    Stressor("grazing", "an open plane seen at 0 to 89.9 degrees from its normal, grazing from 80", grazing),
    Stressor(
        "triangles", "sub-pixel triangles, slivers (aspect 4096) and huge triangles (planes of 1e4 to 1e9)", triangles
    ),
    Stressor(
        "normals",
        "zero, NaN, infinite, tiny, huge, back-facing and tangent normals on 2% of the pixels (GL methods)",
        normals,
    ),
    Stressor(
        "depth_texels",
        "NaN, infinite, zero, negative, huge and tiny depth texels on 2% of the pixels, or all NaN (GL methods)",
        depth_texels,
    ),
    Stressor("resolution", "images from 1 x 1 to 512 x 384 (full: to 4096 x 4096)", resolution),
    Stressor(
        "scale",
        "scene, camera, radius and scene-unit parameters scaled together by 1e-3 to 1e3: the same accessibility",
        scale,
    ),
    Stressor("translate", "scene and camera moved together by 1e3 to 1e7: the same accessibility", translate),
    Stressor(
        "pixel_size",
        "halving the pixel size (32 x 24 to 128 x 96; full: to 512 x 384) does not raise the error against the reference",
        pixel_size,
    ),
)

STRESSOR_NAMES = tuple(s.name for s in STRESSORS)


def build_cases(quick: bool, stressors: tuple[str, ...] | None = None) -> list[Case]:
    chosen = [s for s in STRESSORS if stressors is None or s.name in stressors]
    return [case for s in chosen for case in s.build(quick)]


def radius_px(case: Case) -> float:
    """The case's AO radius projected to pixels at the view's target (for the table)."""
    return case.definition.radius / _radius_for_pixels(case.view, 1.0)
