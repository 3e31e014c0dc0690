"""One AO sample: trace a ray from a surface point and return 1 - V(w) W(d) (BRIEF section 2).

Shared by the wavefront reference (integrator.py) and the Mitsuba integrator plugin
(plugin.py), so both compute exactly the same definition.
"""

from __future__ import annotations

from aobench.definition import AODefinition


def facing_normals(si, ray):
    """Geometric and shading normals flipped to the side the ray came from (the G-buffer's rule)."""
    import drjit as dr

    back = dr.dot(si.n, ray.d) > 0
    return dr.select(back, -si.n, si.n), dr.select(back, -si.sh_frame.n, si.sh_frame.n)


def sample_accessibility(mi_scene, p, n_geo, n_shading, local_dir, definition: AODefinition):
    """1 - V W for the direction ``local_dir`` (in the frame of ``n_shading``) from the point ``p``.

    The ray starts at ``p`` offset by Mitsuba's spawn_ray along the geometric normal, towards
    the side the direction leaves on, so an open flat surface never hits itself and reads
    exactly 1. It stops at the radius R (maxt): farther geometry never counts. With falloff
    ``none`` only visibility matters and an any-hit shadow ray (ray_test) suffices; otherwise
    the nearest hit distance d gives W(d) = 1 - d/R (linear) or 1 - d^2/R^2 (quadratic).
    """
    import drjit as dr
    import mitsuba as mi

    si = dr.zeros(mi.SurfaceInteraction3f)
    si.p = p
    si.n = n_geo
    ray = si.spawn_ray(mi.Frame3f(n_shading).to_world(local_dir))
    radius = definition.radius
    ray.maxt = mi.Float(radius)
    if definition.falloff == "none":
        return dr.select(mi_scene.ray_test(ray), mi.Float(0.0), mi.Float(1.0))
    pi = mi_scene.ray_intersect_preliminary(ray)
    ratio = pi.t * (1.0 / radius)
    weight = 1.0 - ratio if definition.falloff == "linear" else 1.0 - ratio * ratio
    return 1.0 - dr.select(pi.is_valid(), dr.maximum(weight, 0.0), 0.0)
