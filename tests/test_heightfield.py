"""The height-field reference (aobench/reference/heightfield.py, the G-buffer's surface as a mesh traced
by the Mitsuba reference's integrator): against the path-traced reference where the depth buffer
holds the whole scene, against HBAO where it does not (the dome seen from inside), thickness, its
certified pixels, the CLI."""

from __future__ import annotations

import dataclasses
import itertools
import json
import math

import numpy as np
import pytest

from aobench.cli import main
from aobench.definition import AODefinition
from aobench.gbuffer import render_gbuffer
from aobench.methods import discover, render
from aobench.methods.api import make_frame
from aobench.reference import load_reference, trace_reference
from aobench.reference.heightfield import trace_heightfield
from aobench.scene import load_scene, scene_from_dict
from tests.test_reference import _z_checks

HBAO = discover(entry_points=False).get("hbao")


def _interior(mask: np.ndarray, margin: int) -> np.ndarray:
    keep = mask.copy()
    keep[:margin], keep[-margin:], keep[:, :margin], keep[:, -margin:] = False, False, False, False
    return keep


def test_an_open_plane_reads_exactly_one(ctx):
    """Closed form: nothing lies within R of an open plane, A = 1 (the path-traced reference reads
    exactly 1 too, test_reference.py). The depth mesh of a tilted plane (and every tangent plane) is that plane, so
    no ray is occluded, at either border policy and any thickness."""
    scene = scene_from_dict(
        {
            "objects": [{"shape": "plane", "size": [50, 50]}],
            "cameras": [{"name": "c", "eye": [0.3, 2, 3], "target": [0, 0, 0], "resolution": [64, 48], "far": 50}],
        }
    )
    cam = scene.camera()
    gbuffer = render_gbuffer(ctx, scene, cam)
    for thickness, border in ((math.inf, "open"), (0.05, "clamp")):
        for weighting in ("uniform", "cosine"):
            r = trace_heightfield(
                gbuffer, cam, AODefinition(1.0, "linear", weighting), thickness=thickness, border=border, max_spp=128
            )
            assert r.mask.all()
            assert np.all(r.accessibility == 1.0), (thickness, border, weighting)


def test_a_groove_seen_from_above_matches_the_path_traced_reference(ctx):
    """A 90-degree V-groove seen straight down its opening (along the normal of the plane through its
    crease): both faces are seen whole and nothing hides behind them, so with the scored pixels
    farther than R (projected) from the border the depth buffer holds every occluder and the two
    references must agree within their noise (independent seeds, so their errors are independent)."""
    scene = scene_from_dict(
        {
            "objects": [{"shape": "groove", "opening_deg": 90, "width": 1.5, "length": 6}],
            "cameras": [
                {
                    "name": "down",
                    "eye": [0, 3, 0],
                    "target": [0, 0, 0],
                    "up": [0, 0, -1],
                    "fov_y": 30,
                    "resolution": [64, 48],
                    "near": 0.5,
                    "far": 10,
                }
            ],
        }
    )
    cam = scene.camera()
    for definition in (AODefinition(0.3, "linear", "uniform"), AODefinition(0.3, "none", "cosine")):
        hf = trace_heightfield(render_gbuffer(ctx, scene, cam), cam, definition, target_stderr=0.01, seed=1)
        ref = trace_reference(scene, cam, definition, target_stderr=0.01, seed=2)
        # R projects to at most R f / (nearest depth): the crease is 3 units away, the rims 1.94
        margin = math.ceil(definition.radius * cam.focal_px / 1.9) + 1
        keep = _interior(hf.mask & ref.mask, margin)
        assert keep.sum() > 300 and ref.accessibility[keep].min() < 0.7  # occluded pixels are scored
        combined = np.sqrt(hf.stderr[keep] ** 2 + ref.stderr[keep] ** 2)
        _z_checks(hf.accessibility[keep] - ref.accessibility[keep], combined, 0.0, f"groove {definition}")


@pytest.mark.parametrize(
    ("size", "fov_y", "definition"),
    [(64, 6.0, AODefinition(0.2, "linear", "uniform")), (48, 3.0, AODefinition(0.12, "none", "cosine"))],
)
def test_terrain_seen_from_above_matches_the_path_traced_reference(ctx, scene_dir, size, fov_y, definition):
    """scenes/terrain.yaml is a pure height field (vertex normals) and its top camera looks straight
    down, so with the scored pixels farther than R (projected) from the border the depth buffer
    holds every occluder and the two references must agree within their noise (independent seeds).
    The field of view is narrowed until a mesh cell (20 / 192 units) spans 4.9 and 7.3 pixels:
    the buffer then resolves the mesh's facets, whose edges the joined surface follows to within a
    pixel (at 2.4 pixels a cell the mean error is still +3e-3, docs/definition.md, "Known limits"). Measured with the
    G-buffer's geometric normal: 100% and 100% of pixels within 4 standard errors, mean error -1.0 and +0.8 of its
    standard error (with the normal reconstructed from the depths: 99.89% and 100%, +1.4 and +1.3)."""
    scene = load_scene(scene_dir / "terrain.yaml")
    cam = dataclasses.replace(scene.camera("top"), resolution=(size, size), fov_y=fov_y)
    hf = trace_heightfield(render_gbuffer(ctx, scene, cam), cam, definition, target_stderr=0.01, seed=1)
    ref = trace_reference(scene, cam, definition, target_stderr=0.01, seed=2)
    margin = math.ceil(definition.radius * cam.focal_px / (14 - 1.5)) + 1  # the terrain's peaks lie below 1.5
    keep = _interior(hf.mask & ref.mask, margin)
    assert keep.sum() > 600 and ref.accessibility[keep].min() < 0.95  # occluded pixels are scored
    combined = np.sqrt(hf.stderr[keep] ** 2 + ref.stderr[keep] ** 2)
    _z_checks(hf.accessibility[keep] - ref.accessibility[keep], combined, 0.0, f"terrain {definition}")


def test_inside_the_dome_the_height_field_reads_what_hbao_converges_to(ctx, scene_dir):
    """The floor centre under the dome seen from inside (R = 2, linear, uniform): the closed form is
    r / R = 0.5, but the shell above and behind the camera is off the screen or hidden, so the
    height-field reference reads about 0.90 there (measured 0.899, stderr 0.0015 at a
    mean standard error of 0.002). HBAO without
    jitter at 64 directions x 64 steps lies far closer to it than to 0.5, and its mean absolute
    difference from the height-field reference over the image falls as its samples grow (measured
    0.099, 0.062, 0.052, 0.045, 0.043 at 4, 8, 16, 32, 64)."""
    scene = load_scene(scene_dir / "dome.yaml")
    cam = dataclasses.replace(scene.camera("inside"), resolution=(64, 64))
    definition = AODefinition(2.0, "linear", "uniform")
    frame = make_frame(scene, cam, definition, (*HBAO.channels, "view_normal_geo"), ctx)  # and the reference's
    hf = trace_heightfield(frame.gbuffer, cam, definition, target_stderr=0.004)
    centre = hf.accessibility[30:34, 30:34].mean()
    print(f"dome from inside: height-field reference at the floor centre {centre:.4f}, closed form 0.5")
    assert centre > 0.85  # far from the closed form: the shell is not in the depth buffer
    diffs, hbao_centre = [], None
    for n in (4, 8, 16, 32, 64):
        a = render(HBAO(), frame, {"directions": n, "steps": n, "jitter": "none"})
        diffs.append(float(np.mean(np.abs(a - hf.accessibility)[frame.gbuffer.mask])))
        hbao_centre = a[30:34, 30:34].mean()
    frame.release()
    print(f"HBAO at the floor centre {hbao_centre:.4f}; mean |HBAO - height field| {[round(x, 4) for x in diffs]}")
    assert abs(hbao_centre - centre) < 0.02 < abs(hbao_centre - 0.5)
    assert all(b < a for a, b in itertools.pairwise(diffs)), diffs


def test_a_finite_thickness_opens_what_lies_behind_thin_objects(ctx, scene_dir):
    """A slab of finite thickness is a subset of the half-space behind the same surface, so with
    the same rays (same seed, a fixed number of passes) no pixel reads darker with thickness 0.05
    than with infinite thickness, and behind the fence and the sheet of scenes/thin.yaml many read
    clearly lighter: the depth buffer no longer extends each 3 cm bar into a wall."""
    scene = load_scene(scene_dir / "thin.yaml")
    cam = dataclasses.replace(scene.camera("above"), resolution=(64, 48))
    gbuffer = render_gbuffer(ctx, scene, cam)
    definition = AODefinition(1.0, "linear", "uniform")
    fixed = {"target_stderr": 1e-9, "max_spp": 128}  # the cap ends both: the same 16 passes
    solid = trace_heightfield(gbuffer, cam, definition, **fixed)
    thin = trace_heightfield(gbuffer, cam, definition, thickness=0.05, **fixed)
    m = solid.mask
    assert solid.passes == thin.passes == 16
    lighter = thin.accessibility[m] - solid.accessibility[m]
    print(f"thickness 0.05 against inf: mean +{lighter.mean():.4f}, {np.sum(lighter > 0.05)} pixels lighter by > 0.05")
    assert lighter.min() >= -1e-6
    assert np.sum(lighter > 0.05) >= 20


def test_bad_arguments_are_refused(ctx):
    scene = scene_from_dict(
        {
            "objects": [{"shape": "plane"}],
            "cameras": [{"name": "c", "eye": [0, 2, 3], "target": [0, 0, 0], "resolution": [8, 6]}],
        }
    )
    gbuffer = render_gbuffer(ctx, scene, scene.camera())
    for kwargs, needle in (
        ({"thickness": 0.0}, "thickness"),
        ({"thickness": math.nan}, "thickness"),
        ({"border": "wrap"}, "border"),
    ):
        with pytest.raises(ValueError, match=needle):
            trace_heightfield(gbuffer, scene.camera(), AODefinition(), **kwargs)


def test_cli_writes_the_reference_format(tmp_path, scene_dir, capsys):
    scene = tmp_path / "groove.yaml"  # the shipped groove at 48 x 36
    scene.write_text((scene_dir / "groove.yaml").read_text().replace("[512, 384]", "[48, 36]"))
    out = tmp_path / "hf.npz"
    args = ["reference", str(scene), "--kind", "heightfield", "--thickness", "0.1"]
    args += ["--border", "clamp", "--radius", "0.5", "--target-stderr", "0.05", "--max-spp", "64", "--out", str(out)]
    assert main(args) == 0
    ref = load_reference(out)
    meta = ref["metadata"]
    h, w = ref["mask"].shape
    assert (w, h) == tuple(meta["camera"]["resolution"]) == (48, 36)
    assert ref["accessibility"].dtype == np.float32 and ref["spp"].dtype == np.int32
    assert np.isnan(ref["accessibility"][~ref["mask"]]).all() and np.isfinite(ref["accessibility"][ref["mask"]]).all()
    assert (meta["reference_kind"], meta["thickness"], meta["border"]) == ("heightfield", 0.1, "clamp")
    assert meta["hit_pixels"] == int(ref["mask"].sum())
    assert meta["rays"] == meta["spp"] * (meta["hit_pixels"] - meta["certified_pixels"])  # certified: no rays
    json.dumps(meta)  # plain JSON
    capsys.readouterr()
    for extra, needle in (
        (["--thickness", "0.1"], "apply only to --kind heightfield"),
        (["--kind", "heightfield", "--border", "wrap"], "border must be one of"),
        (["--kind", "heightfield", "--thickness", "-1"], "thickness must be a number > 0"),
    ):
        assert main(["reference", str(scene), *extra, "--out", str(tmp_path / "x.npz")]) == 1
        assert needle in capsys.readouterr().err


def _within_4_standard_errors(ctx, scene, cam, definition, nearest: float, keep_min: int) -> float:
    """The fraction of the scored pixels (farther than R projected from the border, R seen from
    ``nearest``, the eye's distance to the terrain's highest point) where the height-field reference and the
    path-traced one, each at a mean standard error of 0.002 with its own seed (independent errors),
    lie within 4 combined standard errors of each other."""
    hf = trace_heightfield(render_gbuffer(ctx, scene, cam), cam, definition, target_stderr=0.002, seed=1)
    ref = trace_reference(scene, cam, definition, target_stderr=0.002, seed=2)
    margin = math.ceil(definition.radius * cam.focal_px / nearest) + 1
    keep = _interior(hf.mask & ref.mask, margin)
    assert keep.sum() > keep_min and ref.accessibility[keep].min() < 0.9  # occluded pixels are scored
    diff = hf.accessibility[keep] - ref.accessibility[keep]
    z = np.abs(diff) / np.sqrt(hf.stderr[keep] ** 2 + ref.stderr[keep] ** 2)
    within = float(np.mean(z < 4))
    print(f"{within:.4f} of {keep.sum()} pixels within 4 standard errors, mean error {diff.mean():+.2e}")
    return within


def test_terrain_from_above_agrees_with_the_mesh_at_target_stderr_0002(ctx, scene_dir):
    """scenes/terrain.yaml from above at 48 x 48 with fov 4 degrees, so a terrain cell (20 / 192
    units) spans 5.1 pixels and the depth buffer resolves the mesh: at a mean standard error of 0.002
    (both references, independent seeds) at least 99.5% of the scored pixels lie within 4 combined
    standard errors of the path-traced reference. The geometric normal cutting each hemisphere is the
    rasterized triangle's (the G-buffer's view_normal_geo). Measured 99.65% (2 of 576 pixels outside;
    95.49% with the normal reconstructed from the depths): the camera's axis passes through a mesh
    vertex, so the pixel centres on the image's diagonal lie on the cells' diagonal edges, where the
    rasterizer and the ray tracer may pick different facets (15 of the 576 here) and the hemispheres
    differ by the lune between the facets; one of the two pixels outside is such a pixel."""
    scene = load_scene(scene_dir / "terrain.yaml")
    cam = dataclasses.replace(scene.camera("top"), resolution=(48, 48), fov_y=4.0)
    assert 20 / 192 * cam.focal_px / 14 > 5  # pixels per cell at the terrain's mean height
    within = _within_4_standard_errors(ctx, scene, cam, AODefinition(0.2, "linear", "uniform"), 14 - 1.5, 500)
    assert within >= 0.995


def test_another_terrain_from_above_agrees_with_the_mesh_at_target_stderr_0002(ctx):
    """The same criterion on a terrain not shipped (another seed, size, cell count, amplitude and
    noise), seen through a 56 x 40 camera whose axis passes through no mesh vertex: a cell (6 / 40
    units) spans 5.3 to 6.2 pixels. Measured 99.72% of 720 pixels within 4 standard errors (96.53%
    with the normal reconstructed from the depths), mean error -1.1e-4."""
    eye = [0.37, 10.0, -0.21]
    scene = scene_from_dict(
        {
            "objects": [
                {
                    "shape": "heightfield",
                    "size": [6, 6],
                    "cells": 40,
                    "amplitude": 0.8,
                    "frequency": 2,
                    "octaves": 5,
                    "gain": 0.5,
                    "seed": 23,
                    "normals": "vertex",
                }
            ],
            "cameras": [
                {
                    "name": "down",
                    "eye": eye,
                    "target": [eye[0], 0.0, eye[2]],
                    "up": [0, 0, -1],
                    "fov_y": 6.0,
                    "resolution": [56, 40],
                    "near": 1,
                    "far": 20,
                }
            ],
        }
    )
    cam = scene.camera()
    assert 6 / 40 * cam.focal_px / (10 + 0.8) > 5  # pixels per cell at the lowest point
    within = _within_4_standard_errors(ctx, scene, cam, AODefinition(0.2, "linear", "uniform"), 10 - 0.8, 600)
    assert within >= 0.995


def test_certified_pixels_read_what_the_mesh_reads(ctx, scene_dir):
    """The height-field reference certifies, by the Mitsuba reference's rule, the pixels of
    sphere_on_plane's floor whose hemisphere reaches nothing within R: they read 1 exactly (closed
    form: an open plane) and trace no rays, and the path-traced reference reads 1 there too within
    its noise (its own certification or sampling)."""
    scene = load_scene(scene_dir / "sphere_on_plane.yaml")
    cam = dataclasses.replace(scene.camera(), resolution=(128, 96))
    definition = AODefinition(1.0, "linear", "uniform")
    hf = trace_heightfield(render_gbuffer(ctx, scene, cam), cam, definition, target_stderr=0.005, seed=1)
    ref = trace_reference(scene, cam, definition, target_stderr=0.005, seed=2)
    certified = hf.mask & (hf.spp == 0)
    print(f"{certified.sum()} of {hf.mask.sum()} pixels certified (the mesh: {ref.certified_pixels})")
    assert hf.certified_pixels == certified.sum() > hf.mask.sum() // 4
    assert np.all(hf.accessibility[certified] == 1.0) and np.all(hf.stderr[certified] == 0.0)
    both = certified & ref.mask
    assert np.all(ref.accessibility[both] >= 1.0 - 4 * np.maximum(ref.stderr[both], 1e-9))
    assert hf.rays == hf.passes * hf.spp_per_pass * (hf.mask.sum() - hf.certified_pixels)


def test_certification_queries_agree_with_a_query_of_every_pixel():
    """_near_centres answers most pixels from bounds by their neighbours' nearest centres (the
    distance to the nearest centre is 1-Lipschitz): its answers must equal those of a k-d query of
    every pixel (independent computation), on a plane of pixels under scattered centres and under
    a shell of centres at about one distance from the pixels (the dome seen from inside)."""
    from scipy.spatial import cKDTree

    from aobench.reference.heightfield import _near_centres

    rng = np.random.default_rng(7)
    h, w = 48, 64
    jj, ii = np.mgrid[0:h, 0:w]
    keep = rng.random((h, w)) < 0.9  # pixels off the plane leave holes in the grid
    jj, ii = jj[keep], ii[keep]
    q = np.stack([ii * 0.05, jj * 0.05, rng.normal(0, 1e-3, len(ii))], axis=1)
    reach = 0.3 + 0.1 * rng.random(len(q))
    scattered = rng.random((400, 3)) * [3.2, 2.4, 0.6] + [0, 0, 0.05]
    direction = rng.normal(size=(4000, 3))
    direction[:, 2] = np.abs(direction[:, 2])
    shell = [1.6, 1.2, 0.0] + 1.0 * direction / np.linalg.norm(direction, axis=1)[:, None]
    for centres, r_max in ((scattered, 0.1), (shell, 0.25)):
        tree = cKDTree(centres)
        bound = float(reach.max()) + r_max
        dist, _ = tree.query(q, k=1, distance_upper_bound=bound)
        expected = dist - r_max < reach
        got = _near_centres(tree, centres, q, (jj, ii), reach, r_max, bound, (h, w))
        assert 0 < expected.sum() < len(q)
        assert np.array_equal(got, expected)


def test_plane_spheres_keep_every_class_and_every_near_centre():
    """_plane_spheres counts the parts of triangles far from every pixel instead of splitting them:
    each class's largest radius must still be that of every sphere _bounding_spheres makes (without
    the pruning: an independent computation of the same split), and every sphere centre within the
    grid's cell of a pixel must be among the class's centres."""
    from aobench.reference.heightfield import _bounding_spheres, _plane_spheres

    rng = np.random.default_rng(3)
    q = np.stack([rng.random(500) * 4, rng.random(500) * 4, np.zeros(500)], axis=1)  # the plane z = 0
    corner = rng.random((300, 3)) * [12, 12, 3] - [4, 4, 0]
    tri = corner[:, None, :] + rng.normal(0, 1, (300, 3, 3)) * rng.choice([0.05, 0.6, 2.5], (300, 1, 1))
    height = tri[..., 2].max(axis=1)
    harmful = height > 1e-3
    tri, height = tri[harmful], height[harmful]
    tau = np.full(len(q), 2.0**-22)
    largest, reach_max = 0.5, 1.0 + 1e-6
    classes = _plane_spheres(tri, height, q, reach_max, tau, largest, 1 << 22)
    r, cen, parent = _bounding_spheres(tri, largest, 1 << 22)
    bucket = np.clip(np.ceil(np.log2(np.maximum(r, 1e-30) / largest) / 2), -3, 0)
    level = np.clip(np.ceil(np.log2(height[parent])), math.floor(math.log2(tau.min())), math.ceil(math.log2(tau.max())) + 1)
    cell = 1.25 * (reach_max + largest)
    from scipy.spatial import cKDTree

    near = cKDTree(q).query(cen, k=1)[0] <= cell
    expected = {}
    for key in sorted(set(zip(bucket, level, strict=True))):
        mine = (bucket == key[0]) & (level == key[1])
        expected[key] = (float(r[mine].max()), cen[mine & near])
    assert len(classes) == len(expected)
    for centres, r_max, top in classes:
        matches = [k for k, (rm, _) in expected.items() if k[1] == top and rm == r_max]
        assert len(matches) == 1, (top, r_max)
        wanted = expected.pop(matches[0])[1]
        have = {tuple(c) for c in centres}
        assert all(tuple(c) in have for c in wanted)
