"""Counted cost (docs/timing.md, "Counted cost"): the fetch-counting build of a method's shader counts
the texture reads each pixel really makes, leaves the method's output as it is, and the SPIR-V
instruction count is the code's, or NaN with a reason.

The fixed fetches come from the shader sources: aobench/glsl/prologue.glsl ``aob_pixel`` reads the
pixel's own depth texel once and, with the view_normal channel, its normal once; SSAO
(methods/ssao/ssao.frag.glsl ``main``) reads the normal a second time for its own normal rule."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from aobench import cost
from aobench.cost import CostUnavailable, cost_columns, count_fetches, shader_instructions, spirv_function_instructions
from aobench.definition import AODefinition
from aobench.glsl import load_shader
from aobench.glsl.fetch_count import COUNT_DEFINE, instrument, samplers
from aobench.methods import discover, render
from aobench.methods.api import make_frame
from aobench.scene import scene_from_dict

REGISTRY = discover(entry_points=False)
DEFINITION = AODefinition(1.0, "linear", "uniform")


def _plane(resolution=(48, 36)):
    """An open plane seen head-on: every pixel a hit, every texel a surface at view depth 4."""
    scene = scene_from_dict(
        {
            "objects": [{"shape": "plane", "size": [200, 200]}],
            "cameras": [
                {
                    "name": "head_on",
                    "eye": [0, 4, 0],
                    "target": [0, 0, 0],
                    "up": [0, 0, -1],
                    "resolution": list(resolution),
                }
            ],
        }
    )
    return scene, scene.cameras[0]


def _counts(ctx, name, params, resolution=(48, 36)):
    cls = REGISTRY.get(name)
    scene, cam = _plane(resolution)
    frame = make_frame(scene, cam, DEFINITION, cls.channels, ctx)
    try:
        resolved = cls.resolve(params, DEFINITION)
        return count_fetches(cls(), frame, resolved), frame.gbuffer, cam, resolved
    finally:
        frame.release()


@pytest.mark.parametrize("jitter", ["none", "hash"])
@pytest.mark.parametrize(("directions", "steps"), [(4, 3), (8, 8), (3, 32)])
def test_hbao_reads_d_times_s_depth_texels_and_its_fixed_ones(ctx, jitter, directions, steps):
    """Closed form: HBAO with snapped steps fetches every step of every direction (clamped to the
    screen, hbao.frag.glsl), so each pixel reads 1 + D x S depth texels and 1 normal."""
    counts, g, _, _ = _counts(ctx, "hbao", {"directions": directions, "steps": steps, "jitter": jitter, "seed": 5})
    assert g.mask.all()
    depth = counts.per_sampler["u_view_depth"][g.mask]
    normal = counts.per_sampler["u_view_normal"][g.mask]
    assert np.all(depth == 1 + directions * steps)
    assert np.all(normal == 1)
    assert counts.mean() == counts.max() == 2 + directions * steps


def test_hbao_fetches_whole_batches(ctx):
    """From hbao.frag.glsl: its fetch loop reads HBAO_BATCH = 32 texels per batch even where fewer
    steps remain, so 40 steps read 2 x 32 per direction: the count is what the shader does."""
    counts, g, _, _ = _counts(ctx, "hbao", {"directions": 3, "steps": 40, "jitter": "none"})
    assert np.all(counts.per_sampler["u_view_depth"][g.mask] == 1 + 3 * 64)


@pytest.mark.parametrize("samples", [8, 16])
def test_ssao_reads_n_and_fewer_where_samples_leave_the_screen(ctx, samples):
    """SSAO fetches a sample's texel only when the sample is in front of the camera and on screen
    (ssao.frag.glsl); its NumPy oracle (methods/ssao/oracle.py) decides the same independently, and
    on this plane every on-screen texel is a valid depth, so the oracle's tested samples are exactly
    the fetched ones. Where every sample lands on screen, 1 + N."""
    from aobench_methods.ssao.oracle import ssao_oracle_detail

    counts, g, cam, resolved = _counts(ctx, "ssao", {"samples": samples}, resolution=(64, 48))
    detail = ssao_oracle_detail(g, cam, resolved)
    expected = np.zeros(g.mask.shape)
    expected[detail.pixels] = 1 + np.isfinite(detail.depth_margin).sum(axis=1)
    # a projected sample within 1e-3 px of a texel edge may round to either side in float32
    ties = detail.near_ties(1e-3, 0.0) > 0
    depth = counts.per_sampler["u_view_depth"]
    assert np.array_equal(depth[g.mask & ~ties], expected[g.mask & ~ties])
    assert np.all(counts.per_sampler["u_view_normal"][g.mask] == 2)
    assert depth.max() == 1 + samples  # interior pixels read every sample
    assert counts.mean("u_view_depth") < 1 + samples  # border pixels, really fewer


def test_vbao_stops_its_march_at_the_border(ctx):
    """The visibility bitmask breaks a march at the first off-screen texel (vbao.frag.glsl
    ``vbao_side``). With the radius clamped to 8 px, 4 steps and no jitter, step j of side s lands on
    floor(frag + s j step_vec), step_vec = floor(2 (cos, sin)(pi k / 4) + 0.5) (aobench/glsl/march.glsl
    ``aob_slice_step``): (2, 0), (1, 1), (0, 2), (-1, 1), no rounding tie. Counted here in NumPy."""
    counts, _, cam, _ = _counts(
        ctx, "vbao", {"slices": 4, "steps": 4, "jitter": "none", "max_radius_px": 8.0}, resolution=(40, 30)
    )
    assert DEFINITION.radius * cam.focal_px / 4.0 > 8.0  # the clamp is what sets the radius
    w, h = cam.resolution
    x, y = np.meshgrid(np.arange(w), np.arange(h))  # bottom-first texels, as gl_FragCoord
    expected = np.ones((h, w))
    for step in ((2, 0), (1, 1), (0, 2), (-1, 1)):
        for side in (1, -1):
            inside = np.ones((h, w), bool)
            for j in range(1, 5):
                tx, ty = x + side * j * step[0], y + side * j * step[1]
                inside &= (tx >= 0) & (ty >= 0) & (tx < w) & (ty < h)
                expected += inside
    depth = counts.per_sampler["u_view_depth"][::-1]  # back to bottom-first
    assert np.array_equal(depth, expected)
    assert counts.max() == 2 + 2 * 4 * 4
    assert counts.mean() < counts.max()


def test_the_counting_build_keeps_the_output_and_the_timed_source(ctx):
    """The output of the counting build is the method's, bit for bit, and without the define the
    source has no trace of the instrumentation (the timed shader is unchanged)."""
    cls = REGISTRY.get("gtao")
    scene, cam = _plane()
    frame = make_frame(scene, cam, DEFINITION, cls.channels, ctx)
    method = cls()
    params = cls.resolve({}, DEFINITION)
    try:
        plain = render(method, frame, params)
        vars(method)["_compiled"] = lambda f, p, extra=None, c=method._compiled: c(f, p, {COUNT_DEFINE: None})
        counted = render(method, frame, params)
    finally:
        frame.release()
    np.testing.assert_array_equal(plain, counted)
    path = cls.source_dir() / cls.shader
    assert "aob_counted" not in load_shader(path, {"STEPS": 4})
    assert "aob_counted" in instrument(load_shader(path, {"STEPS": 4}))


def test_samplers_found_in_order_and_more_than_four_outputs():
    source = "#version 430\nuniform sampler2D a;\n// uniform sampler2D commented;\n" + "".join(
        f"uniform sampler2D s{i};\n" for i in range(5)
    )
    assert samplers(source) == ["a", "s0", "s1", "s2", "s3", "s4"]
    out = instrument(source + "void main() {}\n")
    assert "aob_fetch_counts_1 = vec4(aob_fetch_count[4], aob_fetch_count[5], 0.0, 0.0)" in out


def test_spirv_instruction_count_of_a_handmade_module():
    """Closed form: a header (5 words), one declaration outside any function (OpCapability, 2 words),
    then OpFunction (5 words), OpLabel (2), OpReturn (1), OpFunctionEnd (1): four instructions."""
    words = [0x07230203, 0x00010000, 0, 10, 0, (2 << 16) | 17, 1]
    words += [(5 << 16) | 54, 1, 2, 0, 3, (2 << 16) | 248, 4, (1 << 16) | 253, (1 << 16) | 56]
    assert spirv_function_instructions(np.array(words, dtype=np.uint32)) == 4
    with pytest.raises(CostUnavailable):
        spirv_function_instructions(np.array([1, 2, 3, 4, 5], dtype=np.uint32))


def test_instruction_count_needs_glslang_and_says_so(ctx, monkeypatch):
    cls = REGISTRY.get("hbao")
    scene, cam = _plane((8, 6))
    frame = make_frame(scene, cam, DEFINITION, cls.channels, ctx)
    try:
        method = cls()
        params = cls.resolve({"directions": 4, "steps": 4}, DEFINITION)
        source = method.shader_source(cls.source_dir() / cls.shader, method.defines(frame, params))
        monkeypatch.setattr(cost, "GLSLANG", "no-such-glslangValidator")
        shader_instructions.cache_clear()  # counts are kept per source
        with pytest.raises(CostUnavailable, match="glslang-tools"):
            shader_instructions(source)
        row = cost_columns(method, frame, params)
    finally:
        frame.release()
    shader_instructions.cache_clear()
    assert math.isnan(row["shader_instructions"]) and "glslang-tools" in row["cost_note"]
    assert row["fetches_px_depth"] == 17 and json.loads(row["fetches_px_textures"])["u_view_normal"] == 1


def test_instruction_count_with_glslang(ctx):
    # the set-up installs glslang-tools (tools/install-system-packages.sh): missing, the count is a failure here
    assert cost.shutil.which(cost.GLSLANG) is not None, "glslangValidator is missing: run make setup"
    cls = REGISTRY.get("hbao")
    method = cls()
    scene, cam = _plane((8, 6))
    frame = make_frame(scene, cam, DEFINITION, cls.channels, ctx)
    try:
        n = {}
        for d in (2, 16):
            params = cls.resolve({"directions": d, "steps": 4}, DEFINITION)
            n[d] = shader_instructions(
                method.shader_source(cls.source_dir() / cls.shader, method.defines(frame, params))
            )
    finally:
        frame.release()
    assert n[2][0] > 50 and n[2][1] in ("spirv-opt -O", "glslang")
    # the direction loop is a do-while over DIRECTIONS: its size does not grow with the count
    assert n[16][0] < 2 * n[2][0]


def test_a_mitsuba_method_has_no_counted_cost(ctx):
    cls = REGISTRY.get("pathtraced")
    scene, cam = _plane((8, 6))
    frame = make_frame(scene, cam, DEFINITION, cls.channels, ctx)
    try:
        row = cost_columns(cls(), frame, cls.resolve({}, DEFINITION))
    finally:
        frame.release()
    assert math.isnan(row["fetches_px_mean"]) and "not a GLSL screen pass" in row["cost_note"]


def test_run_rows_carry_the_counted_cost(tmp_path):
    """End to end: a GL row has the counted columns (HBAO 4 x 4 with snapped steps: 1 + 16 depth
    texels, 1 normal, on every hit pixel), a Mitsuba row NaN and the reason."""
    from pathlib import Path

    from aobench.experiment import run

    root = Path(__file__).resolve().parent.parent
    spec = {
        "name": "cost",
        "scenes": [
            {"path": str(root / "scenes" / "sphere_on_plane.yaml"), "cameras": ["main"], "resolution": [24, 18]}
        ],
        "ao": {"radius": 1.0, "falloff": "linear", "weighting": "uniform"},
        "reference": {"target_stderr": 0.05, "max_spp": 16},
        "methods": [
            {"name": "hbao", "params": {"directions": 4, "steps": 4, "jitter": "none"}},
            {"name": "pathtraced", "params": {"spp": 1}},
        ],
        "timing": {"warmup": 1, "repeats": 2, "time_limit_s": 120},
        "output": str(tmp_path / "out"),
    }
    table, _ = run(spec, progress=False)
    hbao = table[table["method"] == "hbao"].iloc[0]
    assert hbao["fetches_px_depth"] == 17 and hbao["fetches_px_normal"] == 1
    assert hbao["fetches_px_mean"] == hbao["fetches_px_max"] == 18
    traced = table[table["method"] == "pathtraced"].iloc[0]
    assert math.isnan(traced["fetches_px_mean"]) and "Mitsuba" in traced["cost_note"]


# ---------------------------------------------------------------- pipelines: post passes and extra passes


def _on_screen_taps(n: int, radius: int) -> np.ndarray:
    """Per coordinate 0..n-1: how many of the offsets -radius..radius (0 included) stay inside 0..n-1."""
    x = np.arange(n)
    return np.minimum(x + radius, n - 1) - np.maximum(x - radius, 0) + 1


def _pipeline_counts(ctx, method, params, post, resolution=(40, 30)):
    cls = REGISTRY.get(method)
    scene, cam = _plane(resolution)
    channels = tuple(dict.fromkeys([*cls.channels, *(c for name, _ in post for c in REGISTRY.get(name).channels)]))
    frame = make_frame(scene, cam, DEFINITION, channels, ctx)
    try:
        resolved = cls.resolve(params, DEFINITION)
        stages = [(REGISTRY.get(n)(), REGISTRY.get(n).resolve(p, DEFINITION)) for n, p in post]
        instance = cls()
        counts = count_fetches(instance, frame, resolved, post=stages)
        pipeline, own = cost.pipeline_cost_columns(instance, frame, resolved, stages)
        return counts, pipeline, own, frame.gbuffer
    finally:
        frame.release()


@pytest.mark.parametrize("radius", [1, 3])
def test_a_bilateral_post_pass_adds_its_taps(ctx, radius):
    """From methods/bilateral/bilateral.frag.glsl: each of its two draws (x, then y) reads the pixel's
    depth (aob_pixel) and source texel once, then per on-screen tap i = 1..RADIUS each side one depth
    texel and, the tap being a surface (every texel of this plane is), one source texel. So at a
    pixel with t on-screen taps along the draw's axis: 1 + t of each; 2 + 4 RADIUS inside the border."""
    w, h = 40, 30
    counts, pipeline, own, g = _pipeline_counts(
        ctx, "hbao", {"directions": 4, "steps": 3, "jitter": "none"}, [("bilateral", {"radius": radius})], (w, h)
    )
    assert g.mask.all()
    tx = _on_screen_taps(w, radius) - 1  # taps besides the pixel itself, along x (columns)
    ty = _on_screen_taps(h, radius) - 1  # along y (rows; symmetric, so top-first and bottom-first agree)
    per_pixel = 1 + tx[None, :] + 1 + ty[:, None]  # draw x plus draw y, of one sampler
    for sampler in ("u_source", "u_view_depth"):
        np.testing.assert_array_equal(counts.per_sampler[f"bilateral: {sampler}"], per_pixel)
    interior = per_pixel[radius:-radius, radius:-radius]
    assert np.all(interior == 2 + 4 * radius)
    # the method's own counts are untouched: HBAO 4 x 3 reads 1 + 12 depth texels and 1 normal
    assert own["fetches_px_mean"] == 14 and own["fetches_px_depth"] == 13
    added = 2 * per_pixel.mean()
    assert pipeline["fetches_px_mean"] == pytest.approx(14 + added, rel=1e-12)
    assert pipeline["fetches_px_depth"] == pytest.approx(13 + per_pixel.mean(), rel=1e-12)
    assert pipeline["fetches_px_max"] == 14 + 2 * (2 + 4 * radius)
    assert json.loads(pipeline["fetches_px_textures"])["bilateral: u_source"] == pytest.approx(per_pixel.mean())
    assert pipeline["cost_note"] is None and own["cost_note"] is None
    # two draws of the bilateral shader on top of HBAO's
    assert pipeline["shader_instructions"] > own["shader_instructions"]


@pytest.mark.parametrize(("kernel", "radius"), [("3x3", 1), ("5x5", 2)])
def test_an_edge_aware_post_pass_reads_its_square_kernel_each_iteration(ctx, kernel, radius):
    """From methods/edge_aware/edge_aware.frag.glsl: per iteration the pixel's depth (aob_pixel), then
    per on-screen tap of the (2 r + 1)^2 square (the centre included) one depth and one source texel:
    (2 r + 1)^2 + 1 depth and (2 r + 1)^2 source texels inside the border, twice for 2 iterations."""
    w, h = 24, 18
    counts, pipeline, own, _ = _pipeline_counts(
        ctx, "hbao", {"directions": 2, "steps": 2, "jitter": "none"},
        [("edge_aware", {"kernel": kernel, "iterations": 2})], (w, h),
    )  # fmt: skip
    taps = _on_screen_taps(h, radius)[:, None] * _on_screen_taps(w, radius)[None, :]
    np.testing.assert_array_equal(counts.per_sampler["edge_aware: u_source"], 2 * taps)
    np.testing.assert_array_equal(counts.per_sampler["edge_aware: u_view_depth"], 2 * (1 + taps))
    assert counts.per_sampler["edge_aware: u_source"].max() == 2 * (2 * radius + 1) ** 2
    assert pipeline["fetches_px_mean"] == pytest.approx(own["fetches_px_mean"] + 2 * (1 + 2 * taps.mean()))


def test_two_post_passes_each_count_on_the_output_before_them(ctx):
    """A pipeline of two bilateral passes: the second is counted apart (``bilateral#2``), and adds what
    the first does (its reads do not depend on the values it reads)."""
    counts, pipeline, own, _ = _pipeline_counts(
        ctx, "hbao", {"directions": 2, "steps": 2, "jitter": "none"},
        [("bilateral", {"radius": 2}), ("bilateral", {"radius": 2})], (20, 16),
    )  # fmt: skip
    np.testing.assert_array_equal(
        counts.per_sampler["bilateral: u_source"], counts.per_sampler["bilateral#2: u_source"]
    )
    first = counts.mean("u_source") / 2  # both passes' u_source, the same per pass
    assert pipeline["fetches_px_mean"] == pytest.approx(own["fetches_px_mean"] + 4 * first)  # source and depth alike


def test_sao_counts_its_depth_mip_chain(ctx):
    """SAO's chain (methods/sao/__init__.py _LEVEL0, _DOWNSAMPLE: one read per texel of each level it
    writes, no loop) reads W x H view-depth texels and, for levels 1..5, level m - 1 once per texel of
    level m: spread over the hit pixels (all of them on this plane), (W H + sum of the levels' texels) / (W H)."""
    from aobench_methods.sao import MAX_MIP_LEVEL

    w, h = 40, 30
    counts, pipeline, _, g = _pipeline_counts(ctx, "sao", {"samples": 5}, [], (w, h))
    levels = sum(max(w >> m, 1) * max(h >> m, 1) for m in range(1, MAX_MIP_LEVEL + 1))
    chain = counts.per_sampler["depth mip chain: u_view_depth"][g.mask]
    np.testing.assert_allclose(chain, 1.0)
    np.testing.assert_allclose(counts.per_sampler["depth mip chain: levels"][g.mask], levels / (w * h))
    fragment = sum(a for k, a in counts.per_sampler.items() if not k.startswith("depth mip chain"))
    assert pipeline["fetches_px_mean"] == pytest.approx(fragment.mean() + 1 + levels / (w * h))
    assert "compute dispatches" in pipeline["cost_note"]  # its instruction count is the AO pass's alone


def test_a_post_pass_that_cannot_be_counted_leaves_the_pipeline_without_a_count(ctx, monkeypatch):
    """Not a part of the pipeline's count as if it were the whole: NaN and the reason; the method's own
    counts (its own row) stay, HBAO 2 x 2's 1 + 4 depth texels and 1 normal."""

    def fails(*args, **kwargs):
        raise RuntimeError("no counting build here")

    monkeypatch.setattr(cost, "_count_post", fails)
    _, pipeline, own, _ = _pipeline_counts(
        ctx, "hbao", {"directions": 2, "steps": 2, "jitter": "none"}, [("bilateral", {"radius": 2})], (16, 12)
    )
    assert math.isnan(pipeline["fetches_px_mean"]) and math.isnan(pipeline["fetches_px_depth"])
    assert "post pass 'bilateral'" in pipeline["cost_note"] and "no counting build here" in pipeline["cost_note"]
    assert own["fetches_px_mean"] == 6 and own["cost_note"] is None
    assert pipeline["shader_instructions"] > own["shader_instructions"]  # the static count does not need the run


def test_sao_then_a_blur_keeps_the_chain_in_the_method_s_own_counts(ctx):
    """The method's own row (the stage a pipeline stores apart) keeps SAO's chain; the pipeline adds the
    blur's reads to it."""
    counts, pipeline, own, _ = _pipeline_counts(ctx, "sao", {"samples": 5}, [("bilateral", {"radius": 1})], (24, 18))
    assert "depth mip chain: levels" in json.loads(own["fetches_px_textures"])
    blur = sum(np.mean(a) for k, a in counts.per_sampler.items() if k.startswith("bilateral: "))
    assert pipeline["fetches_px_mean"] == pytest.approx(own["fetches_px_mean"] + blur)
    assert "compute dispatches" in own["cost_note"] and "compute dispatches" in pipeline["cost_note"]
