"""hbao_plus (NVIDIA's HBAO+ SDK obscurance): the shader against its NumPy oracle, the plugin contract,
an open plane, the power exponent against its closed form, finite output everywhere, and error falling
with samples (after the best power remap, and raw against the reference)."""

from __future__ import annotations

import dataclasses
import itertools

import numpy as np
import pytest
from aobench_methods.hbao_plus.oracle import hbao_plus_oracle

from aobench.definition import AODefinition
from aobench.errors import ParamError
from aobench.methods import discover, render
from aobench.methods.api import make_frame
from aobench.scene import load_scene
from aobench.testing import assert_method_contract
from tests import obscurance_checks as checks
from tests.conftest import SCENES

HBAO_PLUS = discover(entry_points=False).get("hbao_plus")

ORACLE_PARAMS = [
    {},
    {"deinterleave": False, "seed": 3, "directions": 5, "steps": 7},
    {"directions": 3, "steps": 40},  # more than one batch of 32 fetches (hbao_plus.frag.glsl)
    {"bias": 0.0, "small_scale_ao": 0.5, "radius": 3.0, "max_radius_px": 20.0, "seed": 9},
    # steps not a multiple of 4 (the small-scale band ends inside a step), both weights and the power moved
    {"steps": 6, "bias": 0.3, "small_scale_ao": 2.0, "large_scale_ao": 0.25, "power_exponent": 3.5},
]


@pytest.mark.parametrize("scene", checks.ORACLE_SCENES)
def test_shader_matches_the_numpy_oracle(ctx, scene):
    """Reference: methods/hbao_plus/oracle.py, the shader's arithmetic in float32 NumPy, 1e-4."""
    checks.check_oracle(ctx, HBAO_PLUS, hbao_plus_oracle, ORACLE_PARAMS, scene)


def test_passes_the_plugin_contract(ctx):
    assert_method_contract(HBAO_PLUS, ctx)


@pytest.mark.parametrize("deinterleave", [True, False])
def test_an_open_plane_reads_exactly_one(ctx, deinterleave):
    """Closed form A = 1: every sample is a texel centre of the plane, so N.V/|V| is 0 up to rounding
    (about 1e-7), below the default bias 0.1, and every term clamps to exactly 0."""
    assert checks.open_plane_minimum(ctx, HBAO_PLUS, {"deinterleave": deinterleave}) == 1.0


def test_an_open_plane_with_no_bias_reads_one_to_rounding(ctx):
    """With bias 0 the rounding of N.V (positive half the time) is all that is left: within 1e-4 of 1."""
    assert checks.open_plane_minimum(ctx, HBAO_PLUS, {"bias": 0.0, "directions": 16, "steps": 8}) >= 1.0 - 1e-4


@pytest.mark.parametrize("power_exponent", [1.0, 2.0, 4.0])
def test_an_open_plane_reads_exactly_one_for_any_power(ctx, power_exponent):
    """Closed form: pow(1, p) = 1, so the SDK's PowerExponent keeps an open surface open."""
    assert checks.open_plane_minimum(ctx, HBAO_PLUS, {"power_exponent": power_exponent}) == 1.0


@pytest.mark.parametrize("power_exponent", [1.5, 2.0, 4.0])
def test_the_power_exponent_raises_the_unpowered_value_to_its_power(ctx, power_exponent):
    """Closed form FinalAO = pow(AO, PowerExponent) (NVIDIA HBAO+ documentation, "Power Exponent"): the
    same view and samples at power 1 give v, at power p every hit pixel reads v ** p (float32 pow, 1e-5);
    on bunny, where v spans open and occluded pixels alike."""
    scene = load_scene(SCENES / "bunny.yaml")
    cam = dataclasses.replace(scene.camera(), resolution=(64, 48))
    frame = make_frame(scene, cam, AODefinition(1.0), HBAO_PLUS.channels, ctx)
    try:
        v = render(HBAO_PLUS(), frame, {"power_exponent": 1.0})
        powered = render(HBAO_PLUS(), frame, {"power_exponent": power_exponent})
        mask = frame.gbuffer.mask
    finally:
        frame.release()
    assert np.nanmin(v) < 0.75 and np.nanmax(v) == 1.0  # not trivial: occluded and open pixels both
    np.testing.assert_allclose(powered[mask], v[mask] ** power_exponent, rtol=0, atol=1e-5)
    assert np.array_equal(np.isnan(powered), np.isnan(v))


@pytest.mark.parametrize("deinterleave", [True, False])
def test_finite_and_in_range_on_every_shipped_scene(ctx, deinterleave):
    checks.check_every_shipped_scene(ctx, HBAO_PLUS, {"deinterleave": deinterleave})


@pytest.fixture(scope="module")
def references():
    return checks.reference_views()


@pytest.mark.parametrize("scene", list(checks.ERROR_SCENES))
def test_error_falls_as_directions_and_steps_grow(ctx, references, scene):
    """RMSE after the best power remap per view (an obscurance has no AO definition to match), 2x2 to
    16x16 directions x steps, mean of 4 seeds, 64 x 48: never rising. Measured (llvmpipe): sphere
    0.0416, 0.0307, 0.0276, 0.0273; cornell (R = 0.5) 0.140, 0.094, 0.075, 0.071."""
    errors = checks.remapped_errors(
        ctx, HBAO_PLUS, references[scene], [{"directions": n, "steps": n} for n in (2, 4, 8, 16)]
    )
    print(scene, [round(e, 4) for e in errors])
    assert all(b <= a for a, b in itertools.pairwise(errors)), errors


def test_raw_error_does_not_rise_from_8x4_to_8x8(ctx, references):
    """Raw RMSE against the path-traced reference (no remap: the SDK's weights and power exponent are the
    method's own calibration), 8 x 4 then 8 x 8 samples, mean of 4 seeds, sphere_on_plane at 64 x 48. The
    steps span the SDK's nearest 4/5 of R at every count, so more steps only refine the estimate;
    dividing R_px by steps + 1 instead moved the span out and brightened the output (the raw error rose
    with samples, docs/methods.md, "hbao_plus"). Measured (llvmpipe): 0.0280, 0.0276 (0.0331, 0.0345 before)."""
    scene, cam, definition, ref = references["sphere_on_plane"]
    frame = make_frame(scene, cam, definition, HBAO_PLUS.channels, ctx)
    mask = frame.gbuffer.mask & ref.mask
    errors = []
    try:
        for steps in (4, 8):
            per_seed = []
            for seed in range(4):
                a = render(HBAO_PLUS(), frame, {"directions": 8, "steps": steps, "seed": seed})
                per_seed.append(float(np.sqrt(np.mean((a[mask] - ref.accessibility[mask]) ** 2))))
            errors.append(float(np.mean(per_seed)))
    finally:
        frame.release()
    print("sphere_on_plane raw rmse 8x4, 8x8:", [round(e, 4) for e in errors])
    assert errors[1] <= errors[0], errors


@pytest.mark.parametrize(
    ("given", "needle"),
    [
        ({"directions": 0}, "'directions' = 0 is outside its range [1, 64]"),
        ({"bias": 0.6}, "'bias' = 0.6 is outside its range [0, 0.5]"),
        ({"power_exponent": 0.5}, "'power_exponent' = 0.5 is outside its range [1, 4]"),
        ({"small_scale_ao": 3.0}, "'small_scale_ao' = 3.0 is outside its range [0, 2]"),
        ({"deinterleave": "yes"}, "'deinterleave' must be bool"),
    ],
)
def test_bad_parameters_name_the_method_and_the_parameter(given, needle):
    with pytest.raises(ParamError, match="method 'hbao_plus'") as info:
        HBAO_PLUS.resolve(given)
    assert needle in str(info.value)
