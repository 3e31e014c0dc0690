"""The ground-truth integrator against closed forms (docs/definition.md, "The AO definition and the ground truth"), against Mitsuba's own path
tracer, and the statistics of its hemisphere sampling."""

from __future__ import annotations

import dataclasses
import json
import math
import warnings

import numpy as np
import pytest
from scipy import stats

from aobench.cli import main
from aobench.definition import FALLOFFS, WEIGHTINGS, AODefinition
from aobench.mitsuba import primary_hits
from aobench.reference import load_reference, trace_reference
from aobench.reference.integrator import NoGeometryWarning
from aobench.scene import load_scene, scene_from_dict
from tests.imagetools import edge_pixels


def _z_checks(estimate, stderr, expected, label, spread=False, bias=0.0):
    """The acceptance rule: >= 99% of pixels within 4 standard errors of the expected value, and the
    mean error within 3 standard errors (of the mean) of zero, or of ``bias``, a bound on the known
    departures of the scene from its closed form (_dome_bias). With ``spread``, the claimed standard
    errors are also calibrated: the standard deviation of z = error / stderr lies in [0.85, 1.2] (1 for
    exact errors; sqrt(15/13) = 1.07 for a t distribution with the 15 degrees of freedom of 16 passes)."""
    err = estimate - expected
    z = np.abs(err) / stderr
    within = float(np.mean(z < 4))
    se_mean = float(np.sqrt(np.sum(stderr**2)) / err.size)
    z_sd = float(np.std(err / stderr))
    print(
        f"{label}: {err.size} pixels, {within:.4f} within 4 se, mean error {err.mean():+.2e} (se {se_mean:.1e}), "
        f"z spread {z_sd:.3f}"
    )
    assert within >= 0.99, label
    assert abs(err.mean()) <= 3 * se_mean + bias, label
    if spread:
        assert 0.85 <= z_sd <= 1.2, label


# ---------------------------------------------------------------- closed forms


def test_open_plane_reads_exactly_one():
    """Closed form: nothing within R of an open plane, so A = 1 for every falloff and weighting."""
    scene = scene_from_dict(
        {
            "objects": [{"shape": "plane", "size": [50, 50]}],
            "cameras": [{"name": "c", "eye": [0.3, 2, 3], "target": [0, 0, 0], "resolution": [32, 24], "far": 50}],
        }
    )
    for falloff in FALLOFFS:
        for weighting in WEIGHTINGS:
            r = trace_reference(scene, scene.camera(), AODefinition(1.0, falloff, weighting), max_spp=64)
            assert r.mask.all()
            assert np.all(r.accessibility == 1.0), (falloff, weighting)


DOME = {"radius": 1.0, "sections": 1024, "rings": 256}  # the dome of dome_scene
DOME_EYE, DOME_FOV = 0.5, 0.5  # its camera: height above the floor, field of view (degrees)


def _dome_bias(result, definition: AODefinition, scale: float = 1.0) -> float:
    """A bound on |mean A - closed form| from the dome's known geometric departures, each a shift of
    the hit distance d: the AO ray's origin offset by its rule (estimator.ray_offset: OFFSET_POINT
    times max|p|, the eye's height, plus OFFSET_EDGE times the floor triangles' 8 sqrt 2 diagonal;
    the reference must not exceed it), the facets' sagitta (a cell's diagonal spans pi sqrt 2 / 1024
    of arc), and a pixel's offset s from the centre (|mean d - r| <= s^2 / 2r, dome_scene); times the
    largest slope of W (1/R linear, 2r/R^2 quadratic, 0 with no falloff or a dome beyond R)."""
    from aobench.reference.estimator import OFFSET_EDGE, OFFSET_POINT

    offset = (OFFSET_POINT * DOME_EYE * 1.0001 + OFFSET_EDGE * 8 * math.sqrt(2)) * scale
    assert result.max_offset_over_r * definition.radius <= offset  # the rule, not a larger offset
    r, big_r = DOME["radius"] * scale, definition.radius
    if r >= big_r or definition.falloff == "none":
        return 0.0
    s_max = DOME_EYE * scale * math.tan(math.radians(DOME_FOV / 2)) * math.sqrt(2)
    shift = offset + r * (1 - math.cos(math.pi * math.sqrt(2) / 1024)) + s_max**2 / (2 * r)
    slope = 1 / big_r if definition.falloff == "linear" else 2 * (r + shift) / big_r**2
    return shift * slope


@pytest.fixture(scope="module")
def dome_scene():
    """The floor under a finely tessellated dome of radius 1 (sagitta below 5e-6), seen from inside
    looking straight down at its centre through a 0.5 degree field. At offset s from the centre the
    hit distance along w is -p.w + sqrt((p.w)^2 + r^2 - s^2), whose mean over the hemisphere is
    r - k s^2 / r to second order (k = 3/8 cosine-weighted, 1/3 uniform; p.w has mean 0 and mean
    square s^2/4 or s^2/3): every pixel lies within 0.0031 of the centre, so linear falloff reads
    at most 2e-6 below r / R, a third of the mean's standard error at the tests' target (a 2 degree
    field put the mean 9.5e-6 below it, 1.6 standard errors, enough to fail the mean test by chance)."""
    return scene_from_dict(
        {
            "objects": [
                {"shape": "plane", "size": [8, 8]},
                {"shape": "dome", **DOME},
            ],
            "cameras": [
                {
                    "name": "down",
                    "eye": [0, DOME_EYE, 0],
                    "target": [0, 0, 0],
                    "up": [0, 0, -1],
                    "fov_y": DOME_FOV,
                    "resolution": [16, 16],
                    "near": 0.01,
                    "far": 10,
                }
            ],
        }
    )


@pytest.mark.parametrize("weighting", WEIGHTINGS)
@pytest.mark.parametrize(
    ("falloff", "radius", "expected"),
    [
        ("none", 2.0, 0.0),  # every direction hits within R: A = 1 - W(r) = 0
        ("linear", 2.0, 0.5),  # A = r / R
        ("quadratic", 2.0, 0.25),  # A = 1 - (1 - r^2 / R^2) = r^2 / R^2
        ("linear", 0.5, 1.0),  # the dome lies beyond R: nothing counts
    ],
)
def test_floor_under_a_dome(dome_scene, falloff, radius, expected, weighting):
    """docs/definition.md, "The AO definition and the ground truth": at the centre of the floor under a dome of radius r < R, every direction
    hits at distance r, so A = 1 - W(r), for either weighting."""
    definition = AODefinition(radius, falloff, weighting)
    r = trace_reference(dome_scene, dome_scene.camera(), definition, target_stderr=0.001)
    assert r.mask.all()
    label = f"dome {falloff} R={radius} {weighting} (bias bound {_dome_bias(r, definition):.1e})"
    _z_checks(r.accessibility[r.mask], r.stderr[r.mask], expected, label, bias=_dome_bias(r, definition))
    # The geometric departures from the closed form (tessellation, ray offset, s^2) are smooth, the same
    # in every pixel, and tiny. Apart from them a pixel can lose a sample or two to Embree's ray-triangle
    # test, which is not watertight: about 1e-5 of the rays pass between the dome's triangles (measured,
    # falloff none, R = 2: 3 of 262144 with seed 0, 1 of 262144 with Mitsuba's own spawn_ray offset),
    # each moving its pixel by 1/N.
    err = np.abs(r.accessibility - expected)
    assert np.median(err) < 2e-4 and np.max(err) <= 2e-4 + 2.0 / r.spp.max()


@pytest.fixture(scope="module")
def sphere_scene():
    """A unit icosphere (subdivision 7, sagitta about 1e-5) resting on a floor, seen from above."""
    height = 10.0
    return scene_from_dict(
        {
            "objects": [
                {"shape": "plane", "size": [200, 200]},
                {"shape": "sphere", "radius": 1.0, "subdivisions": 7, "transform": {"translate": [0, 1, 0]}},
            ],
            "cameras": [
                {
                    "name": "top",
                    "eye": [0, height, 0],
                    "target": [0, 0, 0],
                    "up": [0, 0, -1],
                    "fov_y": float(2 * np.degrees(np.arctan(7 / height))),
                    "resolution": [64, 64],
                    "near": 0.1,
                    "far": 100,
                }
            ],
        }
    )


def _floor_pixels(camera, sphere_radius=1.0, margin=0.05):
    """Floor points seen by each pixel (closed-form ray-plane intersection) and a mask of pixels whose
    ray passes the sphere by more than ``margin`` (so silhouettes are not tested)."""
    eye = np.asarray(camera.eye)
    d = camera.pixel_rays() @ camera.view_matrix[:3, :3]
    d /= np.linalg.norm(d, axis=-1, keepdims=True)
    t = eye[1] / -d[..., 1]
    p = eye + t[..., None] * d
    s = np.hypot(p[..., 0], p[..., 2])
    o = eye - np.array([0, sphere_radius, 0])
    b = d @ o
    miss_distance = np.sqrt(np.maximum(o @ o - b * b, 0.0))
    return s, miss_distance > sphere_radius + margin


@pytest.mark.parametrize("weighting", WEIGHTINGS)
def test_floor_beside_a_sphere(sphere_scene, weighting):
    """docs/definition.md, "The AO definition and the ground truth": a floor point at distance s from the contact point of a sphere of radius r,
    no falloff, R beyond the scene: with d = sqrt(s^2 + r^2), uniform A = s/d, cosine A = 1 - (r/d)^3
    (the solid angle and the projected solid angle of the sphere's tangent cone)."""
    cam = sphere_scene.camera()
    r = trace_reference(sphere_scene, cam, AODefinition(1e4, "none", weighting))
    s, floor = _floor_pixels(cam)
    d = np.sqrt(s**2 + 1.0)
    expected = s / d if weighting == "uniform" else 1.0 - (1.0 / d) ** 3
    tested = floor & r.mask
    assert tested.sum() > 3000
    _z_checks(r.accessibility[tested], r.stderr[tested], expected[tested], f"sphere on plane {weighting}", spread=True)
    assert r.mean_stderr <= 0.002


# ---------------------------------------------------------------- Mitsuba's own path tracer


def _white_sky_scene(scene, camera):
    from aobench.mitsuba import mitsuba_scene

    white = {"type": "twosided", "bsdf": {"type": "diffuse", "reflectance": {"type": "rgb", "value": 1.0}}}
    env = {"env": {"type": "constant", "radiance": {"type": "rgb", "value": 1.0}}}
    return mitsuba_scene(scene, camera, bsdf=white, extra=env)


def _path_traced_cosine_ao(ms, camera, spp=4096, batch=512):
    """Mitsuba's `path` integrator (max_depth 2) in a constant environment of radiance 1 with white
    two-sided diffuse surfaces, driven with the same pixel-centre rays: its radiance is the
    cosine-weighted accessibility with no falloff and infinite R (docs/definition.md, "The AO definition and the ground truth"). Per-pixel mean
    and standard error of its independent samples."""
    import drjit as dr
    import mitsuba as mi

    from aobench.mitsuba.hits import pixel_centre_rays

    integrator = mi.load_dict({"type": "path", "max_depth": 2})
    rays = pixel_centre_rays(ms, camera)
    n = camera.width * camera.height
    total, total_sq = np.zeros(n), np.zeros(n)
    for b in range(spp // batch):
        idx = dr.arange(mi.UInt32, n * batch) // batch
        ray = mi.RayDifferential3f(dr.gather(mi.Ray3f, rays, idx))
        sampler = mi.load_dict({"type": "independent"})
        sampler.seed(1000 + b, n * batch)
        spec, _, _ = integrator.sample(ms, sampler, ray)
        v = np.asarray(spec[0], dtype=np.float64).reshape(n, batch)
        total += v.sum(axis=1)
        total_sq += (v * v).sum(axis=1)
    mean = total / spp
    var = np.maximum(total_sq / spp - mean**2, 0.0) * spp / (spp - 1)
    return mean.reshape(camera.height, camera.width), np.sqrt(var / spp).reshape(camera.height, camera.width)


@pytest.mark.parametrize("name", ["cornell", "sphere_on_plane"])
def test_agrees_with_mitsubas_path_integrator(scene_dir, name):
    scene = load_scene(scene_dir / f"{name}.yaml")
    cam = dataclasses.replace(scene.camera(), resolution=(96, 72))
    # One Mitsuba scene for both, so both trace the same BVH: the Cornell box's meshes leave
    # cracks along some edges, and two BVH builds may send a pixel-centre ray on either side.
    ms = _white_sky_scene(scene, cam)
    ours = trace_reference(scene, cam, AODefinition(1e4, "none", "cosine"), target_stderr=0.002, mi_scene=ms)
    theirs, theirs_se = _path_traced_cosine_ao(ms, cam)
    # Pixels on a crease or silhouette are left out: there the pixel centre's hit lies within float
    # rounding of a second surface (the Cornell box's floor meets a wall at x = 1 - 1.2e-7), and the
    # AO of such a point depends on sub-ulp details of each renderer's ray offsets.
    hits = primary_hits(scene, cam, ms)
    m = ours.mask & ~edge_pixels(hits["view_normal"], masks=(hits["mask"],), crease_deg=30.0)
    left_out = int((ours.mask & ~m).sum())
    print(f"{name}: {left_out} crease or silhouette pixels of {int(ours.mask.sum())} left out")
    assert left_out < 0.25 * ours.mask.sum()  # creases are two pixels wide at 96 x 72 (one on each side)
    combined = np.sqrt(ours.stderr[m] ** 2 + theirs_se[m] ** 2)
    _z_checks(ours.accessibility[m] - theirs[m], combined, 0.0, f"{name} against Mitsuba's path integrator")


# ---------------------------------------------------------------- sampling


def _directions(weighting, pixels, samples_per_pixel, seed=0):
    import drjit as dr
    import mitsuba as mi

    from aobench.reference.sampling import hemisphere, unit_square
    from aobench.runtime import select_mitsuba_variant

    select_mitsuba_variant()
    j = dr.arange(mi.UInt32, pixels * samples_per_pixel)
    d = hemisphere(unit_square(j % samples_per_pixel, j // samples_per_pixel, mi.UInt32(seed)), weighting)
    return np.stack([np.asarray(d.x), np.asarray(d.y), np.asarray(d.z)], axis=1)


@pytest.mark.parametrize("weighting", WEIGHTINGS)
def test_hemisphere_directions_follow_their_density(weighting):
    """Chi-square test over 10 x 10 equal-probability cells of (F(cos theta), phi): uniform in solid
    angle has P(cos theta < c) = c, cosine-weighted has P(cos theta < c) = c^2. One sample per pixel
    over 200000 pixels: the per-pixel rotations make these independent uniform points."""
    d = _directions(weighting, 200_000, 1)
    assert np.all(d[:, 2] >= 0) and np.allclose(np.linalg.norm(d, axis=1), 1, atol=1e-6)
    cdf = d[:, 2] if weighting == "uniform" else d[:, 2] ** 2
    phi = (np.arctan2(d[:, 1], d[:, 0]) + 2 * np.pi) % (2 * np.pi) / (2 * np.pi)
    counts, _, _ = np.histogram2d(cdf, phi, bins=10, range=[[0, 1], [0, 1]])
    chi2, p = stats.chisquare(counts.ravel())
    print(f"{weighting}: chi2 {chi2:.1f} on 99 dof, p = {p:.3f}")
    assert p > 1e-3
    # first moment: E[cos theta] = 1/2 (uniform), 2/3 (cosine); MC error about 0.3 / sqrt(2e5) = 7e-4
    assert abs(d[:, 2].mean() - (0.5 if weighting == "uniform" else 2 / 3)) < 5e-3


def test_samples_within_a_pixel_are_low_discrepancy():
    """The R2 points of one pixel integrate E[cos theta] = 1/2 far better than independent samples:
    with 1024 points every one of 64 pixels errs by less than 1.5e-3, where independent sampling's
    standard error is 0.29 / 32 = 9e-3 (so about a third of its pixels would err by more)."""
    d = _directions("uniform", 64, 1024).reshape(64, 1024, 3)
    errors = np.abs(d[..., 2].mean(axis=1) - 0.5)
    print(f"R2 error in E[cos theta], 1024 points: max {errors.max():.1e}, rms {np.sqrt(np.mean(errors**2)):.1e}")
    assert errors.max() < 1.5e-3, errors


# ---------------------------------------------------------------- implementation properties


def test_batching_does_not_change_the_result(scene_dir):
    """Tiles of the AO passes (ray_budget) are a memory bound only: the same bits with tiny batches."""
    scene = load_scene(scene_dir / "groove.yaml")
    cam = dataclasses.replace(scene.camera(), resolution=(40, 30))
    definition = AODefinition(1.0, "linear", "cosine")
    a = trace_reference(scene, cam, definition, max_spp=64)
    b = trace_reference(scene, cam, definition, max_spp=64, ray_budget=100)
    for field in ("accessibility", "stderr", "spp", "mask"):
        np.testing.assert_array_equal(getattr(a, field), getattr(b, field))


def test_only_hit_pixels_are_traced_and_the_mask_matches_the_gbuffer(ctx, scene_dir):
    from aobench.gbuffer import render_gbuffer

    scene = load_scene(scene_dir / "sphere_on_plane.yaml")
    cam = dataclasses.replace(scene.camera(), resolution=(64, 48))
    r = trace_reference(scene, cam, AODefinition(), max_spp=32, spp_per_pass=8, min_passes=4)
    g = render_gbuffer(ctx, scene, cam, ("view_depth",))
    np.testing.assert_array_equal(r.mask, g.mask)
    # certified pixels (nothing within R on their open side) trace no AO rays
    assert 0 < r.certified_pixels < r.mask.sum() and not r.certified[~r.mask].any()
    assert r.rays == (r.mask & ~r.certified).sum() * r.passes * r.spp_per_pass
    assert np.all(r.spp[r.certified] == 0) and np.all(r.stderr[r.certified] == 0)
    assert np.all(np.isnan(r.accessibility[~r.mask])) and np.all(r.spp[~r.mask] == 0)
    assert np.all(np.isfinite(r.accessibility[r.mask]))


def test_mitsuba_plugin_computes_the_same_definition(dome_scene):
    """`aobench_ao` in mi.render: the dome's closed form (linear falloff, R = 2: A = 0.5)."""
    import mitsuba as mi

    from aobench.mitsuba import mitsuba_scene
    from aobench.reference.plugin import register_mitsuba_plugin
    from aobench.runtime import select_mitsuba_variant

    register_mitsuba_plugin(select_mitsuba_variant())
    ms = mitsuba_scene(dome_scene, dome_scene.camera())
    integrator = mi.load_dict({"type": "aobench_ao", "radius": 2.0, "falloff": "linear", "weighting": "cosine"})
    image = np.asarray(mi.render(ms, integrator=integrator, spp=16))[..., 0]
    assert np.max(np.abs(image - 0.5)) < 2e-4


def test_a_camera_that_sees_nothing_gives_an_empty_mask_and_a_warning():
    scene = scene_from_dict(
        {
            "objects": [{"shape": "box"}],
            "cameras": [{"name": "away", "eye": [0, 0, 5], "target": [0, 0, 10], "resolution": [16, 12]}],
        }
    )
    with pytest.warns(NoGeometryWarning, match="sees no geometry"):
        r = trace_reference(scene, scene.camera(), AODefinition())
    assert not r.mask.any() and np.all(np.isnan(r.accessibility)) and r.rays == 0


# ---------------------------------------------------------------- CLI


def test_reference_cli_writes_the_arrays_and_metadata(tmp_path, scene_dir, capsys):
    out = tmp_path / "ref.npz"
    args = [
        "reference",
        str(scene_dir / "groove.yaml"),
        "--radius",
        "0.8",
        "--falloff",
        "quadratic",
        "--weighting",
        "cosine",
        "--target-stderr",
        "0.004",
        "--max-spp",
        "256",
        "--out",
        str(out),
    ]
    assert main(args) == 0
    assert "mean standard error" in capsys.readouterr().out
    ref = load_reference(out)
    meta = ref["metadata"]
    scene = load_scene(scene_dir / "groove.yaml")
    h, w = scene.camera().height, scene.camera().width
    assert ref["accessibility"].shape == (h, w) and ref["accessibility"].dtype == np.float32
    assert ref["stderr"].shape == ref["spp"].shape == ref["mask"].shape == (h, w)
    assert meta["definition"] == {"radius": 0.8, "falloff": "quadratic", "weighting": "cosine"}
    assert meta["scene_hash"] == scene.content_hash and meta["time_s"] > 0
    assert meta["mean_stderr"] <= 0.004 or meta["spp"] == 256
    assert json.loads(json.dumps(meta)) == meta


@pytest.mark.parametrize(
    ("extra", "needle"),
    [
        (["--radius", "0"], "radius must be a finite number > 0"),
        (["--radius", "-2"], "radius must be a finite number > 0"),
        (["--radius", "nan"], "radius must be a finite number > 0"),
        (["--falloff", "cubic"], "falloff must be one of"),
        (["--weighting", "phong"], "weighting must be one of"),
        (["--target-stderr", "0"], "--target-stderr must be > 0"),
        (["--target-stderr", "-1"], "--target-stderr must be > 0"),
        (["--camera", "nope"], "no camera named 'nope'"),
    ],
)
def test_reference_cli_bad_input(tmp_path, scene_dir, capsys, extra, needle):
    out = tmp_path / "ref.npz"
    assert main(["reference", str(scene_dir / "groove.yaml"), "--out", str(out), *extra]) == 1
    err = capsys.readouterr().err
    assert err.startswith("aobench: error:") and needle in err and "Traceback" not in err
    assert not out.exists()


def test_the_pathtraced_method_converges_to_the_reference(ctx, scene_dir):
    """`pathtraced` at increasing spp: its RMSE against a high-sample reference falls like 1/sqrt(spp)
    or faster (randomised QMC), and it passes the plugin contract."""
    from aobench.methods import discover, render
    from aobench.methods.api import make_frame
    from aobench.testing import assert_method_contract

    cls = discover(entry_points=False).get("pathtraced")
    assert_method_contract(cls, ctx)
    scene = load_scene(scene_dir / "groove.yaml")
    cam = dataclasses.replace(scene.camera(), resolution=(64, 48))
    definition = AODefinition(1.0, "linear", "uniform")
    ref = trace_reference(scene, cam, definition, target_stderr=0.0005)
    frame = make_frame(scene, cam, definition, cls.channels, ctx)
    method = cls()
    m = ref.mask & frame.gbuffer.mask
    rmse = [
        float(np.sqrt(np.nanmean((render(method, frame, {"spp": spp, "seed": 3})[m] - ref.accessibility[m]) ** 2)))
        for spp in (4, 16, 64)
    ]
    print("pathtraced rmse at 4, 16, 64 spp:", rmse)
    assert rmse[1] < rmse[0] / 1.8 and rmse[2] < rmse[1] / 1.8
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        frame.release()


@pytest.mark.parametrize("size", [1e5, 1e6, 1e8])
def test_a_huge_open_floor_reads_one(size):
    """Closed form: an open plane reads A = 1. Regression test for the stress suite's huge-triangle
    case: Embree intersects in float32 relative to the corners, so on a two-triangle floor of 1e5
    units or more the AO rays hit the floor they start from (error 0.2 to 0.6 before huge triangles
    were cut to the far plane plus R around the camera, aobench.mitsuba.scene._clip_to_reach)."""
    scene = scene_from_dict(
        {
            "objects": [{"shape": "plane", "size": [size, size]}],
            "cameras": [{"name": "c", "eye": [0.3, 2, 3], "target": [0, 0, 0], "resolution": [32, 24], "far": 50}],
        }
    )
    r = trace_reference(scene, scene.camera(), AODefinition(1.0, "linear", "cosine"), max_spp=64)
    assert r.mask.any()
    assert np.all(r.accessibility[r.mask] == 1.0)


# ---------------------------------------------------------------- the AO ray offset (docs/definition.md, "The AO definition and the ground truth")


def _crossing_occlusion(a, lo, hi, radius):
    """Closed form (one quadrature in azimuth): the fraction of uniform hemisphere directions from a floor
    point at distance ``a`` from the vertical plane x = 0 that cross that plane at a height in [lo, hi]
    above the ray origin within distance ``radius``.

    A direction at zenith angle theta and azimuth phi, with c = -cos(phi) > 0 towards the plane, reaches it
    after a horizontal run a / c, at height (a / c) cot(theta) and distance a / (c sin(theta)). So the
    height lies in [lo, hi] for cot(theta) in [lo c / a, hi c / a], and the distance is at most R for
    sin(theta) >= a / (R c); the uniform measure of cot(theta) in [x0, x1] is f(x1) - f(x0) with
    f(x) = cos(theta) = x / sqrt(1 + x^2), over 2 pi."""
    from scipy.integrate import quad

    def f(x):
        return x / np.sqrt(1.0 + x * x)

    def integrand(phi):
        c = -np.cos(phi)
        s = a / (radius * c)
        if s >= 1.0:
            return 0.0
        x0, x1 = max(lo, 0.0) * c / a, min(hi * c / a, np.sqrt(1.0 - s * s) / s)
        return f(x1) - f(x0) if x1 > x0 else 0.0

    return quad(integrand, np.pi / 2, 3 * np.pi / 2, limit=400, points=[np.pi])[0] / (2 * np.pi)


def _floor_points(camera, height=0.0):
    """World points where each pixel-centre ray meets the plane y = height (closed-form ray-plane hit)."""
    eye = np.asarray(camera.eye)
    d = camera.pixel_rays() @ camera.view_matrix[:3, :3]
    t = (height - eye[1]) / d[..., 1]
    return eye + t[..., None] * d


def _check_within_bracket(r, tested, low, high, label):
    """The reference lies within 4 of its standard errors of [low, high] on >= 99% of the tested pixels,
    and its mean within 3 standard errors of the mean of [mean(low), mean(high)]."""
    a, se = r.accessibility[tested], r.stderr[tested]
    lo, hi = low[tested], high[tested]
    within = float(np.mean((a >= lo - 4 * se) & (a <= hi + 4 * se)))
    se_mean = float(np.sqrt(np.sum(se**2)) / a.size)
    print(f"{label}: {a.size} px, mean {a.mean():.4f} in [{lo.mean():.4f}, {hi.mean():.4f}] (se {se_mean:.1e}), "
          f"{within:.3f} within 4 se, max offset/R {r.max_offset_over_r:.1e}")
    assert within >= 0.99, label
    assert lo.mean() - 3 * se_mean <= a.mean() <= hi.mean() + 3 * se_mean, label


def test_ao_rays_do_not_skip_a_fold_just_above_the_surface(tmp_path):
    """A non-manifold mesh: a floor, and folded over its left half a sheet h = 1e-4 above it, joined to
    the floor by a strip x = 0, 0 <= y <= h (three faces share the edge x = y = 0). A floor point at
    x = a > 0 is occluded (falloff none) by exactly the directions that cross x = 0 below h, so
    A = 1 - _crossing_occlusion(a, 0, h, R) (closed form). The ray origin sits ``offset`` above the floor,
    which moves the strip's top to h - offset: the offset may be at most h / 8, and the reference must lie
    between the closed forms for the origin heights 0 and h / 8. Mitsuba's spawn_ray (offset 1.8e-4 > h
    here) started every ray above the strip: mean 1.000 where the closed form is 0.892."""
    h = 1e-4
    (tmp_path / "fold.obj").write_text(
        "v -1 0 -1\nv 0 0 -1\nv 0 0 1\nv -1 0 1\nv 1 0 -1\nv 1 0 1\n"
        f"v 0 {h} -1\nv 0 {h} 1\nv -1 {h} -1\nv -1 {h} 1\n"
        "f 1 2 3\nf 1 3 4\nf 2 5 6\nf 2 6 3\nf 2 3 8\nf 2 8 7\nf 7 8 10\nf 7 10 9\n"
    )
    x0 = 2.5e-4
    scene = scene_from_dict(
        {
            "objects": [{"shape": "mesh", "path": "fold.obj"}],
            "cameras": [
                {
                    "name": "c",
                    "eye": [x0, 1, 0],
                    "target": [x0, 0, 0],
                    "up": [0, 0, -1],
                    "fov_y": float(2 * np.degrees(np.arctan(5e-5))),  # 40 px across x in [-2.5e-4, 7.5e-4]
                    "resolution": [40, 4],
                    "near": 0.01,
                    "far": 10,
                }
            ],
        },
        base_dir=tmp_path,
    )
    radius = 1.0
    r = trace_reference(scene, scene.camera(), AODefinition(radius, "none", "uniform"), target_stderr=0.003)
    x = _floor_points(scene.camera())[..., 0]
    tested = r.mask & (x > 2e-5)
    assert tested.sum() >= 100 and not r.certified[tested].any()
    allowed = h / 8
    assert r.max_offset_over_r * radius <= allowed
    ideal = np.vectorize(lambda a: 1.0 - _crossing_occlusion(a, 0.0, h, radius))(np.where(tested, x, 1.0))
    raised = np.vectorize(lambda a: 1.0 - _crossing_occlusion(a, 0.0, h - allowed, radius))(np.where(tested, x, 1.0))
    _check_within_bracket(r, tested, ideal, raised, "fold 1e-4 above a floor")


def test_ao_rays_do_not_jump_a_slot_far_from_the_camera():
    """An interior: a room 60 units wide, the camera 28 units from the floor point it looks at, and a
    wall x = 0 standing g = 2.5e-3 above the floor (a slot under it). A floor point at x = a > 0 is
    occluded (falloff none, R = 1: the room's other walls are farther) by the directions that cross
    x = 0 between g and the wall's top, A = 1 - _crossing_occlusion(a, g, top, R) (closed form); the
    ray origin at height ``offset`` moves the slot to g - offset: the offset may be at most g / 5, and the
    reference must lie between the closed forms for the origin heights 0 and g / 5. Mitsuba's spawn_ray
    (offset 2.6e-3 > g at 28 units) closed the slot: mean 0.504 where the closed form is 0.640."""
    g, top = 2.5e-3, 4.0 + 2.5e-3
    scene = scene_from_dict(
        {
            "objects": [
                {"shape": "box", "size": [60, 60, 60], "transform": {"translate": [0, 30, 0]}},
                {"shape": "plane", "size": [4, 3], "transform": {"rotate": [0, 0, 90], "translate": [0, 2 + g, 0]}},
            ],
            "cameras": [
                {
                    "name": "c",
                    "eye": [20, 20, 0],
                    "target": [2.5 * g, 0, 0],
                    "fov_y": 0.02,
                    "resolution": [8, 40],
                    "near": 1,
                    "far": 100,
                }
            ],
        }
    )
    cam = scene.camera()
    assert 27.5 < np.linalg.norm(np.asarray(cam.eye) - cam.target) < 28.5
    radius = 1.0
    r = trace_reference(scene, cam, AODefinition(radius, "none", "uniform"), target_stderr=0.003)
    x = _floor_points(cam)[..., 0]
    tested = r.mask & (x > 0.2 * g) & (x < 5 * g)
    assert tested.sum() >= 100 and not r.certified[tested].any()
    allowed = g / 5
    assert r.max_offset_over_r * radius <= allowed
    a = np.where(tested, x, 1.0)
    ideal = np.vectorize(lambda a: 1.0 - _crossing_occlusion(a, g, top, radius))(a)
    raised = np.vectorize(lambda a: 1.0 - _crossing_occlusion(a, g - allowed, top - allowed, radius))(a)
    _check_within_bracket(r, tested, np.minimum(ideal, raised), np.maximum(ideal, raised), "slot 2.5e-3 at 28 units")


def _solid_angle(p, tri):
    """Solid angle of the triangle ``tri`` (3 x 3) seen from each point of ``p`` (n x 3): Van Oosterom and
    Strackee, "The solid angle of a plane triangle", IEEE Trans. Biomed. Eng. 30(2), 1983."""
    a, b, c = (tri[k] - p for k in range(3))
    la, lb, lc = (np.linalg.norm(v, axis=1) for v in (a, b, c))
    det = np.abs(np.einsum("ij,ij->i", a, np.cross(b, c)))
    dot = np.einsum("ij,ij->i", a, b) * lc + np.einsum("ij,ij->i", a, c) * lb + np.einsum("ij,ij->i", b, c) * la
    return 2.0 * np.arctan2(det, la * lb * lc + dot)


def _groove_pixels(camera, opening_deg, width, length):
    """Closed-form primary hits on the groove shape (aobench.scene.shapes.groove): each pixel ray against
    the two face rectangles; (hit points, face index 0 for +z, 1 for -z, -1 on a miss), and the faces."""
    half = np.radians(opening_deg) / 2
    y, z, lx = width * np.cos(half), width * np.sin(half), length / 2
    faces = [np.array([[-lx, 0, 0], [lx, 0, 0], [lx, y, sz * z], [-lx, y, sz * z]]) for sz in (1, -1)]
    eye = np.asarray(camera.eye)
    d = (camera.pixel_rays() @ camera.view_matrix[:3, :3]).reshape(-1, 3)
    best_t, face_of = np.full(len(d), np.inf), np.full(len(d), -1)
    for k, quad in enumerate(faces):
        e1, e2 = quad[1] - quad[0], quad[3] - quad[0]
        n = np.cross(e1, e2)
        t = ((quad[0] - eye) @ n) / (d @ n)
        q = eye + t[:, None] * d - quad[0]
        u, v = q @ e1 / (e1 @ e1), q @ e2 / (e2 @ e2)
        hit = (t > 0) & (u >= 0) & (u <= 1) & (v >= 0) & (v <= 1) & (t < best_t)
        best_t[hit], face_of[hit] = t[hit], k
    points = eye + np.where(np.isfinite(best_t), best_t, 0)[:, None] * d
    shape = camera.height, camera.width
    return points.reshape(*shape, 3), face_of.reshape(shape), faces


@pytest.mark.parametrize(
    ("scale", "opening", "distance", "fov"), [(1e-3, 45.0, 3.0, 12.0), (1.0, 45.0, 0.3, 0.15), (1.0, 120.0, 0.3, 0.15)]
)
def test_a_groove_matches_the_solid_angle_of_its_far_face(scale, opening, distance, fov):
    """Closed form: with falloff none and R beyond the whole groove, a point on one face (a plane, which
    cannot occlude itself) is occluded by exactly the solid angle Omega of the other face, which lies
    wholly above its plane: uniform A = 1 - Omega / (2 pi), Omega the sum of the two triangles' solid
    angles (_solid_angle). The camera looks into the crease from above: at scale 1e-3 from 3 widths
    (fov 12 degrees, 17% of the pixels within 0.05 widths of the crease), at scale 1 from 0.3 widths
    (fov 0.15 degrees, every pixel within 4e-4 widths). Mitsuba's spawn_ray started the rays of
    pixels near the crease behind the far face at scale 1e-3 (mean error +4.6e-2, 4% of the pixels
    within 4 se). At scale 1 the mean error must stay within 3 se (1.5e-4) of zero, well below the
    -5.2e-4 (45 degrees) and +1.7e-4 (120) an independent renderer measured for spawn_ray in its
    own setting; in this one spawn_ray's bias (-7.5e-5 and +3.0e-5) is below the noise too."""
    width, length = scale, 4 * scale
    scene = scene_from_dict(
        {
            "objects": [{"shape": "groove", "opening_deg": opening, "width": width, "length": length}],
            "cameras": [
                {
                    "name": "c",
                    "eye": [x * distance * scale for x in (1 / 30, 1, 1 / 60)],
                    "target": [0, 0, 0],
                    "up": [0, 0, -1],
                    "fov_y": fov,
                    "resolution": [48, 48],
                    "near": 0.01 * scale,
                    "far": 100 * scale,
                }
            ],
        }
    )
    cam = scene.camera()
    r = trace_reference(scene, cam, AODefinition(10 * scale, "none", "uniform"), target_stderr=0.002)
    points, face_of, faces = _groove_pixels(cam, opening, width, length)
    crease = np.abs(points[..., 2]) / scale
    tested = r.mask & (face_of >= 0) & (crease > 1e-4)
    assert tested.sum() > 1500 and np.mean(crease[tested] < 0.05) > 0.1
    print(f"pixels within 0.05 widths of the crease: {np.mean(crease[tested] < 0.05):.2f}")
    omega = np.zeros(face_of.shape)
    for k in (0, 1):
        on = tested & (face_of == k)
        far = faces[1 - k]
        omega[on] = _solid_angle(points[on], far[[0, 1, 2]]) + _solid_angle(points[on], far[[0, 2, 3]])
    expected = 1.0 - omega / (2 * np.pi)
    _z_checks(r.accessibility[tested], r.stderr[tested], expected[tested], f"groove {opening} x {scale:g} fov {fov}", spread=True)


def test_the_floor_under_a_dome_a_thousandth_the_size(dome_scene):
    """The dome's closed form (linear falloff, R = 2r: A = r / R = 0.5) with the scene, the camera and R
    scaled by 1e-3. Mitsuba's spawn_ray offset, 8.9e-5 at least, is 9% of r there (mean error -8.6e-3)."""
    from aobench.stress.scenes import View, transformed

    s = 1e-3
    small = transformed(View("dome", dome_scene, dome_scene.camera()), scale=s)
    definition = AODefinition(2.0 * s, "linear", "uniform")
    r = trace_reference(small.scene, small.camera, definition, target_stderr=0.001)
    assert r.mask.all()
    _z_checks(r.accessibility[r.mask], r.stderr[r.mask], 0.5, "dome x 1e-3", bias=_dome_bias(r, definition, s))
    assert np.median(np.abs(r.accessibility - 0.5)) < 2e-4


# ---------------------------------------------------------------- vertex normals


def _icosphere_pixels(camera, obj):
    """Closed-form primary hits on a mesh (every pixel ray against every triangle, Moller and Trumbore):
    the angle between the interpolated, renormalised vertex normal and the geometric normal at each hit,
    and the smallest barycentric coordinate (how close the hit lies to an edge); NaN on a miss."""
    eye = np.asarray(camera.eye)
    d = (camera.pixel_rays() @ camera.view_matrix[:3, :3]).reshape(-1, 3)
    v0, v1, v2 = (obj.vertices[obj.faces[:, k]] for k in range(3))
    e1, e2 = v1 - v0, v2 - v0
    pv = np.cross(d[:, None, :], e2[None])
    det = np.einsum("fk,pfk->pf", e1, pv)
    tv = eye - v0
    u = np.einsum("fk,pfk->pf", tv, pv) / det
    qv = np.cross(tv, e1)
    v = (d @ qv.T) / det
    t = np.einsum("fk,fk->f", e2, qv)[None] / det
    hit = (u >= 0) & (v >= 0) & (u + v <= 1) & (t > 0)
    t = np.where(hit, t, np.inf)
    f = np.argmin(t, axis=1)
    rows = np.arange(len(d))
    ok = np.isfinite(t[rows, f])
    b1, b2 = u[rows, f], v[rows, f]
    b = np.stack([1 - b1 - b2, b1, b2], axis=1)
    ns = np.einsum("pk,pkj->pj", b, obj.vertex_normals[obj.faces[f]])
    ns /= np.linalg.norm(ns, axis=1, keepdims=True)
    ng = np.cross(e1[f], e2[f])
    ng /= np.linalg.norm(ng, axis=1, keepdims=True)
    angle = np.arccos(np.clip(np.abs(np.einsum("pj,pj->p", ns, ng)), -1, 1))
    shape = camera.height, camera.width
    return np.where(ok, angle, np.nan).reshape(shape), np.where(ok, b.min(axis=1), np.nan).reshape(shape)


@pytest.mark.parametrize("weighting", WEIGHTINGS)
@pytest.mark.parametrize("certify", [False, True])
def test_directions_under_a_vertex_normal_surface_are_occluded(weighting, certify):
    """A coarse vertex-normal icosphere (subdivisions 1), alone, R = 0.05. It is convex, so no ray leaving
    a facet on its open side meets it again; the only occlusion is the surface itself, which blocks at
    distance 0 (W(0) = 1 for every falloff) the directions of the shading hemisphere (around the
    interpolated normal n_s) that lie under the facet (the plane of the geometric normal n_g). With a the
    angle between n_s and n_g, those directions form a lune of dihedral angle a:
    - uniform: the lune's solid angle is 2a of the hemisphere's 2 pi, so A = 1 - a / pi;
    - cosine: projected onto the disk around n_s, the boundary great circle is a half-ellipse of semi-axes
      1 and cos a, so the lune's projected area is pi / 2 - (pi / 2) cos a of the disk's pi, and
      A = 1 - (1 - cos a) / 2 = (1 + cos a) / 2.
    The angle a comes from a closed-form ray cast of every pixel against the triangles (_icosphere_pixels).
    Sampled (certify=False), the reference must match within its standard errors (the old rule, rays
    under the facet sent through it, read 0.984 on average where this reads 0.948); certified (no
    geometry within R on the open side), it must read the closed form itself."""
    scene = scene_from_dict(
        {
            "objects": [{"shape": "sphere", "radius": 1.0, "subdivisions": 1, "normals": "vertex"}],
            "cameras": [{"name": "c", "eye": [0.3, 0.4, 4], "target": [0, 0, 0], "resolution": [40, 40], "fov_y": 32}],
        }
    )
    cam = scene.camera()
    definition = AODefinition(0.05, "linear", weighting)
    r = trace_reference(scene, cam, definition, target_stderr=0.002, certify=certify)
    angle, edge = _icosphere_pixels(cam, scene.objects[0])
    expected = 1.0 - angle / np.pi if weighting == "uniform" else 0.5 * (1.0 + np.cos(angle))
    tested = r.mask & (edge > 1e-3)
    assert tested.sum() > 500 and np.array_equal(r.mask, np.isfinite(angle))
    print(f"icosphere {weighting}: mean closed form {np.mean(expected[tested]):.4f}, reference {np.mean(r.accessibility[tested]):.4f}")
    if certify:
        assert r.certified[r.mask].all() and r.rays == 0
        np.testing.assert_allclose(r.accessibility[tested], expected[tested], atol=2e-5)  # float32 normals
    else:
        _z_checks(r.accessibility[tested], r.stderr[tested], expected[tested], f"icosphere {weighting}", spread=True)


# ---------------------------------------------------------------- certified pixels, one primary-ray function, --verify


def test_certified_pixels_read_what_sampling_reads(scene_dir):
    """Pixels certified as reaching no geometry within R (aobench.reference.certify) against the sampled
    estimate of the same pixels (certify=False, an independent computation: real rays): on face-normal
    surfaces (the floor) every sample of a certified pixel misses, so it reads exactly 1; on the
    vertex-normal sphere the sampled value agrees with the certified closed form within its standard
    error. A pixel whose open side sees the sphere within R is never certified."""
    scene = load_scene(scene_dir / "sphere_on_plane.yaml")
    cam = dataclasses.replace(scene.camera(), resolution=(64, 48))
    definition = AODefinition(1.0, "linear", "uniform")
    cert = trace_reference(scene, cam, definition, max_spp=32, min_passes=4)
    sampled = trace_reference(scene, cam, definition, target_stderr=0.002, certify=False, seed=5)
    c = cert.certified
    assert 0.3 < c.sum() / cert.mask.sum() < 0.95
    flat = c & (cert.accessibility == 1.0)
    assert flat.sum() > 0.5 * c.sum()
    np.testing.assert_array_equal(sampled.accessibility[flat], 1.0)
    curved = c & ~flat
    _z_checks(sampled.accessibility[curved], sampled.stderr[curved], cert.accessibility[curved], "certified sphere")
    assert np.all(sampled.accessibility[cert.mask & ~c].min() < 1.0)
    assert np.all(cert.stderr[c] == 0) and np.all(cert.stderr[cert.mask & ~c] > 0)
    # the open side of every uncertified pixel, as sampled, is not all open: at least one reads below 1
    assert (sampled.accessibility[cert.mask & ~c] < 1.0).mean() > 0.5


def test_one_primary_ray_function_for_the_reference_and_the_gbuffer_checks():
    """primary_hits (the G-buffer cross-checks) and the reference trace the same primary hits, retry
    included: inside a closed sphere, looking at a vertex where the 3 x 3 pixel rays run along shared
    edges, Mitsuba's first rays miss on 2 of 9 pixels (aobench.stress.scenes.inside_sphere) and every
    pixel must hit (closed form: a closed surface around the camera)."""
    from aobench.mitsuba import mitsuba_scene
    from aobench.reference.integrator import trace_primary
    from aobench.stress.scenes import inside_sphere

    view = inside_sphere()
    ms = mitsuba_scene(view.scene, view.camera)
    hits = primary_hits(view.scene, view.camera, ms)
    assert hits["mask"].all() and np.isfinite(hits["view_depth"]).all()
    primary = trace_primary(ms, view.camera)
    np.testing.assert_array_equal(primary.mask, hits["mask"])
    p = np.zeros((9, 3), np.float32)
    p[np.asarray(primary.pixel, dtype=np.int64)] = primary.points
    np.testing.assert_array_equal(-p[:, 2].reshape(3, 3), hits["view_depth"])


def test_verify_accepts_an_independent_reference_and_refuses_a_biased_one(scene_dir):
    """verify_reference: two references of one view with different seeds agree (per-pixel z-test at
    alpha 0.01, Sidak-corrected over the hit pixels); the same reference with 0.02 added to a tenth of
    its pixels (far beyond their standard errors, about 0.002) fails."""
    from aobench.reference.verify import verify_reference

    scene = load_scene(scene_dir / "groove.yaml")
    cam = dataclasses.replace(scene.camera(), resolution=(48, 36))
    definition = AODefinition(1.0, "linear", "uniform")
    a = trace_reference(scene, cam, definition, target_stderr=0.004, seed=0)
    b = trace_reference(scene, cam, definition, target_stderr=0.004, seed=1)
    good = verify_reference(a, b)
    print(good)
    assert good["passed"] and good["accepted_fraction"] >= 0.9975 and good["pixels"] == int(a.mask.sum())
    biased = dataclasses.replace(b, accessibility=b.accessibility.copy())
    idx = np.flatnonzero(b.mask & ~b.certified)[::10]
    biased.accessibility.flat[idx] += 0.02
    bad = verify_reference(a, biased)
    assert not bad["passed"] and bad["accepted_fraction"] < 0.95


def test_reference_cli_verify_writes_the_verdict_into_the_metadata(tmp_path, scene_dir, capsys):
    out = tmp_path / "ref.npz"
    args = ["reference", str(scene_dir / "groove.yaml"), "--target-stderr", "0.01", "--seed", "3", "--verify"]
    assert main([*args, "--out", str(out)]) == 0
    printed = capsys.readouterr().out
    meta = load_reference(out)["metadata"]
    v = meta["verify"]
    assert v["seeds"] == [3, v["seeds"][1]] and v["seeds"][1] != 3
    assert v["passed"] is True and v["accepted_fraction"] >= 0.9975 and v["alpha"] == 0.01
    assert "verify:" in printed and "passed" in printed
    assert meta["max_offset_over_r"] > 0 and meta["certified_pixels"] >= 0
