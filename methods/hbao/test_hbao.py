"""HBAO (Bavoil, Sainz and Dimitrov 2008): the shader against its NumPy oracle, against the
path-traced reference, and on inputs that break naive implementations."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from aobench_methods.hbao.oracle import hbao_oracle

from aobench.definition import AODefinition
from aobench.errors import ParamError
from aobench.methods import discover, render
from aobench.methods.api import make_frame
from aobench.reference import trace_reference
from aobench.scene import load_scene, scene_from_dict

HBAO = discover(entry_points=False).get("hbao")
LINEAR_UNIFORM = AODefinition(1.0, "linear", "uniform")  # the paper's definition

ORACLE_PARAMS = [
    {"jitter": "none"},
    {"jitter": "hash", "seed": 3},
    {"jitter": "interleaved4x4", "seed": 11, "attenuation": "horizon"},
    {"jitter": "hash", "falloff": "quadratic", "directions": 5, "steps": 3, "tangent_bias": 0.1},
    {"jitter": "interleaved4x4", "falloff": "none", "tangent": "orthographic", "max_radius_px": 6.0},
    {"jitter": "hash", "snap_texels": False, "steps": 12},
    # more steps than one batch of fetches (32, hbao.frag.glsl): the march continues across batches
    {"jitter": "none", "directions": 3, "steps": 48},
    {"jitter": "hash", "snap_texels": False, "directions": 3, "steps": 40},
]


def _frame(ctx, scene, camera, definition=LINEAR_UNIFORM):
    return make_frame(scene, camera, definition, HBAO.channels, ctx)


@pytest.fixture(scope="module")
def method():
    return HBAO()


@pytest.mark.parametrize("name", ["sphere_on_plane", "groove", "bunny"])
def test_shader_matches_the_numpy_oracle(ctx, method, scene_dir, name):
    """Reference: methods/hbao/oracle.py, the shader's arithmetic in float32 NumPy. Where the two
    may legitimately differ: an unsnapped sample (snap_texels off) within rounding of a texel
    boundary can fall in a neighbouring texel in one of them; only pixels whose samples come within
    1e-3 px of a boundary may differ, and they must be rare."""
    scene = load_scene(scene_dir / f"{name}.yaml")
    cam = dataclasses.replace(scene.camera(), resolution=(96, 72))
    frame = _frame(ctx, scene, cam)
    mask = frame.gbuffer.mask
    for params in ORACLE_PARAMS:
        glsl = render(method, frame, params)
        trace: dict = {}
        oracle = hbao_oracle(frame.gbuffer, cam, HBAO.resolve(params, frame.definition), trace)
        assert np.array_equal(np.isnan(glsl), np.isnan(oracle))
        diff = np.abs(glsl - oracle)
        differing = mask & (diff > 1e-4)
        print(f"{name} {params}: max |glsl - oracle| {diff[mask].max():.1e}, {differing.sum()} pixels above 1e-4")
        assert np.all(trace["margin"][differing] < 1e-3), params
        assert differing.sum() <= 0.001 * mask.sum(), params
    frame.release()


def test_passes_the_plugin_contract(ctx):
    from aobench.testing import assert_method_contract

    assert_method_contract(HBAO, ctx)


# ---------------------------------------------------------------- against the reference


@pytest.fixture(scope="module")
def references(scene_dir):
    """High-sample path-traced references (mean standard error 0.001) at 256 x 192."""
    out = {}
    for name, camera in (("sphere_on_plane", "main"), ("dome", "outside")):
        scene = load_scene(scene_dir / f"{name}.yaml")
        cam = dataclasses.replace(scene.camera(camera), resolution=(256, 192))
        out[name] = (scene, cam, trace_reference(scene, cam, LINEAR_UNIFORM, target_stderr=0.001))
    return out


def _mae(a, ref, mask):
    m = mask & ref.mask
    return float(np.abs(a[m] - ref.accessibility[m]).mean())


@pytest.mark.parametrize(("name", "threshold"), [("sphere_on_plane", 0.005), ("dome", 0.012)])
def test_accuracy_16_directions_16_steps(ctx, method, references, name, threshold):
    """HBAO 16 x 16, no jitter, linear falloff, uniform weighting against the path-traced reference.

    Thresholds from measurement (256 x 192, llvmpipe): sphere_on_plane 0.0028, dome seen from
    outside 0.0081; each threshold leaves about 50% headroom, while the seed report's orthographic
    tangent (measured 0.020 and 0.021 at 128 x 96) or unsnapped samples (0.13 and 0.03) fail it.
    What remains is the height field's limit: what the depth buffer hides does not occlude."""
    scene, cam, ref = references[name]
    frame = _frame(ctx, scene, cam)
    a = render(method, frame, {"directions": 16, "steps": 16, "jitter": "none"})
    mae = _mae(a, ref, frame.gbuffer.mask)
    print(f"{name}: HBAO 16x16 MAE {mae:.4f} (reference mean stderr {ref.mean_stderr:.4f})")
    frame.release()
    assert mae < threshold


@pytest.mark.parametrize("name", ["sphere_on_plane", "dome"])
def test_error_falls_as_directions_and_steps_grow(ctx, method, references, name):
    """MAE at 4, 8, 16 and 32 directions x steps, hash jitter, averaged over 4 seeds: strictly falling
    (measured at 256 x 192: sphere 0.0060, 0.0041, 0.0032, 0.0029; dome 0.0193, 0.0127, 0.0098, 0.0087)."""
    scene, cam, ref = references[name]
    frame = _frame(ctx, scene, cam)
    maes = []
    for n in (4, 8, 16, 32):
        runs = [render(method, frame, {"directions": n, "steps": n, "jitter": "hash", "seed": s}) for s in range(4)]
        maes.append(float(np.mean([_mae(a, ref, frame.gbuffer.mask) for a in runs])))
    frame.release()
    print(f"{name}: MAE at 4, 8, 16, 32: {[round(m, 4) for m in maes]}")
    assert maes[0] > maes[1] > maes[2] > maes[3]


def test_the_dome_seen_from_inside_is_beyond_a_height_field(ctx, method, scene_dir):
    """The closed-form case (docs/definition.md, "The AO definition and the ground truth"): the floor centre under a dome of radius 1, R = 2,
    linear falloff, has A = r / R = 0.5. Seen from inside, the dome above the camera is outside the
    view, so no screen-space method can see it: HBAO reads almost open there (measured 0.90) and
    never darker than the truth, since it can only miss occluders, not invent them."""
    scene = load_scene(scene_dir / "dome.yaml")
    cam = dataclasses.replace(scene.camera("inside"), resolution=(64, 64))
    frame = _frame(ctx, scene, cam, AODefinition(2.0, "linear", "uniform"))
    a = render(method, frame, {"directions": 16, "steps": 16, "jitter": "none"})
    centre = a[30:34, 30:34]
    print(f"dome from inside: HBAO at the floor centre {centre.mean():.3f}, closed form 0.5")
    frame.release()
    assert np.all(centre >= 0.5 - 1e-3) and np.all(centre <= 1.0)


# ---------------------------------------------------------------- planes and robustness


def _plane_scene():
    return scene_from_dict(
        {
            "objects": [{"shape": "plane", "size": [200, 200]}],
            "cameras": [
                {"name": "tilted", "eye": [0.4, 3, 3], "target": [0, 0, 0], "resolution": [128, 96], "far": 200},
                {"name": "head_on", "eye": [0, 4, 0], "target": [0, 0, 0], "up": [0, 0, -1], "resolution": [64, 48]},
            ],
        }
    )


@pytest.mark.parametrize("jitter", ["none", "hash", "interleaved4x4"])
@pytest.mark.parametrize("n", [4, 8, 32])
def test_an_open_plane_reads_one(ctx, method, jitter, n):
    """Closed form: nothing above an open plane, A = 1. With exact normals HBAO must not occlude
    itself, seen head-on or at 45 degrees, whatever the jitter: the samples of a snapped step lie on
    the plane's tangent line in the perspective slice."""
    scene = _plane_scene()
    for cam in scene.cameras:
        frame = _frame(ctx, scene, cam)
        a = render(method, frame, {"directions": n, "steps": n, "jitter": jitter, "seed": 5})
        frame.release()
        assert np.nanmin(a) >= 1.0 - 1e-3, (cam.name, np.nanmin(a))


@pytest.mark.parametrize(
    ("variant", "expected_min_below"),
    [
        ({"tangent": "orthographic"}, 0.99),  # the seed report's tangent: exact only at the image centre
        ({"snap_texels": False}, 0.99),  # positions that do not match their texels
    ],
)
def test_the_seed_variants_occlude_an_open_plane(ctx, method, variant, expected_min_below):
    """Why the defaults are what they are: on the tilted plane, the seed report's variants read
    less than 1 (measured minimum about 0.97), which the open-plane test above would catch."""
    scene = _plane_scene()
    frame = _frame(ctx, scene, scene.camera("tilted"))
    a = render(method, frame, {"jitter": "hash", **variant})
    frame.release()
    assert np.nanmin(a) < expected_min_below


@pytest.mark.parametrize("jitter", ["none", "hash", "interleaved4x4"])
def test_finite_and_in_range_on_every_shipped_scene(ctx, method, scene_dir, jitter):
    for path in sorted(scene_dir.glob("*.yaml")):
        scene = load_scene(path)
        for cam in scene.cameras:
            small = dataclasses.replace(cam, resolution=(64, 48))
            frame = _frame(ctx, scene, small)
            a = render(method, frame, {"jitter": jitter})
            mask = frame.gbuffer.mask
            frame.release()
            hit = a[mask]
            assert np.all(np.isfinite(hit)) and hit.min() >= 0 and hit.max() <= 1, (path.name, cam.name)
            assert np.all(np.isnan(a[~mask]))


def test_nan_inf_depth_and_zero_normals_stay_local(ctx, method, scene_dir):
    """Corrupt texels (NaN and infinite depth, zero and NaN normals) read as background or as facing
    the viewer: no NaN reaches any pixel, and pixels farther than the projected radius from every
    corrupt texel are unchanged."""
    scene = load_scene(scene_dir / "sphere_on_plane.yaml")
    cam = dataclasses.replace(scene.camera(), resolution=(96, 72))
    frame = _frame(ctx, scene, cam)
    clean = render(method, frame, {})
    g = frame.gbuffer
    depth, normal = g.view_depth.copy(), g.view_normal.copy()
    depth[40, 30], depth[41, 60], depth[50, 50] = np.nan, np.inf, -np.inf
    normal[45, 40] = 0.0
    normal[46, 70] = np.nan
    frame.release()
    bad = dataclasses.replace(g, view_depth=depth, view_normal=normal)
    corrupt = dataclasses.replace(frame, gbuffer=bad, _textures={})
    a = render(method, corrupt, {})
    corrupt.release()
    assert np.all(np.isfinite(a[g.mask]))
    far = np.ones(g.mask.shape, bool)
    reach = int(np.ceil(HBAO.resolve({}, LINEAR_UNIFORM)["max_radius_px"])) + 1
    for y, x in ((40, 30), (41, 60), (50, 50), (45, 40), (46, 70)):
        far[max(0, y - reach) : y + reach + 1, max(0, x - reach) : x + reach + 1] = False
    np.testing.assert_array_equal(a[far & g.mask], clean[far & g.mask])


@pytest.mark.parametrize(
    ("params", "needle"),
    [
        ({"directions": 0}, "'directions' = 0 is outside its range [1, 64]"),
        ({"steps": "eight"}, "'steps' must be int"),
        ({"radius": -1.0}, "'radius' = -1.0 is outside its range (0, 1e9]"),
        ({"jitter": "blue"}, "'jitter' = 'blue' is not one of"),
        ({"attenuation": "exp"}, "'attenuation' = 'exp' is not one of"),
    ],
)
def test_bad_parameters_name_the_method_and_the_parameter(params, needle):
    with pytest.raises(ParamError, match="method 'hbao'") as info:
        HBAO.resolve(params, LINEAR_UNIFORM)
    assert needle in str(info.value)
