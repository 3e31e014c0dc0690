"""GTAO (Jimenez, Wu, Pesce and Jarabo 2016): the shader against its NumPy oracle, the plugin
contract, open planes, the closed forms of the floor beside a sphere and of the dome, and the error
against the path-traced reference as the samples grow."""

from __future__ import annotations

import dataclasses
import itertools

import numpy as np
import pytest
from aobench_methods.gtao.oracle import gtao_oracle

from aobench.definition import AODefinition
from aobench.errors import ParamError
from aobench.methods import discover, render
from aobench.methods.api import make_frame
from aobench.scene import load_scene
from tests import slice_methods

GTAO = discover(entry_points=False).get("gtao")
COSINE = AODefinition(1.0, "none", "cosine")  # what GTAO estimates

ORACLE_PARAMS = [
    {"jitter": "none"},
    {"jitter": "hash", "seed": 3},
    {"jitter": "interleaved4x4", "seed": 11, "slices": 3, "steps": 5},
    {"jitter": "hash", "falloff_range": 0.5, "thickness": 0.3, "max_radius_px": 6.0},
    {"jitter": "interleaved4x4", "falloff_range": 1.0, "thickness": 1.0, "radius": 0.3, "slices": 1, "steps": 12},
    {"jitter": "hash", "slices": 2, "steps": 40},  # more steps than HBAO's batch of fetches: GTAO fetches a side whole
]


@pytest.mark.parametrize("name", ["sphere_on_plane", "groove", "bunny"])
def test_shader_matches_the_numpy_oracle(ctx, scene_dir, name):
    """Reference: methods/gtao/oracle.py, the shader's arithmetic in float32 NumPy. Every decision
    (march, cut at R, horizon update) is continuous in the sample values or exact on whole texels,
    so every hit pixel must agree to 1e-4 (measured: 1.8e-6 at most)."""
    scene = load_scene(scene_dir / f"{name}.yaml")
    cam = dataclasses.replace(scene.camera(), resolution=(96, 72))
    frame = make_frame(scene, cam, COSINE, GTAO.channels, ctx)
    for params in ORACLE_PARAMS:
        glsl = render(GTAO(), frame, params)
        oracle = gtao_oracle(frame.gbuffer, cam, GTAO.resolve(params, frame.definition))
        assert np.array_equal(np.isnan(glsl), np.isnan(oracle))
        diff = np.abs(glsl - oracle)[frame.gbuffer.mask]
        print(f"{name} {params}: max |glsl - oracle| {diff.max():.1e}")
        assert diff.max() <= 1e-4, params
    frame.release()


def test_passes_the_plugin_contract(ctx):
    from aobench.testing import assert_method_contract

    assert_method_contract(GTAO, ctx)


@pytest.mark.parametrize("jitter", ["none", "hash", "interleaved4x4"])
@pytest.mark.parametrize("n", [1, 4, 16])
def test_an_open_plane_reads_one(ctx, jitter, n):
    """Closed form: A = 1 on an open plane. The samples of a snapped step lie on the plane's line in
    the slice, so both horizons sit on the hemisphere's border, and dividing by the slices' own
    hemisphere integral makes the result 1 whatever the (snapped, uneven) slice directions."""
    lowest = slice_methods.open_plane_minimum(ctx, GTAO, "cosine", {"slices": n, "steps": n, "jitter": jitter})
    assert lowest >= 1.0 - 1e-4, lowest


def test_the_floor_beside_a_sphere_converges_to_its_closed_form(ctx):
    """Reference: the closed form 1 - 1 / d^3 (cosine, no falloff, R beyond the sphere). The error
    falls from 2 to 32 slices x steps and ends within 0.02 (measured at 128 x 128: MAE 0.078, 0.036,
    0.010, 0.008, 0.012 at 2, 4, 8, 16, 32; mean error -0.006 at 32). What remains is the height
    field's: the depth buffer cannot see the gap under the sphere, so GTAO fills it and reads the
    floor slightly darker than it is."""
    (_, mae_2), (bias_32, mae_32) = slice_methods.floor_errors(ctx, GTAO, "cosine", (2, 32))
    print(f"floor beside a sphere: MAE {mae_2:.4f} at 2, {mae_32:.4f} at 32 (mean error {bias_32:+.4f})")
    assert mae_32 < 0.02
    assert mae_2 > 2 * mae_32
    assert -0.02 < bias_32 < 0.0  # darker than the truth: the hidden gap counts as solid


def test_the_dome_seen_from_inside_is_beyond_a_height_field(ctx):
    """The closed form at the floor centre under the dome, R = 2, no falloff, is A = 0: every
    direction hits the shell within R. Seen from inside (90 degree field), most of the shell, above
    and behind the camera, is off screen or hidden, and the march ends at the screen border, so GTAO
    reads almost open there (measured 0.918, 0.918, 0.908, 0.900 at 4, 8, 16, 32 slices x steps;
    HBAO reads 0.81 under the same definition), never darker than the truth, and settles as the
    samples grow."""
    values = slice_methods.dome_centre(ctx, GTAO, "cosine", (4, 16, 32))
    print(f"dome from inside: GTAO at the floor centre {values}, closed form 0")
    assert all(0.85 < v <= 1.0 for v in values)
    assert abs(values[2] - values[1]) < 0.02


@pytest.mark.parametrize("name", ["sphere_on_plane", "cornell"])
def test_error_does_not_rise_with_samples(ctx, name):
    """MAE against the path-traced reference at 2, 4, 8 and 16 slices x steps (hash jitter, 4 seeds)
    does not rise (measured at 96 x 72: sphere_on_plane 0.018, 0.011, 0.0089, 0.0088; cornell 0.22,
    0.13, 0.082, 0.070)."""
    maes = slice_methods.reference_errors(ctx, GTAO, name, (2, 4, 8, 16))
    print(f"{name}: GTAO MAE at 2, 4, 8, 16: {[round(m, 4) for m in maes]}")
    assert all(b <= a for a, b in itertools.pairwise(maes)), maes


@pytest.mark.parametrize(
    ("params", "needle"),
    [
        ({"slices": 0}, "'slices' = 0 is outside its range [1, 64]"),
        ({"falloff_range": 1.5}, "'falloff_range' = 1.5 is outside its range [0, 1]"),
        ({"thickness": -0.1}, "'thickness' = -0.1 is outside its range"),
        ({"jitter": "blue"}, "'jitter' = 'blue' is not one of"),
    ],
)
def test_bad_parameters_name_the_method_and_the_parameter(params, needle):
    with pytest.raises(ParamError, match="method 'gtao'") as info:
        GTAO.resolve(params, COSINE)
    assert needle in str(info.value)
