"""The scenes that stress AO (terrain, thin, characters, atrium, foliage) and the procedural shapes they build on
(heightfield, colonnade, quads).

Expected values come from the scene files' own keys, the shapes' definitions (shapes.py: a heightfield is a grid
of (cells + 1)^2 vertices with |h| <= amplitude; a colonnade's blocks, shafts and beam; quads' density and
isotropy, in closed form below) and scenes/meshes/SOURCES.md (triangle counts).
"""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np
import pytest
import yaml

from aobench.definition import AODefinition
from aobench.errors import ConfigError
from aobench.gbuffer import render_gbuffer
from aobench.reference import trace_reference
from aobench.scene import load_scene, scene_from_dict, shapes

ROOT = Path(__file__).resolve().parent.parent
STRESS_SCENES = ("terrain", "thin", "characters", "atrium", "foliage")
PROCEDURAL_SCENES = ("atrium", "foliage")
FIELD = {"size": (4.0, 6.0), "cells": 16, "amplitude": 0.7, "frequency": 2.0, "octaves": 4, "gain": 0.5, "seed": 3}


def test_heightfield_is_a_seeded_grid_within_its_amplitude():
    v, f = shapes.heightfield(**FIELD)
    assert v.shape == (17 * 17, 3) and f.shape == (2 * 16 * 16, 3)
    assert np.allclose(v.min(axis=0)[[0, 2]], [-2.0, -3.0]) and np.allclose(v.max(axis=0)[[0, 2]], [2.0, 3.0])
    assert np.abs(v[:, 1]).max() <= 0.7 and np.ptp(v[:, 1]) > 0.1  # heights vary, within the amplitude
    assert np.array_equal(v, shapes.heightfield(**FIELD)[0])  # the seed fixes the surface
    assert not np.array_equal(v, shapes.heightfield(**{**FIELD, "seed": 4})[0])
    assert np.all(shapes.heightfield(**{**FIELD, "amplitude": 0.0})[0][:, 1] == 0.0)
    # wound as plane(): every face normal points up
    tri = v[f]
    assert np.all(np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])[:, 1] > 0)
    # planning's bound holds every vertex (shapes.extent)
    assert np.abs(v).max() <= shapes.extent("heightfield", FIELD)


@pytest.mark.parametrize("name", STRESS_SCENES)
def test_stress_scene_loads_and_renders_a_gbuffer(ctx, name):
    scene = load_scene(ROOT / "scenes" / f"{name}.yaml")
    assert scene.tags and scene.description and "\n" not in scene.description
    for camera in scene.cameras:
        small = dataclasses.replace(camera, resolution=(48, 36))
        g = render_gbuffer(ctx, scene, small)
        hit = g.mask
        assert hit.any(), camera.name
        depth = g.view_depth[hit]
        assert np.all((depth >= camera.near) & (depth <= camera.far)), camera.name
        assert np.allclose(np.linalg.norm(g.view_normal[hit], axis=-1), 1.0, atol=1e-3), camera.name


def test_terrain_is_a_pure_height_field_seen_from_above_and_low(ctx):
    scene = load_scene(ROOT / "scenes" / "terrain.yaml")
    assert [o.shape for o in scene.objects] == ["heightfield"]
    # the cameras' own aspect ratios (terrain.yaml: 384 x 384 and 512 x 288), at a small size
    top = dataclasses.replace(scene.camera("top"), resolution=(36, 36))
    low = dataclasses.replace(scene.camera("low"), resolution=(64, 36))
    # terrain.yaml: 14 above a 20 x 20 field, a square view of 60 degrees spans 2 * 14 tan 30 = 16.2 < 20
    assert render_gbuffer(ctx, scene, top).mask.all()
    # the low camera (eye 2.6 above the field, looking 15 degrees down) sees sky at the top, ground at the bottom
    mask = render_gbuffer(ctx, scene, low).mask
    assert not mask[0].any() and mask[-1].all()


def test_characters_are_spot_and_the_armadillo_with_vertex_normals():
    scene = load_scene(ROOT / "scenes" / "characters.yaml")
    meshes = {o.name: o for o in scene.objects if o.shape == "mesh"}
    # SOURCES.md: spot 5,856 triangles, armadillo 86,482
    assert {n: len(o.faces) for n, o in meshes.items()} == {"cow": 5856, "armadillo": 86482}
    assert all(o.normals_mode == "vertex" for o in meshes.values())
    # both stand on the floor (y = 0): the transforms in characters.yaml put each mesh's lowest point there
    assert all(abs(o.bounds[0, 1]) < 1e-3 for o in meshes.values())


# ---------------------------------------------------------------- atrium and foliage

QUADS = {"count": 4000, "region": (2.0, 2.0, 4.0), "size": (0.05, 0.15), "seed": 5}


def _crossings_along_z(vertices: np.ndarray, faces: np.ndarray, points: np.ndarray) -> np.ndarray:
    """How many triangles each line parallel to z through ``points`` (K, 2) crosses: the point lies inside the
    triangle's projection on the xy plane (same sign of all three edge functions)."""
    tri = vertices[faces][:, :, :2]  # (M, 3, 2)
    counts = np.zeros(len(points), dtype=np.int64)
    for chunk in np.array_split(np.arange(len(points)), 8):
        p = points[chunk][:, None, None, :]  # (k, 1, 1, 2)
        a, b = tri[None], np.roll(tri, -1, axis=1)[None]
        edge = (b[..., 0] - a[..., 0]) * (p[..., 1] - a[..., 1]) - (b[..., 1] - a[..., 1]) * (p[..., 0] - a[..., 0])
        counts[chunk] = (np.all(edge > 0, axis=-1) | np.all(edge < 0, axis=-1)).sum(axis=1)
    return counts


def test_quads_are_seeded_squares_turned_uniformly_at_the_density_of_their_region():
    v, f = shapes.quads(**QUADS)
    assert v.shape == (4 * 4000, 3) and f.shape == (2 * 4000, 3)
    assert np.array_equal(v, shapes.quads(**QUADS)[0])  # the seed fixes the squares
    assert not np.array_equal(v, shapes.quads(**{**QUADS, "seed": 6})[0])
    assert np.abs(v).max() <= shapes.extent("quads", QUADS)
    # each quad is a square with its side in [min, max]: four equal sides, diagonals side * sqrt(2)
    sq = v.reshape(-1, 4, 3)
    sides = np.linalg.norm(sq - np.roll(sq, -1, axis=1), axis=-1)
    assert np.allclose(sides, sides[:, :1]) and np.all((sides >= 0.05 - 1e-12) & (sides <= 0.15 + 1e-12))
    assert np.allclose(np.linalg.norm(sq[:, 2] - sq[:, 0], axis=-1), sides[:, 0] * np.sqrt(2))
    # uniform orientations: every component of a unit normal uniform on the sphere has E|n_i| = 1/2
    # (sigma of the mean over 4000 quads: sqrt(1/12) / sqrt(4000) = 0.0046)
    tri = v[f[::2]]
    n = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
    n /= np.linalg.norm(n, axis=1, keepdims=True)
    assert np.allclose(np.abs(n).mean(axis=0), 0.5, atol=0.02)
    # a line along z, more than a half-diagonal (0.106) inside the x and y faces, crosses on average
    # density * length * E[side^2] * E|n_z| = (4000 / 16) * 4 * (a^2 + ab + b^2) / 3 * 1/2 = 5.42 squares
    rng = np.random.default_rng(0)
    counts = _crossings_along_z(v, f, rng.uniform(-0.8, 0.8, (1000, 2)))
    expected = 4000 / 16 * 4 * (0.05**2 + 0.05 * 0.15 + 0.15**2) / 3 / 2
    assert abs(counts.mean() / expected - 1) < 0.1, (counts.mean(), expected)


def test_quads_size_is_min_then_max(tmp_path):
    spec = {
        "objects": [{"shape": "quads", "size": [0.3, 0.1]}],
        "cameras": [{"name": "c", "eye": [0, 0, 5], "target": [0, 0, 0], "resolution": [8, 8]}],
    }
    with pytest.raises(ConfigError, match=r"objects\[0\]\.size: size is \[min, max\]: 0.3 > 0.1"):
        scene_from_dict(spec)


def test_colonnade_is_pillars_under_an_architrave():
    p = {"count": 4, "spacing": 2.0, "height": 3.0, "radius": 0.2, "block": (0.6, 0.25), "beam": (0.4, 0.3)}
    p["sections"] = 16
    v, f = shapes.colonnade(**p)
    # per pillar two boxes (12 triangles each) and a capped cylinder (4 x sections), and the beam's box
    assert len(f) == 4 * (12 + 12 + 4 * 16) + 12
    # the blocks' side spans x; the row spans (count - 1) * spacing + side along z; the beam lies on the capitals
    assert np.allclose(v.min(axis=0), [-0.3, 0.0, -3.3]) and np.allclose(v.max(axis=0), [0.3, 3.3, 3.3])
    assert np.abs(v).max() <= shapes.extent("colonnade", p)
    # each shaft's foot is a ring of `sections` vertices at radius 0.2 around its axis, on top of its plinth
    foot = v[np.isclose(v[:, 1], 0.25)]
    axes = (np.arange(4) - 1.5) * 2.0
    radial = np.min(np.hypot(foot[:, 0, None], foot[:, 2, None] - axes), axis=1)
    assert np.isclose(radial, 0.2).sum() == 4 * 16
    bad = {
        "objects": [{"shape": "colonnade", "height": 0.5, "block": [0.8, 0.3]}],
        "cameras": [{"name": "c", "eye": [0, 0, 5], "target": [0, 0, 0], "resolution": [8, 8]}],
    }
    with pytest.raises(ConfigError, match=r"objects\[0\]: height \(0.5\) must exceed the plinth and the capital"):
        scene_from_dict(bad)


def test_atrium_is_a_closed_interior(ctx):
    scene = load_scene(ROOT / "scenes" / "atrium.yaml")
    assert {"colonnade", "stairs", "box", "plane"} <= {o.shape for o in scene.objects}
    # atrium.yaml: walls at x = +-10 and z = +-8 under a ceiling at 5.5, and every camera inside, so every
    # primary ray hits something no farther than the room's diagonal
    for camera in scene.cameras:
        assert -10 < camera.eye[0] < 10 and 0 < camera.eye[1] < 5.5 and -8 < camera.eye[2] < 8
        g = render_gbuffer(ctx, scene, dataclasses.replace(camera, resolution=(48, 36)))
        assert g.mask.all(), camera.name
        assert g.view_depth.max() < np.sqrt(20**2 + 16**2 + 5.5**2)


def test_foliage_leaves_are_seen_at_each_of_their_depths(ctx):
    """Each cluster shows through the ones in front of it: with the floor and trunks left out, the main camera
    sees leaves at the view depths of each cluster's region (foliage.yaml: eye at z = 6, looking 2 degrees up
    along -z; the clusters span z 1.25..2.75, -3..0 and -9..-5, with leaves up to 0.35 past the region)."""
    data = yaml.safe_load((ROOT / "scenes" / "foliage.yaml").read_text())
    data["objects"] = [o for o in data["objects"] if o["shape"] == "quads"]
    assert [o["name"] for o in data["objects"]] == ["leaves_near", "leaves_mid", "leaves_far"]
    scene = scene_from_dict(data)
    camera = dataclasses.replace(scene.camera("main"), resolution=(96, 72))
    g = render_gbuffer(ctx, scene, camera)
    depth = g.view_depth[g.mask]
    shares = [np.mean((depth > lo) & (depth < hi)) for lo, hi in ((2.8, 5.2), (5.6, 9.4), (10.6, 15.4))]
    assert all(share > 0.05 for share in shares), shares
    assert sum(shares) > 0.99  # nothing between the clusters


@pytest.mark.parametrize("name", PROCEDURAL_SCENES)
def test_procedural_scene_reference_converges_at_a_tiny_resolution(name):
    """The path-traced reference of every camera reaches a coarse target standard error (0.01) before its
    sample cap (4096): the scene has no pixel whose AO is too noisy to ever converge."""
    scene = load_scene(ROOT / "scenes" / f"{name}.yaml")
    for camera in scene.cameras:
        small = dataclasses.replace(camera, resolution=(32, 24))
        result = trace_reference(scene, small, AODefinition(1.0, "linear", "uniform"), target_stderr=0.01, max_spp=4096)
        assert result.mask.any()
        assert result.mean_stderr <= 0.01, camera.name
        assert result.passes * result.spp_per_pass < 4096, camera.name  # stopped by the target, not the cap
        acc = result.accessibility[result.mask]
        assert np.all((acc >= 0) & (acc <= 1)) and acc.min() < 0.9, camera.name  # creases and leaves occlude


def _surface(v: np.ndarray, f: np.ndarray) -> tuple[float, float]:
    """Area and signed volume (divergence theorem: positive when every face winds counter-clockwise seen
    from outside)."""
    a, b, c = v[f[:, 0]], v[f[:, 1]], v[f[:, 2]]
    cross = np.cross(b - a, c - a)
    return 0.5 * np.linalg.norm(cross, axis=1).sum(), float(np.einsum("ij,ij->", a, cross) / 6.0)


def _closed_and_consistent(f: np.ndarray) -> bool:
    """Every directed edge appears once and its reverse once: a closed surface, consistently wound."""
    directed = np.concatenate([f[:, [0, 1]], f[:, [1, 2]], f[:, [2, 0]]])
    forward = {tuple(e) for e in directed}
    return len(forward) == len(directed) and forward == {(b, a) for a, b in forward}


def _points(v: np.ndarray) -> set:
    return {tuple(p) for p in np.round(v, 9)}


@pytest.mark.parametrize("subdivisions", [0, 1, 3])
def test_sphere_is_trimeshs_icosphere(subdivisions):
    """The icosphere equals trimesh.creation.icosphere (an independent implementation) triangle for triangle,
    with 10 * 4^s + 2 vertices on the sphere."""
    import trimesh.creation

    v, f = shapes.sphere(0.7, subdivisions)
    ref = trimesh.creation.icosphere(subdivisions=subdivisions, radius=0.7)
    assert len(v) == 10 * 4**subdivisions + 2 and len(f) == 20 * 4**subdivisions
    np.testing.assert_allclose(np.linalg.norm(v, axis=1), 0.7, rtol=1e-12)
    triangles = lambda vv, ff: {frozenset(map(tuple, np.round(vv[t], 9))) for t in ff}  # noqa: E731
    assert triangles(v, f) == triangles(ref.vertices, ref.faces)
    area, volume = _surface(v, f)
    assert _closed_and_consistent(f) and volume > 0
    np.testing.assert_allclose([area, volume], [ref.area, ref.volume], rtol=1e-12)


def test_box_and_cylinder_match_trimesh_and_closed_forms():
    """Box and cylinder: the same corners and surface as trimesh.creation's (their quads may be split along the
    other diagonal), closed, wound outward; box area and volume, and the cylinder's (a regular n-gon prism:
    n r^2 sin(2 pi / n) / 2 per cap), in closed form."""
    import math

    import trimesh
    import trimesh.creation

    v, f = shapes.box((1.0, 2.0, 3.0))
    assert _points(v) == _points(trimesh.creation.box(extents=(1.0, 2.0, 3.0)).vertices)
    assert _closed_and_consistent(f)
    np.testing.assert_allclose(_surface(v, f), [2 * (2 + 3 + 6), 6.0], rtol=1e-12)

    r, h, n = 0.5, 1.5, 16
    v, f = shapes.cylinder(r, h, n)
    ref = trimesh.creation.cylinder(radius=r, height=h, sections=n)
    ref.apply_transform(trimesh.transformations.rotation_matrix(-math.pi / 2, [1, 0, 0]))  # its z axis to our y
    assert _points(v) == _points(ref.vertices)
    assert _closed_and_consistent(f)
    cap = n * r * r * math.sin(2 * math.pi / n) / 2
    side = n * 2 * r * math.sin(math.pi / n) * h
    np.testing.assert_allclose(_surface(v, f), [2 * cap + side, cap * h], rtol=1e-12)


def test_stairs_are_boxes_rising_towards_minus_z():
    """Step k is a box (width, (k + 1) * step height, step depth) on y = 0: volume sum_k of them."""
    v, f = shapes.stairs(steps=3, step_height=0.25, step_depth=0.5, width=2.0)
    assert len(f) == 3 * 12 and v[:, 1].min() == 0.0 and v[:, 1].max() == 0.75
    assert v[:, 2].max() == 0.0 and v[:, 2].min() == -1.5
    np.testing.assert_allclose(_surface(v, f)[1], sum(2.0 * 0.25 * (k + 1) * 0.5 for k in range(3)), rtol=1e-12)
