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
    assert np.max(rel[interior]) < 1e-4
    assert np.max(angle[interior]) < 0.1

    both = g.mask & m["mask"]
    differing = both & ((rel > 1e-4) | (angle > 0.1))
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
