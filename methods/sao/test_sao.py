"""sao: the shader against its NumPy oracle, the plugin contract, an open plane, finite output on
every shipped scene, and error falling with samples (obscurance: after the best power remap)."""

from __future__ import annotations

import itertools

import pytest
from aobench_methods.sao.oracle import sao_oracle

from aobench.errors import ParamError
from aobench.methods import discover
from aobench.testing import assert_method_contract
from tests import obscurance_checks as checks

SAO = discover(entry_points=False).get("sao")

ORACLE_PARAMS = [
    {},
    {"samples": 16, "turns": 5, "seed": 4, "beta": 0.05, "k": 2.0, "sigma": 0.5, "radius": 3.0},
    # R_px above 256 px: samples read every MIP level up to the coarsest
    {"samples": 23, "turns": 9, "radius": 8.0, "max_radius_px": 1000.0, "epsilon": 0.001, "seed": 1},
]


@pytest.mark.parametrize("scene", checks.ORACLE_SCENES)
def test_shader_matches_the_numpy_oracle(ctx, scene):
    """Reference: methods/sao/oracle.py, the shader's arithmetic in float32 NumPy, 1e-4."""
    checks.check_oracle(ctx, SAO, sao_oracle, ORACLE_PARAMS, scene)


def test_passes_the_plugin_contract(ctx):
    assert_method_contract(SAO, ctx)


def test_an_open_plane_reads_exactly_one(ctx):
    """Closed form A = 1: every sample is a G-buffer point of the plane, so v.n is 0 up to rounding
    (about 1e-7 R) and the bias beta 0.01 R is subtracted from it: every term is exactly 0."""
    assert checks.open_plane_minimum(ctx, SAO, {}) == 1.0


def test_finite_and_in_range_on_every_shipped_scene(ctx):
    checks.check_every_shipped_scene(ctx, SAO, {})
    checks.check_every_shipped_scene(ctx, SAO, {"samples": 41, "turns": 13, "radius": 4.0, "max_radius_px": 4096.0})


@pytest.fixture(scope="module")
def references():
    return checks.reference_views()


@pytest.mark.parametrize("scene", list(checks.ERROR_SCENES))
def test_error_falls_as_samples_grow(ctx, references, scene):
    """RMSE after the best power remap per view (an obscurance has no AO definition to match),
    4, 11, 41 and 163 samples (turns 3, 7, 13, 29, co-prime to each), mean of 4 seeds, 64 x 48: never rising. Measured (llvmpipe): sphere 0.0468, 0.0422, 0.0348, 0.0334;
    cornell (R = 0.5) 0.159, 0.154, 0.140, 0.129."""
    errors = checks.remapped_errors(
        ctx, SAO, references[scene], [{"samples": n, "turns": t} for n, t in ((4, 3), (11, 7), (41, 13), (163, 29))]
    )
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
    with pytest.raises(ParamError, match="method 'sao'") as info:
        SAO.resolve(given)
    assert needle in str(info.value)
