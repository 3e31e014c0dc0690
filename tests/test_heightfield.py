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
    pixel (at 2.4 pixels a cell the mean error is still +3e-3, docs/definition.md, "Known limits"). Measured: 99.94% and 100%
    of pixels within 4 standard errors, mean z +0.84 and +1.07."""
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
    frame = make_frame(scene, cam, definition, HBAO.channels, ctx)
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


@pytest.mark.xfail(
    strict=True,
    reason="the geometric normal reconstructed from the depths misses its facet next to facet edges: "
    "measured 95.5% within 4 standard errors here, 96.3% at 64 x 64 with fov 5 (99.7% there with the mesh's own facet normals); "
    "docs/definition.md, 'Known limits'",
)
def test_terrain_from_above_agrees_with_the_mesh_at_target_stderr_0002(ctx, scene_dir):
    """scenes/terrain.yaml from above at 48 x 48 with fov 4 degrees, so a terrain cell (20 / 192
    units) spans 5.1 pixels and the depth buffer resolves the mesh: at a mean standard error of 0.002
    (both references, independent seeds) at least 99.5% of the scored pixels (farther than R
    projected from the border) lie within 4 combined standard errors of the path-traced reference."""
    scene = load_scene(scene_dir / "terrain.yaml")
    cam = dataclasses.replace(scene.camera("top"), resolution=(48, 48), fov_y=4.0)
    definition = AODefinition(0.2, "linear", "uniform")
    hf = trace_heightfield(render_gbuffer(ctx, scene, cam), cam, definition, target_stderr=0.002, seed=1)
    ref = trace_reference(scene, cam, definition, target_stderr=0.002, seed=2)
    margin = math.ceil(definition.radius * cam.focal_px / (14 - 1.5)) + 1  # the terrain's peaks lie below 1.5
    keep = _interior(hf.mask & ref.mask, margin)
    assert keep.sum() > 500 and ref.accessibility[keep].min() < 0.95
    z = np.abs(hf.accessibility[keep] - ref.accessibility[keep]) / np.sqrt(hf.stderr[keep] ** 2 + ref.stderr[keep] ** 2)
    within = float(np.mean(z < 4))
    print(f"terrain 48 x 48, fov 4: {within:.4f} of {keep.sum()} pixels within 4 standard errors")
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
