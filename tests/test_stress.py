"""The numerical stability stress suite (aobench/stress): the quick run, the regression tests of
the defects it found, its G-buffer transforms, its outputs and CLI, and property-based checks over random
cameras and scenes."""

from __future__ import annotations

import argparse
import dataclasses
import json
import math
import textwrap

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from aobench.definition import AODefinition
from aobench.errors import UserError
from aobench.gbuffer import GBufferRenderer
from aobench.gbuffer.raster import CLIP_GUARD_BAND, clip_huge_triangles
from aobench.methods import discover, render
from aobench.methods.api import Frame
from aobench.scene import scene_from_dict
from aobench.stress import STRESSOR_NAMES, inputs, load_stress, run_stress, stability_summary, write_outputs
from aobench.stress.cli import add_parser
from aobench.stress.output import CSV_NAME, JSON_NAME, MARKDOWN_NAME
from aobench.stress.runner import GBUFFER_ROW, ROW_COLUMNS, scaled_params
from aobench.stress.scenes import inside_sphere, open_plane, plane_gbuffer_truth, sphere_on_plane, transformed
from aobench.stress.stressors import INVARIANCE_TOLERANCE, build_cases

BUILTINS = discover(entry_points=False)


@pytest.fixture(scope="module")
def quick_run(_gl_context):
    """`aobench stress --quick` on every registered method (about 5 s)."""
    return run_stress(quick=True, ctx=_gl_context)


def _rows(doc, stressor, setting=None, method=None):
    return [
        r
        for r in doc["rows"]
        if r["stressor"] == stressor and setting in (None, r["setting"]) and method in (None, r["method"])
    ]


# ---------------------------------------------------------------- the quick run


def test_quick_run_covers_every_registered_method_and_every_stressor(quick_run):
    registered = set(discover().of_kind("method"))
    assert {m["name"] for m in quick_run["methods"]} == registered
    assert {r["method"] for r in quick_run["rows"]} == registered | {GBUFFER_ROW}
    assert [s["name"] for s in quick_run["stressors"]] == list(STRESSOR_NAMES)
    assert {r["stressor"] for r in quick_run["rows"]} == set(STRESSOR_NAMES)
    assert all(list(r) == list(ROW_COLUMNS) for r in quick_run["rows"])


def test_every_row_of_the_quick_run_is_sane(quick_run):
    """The plugin contract's requirement (finite, in [0, 1] on hit pixels, and no exception) holds for
    every built-in method and the G-buffer under every stressor."""
    insane = [(r["stressor"], r["setting"], r["method"], r["message"]) for r in quick_run["rows"] if not r["sane"]]
    assert insane == []


def test_hbao_and_the_gbuffer_survive_every_stressor(quick_run):
    """Measured margins (llvmpipe): hbao's closest rows are R16F depth on the 256 x 192 plane (MAE 0.0027
    against a tolerance of 0.005) and 64 -> 128 px in pixel_size (+0.0009 against +0.005)."""
    summary = stability_summary(quick_run)
    for method in ("hbao", GBUFFER_ROW):
        failed = {s: v["worst"] for s, v in summary["methods"][method]["stressors"].items() if not v["survived"]}
        assert failed == {}, method


@pytest.mark.parametrize("method", ["gtao", "vbao", "hbao_plus", "sao", "alchemy"])
def test_the_other_screen_space_methods_survive_every_stressor(quick_run, method):
    """Measured margins (llvmpipe): the closest rows are 24-bit depth with near 1e-4 on sphere_on_plane,
    against the R32F error + 0.005 (alchemy 0.0178 against 0.0190, gtao 0.0170 against 0.0219, vbao
    0.0114 against 0.0154, sao 0.0096 against 0.0146), and 64 -> 128 px in pixel_size for hbao_plus
    (0.0072 against 0.0113)."""
    assert stability_summary(quick_run)["methods"][method]["fails"] == []


def test_ssao_survives_every_stressor(quick_run):
    """SSAO compares each sample with its texel extended along P's plane (texel_plane, methods/ssao), so
    the depth step across a texel no longer darkens an open plane at grazing angles or at radii of a
    pixel (the test below); every stressor must pass."""
    assert stability_summary(quick_run)["methods"]["ssao"]["fails"] == []


@pytest.mark.parametrize(("stressor", "setting"), [("radius", "0.25 px, open plane"), ("grazing", "88 deg")])
def test_ssao_reads_an_open_plane_as_open_at_a_pixel_radius_and_grazing(ctx, stressor, setting):
    """Found by stress cases radius / 0.1 to 1 px on the open plane (MAE 0.0625) and grazing / 80 to 88
    degrees (MAE 0.0091), ssao: a texel holds its surface's depth at its centre, up to half a pixel from
    where a sample projects, and on a sloped plane that depth step exceeds a bias tied to R once R spans
    about a pixel or the view grazes, so the plane occluded samples above it; at 85 and 88 degrees the
    last row of texels, straddling the plane's vanishing line, still did (0.0032 at 88) until a ray
    that meets the plane nowhere in front of the camera counted as open. Fixed in methods/ssao by
    texel_plane. Reference: the closed form (A = 1 on every hit pixel of an open plane); with
    texel_plane off the same case must still fail, so the case exercises the defect."""
    (case,) = [c for c in build_cases(quick=True, stressors=(stressor,)) if c.setting == setting]
    g = GBufferRenderer(ctx).render(case.view.scene, case.view.camera)
    errors = {}
    for texel_plane in (True, False):
        frame = Frame(case.view.scene, case.view.camera, g, case.definition, ctx)
        a = render(BUILTINS.get("ssao")(), frame, {"texel_plane": texel_plane})
        frame.release()
        errors[texel_plane] = float(np.abs(a[g.mask] - 1.0).mean())
    assert errors[True] == 0.0
    assert errors[False] > case.threshold


def test_pathtraced_survives_every_stressor_but_the_reference_defect(quick_run):
    """pathtraced shares the reference's Mitsuba code (aobench/reference), where the suite found a defect
    outside this module: hit points on huge triangles are off the plane (Mitsuba interpolates the hit from
    the corners: view depth 2e-4 off at a plane of 1e4, 1.8% at 1e6), so AO rays start below it (MAE 0.22
    at 1e5). Scale invariance holds since the AO ray offset is relative to the scene's size (it was 3.8e-3
    at 1e-3 with spawn_ray's absolute floor of 8.9e-5). Everything else must pass."""
    assert set(stability_summary(quick_run)["methods"]["pathtraced"]["fails"]) <= {"triangles"}


# ---------------------------------------------------------------- regression tests of the fixes


def _gbuffer_against_closed_form(ctx, view):
    g = GBufferRenderer(ctx).render(view.scene, view.camera)
    mask, depth = plane_gbuffer_truth(view)
    rel = np.abs(g.view_depth.astype(np.float64) - depth) / depth
    up = view.camera.view_matrix[:3, :3] @ np.array([0.0, 1.0, 0.0])
    return g, mask, rel, up


@pytest.mark.parametrize("size", [1e5, 1e6, 1e8])
def test_huge_triangles_are_drawn_with_exact_depth(ctx, size):
    """Found by stress case triangles / huge (plane of 1e5 .. 1e9), G-buffer row. A floor of two triangles
    seen from 5 units: llvmpipe drew nothing from 2e6 on, and below that the interpolated view depth and
    normal cancelled the huge corners (depth 4.2e-4 off at 1e5, 3.5e-3 at 1e6; normals off by more than
    0.1 degree). Fixed in aobench/gbuffer: huge triangles are clipped in float64 on the CPU, depth is the
    ray-plane intersection, face normals are the plane's. Reference: the closed-form ray-plane
    intersection; 1e-5 relative is test_gbuffer.py's closed-form tolerance."""
    view = open_plane(size, 45.0)
    g, mask, rel, up = _gbuffer_against_closed_form(ctx, view)
    np.testing.assert_array_equal(g.mask, mask)
    assert rel[mask].max() < 1e-5
    np.testing.assert_allclose(g.view_normal[mask], np.broadcast_to(up, (mask.sum(), 3)), atol=1e-6)


def test_sliver_triangles_keep_exact_depth(ctx):
    """Found by stress case triangles / slivers (4096 x 1 cells): strips 1e-3 wide and 4 long had view
    depth 1.3e-4 off, interpolated across their long side. Fixed by the ray-plane depth. Reference: the
    closed form, tolerance as above."""
    view = open_plane(4.0, cells=(4096, 1))
    g, mask, rel, _ = _gbuffer_against_closed_form(ctx, view)
    np.testing.assert_array_equal(g.mask, mask)
    assert rel[mask].max() < 1e-5


@pytest.mark.parametrize("ratio", [1e8, 1e16])
def test_extreme_near_far_ratios_keep_the_nearest_surface(ctx, ratio):
    """Found by stress case near_far / far/near = 1e8 and 1e16, G-buffer row: with OpenGL's projective
    depth in the 24-bit buffer, the floor behind the sphere won the depth test on 120 of 2752 pixels at
    1e8 and every pixel was lost at 1e16. Fixed by a logarithmic gl_FragDepth. Reference: the same view
    at far/near = 1e3 (whose G-buffer matches Mitsuba's primary hits, tests/test_gbuffer.py): the near
    plane changes which depths are representable, not which surface is visible."""
    base = sphere_on_plane()
    r = GBufferRenderer(ctx)
    a = r.render(base.scene, base.camera)
    b = r.render(base.scene, dataclasses.replace(base.camera, near=base.camera.far / ratio))
    np.testing.assert_array_equal(a.mask, b.mask)
    np.testing.assert_array_equal(a.view_normal[a.mask], b.view_normal[b.mask])
    assert np.max(np.abs(b.view_depth[a.mask] / a.view_depth[a.mask] - 1.0)) < 1e-6


def test_the_huge_triangle_clip_keeps_the_visible_part_and_drops_the_rest():
    """clip_huge_triangles: a triangle inside the trigger region is passed through untouched, one wholly
    behind the camera is dropped, a huge one is cut to the guard band, and the pieces lie in the
    original's plane. Reference: the construction (half-spaces of the widened frustum)."""
    cam = sphere_on_plane().camera
    small = np.array([[[-0.1, -0.1, -5.0], [0.1, -0.1, -5.0], [0.0, 0.1, -5.0]]])
    behind = small * np.array([1.0, 1.0, -1.0])
    huge = np.array([[[-1e7, -1.0, -1e7], [1e7, -1.0, -1e7], [0.0, -1.0, 1e7]]])
    normals = np.zeros((3, 3, 3))
    corners, _, origin = clip_huge_triangles(np.concatenate([small, behind, huge]), normals, cam)
    np.testing.assert_array_equal(corners[origin == 0], small)
    assert not np.any(origin == 1)
    pieces = corners[origin == 2]
    assert len(pieces) >= 1
    np.testing.assert_allclose(pieces[..., 1], -1.0)  # still in the plane y = -1
    depth = -pieces[..., 2]
    assert depth.min() >= 0.5 * cam.near * (1 - 1e-12) and depth.max() <= 2.0 * cam.far * (1 + 1e-12)
    assert np.all(np.abs(pieces[..., 0]) <= CLIP_GUARD_BAND * cam.tan_half_fov_y * cam.aspect * depth * (1 + 1e-9))


@pytest.mark.parametrize("factor", [1e-3, 1e3])
def test_ssao_is_scale_invariant_with_its_bias_scaled(ctx, factor):
    """Found by stress case scale / x 1e-3 and x 1e3, ssao: the depth bias is in scene units but was not
    declared as such, so it stayed 0.025 while the scene shrank (MAE 0.023 against the unscaled image)
    or grew; and its range stopped at 10, so 25 for x 1e3 was refused. Fixed in methods/ssao: bias is
    a uniform with no upper bound, declared scales_with_scene (its default now a fraction of the
    definition's radius). Reference: the unscaled
    image (scale invariance); INVARIANCE_TOLERANCE as the suite's."""
    doc = run_stress(["ssao"], quick=True, stressors=["scale"], ctx=ctx)
    (row,) = _rows(doc, "scale", f"x {factor:g}", "ssao")
    assert row["status"] == "ok", row["message"]
    assert row["error"] <= INVARIANCE_TOLERANCE


def test_ssao_accepts_an_infinite_bias(ctx):
    """The limit of the bias: no occluder can be deeper than z - inf, so every hit pixel reads exactly 1.
    Before the fix the range refused it (and a #define of inf would not compile)."""
    view = sphere_on_plane()
    cls = BUILTINS.get("ssao")
    frame = Frame(view.scene, view.camera, GBufferRenderer(ctx).render(view.scene, view.camera), AODefinition(1.0), ctx)
    a = render(cls(), frame, {"bias": math.inf})
    frame.release()
    assert np.all(a[frame.gbuffer.mask] == 1.0)


def test_pathtraced_is_finite_where_its_primary_ray_runs_along_an_edge(ctx):
    """Regression test, found by the property test below (a camera inside the sphere): from the centre
    of a closed sphere every pixel hits (the G-buffer agrees), but Mitsuba's ray-triangle test is not
    watertight and 2 of the 9 rays around an icosahedron vertex passed between the triangles, so
    pathtraced wrote NaN there. Fixed in aobench.reference.integrator.trace_primary: a miss is tried
    again with the pixel position moved by 1e-3 px. Reference: the plugin contract (finite in [0, 1]
    on every hit pixel). The full stress run has the same case (triangles / rays along shared edges)."""
    view = inside_sphere()
    g = GBufferRenderer(ctx).render(view.scene, view.camera)
    assert g.mask.all()
    frame = Frame(view.scene, view.camera, g, AODefinition(0.5), ctx)
    a = render(BUILTINS.get("pathtraced")(), frame, {})
    frame.release()
    assert np.all(np.isfinite(a[g.mask]))


# ---------------------------------------------------------------- the stressed inputs


def test_depth_storage_round_trips_within_the_formats_precision():
    """Closed forms: binary16 rounds to 11 significant bits (relative error at most 2^-11) and overflows
    to inf above 65504; a 24-bit unorm window depth is within half a level, 0.5 / (2^24 - 1), so the view
    depth is within dz/dw * 0.5 / (2^24 - 1) with dz/dw = z^2 (f - n) / (f n), plus float32 rounding."""
    cam = dataclasses.replace(sphere_on_plane().camera, near=0.01, far=1000.0)
    z = np.geomspace(cam.near, cam.far, 2001).astype(np.float32)
    half = inputs.stored_depth(z, "r16f", cam)
    assert np.all(np.abs(half / z - 1) <= 2.0**-11)
    assert np.isinf(inputs.stored_depth(np.float32([70000.0]), "r16f", cam)).all()
    d24 = inputs.stored_depth(z, "depth24", cam).astype(np.float64)
    zz = z.astype(np.float64)
    bound = zz**2 * (cam.far - cam.near) / (cam.far * cam.near) * 0.5 / inputs.DEPTH24_LEVELS + zz * 2.0**-23
    assert np.all(np.abs(d24 - zz) <= bound)
    assert np.array_equal(inputs.stored_depth(z, "r32f", cam), z)
    with_nan = np.float32([np.nan, 1.0])
    assert np.isnan(inputs.stored_depth(with_nan, "depth24", cam)[0])
    np.testing.assert_allclose(
        inputs.view_depth_from_window(inputs.window_depth(zz, 0.01, 1000.0), 0.01, 1000.0), zz, rtol=1e-9
    )


def test_corruptions_change_only_the_chosen_pixels(ctx):
    """Reference: the construction (aobench/stress/inputs.py): 2% of the hit pixels, each changed."""
    view = sphere_on_plane()
    g = GBufferRenderer(ctx).render(view.scene, view.camera)
    depth_before, normal_before = g.view_depth.copy(), g.view_normal.copy()
    expected = round(inputs.CORRUPT_FRACTION * g.mask.sum())
    for kind in inputs.DEPTH_CORRUPTIONS:
        bad, where = inputs.corrupt_depth(g, kind)
        assert where.sum() == (g.mask.sum() if kind == "all_nan" else expected)
        assert not np.any(where & ~g.mask)
        np.testing.assert_array_equal(bad.view_depth[~where], g.view_depth[~where])
        assert not np.any(np.equal(bad.view_depth[where], g.view_depth[where])), kind
    for kind in inputs.NORMAL_CORRUPTIONS:
        bad, where = inputs.corrupt_normals(g, kind)
        assert where.sum() == expected
        np.testing.assert_array_equal(bad.view_normal[~where], g.view_normal[~where])
        assert not np.any(np.all(bad.view_normal[where] == g.view_normal[where], axis=1)), kind
    bad, where = inputs.corrupt_normals(g, "tangent")
    rays = view.camera.pixel_rays()[where]
    cos = np.sum(bad.view_normal[where] * rays, axis=1) / np.linalg.norm(rays, axis=1)
    assert np.abs(cos).max() < 1e-6  # perpendicular to the view ray
    # the input G-buffer is never modified
    assert np.array_equal(g.view_depth, depth_before, equal_nan=True)
    assert np.array_equal(g.view_normal, normal_before, equal_nan=True)


def test_the_closed_form_plane_agrees_with_mitsuba():
    """The suite's closed-form G-buffer truth against an independent renderer: Mitsuba's primary hits of
    a plane whose far edge is in view (80 degrees). Same hit mask; view depth to 1e-5 relative, the
    closed-form tolerance of tests/test_gbuffer.py (measured: 2.3e-6, Mitsuba's float32 intersection)."""
    from aobench.mitsuba import primary_hits

    view = open_plane(40.0, 80.0)
    mask, depth = plane_gbuffer_truth(view)
    hits = primary_hits(view.scene, view.camera)
    assert 0 < mask.sum() < mask.size  # the edge is in view
    np.testing.assert_array_equal(mask, hits["mask"])
    assert np.max(np.abs(hits["view_depth"][mask] / depth[mask] - 1)) < 1e-5


# ---------------------------------------------------------------- outputs, summary and CLI


def _doc(rows):
    return {"schema_version": 1, "kind": "aobench.stress", "stressors": [{"name": "a"}, {"name": "b"}], "rows": rows}


def _r(stressor, method, passed, error=None, threshold=None, setting="s"):
    return {
        "stressor": stressor,
        "setting": setting,
        "method": method,
        "passed": passed,
        "sane": True,
        "error": error,
        "threshold": threshold,
        "message": "",
    }


def test_stability_summary_survives_fails_and_not_applicable():
    doc = _doc(
        [
            _r("a", "m", True, 0.001, 0.005),
            _r("a", "m", False, 0.02, 0.005, setting="bad"),
            _r("a", "m", False, 0.007, 0.005, setting="less bad"),
            _r("b", "m", True),
            _r("a", "gl_only", True),
        ]
    )
    s = stability_summary(doc)
    assert s["stressors"] == ["a", "b"]
    assert s["methods"]["m"]["survives"] == ["b"] and s["methods"]["m"]["fails"] == ["a"]
    assert s["methods"]["m"]["stressors"]["a"]["worst"]["setting"] == "bad"
    assert s["methods"]["m"]["stressors"]["a"]["failed"] == 2
    assert s["methods"]["gl_only"]["not_applicable"] == ["b"]


@pytest.mark.parametrize(
    ("doc", "needle"),
    [
        ({"kind": "aobench.run", "schema_version": 1, "rows": []}, "not an aobench stress document"),
        ({"kind": "aobench.stress", "schema_version": 0, "rows": []}, "stress schema version 0"),
        ([], "not an aobench stress document"),
    ],
)
def test_other_documents_are_refused_with_a_message(doc, needle):
    with pytest.raises(UserError, match=needle):
        stability_summary(doc)


def test_outputs_are_written_and_read_back(quick_run, tmp_path):
    written = write_outputs(quick_run, tmp_path / "stress")
    assert set(written) == {JSON_NAME, CSV_NAME, MARKDOWN_NAME}
    assert load_stress(tmp_path / "stress") == json.loads(json.dumps(quick_run))
    header = (tmp_path / "stress" / CSV_NAME).read_text().splitlines()[0]
    assert header.split(",") == list(ROW_COLUMNS)
    assert len((tmp_path / "stress" / CSV_NAME).read_text().splitlines()) == len(quick_run["rows"]) + 1
    md = (tmp_path / "stress" / MARKDOWN_NAME).read_text()
    assert "| hbao |" in md and "## Which stressors each method survives" in md
    (tmp_path / "bad.json").write_text("{")
    with pytest.raises(UserError, match="not valid JSON"):
        load_stress(tmp_path / "bad.json")


def _cli(argv):
    parser = argparse.ArgumentParser(prog="aobench")
    add_parser(parser.add_subparsers(dest="verb", required=True))
    args = parser.parse_args(argv)
    return args.func(args)


@pytest.mark.parametrize(
    ("argv", "needle"),
    [
        (["--methods", "no_such_method"], "unknown method 'no_such_method'"),
        (["--methods", ","], "--methods names no method"),
        (["--stressors", "no_such"], "unknown stressor 'no_such'; the stressors are: near_far, "),
    ],
)
def test_bad_cli_input_is_one_user_error(tmp_path, argv, needle):
    with pytest.raises(UserError, match=needle):
        _cli(["stress", "--quick", "--out", str(tmp_path), *argv])


def test_out_must_be_a_folder(tmp_path):
    (tmp_path / "file").write_text("")
    with pytest.raises(UserError, match="is not a folder"):
        _cli(["stress", "--out", str(tmp_path / "file")])


NAN_PLUGIN = textwrap.dedent(
    """
    import numpy as np
    from aobench.methods import Method, Pass, register_method

    class _Broken(Pass):
        def __init__(self, frame):
            self.frame = frame

        def execute(self):
            pass

        def read(self):
            mask = self.frame.gbuffer.mask
            a = np.full(mask.shape, np.nan, np.float32)
            a[mask] = 0.5
            hits = np.flatnonzero(mask)
            a.flat[hits[:1]] = np.nan
            a.flat[hits[1:2]] = np.inf
            a.flat[hits[2:3]] = 1.5
            return a

    class NanMethod(Method):
        name = "nan_ao"
        description = "returns one NaN, one inf and one 1.5 on hit pixels"
        backend = "gl"

        def prepare(self, frame, params):
            return _Broken(frame)

    register_method(NanMethod)
    """
)


def test_a_plugin_that_outputs_nan_fails_the_run(tmp_path, capsys):
    """Plugins are stressed like the built-ins, and a row that is not sane makes the exit code 1."""
    folder = tmp_path / "plugins" / "nan_ao"
    folder.mkdir(parents=True)
    (folder / "__init__.py").write_text(NAN_PLUGIN)
    out = tmp_path / "out"
    argv = ["stress", "--quick", "--methods", "nan_ao", "--stressors", "normals,resolution"]
    rc = _cli([*argv, "--plugin-path", str(tmp_path / "plugins"), "--out", str(out), "--json"])
    assert rc == 1
    doc = json.loads(capsys.readouterr().out)
    rows = [r for r in doc["rows"] if r["method"] == "nan_ao"]
    assert {r["stressor"] for r in rows} == {"normals", "resolution"}
    big = [r for r in rows if r["hit_pixels"] >= 3]
    assert big and all((r["nan_count"], r["inf_count"], r["out_of_range_count"]) == (1, 1, 1) for r in big)
    assert not any(r["sane"] or r["passed"] for r in big)
    assert load_stress(out)["rows"] == doc["rows"]


# ---------------------------------------------------------------- property-based checks

METHODS = [BUILTINS.get(n) for n in sorted(BUILTINS.of_kind("method"))]
INSTANCES = {cls.name: cls() for cls in METHODS}


def _log(lo, hi):
    return st.floats(min_value=math.log10(lo), max_value=math.log10(hi)).map(lambda e: 10.0**e)


@st.composite
def views(draw):
    """A sphere and a box on a floor, of random size, seen by a random camera: eye at a random distance,
    elevation and azimuth from a random target, random field of view, near/far and a small resolution."""
    r = draw(_log(0.05, 5.0))
    distance = draw(_log(0.5, 50.0)) * r
    elevation, azimuth = math.radians(draw(st.floats(-80.0, 89.0))), math.radians(draw(st.floats(0.0, 360.0)))
    target = [draw(st.floats(-r, r)), draw(st.floats(0.0, 2 * r)), draw(st.floats(-r, r))]
    eye = [
        target[0] + distance * math.cos(elevation) * math.cos(azimuth),
        target[1] + distance * math.sin(elevation),
        target[2] + distance * math.cos(elevation) * math.sin(azimuth),
    ]
    scene = scene_from_dict(
        {
            "objects": [
                {"shape": "plane", "size": [40 * r, 40 * r]},
                {"shape": "sphere", "radius": r, "subdivisions": 2, "normals": "vertex",
                 "transform": {"translate": [0, r, 0]}},
                {"shape": "box", "size": [r, 2 * r, r],
                 "transform": {"translate": [2 * r, r, 0], "rotate": [0, draw(st.floats(0.0, 90.0)), 0]}},
            ],
            "cameras": [
                {
                    "name": "c",
                    "eye": eye,
                    "target": target,
                    "fov_y": draw(st.floats(5.0, 120.0)),
                    "resolution": [draw(st.integers(1, 24)), draw(st.integers(1, 24))],
                    "near": distance * draw(_log(1e-4, 0.5)),
                    "far": distance * draw(_log(2.0, 1e4)),
                }
            ],
        }
    )  # fmt: skip
    definition = AODefinition(
        draw(_log(0.01, 100.0)) * r,
        draw(st.sampled_from(["none", "linear", "quadratic"])),
        draw(st.sampled_from(["uniform", "cosine"])),
    )
    return scene, definition


def _render_all(ctx, scene, camera, definition):
    g = GBufferRenderer(ctx).render(scene, camera)
    out = {}
    for cls in METHODS:
        frame = Frame(scene, camera, g, definition, ctx)
        out[cls.name] = render(INSTANCES[cls.name], frame, {})
        frame.release()
    return g, out


@settings(max_examples=25, deadline=None, derandomize=True, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(views())
def test_every_method_is_finite_and_in_range_on_random_views(ctx, view):
    """Over random cameras and scene parameters, every method's output is finite and
    within [0, 1] on hit pixels (and NaN on background, the method API's convention)."""
    scene, definition = view
    g, out = _render_all(ctx, scene, scene.cameras[0], definition)
    for name, a in out.items():
        hit = a[g.mask]
        assert np.all(np.isfinite(hit)) and hit.min(initial=0.0) >= 0.0 and hit.max(initial=1.0) <= 1.0, name
        assert np.all(np.isnan(a[~g.mask])), name


def _invariance_error(a, mask_a, b, mask_b):
    both = mask_a & mask_b
    union = mask_a | mask_b
    diff = np.where(both, np.abs(a - b), 1.0)
    return float(diff[union].mean()) if union.any() else 0.0


@settings(max_examples=15, deadline=None, derandomize=True, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(_log(1e-3, 1e3), st.tuples(*(st.floats(-1e5, 1e5),) * 3))
def test_scaling_and_moving_scene_and_camera_together_keeps_the_accessibility(ctx, factor, offset):
    """Scene, camera, radius and scene-unit parameters scaled by a random factor in
    [1e-3, 1e3] give the same accessibility within the suite's INVARIANCE_TOLERANCE (see
    aobench/stress/stressors.py for why 1e-4); moved by a random offset up to 1e5, too. pathtraced
    included: its AO ray offset is relative to the scene's size (aobench.reference.estimator.ray_offset)."""
    base = sphere_on_plane(resolution=(32, 24))
    definition = AODefinition(1.0)
    g0, out0 = _render_all(ctx, base.scene, base.camera, definition)
    for view, d, scale in (
        (transformed(base, scale=factor), AODefinition(factor), factor),
        (transformed(base, offset=offset), definition, 1.0),
    ):
        g = GBufferRenderer(ctx).render(view.scene, view.camera)
        for cls in METHODS:
            params = scaled_params(cls, d, scale)
            frame = Frame(view.scene, view.camera, g, d, ctx)
            a = render(INSTANCES[cls.name], frame, params)
            frame.release()
            error = _invariance_error(a, g.mask, out0[cls.name], g0.mask)
            assert error <= INVARIANCE_TOLERANCE, (cls.name, factor if scale != 1.0 else offset, error)


def test_every_case_of_the_full_suite_builds():
    """The full suite's cases (not run here: 4096 x 4096 takes 25 s) are well formed: each unstressed and
    baseline setting they name exists in their stressor, before them."""
    cases = build_cases(quick=False)
    seen: dict[str, list[str]] = {}
    for c in cases:
        earlier = seen.setdefault(c.stressor, [])
        for named in (c.unstressed, c.baseline):
            assert named is None or named in earlier, (c.stressor, c.setting, named)
        earlier.append(c.setting)
    assert set(seen) == set(STRESSOR_NAMES)
    assert max(c.view.camera.width * c.view.camera.height for c in cases) == 4096 * 4096
