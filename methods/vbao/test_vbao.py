"""The visibility bitmask (Therrien, Levesque and Gilet 2023): the shader against its NumPy oracle,
the plugin contract, open planes, the closed forms of the floor beside a sphere and of the dome,
the height-field limit against GTAO, and the error against the path-traced reference as the
samples grow."""

from __future__ import annotations

import dataclasses
import itertools
import math

import numpy as np
import pytest
from aobench_methods.vbao.oracle import vbao_oracle

from aobench.definition import AODefinition
from aobench.errors import ParamError
from aobench.methods import discover, render
from aobench.methods.api import make_frame
from aobench.scene import load_scene
from tests import slice_methods

REGISTRY = discover(entry_points=False)
VBAO = REGISTRY.get("vbao")
COSINE = AODefinition(1.0, "none", "cosine")

ORACLE_PARAMS = [
    {"jitter": "none", "weighting": "uniform"},
    {"jitter": "hash", "seed": 3},  # the definition's weighting: cosine
    {"jitter": "interleaved4x4", "seed": 11, "slices": 3, "steps": 5, "thickness": 0.1},
    {"jitter": "hash", "weighting": "uniform", "thickness": 100.0, "max_radius_px": 6.0},
    {"jitter": "interleaved4x4", "weighting": "cosine", "radius": 0.3, "slices": 1, "steps": 12, "thickness": 2.0},
    {"jitter": "hash", "weighting": "cosine", "slices": 2, "steps": 40},  # more than one batch of 32 fetches
]
# A sector is in or out by where its centre falls against an interval's end: a near tie (the end
# within 1e-3 sector of a centre; Mesa's atan is within 3.4e-6 rad of NumPy's, 3.5e-5 sector) may be
# decided either way and move one sector, at most pi / 32 of one slice's measure. Measured at
# 96 x 72: at most 2 such pixels per image, all on the groove's crease.
TIE_SECTORS = 1e-3
MAX_EXCUSED_FRACTION = 0.005


@pytest.mark.parametrize("name", ["sphere_on_plane", "groove", "bunny"])
def test_shader_matches_the_numpy_oracle(ctx, scene_dir, name):
    """Reference: methods/vbao/oracle.py, the shader's arithmetic in float32 NumPy: every hit pixel
    agrees to 1e-4 except rare near ties, which move one sector at most."""
    scene = load_scene(scene_dir / f"{name}.yaml")
    cam = dataclasses.replace(scene.camera(), resolution=(96, 72))
    frame = make_frame(scene, cam, COSINE, VBAO.channels, ctx)
    mask = frame.gbuffer.mask
    for params in ORACLE_PARAMS:
        glsl = render(VBAO(), frame, params)
        trace: dict = {}
        oracle = vbao_oracle(frame.gbuffer, cam, VBAO.resolve(params, frame.definition), trace)
        assert np.array_equal(np.isnan(glsl), np.isnan(oracle))
        diff = np.where(mask, np.abs(glsl - oracle), 0.0)
        differing = diff > 1e-4
        print(f"{name} {params}: max |glsl - oracle| {diff.max():.1e}, {differing.sum()} pixels above 1e-4")
        assert np.all(trace["tie"][differing] < TIE_SECTORS), params
        assert differing.sum() <= MAX_EXCUSED_FRACTION * mask.sum(), params
        assert np.all(diff[differing] <= math.pi / 32 + 1e-4), params
    frame.release()


def test_passes_the_plugin_contract(ctx):
    from aobench.testing import assert_method_contract

    assert_method_contract(VBAO, ctx)


@pytest.mark.parametrize("weighting", ["uniform", "cosine"])
@pytest.mark.parametrize("jitter", ["none", "hash", "interleaved4x4"])
@pytest.mark.parametrize("n", [1, 4, 16])
def test_an_open_plane_reads_one(ctx, weighting, jitter, n):
    """Closed form: A = 1 on an open plane. A sample on the plane has its front on the hemisphere's
    border and its back below it, an interval of width 0 after clamping that holds no sector centre."""
    params = {"slices": n, "steps": n, "jitter": jitter, "weighting": weighting}
    lowest = slice_methods.open_plane_minimum(ctx, VBAO, weighting, params)
    assert lowest >= 1.0 - 1e-4, lowest


@pytest.mark.parametrize(
    ("weighting", "tolerance", "measured"),
    [("uniform", 0.04, (0.0925, 0.0266, -0.023)), ("cosine", 0.02, (0.0784, 0.0119, -0.006))],
)
def test_the_floor_beside_a_sphere_converges_to_its_closed_form(ctx, weighting, tolerance, measured):
    """Reference: the closed forms s / d (uniform) and 1 - 1 / d^3 (cosine), no falloff, R beyond the
    sphere; the thickness (0.5 R = 4) exceeds the sphere, so the mask behaves as a height field. The
    error falls from 2 to 32 slices x steps and ends within the tolerance (measured at 128 x 128: MAE
    at 2, at 32 and the mean error at 32 in ``measured``); what remains is the height field's, the
    hidden gap under the sphere counted as solid (darker than the truth), larger for the uniform
    weighting, which weights the directions near the floor more."""
    (_, mae_2), (bias_32, mae_32) = slice_methods.floor_errors(ctx, VBAO, weighting, (2, 32))
    print(f"floor beside a sphere, {weighting}: MAE {mae_2:.4f} at 2, {mae_32:.4f} at 32 (mean error {bias_32:+.4f})")
    assert mae_32 < tolerance
    assert mae_2 > 2 * mae_32
    assert -tolerance < bias_32 < 0.0


@pytest.mark.parametrize(("weighting", "low"), [("uniform", 0.75), ("cosine", 0.85)])
def test_the_dome_seen_from_inside_is_beyond_a_height_field(ctx, weighting, low):
    """The closed form at the floor centre under the dome, R = 2, no falloff, is A = 0. Seen from
    inside, most of the shell is off screen or hidden, so the mask reads almost open there (measured
    at 4, 16, 32 slices x steps: uniform 0.869, 0.819, 0.803; cosine 0.925, 0.910, 0.899; GTAO 0.90,
    HBAO 0.81), and settles as the samples grow."""
    values = slice_methods.dome_centre(ctx, VBAO, weighting, (4, 16, 32))
    print(f"dome from inside, {weighting}: VBAO at the floor centre {values}, closed form 0")
    assert all(low < v <= 1.0 for v in values)
    assert abs(values[2] - values[1]) < 0.02


def test_a_thick_mask_is_gtao_and_a_thin_one_lets_light_behind(ctx, scene_dir):
    """With a thickness far beyond the scene every sample hides all below its front: the mask is a
    height field and agrees with GTAO (methods/gtao/test_gtao.py) up to its 32-sector quantization (measured
    mean |difference| 0.0003 on sphere_on_plane at 96 x 72). A thin mask (0.05 R) lets light pass
    behind the sphere, so it reads lighter on average."""
    scene = load_scene(scene_dir / "sphere_on_plane.yaml")
    cam = dataclasses.replace(scene.camera(), resolution=(96, 72))
    frame = make_frame(scene, cam, COSINE, VBAO.channels, ctx)
    mask = frame.gbuffer.mask
    params = {"slices": 8, "steps": 8, "jitter": "none"}
    gtao = render(REGISTRY.get("gtao")(), frame, params)
    thick = render(VBAO(), frame, {**params, "thickness": 1000.0})
    thin = render(VBAO(), frame, {**params, "thickness": 0.05})
    frame.release()
    difference = float(np.abs(thick - gtao)[mask].mean())
    print(
        f"mean |thick mask - GTAO| {difference:.4f}; mean thick {thick[mask].mean():.4f}, thin {thin[mask].mean():.4f}"
    )
    assert difference < 0.01
    assert thin[mask].mean() > thick[mask].mean() + 0.002


@pytest.mark.parametrize("name", ["sphere_on_plane", "cornell"])
def test_error_does_not_rise_with_samples(ctx, name):
    """MAE against the path-traced reference (cosine) at 2, 4, 8 and 16 slices x steps (hash jitter,
    4 seeds) does not rise (measured at 96 x 72: sphere_on_plane 0.020, 0.015, 0.0125, 0.0106; cornell
    0.25, 0.16, 0.094, 0.074)."""
    maes = slice_methods.reference_errors(ctx, VBAO, name, (2, 4, 8, 16))
    print(f"{name}: VBAO MAE at 2, 4, 8, 16: {[round(m, 4) for m in maes]}")
    assert all(b <= a for a, b in itertools.pairwise(maes)), maes


@pytest.mark.parametrize(
    ("params", "needle"),
    [
        ({"slices": 0}, "'slices' = 0 is outside its range [1, 64]"),
        ({"thickness": 0.0}, "'thickness' = 0.0 is outside its range"),
        ({"weighting": "solid"}, "'weighting' = 'solid' is not one of"),
        ({"jitter": "blue"}, "'jitter' = 'blue' is not one of"),
    ],
)
def test_bad_parameters_name_the_method_and_the_parameter(params, needle):
    with pytest.raises(ParamError, match="method 'vbao'") as info:
        VBAO.resolve(params, COSINE)
    assert needle in str(info.value)
