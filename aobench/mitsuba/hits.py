"""Primary rays and hits through pixel centres in a Mitsuba scene (aobench.mitsuba.scene), the one
primary-hit code of aobench: the reference integrator, its plugin and the G-buffer cross-checks see
the same hits, with the same facing rule as the G-buffer.

Mitsuba's perspective sensor is sampled at ((j + 0.5) / W, (i + 0.5) / H), its film origin being
the top-left corner, so row 0 is the top row as in every aobench array (docs/definition.md, "The AO
definition and the ground truth").
"""

from __future__ import annotations

import numpy as np

from aobench.mitsuba.scene import mitsuba_scene
from aobench.scene import Camera, Scene


def facing_normals(si, ray):
    """Geometric and shading normals flipped to the side the ray came from (the G-buffer's rule)."""
    import drjit as dr

    back = dr.dot(si.n, ray.d) > 0
    return dr.select(back, -si.n, si.n), dr.select(back, -si.sh_frame.n, si.sh_frame.n)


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


NUDGE_PX = (1e-3, 7e-4)  # pixels: far below any AO variation, far above a ray's rounding


def pixel_centre_hits(mi_scene, camera: Camera, first: int = 0, count: int | None = None):
    """Primary hits through the centres of pixels first .. first + count - 1 (default: every pixel):
    (SurfaceInteraction3f, Ray3f), the ray being the one that made each hit.

    The one primary-ray function of aobench: the reference (aobench.reference.integrator) and the
    G-buffer cross-checks (primary_hits) both see exactly these hits. Mitsuba's ray-triangle test is
    not watertight: a ray through a shared vertex or along a shared edge can pass between the
    triangles (the stress suite: 2 of 9 rays around an icosphere vertex, seen from the sphere's
    centre, where the G-buffer has a hit). A miss is tried once more with the pixel position moved
    by NUDGE_PX; true background misses again.
    """
    import drjit as dr

    count = camera.width * camera.height - first if count is None else count
    ray = pixel_centre_rays_range(mi_scene, camera, first, count)
    si = mi_scene.ray_intersect(ray)
    nudged = pixel_centre_rays_range(mi_scene, camera, first, count, offset=NUDGE_PX)
    missed = ~si.is_valid()
    si_nudged = mi_scene.ray_intersect(nudged, active=missed)
    retry = missed & si_nudged.is_valid()
    return dr.select(retry, si_nudged, si), dr.select(retry, nudged, ray)


def primary_hits(scene: Scene, camera: Camera, mi_scene=None) -> dict[str, np.ndarray]:
    """Mitsuba's primary hits through pixel centres: view_depth, view_normal, view_normal_geo and mask,
    rows top-first.

    The same arrays as the G-buffer, from ray tracing instead of rasterization, and the same hits
    as the reference's (pixel_centre_hits); used to check that both see the same surface point in
    every pixel.
    """
    mi_scene = mi_scene if mi_scene is not None else mitsuba_scene(scene, camera)
    si, ray = pixel_centre_hits(mi_scene, camera)
    w, h = camera.resolution
    mask = np.asarray(si.is_valid()).reshape(h, w)
    # drjit 3-vectors convert to (3, N) arrays
    p = np.asarray(si.p).T.reshape(h, w, 3)
    n_geo, n_shading = facing_normals(si, ray)
    n = np.asarray(n_shading).T.reshape(h, w, 3)
    depth = (-p[..., 2]).astype(np.float32)
    depth[~mask] = np.nan
    normal = n.astype(np.float32)
    normal[~mask] = np.nan
    normal_geo = np.asarray(n_geo).T.reshape(h, w, 3).astype(np.float32)
    normal_geo[~mask] = np.nan
    return {"view_depth": depth, "view_normal": normal, "view_normal_geo": normal_geo, "mask": mask}
