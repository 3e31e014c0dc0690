"""hbao_plus (NVIDIA's HBAO+ per-sample obscurance): the shader against its NumPy oracle, the plugin
contract, an open plane, finite output everywhere, and error falling with samples."""

from __future__ import annotations

import itertools

import pytest
from aobench_methods.hbao_plus.oracle import hbao_plus_oracle

from aobench.errors import ParamError
from aobench.methods import discover
from aobench.testing import assert_method_contract
from tests import obscurance_checks as checks

HBAO_PLUS = discover(entry_points=False).get("hbao_plus")

ORACLE_PARAMS = [
    {},
    {"deinterleave": False, "seed": 3, "directions": 5, "steps": 7},
    {"directions": 3, "steps": 40},  # more than one batch of 32 fetches (hbao_plus.frag.glsl)
    {"bias": 0.0, "intensity": 1.0, "radius": 3.0, "max_radius_px": 20.0, "seed": 9},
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
    0.0408, 0.0308, 0.0281, 0.0277; cornell (R = 0.5) 0.137, 0.094, 0.075, 0.070."""
    errors = checks.remapped_errors(
        ctx, HBAO_PLUS, references[scene], [{"directions": n, "steps": n} for n in (2, 4, 8, 16)]
    )
    print(scene, [round(e, 4) for e in errors])
    assert all(b <= a for a, b in itertools.pairwise(errors)), errors


@pytest.mark.parametrize(
    ("given", "needle"),
    [
        ({"directions": 0}, "'directions' = 0 is outside its range [1, 64]"),
        ({"bias": 1.0}, "'bias' = 1.0 is outside its range [0, 0.9]"),
        ({"deinterleave": "yes"}, "'deinterleave' must be bool"),
    ],
)
def test_bad_parameters_name_the_method_and_the_parameter(given, needle):
    with pytest.raises(ParamError, match="method 'hbao_plus'") as info:
        HBAO_PLUS.resolve(given)
    assert needle in str(info.value)
