"""Build a Mitsuba 3 scene that sees exactly what the rasterizer sees.

The meshes are placed in the camera's view space (the same float64 camera-relative
transform the G-buffer uses, then float32), and the sensor sits at the origin looking
down -z with +y up, the same vertical field of view (``fov_axis: y``) and clip planes.
Primary rays go through pixel centres: Mitsuba's perspective sensor is sampled at
((j + 0.5) / W, (i + 0.5) / H), its film origin being the top-left corner, so row 0 is
the top row as in every aobench array (BRIEF sections 5 and 12).
"""

from __future__ import annotations

from typing import Any

import numpy as np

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


def _mesh(obj, camera: Camera, bsdf=None):
    import mitsuba as mi

    vertices = camera.to_view(obj.vertices).astype(np.float32)
    props = mi.Properties()
    if bsdf is not None:
        props["bsdf"] = bsdf
    mesh = mi.Mesh(
        obj.name,
        vertex_count=len(vertices),
        face_count=len(obj.faces),
        has_vertex_normals=obj.vertex_normals is not None,
        has_vertex_texcoords=False,
        props=props,
    )
    params = mi.traverse(mesh)
    params["vertex_positions"] = mi.Float(vertices.ravel())
    params["faces"] = mi.UInt32(obj.faces.astype(np.uint32).ravel())
    if obj.vertex_normals is not None:
        params["vertex_normals"] = mi.Float(camera.directions_to_view(obj.vertex_normals).astype(np.float32).ravel())
    params.update()
    return mesh


def mitsuba_scene(scene: Scene, camera: Camera, bsdf: dict | None = None, extra: dict | None = None):
    """The scene in Mitsuba, in ``camera``'s view space, with the matched sensor.

    ``bsdf`` (a plugin dict) is given to every mesh; ``extra`` adds entries (an emitter,
    an integrator) to the scene dict.
    """
    select_mitsuba_variant()
    import mitsuba as mi

    bsdf_obj = mi.load_dict(bsdf) if bsdf is not None else None
    d: dict[str, Any] = {"type": "scene", "sensor": sensor_dict(camera)}
    for i, obj in enumerate(scene.objects):
        d[f"mesh{i}_{obj.name}"] = _mesh(obj, camera, bsdf_obj)
    d.update(extra or {})
    return mi.load_dict(d)


def pixel_centre_rays(mi_scene, camera: Camera):
    """One primary ray per pixel centre, pixels in row-major order from the top-left."""
    return pixel_centre_rays_range(mi_scene, camera, 0, camera.width * camera.height)


def pixel_centre_rays_range(mi_scene, camera: Camera, first: int, count: int, offset: tuple[float, float] = (0, 0)):
    """Primary rays through the centres of pixels first .. first + count - 1 (row-major from the top-left),
    optionally moved by ``offset`` pixels."""
    import drjit as dr
    import mitsuba as mi

    w, h = camera.resolution
    idx = dr.arange(mi.UInt32, count) + dr.opaque(mi.UInt32, first)
    x = mi.Float(idx % w) + (0.5 + offset[0])
    y = mi.Float(idx // w) + (0.5 + offset[1])
    sensor = mi_scene.sensors()[0]
    ray, _ = sensor.sample_ray(
        time=0.0,
        sample1=0.5,
        sample2=mi.Point2f(x / w, y / h),
        sample3=mi.Point2f(0.5, 0.5),
    )
    return ray


def facing_shading_normal(si, ray):
    """The shading normal flipped to face the ray's origin (the G-buffer's two-sided rule)."""
    from aobench.reference.estimator import facing_normals

    return facing_normals(si, ray)[1]


def primary_hits(scene: Scene, camera: Camera, mi_scene=None) -> dict[str, np.ndarray]:
    """Mitsuba's primary hits through pixel centres: view_depth, view_normal and mask, rows top-first.

    The same arrays as the G-buffer, from ray tracing instead of rasterization; used to check
    that both see the same surface point in every pixel.
    """
    mi_scene = mi_scene if mi_scene is not None else mitsuba_scene(scene, camera)
    ray = pixel_centre_rays(mi_scene, camera)
    si = mi_scene.ray_intersect(ray)
    w, h = camera.resolution
    mask = np.asarray(si.is_valid()).reshape(h, w)
    # drjit 3-vectors convert to (3, N) arrays
    p = np.asarray(si.p).T.reshape(h, w, 3)
    n = np.asarray(facing_shading_normal(si, ray)).T.reshape(h, w, 3)
    depth = (-p[..., 2]).astype(np.float32)
    depth[~mask] = np.nan
    normal = n.astype(np.float32)
    normal[~mask] = np.nan
    return {"view_depth": depth, "view_normal": normal, "mask": mask}
