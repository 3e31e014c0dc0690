"""SSAO (methods/ssao): the shader against its NumPy oracle, the plugin contract, the closed forms of
an open plane, robustness to broken G-buffers, and parameter validation."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from aobench_methods.ssao import SSAOMethod, ssao_constants
from aobench_methods.ssao.oracle import ssao_oracle_detail

from aobench.definition import AODefinition
from aobench.errors import ParamError
from aobench.gbuffer import GBufferRenderer
from aobench.methods import render
from aobench.methods.api import Frame, make_frame
from aobench.scene import load_scene, scene_from_dict
from aobench.testing import assert_method_contract
from tests.conftest import SCENES

RESOLUTION = (96, 72)
DEFINITION = AODefinition(radius=0.5)  # the radius of every parameter set that does not name its own

# Each kernel, each noise mode, the range check and the texel plane on and off; sample counts, radii (small, the
# definition's, screen-sized: many samples off-screen or behind the camera), biases and seeds vary.
PARAM_SETS = {
    "defaults": {},
    "sphere-none-norange": {"kernel": "sphere", "noise": "none", "range_check": False, "samples": 32, "bias": 0.01},
    "hemisphere-none-small": {"noise": "none", "samples": 8, "radius": 0.25},
    "sphere-4x4-wide": {"kernel": "sphere", "samples": 64, "seed": 3, "radius": 2.0},
    "hemisphere-4x4-norange-nobias": {"range_check": False, "seed": 11, "bias": 0.0, "samples": 24},
    "sphere-4x4-no-texel-plane": {"kernel": "sphere", "texel_plane": False, "seed": 5, "bias": 0.0},
}

# A pixel whose oracle and shader outputs differ is excused only when one of its decisions is a
# near tie that float rounding may decide either way. The projected coordinates are below 256 px,
# where a float32 ulp is at most 3e-5 px; the shader compiler may fuse multiply-adds or divide
# through a rounded reciprocal in the ~10 operations before the floor, moving the result by a few
# ulps, well under 1e-4 px: 1e-3 px leaves a factor of 10. Depths: the same argument relative.
TEXEL_TIE_PX = 1e-3
DEPTH_TIE_REL = 1e-5
MAX_EXCUSED_FRACTION = 0.005  # measured on llvmpipe (Mesa 22, LLVM 15): none at all


def _frame(ctx, scene, camera, renderer=None) -> Frame:
    return make_frame(scene, camera, DEFINITION, SSAOMethod.channels, ctx, renderer)


@pytest.fixture(scope="module")
def frames(_gl_context):
    """The three oracle scenes at 96 x 72, G-buffers rendered once for the module."""
    renderer = GBufferRenderer(_gl_context)
    out = {}
    for name in ("sphere_on_plane", "groove", "bunny"):
        scene = load_scene(SCENES / f"{name}.yaml")
        out[name] = _frame(_gl_context, scene, dataclasses.replace(scene.camera(), resolution=RESOLUTION), renderer)
    yield out
    for frame in out.values():
        frame.release()


def _compare(frame: Frame, given: dict) -> tuple[float, int]:
    """Assert the shader matches the oracle on every hit pixel but explained near ties; (max diff, excused)."""
    params = SSAOMethod.resolve(given, frame.definition)
    glsl = render(SSAOMethod(), frame, given)
    detail = ssao_oracle_detail(frame.gbuffer, frame.camera, params)
    mask = frame.gbuffer.mask
    assert np.isfinite(glsl[mask]).all() and np.isfinite(detail.accessibility[mask]).all()
    assert np.isnan(detail.accessibility[~mask]).all()
    diff = np.where(mask, np.abs(glsl - detail.accessibility), 0.0)
    ties = detail.near_ties(TEXEL_TIE_PX, DEPTH_TIE_REL)
    differ = diff > 1e-4
    unexplained = np.argwhere(differ & (ties == 0))
    assert unexplained.size == 0, f"{len(unexplained)} pixels differ with no near tie, e.g. {unexplained[:5].tolist()}"
    excused = differ & (ties > 0)
    assert excused.sum() <= MAX_EXCUSED_FRACTION * mask.sum(), f"{excused.sum()} of {mask.sum()} excused"
    # a near tie flips at most its own sample: the difference is at most (near ties) / samples
    assert np.all(diff[excused] <= ties[excused] / params["samples"] + 1e-4)
    return float(diff.max()), int(excused.sum())


@pytest.mark.parametrize("given", list(PARAM_SETS.values()), ids=list(PARAM_SETS))
@pytest.mark.parametrize("scene", ["sphere_on_plane", "groove", "bunny"])
def test_glsl_matches_the_numpy_oracle(ctx, frames, scene, given):
    """Reference: methods/ssao/oracle.py, the shader's arithmetic in NumPy float32 (an independent
    implementation of the same algorithm, on the texture data the shader reads). 1e-4 absolute on
    every hit pixel; a flipped decision changes a pixel by a multiple of 1/samples (>= 0.004), so
    this holds the two to the same decisions and the range-check weights to float rounding."""
    _compare(frames[scene], given)


def test_ssao_passes_the_plugin_contract(ctx):
    assert_method_contract(SSAOMethod, ctx)


# ---------------------------------------------------------------- constants from Python


@pytest.mark.parametrize("samples", [1, 16, 256])
def test_kernel_and_noise_constants(samples):
    """The kernel is deterministic in its seed; points lie in the unit ball (the hemisphere kernel in
    z >= 0) within LearnOpenGL's accelerating scale lerp(0.1, 1, (i/N)^2); the hemisphere kernel is
    the sphere kernel folded to z >= 0; the noise tile is 16 unit vectors in the view xy plane, all
    (1, 0, 0) for noise none; and the noise tile does not depend on the kernel."""
    base = SSAOMethod.resolve({"samples": samples, "radius": 1.0})
    hemi, noise = ssao_constants(base)
    sphere, noise_sphere = ssao_constants({**base, "kernel": "sphere"})
    again, _ = ssao_constants(dict(base))
    other, other_noise = ssao_constants({**base, "seed": 1})
    _, none = ssao_constants({**base, "noise": "none"})
    assert hemi.dtype == noise.dtype == np.float32 and hemi.shape == (samples, 3) and noise.shape == (16, 3)
    np.testing.assert_array_equal(hemi, again)
    assert not np.array_equal(noise, other_noise) and not np.array_equal(hemi, other)
    assert (hemi[:, 2] >= 0).all()
    np.testing.assert_array_equal(hemi[:, :2], sphere[:, :2])
    np.testing.assert_array_equal(hemi[:, 2], np.abs(sphere[:, 2]))
    scale = 0.1 + 0.9 * (np.arange(samples) / samples) ** 2
    assert (np.linalg.norm(hemi, axis=1) <= scale * (1 + 1e-6)).all()
    np.testing.assert_array_equal(noise, noise_sphere)
    np.testing.assert_allclose(np.linalg.norm(noise, axis=1), 1.0, atol=1e-6)
    assert (noise[:, 2] == 0).all() and len(np.unique(noise, axis=0)) == 16
    np.testing.assert_array_equal(none, np.tile(np.float32([1, 0, 0]), (16, 1)))


# ---------------------------------------------------------------- closed forms on an open plane

PLANE_HEIGHT = 1.0  # the camera's distance to the plane y = 0


@pytest.fixture(scope="module")
def plane_frame(_gl_context):
    """A 100 x 100 plane seen from (0, H, H) looking at the origin: 45 degrees down, every pixel a hit.

    The normals are replaced by the exact view-space normal of the plane (the rasterized ones agree
    to 5e-8). Depth is constant along rows (no roll), so a sample's texel holds the plane's depth at
    the sample's own projection to within one row step, delta.
    """
    scene = scene_from_dict(
        {
            "name": "open_plane",
            "objects": [{"shape": "plane", "size": [100, 100]}],
            "cameras": [
                {
                    "name": "down45",
                    "eye": [0, PLANE_HEIGHT, PLANE_HEIGHT],
                    "target": [0, 0, 0],
                    "fov_y": 45,
                    "resolution": [256, 192],
                }
            ],
        }
    )
    frame = _frame(_gl_context, scene, scene.camera())
    g = frame.gbuffer
    assert g.mask.all()
    normal = frame.camera.directions_to_view(np.array([[0.0, 1.0, 0.0]]))[0].astype(np.float32)
    frame.gbuffer = dataclasses.replace(g, view_normal=np.broadcast_to(normal, g.view_normal.shape).copy())
    yield frame
    frame.release()


def _plane_bounds(frame: Frame, params: dict) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Bounds on A from the geometry of a plane, and the pixels whose kernel stays on screen.

    A kernel point k at signed distance h = -R k_z below the plane (R |k| < H) lies, along its own
    view ray, behind the plane by the depth gap g = z_s h / (H + h), z_s its view depth, within
    z_P +- R |k| (the eye is at distance H from the plane; g < 0 above it). It is occluded when the
    stored depth is below z_s - bias, and the stored depth is the plane's along its ray to within
    delta (one row step). So it is certainly occluded if min g > bias + delta and certainly open
    if max g < bias - delta; with the range check off (weights 1) and every sample on screen,
    1 - #possibly/N <= A <= 1 - #certainly/N.
    """
    assert frame.gbuffer.view_depth is not None  # SSAOMethod.channels names it, so every frame here has it
    z = frame.gbuffer.view_depth.astype(np.float64)
    delta = float(np.abs(np.diff(z, axis=0)).max())
    kernel, _ = ssao_constants(params)
    radius, bias, n = params["radius"], params["bias"], params["samples"]
    k = kernel.astype(np.float64)
    reach = radius * np.linalg.norm(k, axis=1)
    h = -radius * k[:, 2]
    assert reach.max() < PLANE_HEIGHT
    depth_lo, depth_hi = z[..., None] - reach, z[..., None] + reach
    factor = h / (PLANE_HEIGHT + h)
    gap_min = np.where(h > 0, depth_lo, depth_hi) * factor
    gap_max = np.where(h > 0, depth_hi, depth_lo) * factor
    lower = 1.0 - (gap_max > bias - delta).sum(axis=-1) / n
    upper = 1.0 - (gap_min > bias + delta).sum(axis=-1) / n
    reach_px = reach.max() * frame.camera.focal_px / (z - reach.max())
    rows, cols = np.mgrid[0 : z.shape[0], 0 : z.shape[1]]
    on_screen = ((rows - reach_px > 0) & (rows + reach_px < z.shape[0] - 1) & (cols - reach_px > 0)) & (
        cols + reach_px < z.shape[1] - 1
    )
    return lower, upper, on_screen


@pytest.mark.parametrize("range_check", [True, False])
@pytest.mark.parametrize("noise", ["4x4", "none"])
def test_open_plane_reads_one_with_the_hemisphere_kernel(ctx, plane_frame, noise, range_check):
    """Closed form (docs/definition.md, "The AO definition and the ground truth"): an open plane has A = 1. Every hemisphere point lies on or above
    the plane (depth gap <= 0), so none can pass the depth test once the bias exceeds the texel
    quantization delta (checked here: 0.018 < 0.025). A flipped sample would cost 1/64."""
    given = {"kernel": "hemisphere", "samples": 64, "radius": 0.25, "bias": 0.025, "noise": noise}
    params = SSAOMethod.resolve({**given, "range_check": range_check})
    z = plane_frame.gbuffer.view_depth
    assert np.abs(np.diff(z, axis=0)).max() < params["bias"]
    # the lower bound holds with the range check (weights <= 1) and off-screen samples (open) too
    lower, _, _ = _plane_bounds(plane_frame, params)
    assert (lower == 1.0).all()
    a = render(SSAOMethod(), plane_frame, params)
    assert np.abs(a - 1.0).max() <= 1e-3


@pytest.mark.parametrize("bias", [0.025, 0.0])
def test_open_plane_with_the_sphere_kernel_reads_about_one_half(ctx, plane_frame, bias):
    """Closed form: half the sphere kernel lies below the plane (the points with k_z < 0: 0.55 of
    them for seed 0 and N = 256, 0.5 in expectation), and a point below the plane is occluded once
    its depth gap passes the bias. As (bias + delta) / R -> 0, A -> 1 - #(k_z < 0) / N = 0.45; at
    finite bias, points near P (the kernel's scale puts many there) sit inside the bias and read
    open. _plane_bounds gives the per-pixel interval; with bias 0 the mean is within 0.02 of 0.45.
    Measured (llvmpipe): mean 0.750 on the tested pixels at bias 0.025, 0.455 at bias 0."""
    params = SSAOMethod.resolve(
        {"kernel": "sphere", "samples": 256, "radius": 0.25, "bias": bias, "range_check": False}
    )
    kernel, _ = ssao_constants(params)
    below = float((kernel[:, 2] < 0).mean())
    # a binomial(256, 1/2) fraction lies within 3 sigma = 0.094 of 1/2 unless the kernel is lopsided
    assert abs(below - 0.5) < 3 * 0.5 / np.sqrt(256)
    lower, upper, on_screen = _plane_bounds(plane_frame, params)
    assert on_screen.sum() > 0.25 * on_screen.size
    a = render(SSAOMethod(), plane_frame, params)
    assert (a[on_screen] >= lower[on_screen] - 1e-6).all() and (a[on_screen] <= upper[on_screen] + 1e-6).all()
    assert (upper[on_screen] < 1.0).all()
    if bias == 0.0:
        assert abs(a[on_screen].mean() - (1.0 - below)) < 0.02


# ---------------------------------------------------------------- robustness


def _scene_cameras():
    for path in sorted(SCENES.glob("*.yaml")):
        scene = load_scene(path)
        for cam in scene.cameras:
            yield pytest.param(scene, cam, id=f"{path.stem}-{cam.name}")


@pytest.mark.parametrize(("scene", "camera"), list(_scene_cameras()))
def test_every_shipped_scene_is_finite_and_in_range(ctx, scene, camera):
    """Every hit pixel finite in [0, 1] and every background pixel NaN, for each kernel and noise mode,
    at the definition's radius and at a screen-sized one (4: samples off-screen and behind the camera)."""
    frame = _frame(ctx, scene, dataclasses.replace(camera, resolution=(64, 48)))
    try:
        mask = frame.gbuffer.mask
        assert mask.any()
        for kernel in ("hemisphere", "sphere"):
            for noise in ("none", "4x4"):
                for radius in (DEFINITION.radius, 4.0):
                    a = render(SSAOMethod(), frame, {"kernel": kernel, "noise": noise, "radius": radius})
                    hit = a[mask]
                    assert np.isfinite(hit).all() and (hit >= 0).all() and (hit <= 1).all(), (kernel, noise, radius)
                    assert np.isnan(a[~mask]).all()
    finally:
        frame.release()


def test_nan_and_inf_texels_and_zero_normals_do_not_spread(ctx, frames):
    """Broken texels spread over the floor and the sphere (NaN, +-inf, negative and beyond-far depths;
    zero, NaN and infinite normals): every hit pixel stays finite in [0, 1], the broken-depth pixels
    read 1 (nothing is known there), and the shader still matches the oracle, which applies the rules
    of the method's docstring (depth outside (0, far] is background; a zero or non-finite normal is
    the view direction)."""
    base = frames["sphere_on_plane"]
    g = base.gbuffer
    depth, normal = g.view_depth.copy(), g.view_normal.copy()
    hits = np.argwhere(g.mask)
    picks = hits[np.linspace(0, len(hits) - 1, 12).astype(int)]
    huge = np.finfo(np.float32).max  # finite, so it reaches the texture as it is: beyond the far plane
    values = [np.nan, np.inf, -np.inf, huge, -1.0, np.nan]
    broken_depth = {tuple(p): v for p, v in zip(picks[:6], values, strict=True)}
    for (i, j), v in broken_depth.items():
        depth[i, j] = v
    for (i, j), v in zip(picks[6:], [0.0, np.nan, np.inf, 0.0, np.nan, np.inf], strict=True):
        normal[i, j] = v
    frame = Frame(
        base.scene, base.camera, dataclasses.replace(g, view_depth=depth, view_normal=normal), DEFINITION, ctx
    )
    try:
        for given in ({}, {"kernel": "sphere", "noise": "none", "radius": 2.0}):
            a = render(SSAOMethod(), frame, given)
            hit = a[g.mask]
            assert np.isfinite(hit).all() and (hit >= 0).all() and (hit <= 1).all()
            for p in broken_depth:
                assert a[p] == 1.0
            # the pixels whose samples land on broken texels, the broken pixels' neighbours among them
            _compare(frame, given)
    finally:
        frame.release()


@pytest.mark.parametrize("radius", [1e30, float("inf")])
def test_huge_radii_stay_finite(ctx, frames, radius):
    """The declaration allows any radius > 0 (inf included): samples at infinity are off-screen, open."""
    frame = frames["groove"]
    a = render(SSAOMethod(), frame, {"radius": radius})
    hit = a[frame.gbuffer.mask]
    assert np.isfinite(hit).all() and (hit >= 0).all() and (hit <= 1).all()


@pytest.mark.parametrize(
    ("given", "needle"),
    [
        ({"samples": 0}, "outside its range [1, 256]"),
        ({"samples": "eight"}, "must be int"),
        ({"radius": -1.0}, "outside its range (0, inf]"),  # inf allowed
        ({"bias": float("nan")}, "must be a number, got NaN"),
        ({"kernel": "cube"}, "not one of its choices; they are: hemisphere, sphere"),
        ({"noise": "blue"}, "not one of its choices; they are: none, 4x4"),
    ],
)
def test_bad_parameters_are_refused_naming_method_and_parameter(ctx, frames, given, needle):
    (name,) = given
    with pytest.raises(ParamError, match="method 'ssao'") as info:
        render(SSAOMethod(), frames["groove"], given)
    assert f"parameter {name!r}" in str(info.value) and needle in str(info.value)


# ---------------------------------------------------------------- the bias follows the scene


def _calibrated_errors_at_scale(
    ctx, scale: float, samples=(8, 32, 128), bias_per_radius=None, texel_plane=True
) -> list[float]:
    """Calibrated RMSE (aobench.metrics.calibrated_metrics: SSAO is an obscurance) of SSAO on the stress
    suite's sphere_on_plane scaled by ``scale`` (aobench.stress.scenes.transformed, as the scale
    invariance builds it) with R = scale, per sample count, mean of 3 seeds; reference: the path tracer
    at mean standard error 0.005."""
    from aobench.metrics import calibrated_metrics
    from aobench.reference import trace_reference
    from aobench.stress.scenes import sphere_on_plane, transformed

    view = transformed(sphere_on_plane(resolution=(96, 72)), scale=scale)
    definition = AODefinition(scale)
    ref = trace_reference(view.scene, view.camera, definition, target_stderr=0.005)
    frame = make_frame(view.scene, view.camera, definition, SSAOMethod.channels, ctx)
    mask = frame.gbuffer.mask & ref.mask
    extra = {"texel_plane": texel_plane}
    if bias_per_radius is not None:
        extra["bias"] = bias_per_radius * scale
    out = []
    for n in samples:
        errors = [
            calibrated_metrics(render(SSAOMethod(), frame, {"samples": n, "seed": s, **extra}), ref.accessibility, mask)[
                "rmse_calibrated"
            ]
            for s in range(3)
        ]
        out.append(float(np.mean(errors)))
    frame.release()
    return out


def test_the_default_bias_is_a_fraction_of_the_radius():
    """The declared default: 0.1 R, so at R = 0.02 it is 0.002 (the former fixed 0.025 exceeded R)."""
    assert SSAOMethod.resolve({}, AODefinition(0.02))["bias"] == pytest.approx(0.002)
    assert SSAOMethod.resolve({}, AODefinition(50.0))["bias"] == pytest.approx(5.0)
    assert SSAOMethod.resolve({"bias": 0.3}, AODefinition(0.02))["bias"] == 0.3


def test_the_default_error_does_not_rise_with_samples_at_scale_0_02(ctx):
    """sphere_on_plane at x 0.02 with R = 0.02: with the default bias the calibrated error at 8, 32 and
    128 samples never rises. Measured (llvmpipe, 96 x 72): 0.0374, 0.0333, 0.0311 (0.0396, 0.0371,
    0.0342 with texel_plane off)."""
    errors = _calibrated_errors_at_scale(ctx, 0.02)
    print("default bias:", [round(e, 4) for e in errors])
    assert errors[0] >= errors[1] >= errors[2], errors


def test_a_bias_of_a_fortieth_of_the_radius_lets_the_error_rise_without_the_texel_plane(ctx):
    """Why a bias tied to R alone is not enough: with texel_plane off (each sample against its texel's
    depth only), 0.025 R (the former 0.025 at R = 1) shades open floor seen at grazing angles more as
    samples grow, and the calibrated error rises from 8 to 128 samples (measured 0.0428, 0.0442,
    0.0443; the test above would catch it). The cause is the texel's depth step, not the bias: see the
    next test."""
    errors = _calibrated_errors_at_scale(ctx, 0.02, bias_per_radius=0.025, texel_plane=False)
    print("0.025 R, texel_plane off:", [round(e, 4) for e in errors])
    assert errors[2] > errors[0], errors


def test_with_the_texel_plane_even_a_fortieth_of_the_radius_does_not_rise(ctx):
    """The same sweep with texel_plane on (the default): the floor's own texels no longer occlude
    samples above it, and the calibrated error falls with samples at 0.025 R too. Measured (llvmpipe,
    96 x 72): 0.0367, 0.0325, 0.0302."""
    errors = _calibrated_errors_at_scale(ctx, 0.02, bias_per_radius=0.025)
    print("0.025 R:", [round(e, 4) for e in errors])
    assert errors[0] >= errors[1] >= errors[2], errors
