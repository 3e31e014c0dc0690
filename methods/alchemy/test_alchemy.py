"""alchemy: the shader against its NumPy oracle, the plugin contract, an open plane, finite output on
every shipped scene, and error falling with samples (obscurance: after the best power remap)."""

from __future__ import annotations

import itertools

import pytest
from aobench_methods.alchemy.oracle import alchemy_oracle

from aobench.errors import ParamError
from aobench.methods import discover
from aobench.testing import assert_method_contract
from tests import obscurance_checks as checks

ALCHEMY = discover(entry_points=False).get("alchemy")

ORACLE_PARAMS = [
    {},
    {"samples": 7, "seed": 4, "beta": 0.01, "k": 2.0, "sigma": 0.5},
    {"samples": 32, "radius": 3.0, "epsilon": 0.01, "max_radius_px": 24.0, "seed": 2},
]


@pytest.mark.parametrize("scene", checks.ORACLE_SCENES)
def test_shader_matches_the_numpy_oracle(ctx, scene):
    """Reference: methods/alchemy/oracle.py, the shader's arithmetic in float32 NumPy, 1e-4."""
    checks.check_oracle(ctx, ALCHEMY, alchemy_oracle, ORACLE_PARAMS, scene)


def test_passes_the_plugin_contract(ctx):
    assert_method_contract(ALCHEMY, ctx)


def test_an_open_plane_reads_exactly_one(ctx):
    """Closed form A = 1: every sample is a G-buffer point of the plane, so v.n is 0 up to rounding
    (about 1e-7 R) and z_C beta is negative (beta 1e-4 times the depth in units of R): every term is exactly 0."""
    assert checks.open_plane_minimum(ctx, ALCHEMY, {}) == 1.0


def test_finite_and_in_range_on_every_shipped_scene(ctx):
    checks.check_every_shipped_scene(ctx, ALCHEMY, {})
    checks.check_every_shipped_scene(ctx, ALCHEMY, {"samples": 48, "radius": 4.0, "beta": 0.0})


@pytest.fixture(scope="module")
def references():
    return checks.reference_views()


@pytest.mark.parametrize("scene", list(checks.ERROR_SCENES))
def test_error_falls_as_samples_grow(ctx, references, scene):
    """RMSE after the best power remap per view (an obscurance has no AO definition to match),
    4, 12, 48 and 192 samples, mean of 4 seeds, 64 x 48: never rising. Measured
    (llvmpipe): sphere 0.0450, 0.0364, 0.0341, 0.0338; cornell (R = 0.5) 0.161, 0.126, 0.112, 0.109."""
    errors = checks.remapped_errors(ctx, ALCHEMY, references[scene], [{"samples": n} for n in (4, 12, 48, 192)])
    print(scene, [round(e, 4) for e in errors])
    assert all(b <= a for a, b in itertools.pairwise(errors)), errors


@pytest.mark.parametrize(
    ("given", "needle"),
    [
        ({"samples": 0}, "'samples' = 0 is outside its range [1, 256]"),
        ({"epsilon": 0.0}, "'epsilon' = 0.0 is outside its range [1e-9, 1]"),
        ({"k": 0.0}, "'k' = 0.0 is outside its range (0, 16]"),
    ],
)
def test_bad_parameters_name_the_method_and_the_parameter(given, needle):
    with pytest.raises(ParamError, match="method 'alchemy'") as info:
        ALCHEMY.resolve(given)
    assert needle in str(info.value)
