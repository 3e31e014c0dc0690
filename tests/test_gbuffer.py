"""The G-buffer: channels on request, rows top-first, and pixel alignment with Mitsuba's primary hits."""

from __future__ import annotations

import numpy as np
import pytest

from aobench.gbuffer import GBufferRenderer
from aobench.mitsuba import primary_hits
from aobench.scene import load_scene, scene_from_dict
from tests.imagetools import edge_pixels


@pytest.mark.parametrize("name", ["sphere_on_plane", "bunny", "cornell"])
def test_gbuffer_matches_mitsuba_primary_hits(ctx, scene_dir, name):
    """Rasterized and ray-traced pixel centres see the same surface point (docs/cli.md, "Conventions").

    Reference: Mitsuba 3's own ray tracing through its perspective sensor at pixel centres, an
    independent renderer. On interior pixels view depth agrees to 1e-4 relative and normals to
    0.1 degree. Pixels on a silhouette or a crease may differ: when the pixel centre falls on an
    edge shared by two triangles (or by an object and the background) within float32 rounding,
    the rasterizer's fill rule and the ray tracer's watertight test may pick different sides.
    They are counted and must be a tiny fraction.
    """
    scene = load_scene(scene_dir / f"{name}.yaml")
    cam = scene.camera()
    g = GBufferRenderer(ctx).render(scene, cam)
    m = primary_hits(scene, cam)

    edge = edge_pixels(g.view_normal, m["view_normal"], masks=(g.mask, m["mask"]))
    interior = g.mask & m["mask"] & ~edge
    assert interior.sum() > 0.5 * g.mask.sum()
    # the hit masks agree everywhere except on silhouettes
    assert not np.any((g.mask != m["mask"]) & ~edge)

    rel = np.abs(g.view_depth - m["view_depth"]) / m["view_depth"]
    cos = np.clip(np.sum(g.view_normal * m["view_normal"], axis=-1), -1, 1)
    angle = np.degrees(np.arccos(cos))
    # the geometric normal: the triangle's own plane (Mitsuba's si.n); a pixel centre on an edge
    # between two triangles, within rounding, may get either triangle's from each renderer
    cos_geo = np.clip(np.sum(g.view_normal_geo * m["view_normal_geo"], axis=-1), -1, 1)
    angle_geo = np.degrees(np.arccos(cos_geo))
    assert np.max(rel[interior]) < 1e-4
    assert np.max(angle[interior]) < 0.1

    both = g.mask & m["mask"]
    differing = both & ((rel > 1e-4) | (angle > 0.1) | (angle_geo > 0.1))
    mask_mismatch = int((g.mask != m["mask"]).sum())
    print(
        f"{name}: {interior.sum()} interior pixels agree; {differing.sum()} edge pixels differ in depth or "
        f"normal and {mask_mismatch} in the hit mask, of {both.sum()} hit pixels"
    )
    assert differing.sum() + mask_mismatch <= 0.002 * both.sum()


def test_only_requested_channels_are_rendered(ctx, scene_dir):
    scene = load_scene(scene_dir / "sphere_on_plane.yaml")
    renderer = GBufferRenderer(ctx)
    full = renderer.render(scene, scene.camera(), ("view_depth", "view_normal"))
    depth_only = renderer.render(scene, scene.camera(), ("view_depth",))
    normal_only = renderer.render(scene, scene.camera(), ("view_normal",))
    geo_only = renderer.render(scene, scene.camera(), ("view_normal_geo",))
    everything = renderer.render(scene, scene.camera())
    assert geo_only.channels == ("view_normal_geo",) and geo_only.view_normal is None
    assert everything.channels == ("view_depth", "view_normal", "view_normal_geo")
    np.testing.assert_array_equal(geo_only.view_normal_geo, everything.view_normal_geo)
    np.testing.assert_array_equal(everything.view_normal, full.view_normal)
    assert depth_only.channels == ("view_depth",) and depth_only.view_normal is None
    assert normal_only.channels == ("view_normal",) and normal_only.view_depth is None
    np.testing.assert_array_equal(depth_only.mask, full.mask)
    np.testing.assert_array_equal(normal_only.mask, full.mask)
    np.testing.assert_array_equal(depth_only.view_depth, full.view_depth)
    np.testing.assert_array_equal(normal_only.view_normal, full.view_normal)
    with pytest.raises(ValueError, match="unknown G-buffer channels"):
        renderer.render(scene, scene.camera(), ("albedo",))


def _floor_scene(eye, target, up=(0, 1, 0), resolution=(64, 48)):
    return scene_from_dict(
        {
            "objects": [{"shape": "plane", "size": [400, 400]}],
            "cameras": [
                {
                    "name": "c",
                    "eye": list(eye),
                    "target": list(target),
                    "up": list(up),
                    "fov_y": 50,
                    "resolution": list(resolution),
                    "near": 0.05,
                    "far": 1000,
                }
            ],
        }
    )


def test_rows_are_top_first_and_floor_depth_matches_the_closed_form(ctx):
    """A camera above a floor looking at the horizon: sky on top, floor below.

    Reference: the ray-plane intersection in closed form. A pixel-centre ray with view-space
    direction d (z = -1) from an eye at height h meets y = 0 at t = h / -(R d)_y, and its view
    depth is t (the ray's view z is -1 per unit t).
    """
    h = 1.7
    scene = _floor_scene(eye=(0.3, h, 2.0), target=(0.3, h - 0.4, 0.0))
    cam = scene.camera()
    g = GBufferRenderer(ctx).render(scene, cam)
    assert not g.mask[0].any()  # the top row looks above the horizon
    assert g.mask[-1].all()  # the bottom row sees the floor

    d_view = cam.pixel_rays()
    d_world = d_view @ cam.view_matrix[:3, :3]  # inverse rotation (rows are the camera axes)
    down = -d_world[..., 1]
    t = np.where(down > 0, h / np.where(down > 0, down, 1), np.inf)
    expected_hit = t * np.linalg.norm(d_view, axis=-1) / np.linalg.norm(d_world, axis=-1) < 1e30
    interior = g.mask & expected_hit
    rel = np.abs(g.view_depth[interior] - t[interior]) / t[interior]
    assert rel.max() < 1e-5
    # the floor's normal in view space is the world up vector rotated into the camera frame
    up_view = cam.view_matrix[:3, :3] @ np.array([0.0, 1.0, 0.0])
    np.testing.assert_allclose(g.view_normal[g.mask], np.broadcast_to(up_view, (g.mask.sum(), 3)), atol=1e-6)


def test_normals_face_the_camera_from_either_side(ctx):
    """Two-sided surfaces: a floor seen from below has its normal pointing down, at the camera."""
    scene = _floor_scene(eye=(0, -2.0, 3.0), target=(0, -1.0, 0.0))
    cam = scene.camera()
    g = GBufferRenderer(ctx).render(scene, cam)
    assert g.mask.any()
    down_view = cam.view_matrix[:3, :3] @ np.array([0.0, -1.0, 0.0])
    np.testing.assert_allclose(g.view_normal[g.mask], np.broadcast_to(down_view, (g.mask.sum(), 3)), atol=1e-6)
    m = primary_hits(scene, cam)
    np.testing.assert_allclose(m["view_normal"][m["mask"]], np.broadcast_to(down_view, (m["mask"].sum(), 3)), atol=1e-6)


def test_far_from_the_origin_keeps_precision(ctx):
    """Scene and camera moved together by 1e5: the camera-relative transform keeps view depth exact.

    Reference: the same scene at the origin (translation invariance of the view-space G-buffer).
    In float32 world coordinates 1e5 has a spacing of 0.0078, which would show as depth error.
    """
    near = _floor_scene(eye=(0.3, 1.7, 2.0), target=(0.3, 1.3, 0.0))
    offset = np.array([1e5, 0.0, -1e5])
    far = scene_from_dict(
        {
            "objects": [{"shape": "plane", "size": [400, 400], "transform": {"translate": offset.tolist()}}],
            "cameras": [
                {
                    "name": "c",
                    "eye": (np.array([0.3, 1.7, 2.0]) + offset).tolist(),
                    "target": (np.array([0.3, 1.3, 0.0]) + offset).tolist(),
                    "fov_y": 50,
                    "resolution": [64, 48],
                    "near": 0.05,
                    "far": 1000,
                }
            ],
        }
    )
    r = GBufferRenderer(ctx)
    a, b = r.render(near, near.camera()), r.render(far, far.camera())
    np.testing.assert_array_equal(a.mask, b.mask)
    rel = np.abs(a.view_depth[a.mask] - b.view_depth[b.mask]) / a.view_depth[a.mask]
    assert rel.max() < 1e-5


def _terrain_scene(normals: str):
    """A coarse height field (6 x 6 cells, 72 triangles, each over many pixels), seen obliquely."""
    return scene_from_dict(
        {
            "objects": [
                {"shape": "heightfield", "size": [4, 4], "cells": 6, "amplitude": 0.6, "seed": 3, "normals": normals}
            ],
            "cameras": [
                {
                    "name": "c",
                    "eye": [0.7, 2.0, 2.5],
                    "target": [0, 0, 0],
                    "resolution": [64, 48],
                    "near": 0.5,
                    "far": 20,
                }
            ],
        }
    )


def _facets_holding(scene, cam, g):
    """Per hit pixel, the camera-facing unit normals (T, 3) of the mesh's triangles and whether each
    triangle holds the pixel's point P = depth * ray (on its plane and inside its edges, to 1e-4 of
    the depth: a pixel centre on a shared edge is held by both). Reference: the mesh's face normals
    in float64 numpy, the cross product of the view-space corners."""
    (obj,) = scene.objects
    c = cam.to_view(obj.vertices)[obj.faces]  # (T, 3 corners, 3)
    n = np.cross(c[:, 1] - c[:, 0], c[:, 2] - c[:, 0])
    n /= np.linalg.norm(n, axis=1, keepdims=True)
    n = np.where((np.sum(n * c[:, 0], axis=1) > 0)[:, None], -n, n)  # towards the eye at the origin
    p = cam.pixel_rays()[g.mask] * g.view_depth[g.mask][:, None].astype(np.float64)  # (N, 3)
    tol = 1e-4 * g.view_depth[g.mask][:, None]
    on_plane = np.abs((p @ n.T) - np.sum(n * c[:, 0], axis=1)[None, :]) <= tol
    inside = on_plane.copy()
    for k in range(3):  # P on the inner side of each edge, within tol
        a, b = c[:, k], c[:, (k + 1) % 3]
        inward = np.cross(n, b - a)  # in the plane, perpendicular to the edge, towards the triangle
        inward /= np.linalg.norm(inward, axis=1, keepdims=True)
        inward = np.where((np.sum(inward * (c[:, (k + 2) % 3] - a), axis=1) < 0)[:, None], -inward, inward)
        inside &= (p @ inward.T) - np.sum(inward * a, axis=1)[None, :] >= -tol
    return n, inside


@pytest.mark.parametrize("normals", ["vertex", "face"])
def test_geometric_normal_is_the_plane_of_the_triangle_at_the_pixel(ctx, normals):
    """view_normal_geo at every hit pixel is the face normal of a mesh triangle that holds the pixel's
    point (closed form: the triangles' planes in numpy), turned to the camera; NaN on background. With
    vertex normals it is not the shading normal (view_normal, interpolated); with face normals the two
    channels are the same values bit for bit."""
    scene = _terrain_scene(normals)
    cam = scene.camera()
    g = GBufferRenderer(ctx).render(scene, cam)
    assert g.channels == ("view_depth", "view_normal", "view_normal_geo")
    assert g.mask.sum() > 0.5 * g.mask.size
    assert np.isnan(g.view_normal_geo[~g.mask]).all()
    n, inside = _facets_holding(scene, cam, g)
    assert inside.any(axis=1).all()  # every hit point lies on the mesh
    geo = g.view_normal_geo[g.mask].astype(np.float64)
    # the normal of one of the triangles holding P (two where P lies on a shared edge)
    err = np.linalg.norm(geo[:, None, :] - n[None, :, :], axis=2)
    assert np.all(np.min(np.where(inside, err, np.inf), axis=1) < 1e-6)
    angle = np.degrees(np.arccos(np.clip(np.sum(geo * g.view_normal[g.mask], axis=1), -1, 1)))
    if normals == "face":
        np.testing.assert_array_equal(g.view_normal_geo, g.view_normal)  # NaN background in both
    else:
        assert np.median(angle) > 1.0  # interpolated vertex normals are not the facets' planes


def test_geometric_normal_of_a_floor_seen_from_below_is_its_face_normal(ctx):
    """A face-normal floor seen from below: view_normal_geo is the floor's normal turned to the camera
    (closed form: world down rotated into the view), the same values as view_normal."""
    scene = _floor_scene(eye=(0, -2.0, 3.0), target=(0, -1.0, 0.0))
    cam = scene.camera()
    g = GBufferRenderer(ctx).render(scene, cam)
    down_view = cam.view_matrix[:3, :3] @ np.array([0.0, -1.0, 0.0])
    np.testing.assert_allclose(g.view_normal_geo[g.mask], np.broadcast_to(down_view, (g.mask.sum(), 3)), atol=1e-6)
    np.testing.assert_array_equal(g.view_normal_geo, g.view_normal)
