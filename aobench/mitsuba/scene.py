"""Build a Mitsuba 3 scene that sees exactly what the rasterizer sees (its primary hits: hits.py).

The meshes are placed in the camera's view space (the same float64 camera-relative
transform the G-buffer uses, then float32), and the sensor sits at the origin looking
down -z with +y up, the same vertical field of view (``fov_axis: y``) and clip planes.
Primary rays go through pixel centres: Mitsuba's perspective sensor is sampled at
((j + 0.5) / W, (i + 0.5) / H), its film origin being the top-left corner, so row 0 is
the top row as in every aobench array (docs/definition.md, "The AO definition and the ground truth").
"""

from __future__ import annotations

from typing import Any

import numpy as np

from aobench.geometry import clip_triangles, cube_half_spaces
from aobench.runtime import select_mitsuba_variant
from aobench.scene import Camera, Scene


def sensor_dict(camera: Camera) -> dict[str, Any]:
    """A perspective sensor at the view-space origin with one unjittered sample per pixel centre."""
    import mitsuba as mi

    return {
        "type": "perspective",
        "fov": camera.fov_y,
        "fov_axis": "y",
        "near_clip": camera.near,
        "far_clip": camera.far,
        "to_world": mi.ScalarTransform4f().look_at(origin=[0, 0, 0], target=[0, 0, -1], up=[0, 1, 0]),
        "sampler": {"type": "stratified", "sample_count": 1, "jitter": False},
        "film": {
            "type": "hdrfilm",
            "width": camera.width,
            "height": camera.height,
            "rfilter": {"type": "box"},
            "pixel_format": "rgb",
        },
    }


CLIP_REACH_TRIGGER = 64.0
"""A triangle is cut to the reach cube only if a corner lies beyond this many reaches from the camera
(not the G-buffer's CLIP_FRUSTUM_TRIGGER, a multiple of the view frustum)."""


def _clip_to_reach(vertices: np.ndarray, faces: np.ndarray, normals: np.ndarray | None, reach: float):
    """Huge triangles cut to the cube |x|, |y|, |z| <= reach around the camera, in float64.

    Embree intersects in float32 relative to the triangle's corners: on a floor of 1e5 units seen
    from 5 units away the hit points and the AO rays' self-intersection tests lose all precision
    (the stress suite: pathtraced error 0.2 to 0.6 on floors of 1e5 to 1e8). Nothing beyond the reach
    (far plane plus AO radius) can be seen or reached by an AO ray, so the cut changes no result.
    Returns a triangle soup (vertices, faces, normals) when something was cut, else the input.
    """
    corners = vertices[faces]
    huge = (np.abs(corners) > CLIP_REACH_TRIGGER * reach).any(axis=(1, 2))
    if not huge.any():
        return vertices, faces, normals
    corner_normals = normals[faces] if normals is not None else np.zeros_like(corners)
    tris, tri_normals, _ = clip_triangles(corners, corner_normals, huge, cube_half_spaces(reach))
    soup = tris.reshape(-1, 3)
    soup_normals = tri_normals.reshape(-1, 3) if normals is not None else None
    if soup_normals is not None:
        soup_normals /= np.maximum(np.linalg.norm(soup_normals, axis=1, keepdims=True), 1e-30)
    return soup, np.arange(len(soup), dtype=np.int64).reshape(-1, 3), soup_normals


def _mesh(obj, camera: Camera, bsdf=None, reach: float | None = None):
    import mitsuba as mi

    vertices = camera.to_view(obj.vertices)
    normals = camera.directions_to_view(obj.vertex_normals) if obj.vertex_normals is not None else None
    vertices, faces, normals = _clip_to_reach(vertices, obj.faces, normals, reach or camera.far)
    props = mi.Properties()
    if bsdf is not None:
        props["bsdf"] = bsdf
    mesh = mi.Mesh(
        obj.name,
        vertex_count=len(vertices),
        face_count=len(faces),
        has_vertex_normals=normals is not None,
        has_vertex_texcoords=False,
        props=props,
    )
    params = mi.traverse(mesh)
    params["vertex_positions"] = mi.Float(vertices.astype(np.float32).ravel())
    params["faces"] = mi.UInt32(faces.astype(np.uint32).ravel())
    if normals is not None:
        params["vertex_normals"] = mi.Float(normals.astype(np.float32).ravel())
    params.update()
    return mesh


def mitsuba_scene(
    scene: Scene, camera: Camera, bsdf: dict | None = None, extra: dict | None = None, radius: float = 0.0
):
    """The scene in Mitsuba, in ``camera``'s view space, with the matched sensor.

    ``bsdf`` (a plugin dict) is given to every mesh; ``extra`` adds entries (an emitter,
    an integrator) to the scene dict. ``radius`` is the AO radius the scene will be traced with:
    huge triangles are cut to the camera's far plane plus it (_clip_to_reach).
    """
    select_mitsuba_variant()
    import mitsuba as mi

    bsdf_obj = mi.load_dict(bsdf) if bsdf is not None else None
    d: dict[str, Any] = {"type": "scene", "sensor": sensor_dict(camera)}
    for i, obj in enumerate(scene.objects):
        d[f"mesh{i}_{obj.name}"] = _mesh(obj, camera, bsdf_obj, camera.far + radius)
    d.update(extra or {})
    return mi.load_dict(d)
