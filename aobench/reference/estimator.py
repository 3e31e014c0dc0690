"""One AO sample: trace a ray from a surface point and return 1 - V(w) W(d) (docs/definition.md, "The AO
definition and the ground truth").

Shared by the wavefront reference (integrator.py) and the Mitsuba integrator plugin
(plugin.py), so both compute exactly the same definition; both start from the primary hits and
facing normals of aobench.mitsuba.hits.
"""

from __future__ import annotations

from aobench.definition import AODefinition

OFFSET_POINT = 2.0**-17
"""AO ray origins move this much times max|p| (64 float32 ulps) ..."""
OFFSET_EDGE = 2.0**-20
"""... plus this much times the hit triangle's longest edge (8 ulps): ray_offset."""


def ray_offset(si):
    """How far an AO ray's origin moves off the hit point ``si.p``, along the geometric normal.

    OFFSET_POINT * max|p| + OFFSET_EDGE * (the hit triangle's longest edge), p camera-relative.
    Embree intersects in float32 relative to the ray origin: the hit point lies off its plane by a
    few ulps of max|p|, and the plane distance of a moved origin is computed from the triangle's
    corners, with an error of about 2^-24 times their distance, the edge length (measured: with
    64 ulps of max|p| alone, AO rays from a 600-unit two-triangle floor seen from 3 units hit it
    again; 16 ulps of the edge never did). Both terms are pure ratios of the scene's size, so
    scaling a scene scales the offset. Mitsuba's spawn_ray offsets by (1 + max|p|) * 8.9e-5, an
    absolute floor that is 9% of R at scale 1e-3 and, at scale 1, a bias of up to 1e-3 near
    creases and a jump over slots a few times 1e-4 wide (docs/definition.md, "The AO definition and the
    ground truth"). Triangles only: without texture coordinates a mesh's dp_du and dp_dv are its
    edges p1 - p0 and p2 - p0.
    """
    import drjit as dr

    edge = dr.maximum(dr.maximum(dr.norm(si.dp_du), dr.norm(si.dp_dv)), dr.norm(si.dp_du - si.dp_dv))
    scale = dr.maximum(dr.maximum(dr.abs(si.p.x), dr.abs(si.p.y)), dr.abs(si.p.z))
    return OFFSET_POINT * scale + OFFSET_EDGE * edge


def sample_accessibility(mi_scene, p, n_geo, n_shading, offset, local_dir, definition: AODefinition):
    """1 - V W for the direction ``local_dir`` (in the frame of ``n_shading``) from the point ``p``.

    A direction under the geometric surface (possible when the shading normal is a vertex
    normal) enters the solid: the surface itself blocks it at distance 0, so it counts as
    occluded with W(0) = 1 and traces no ray. Every other ray starts at ``p`` moved by
    ``offset`` (ray_offset) along ``n_geo``, the side it leaves on, so an open flat surface
    never hits itself and reads exactly 1. It stops at the radius R (maxt): farther geometry
    never counts. With falloff ``none`` only visibility matters and an any-hit shadow ray
    (ray_test) suffices; otherwise the nearest hit distance d gives W(d) = 1 - d/R (linear) or
    1 - d^2/R^2 (quadratic).
    """
    import drjit as dr
    import mitsuba as mi

    d = mi.Frame3f(n_shading).to_world(local_dir)
    under = dr.dot(d, n_geo) < 0
    radius = definition.radius
    ray = mi.Ray3f(p + n_geo * offset, d)
    # Ray3f(o, d, x) would read x as the time, not maxt. (mypy: the stubs type maxt as drjit.auto.ad.Float,
    # the variant-free alias; mi.Float is the active variant's concrete Float.)
    ray.maxt = mi.Float(radius)  # type: ignore[assignment]
    if definition.falloff == "none":
        return dr.select(under | mi_scene.ray_test(ray, ~under), mi.Float(0.0), mi.Float(1.0))
    pi = mi_scene.ray_intersect_preliminary(ray, active=~under)
    ratio = pi.t * (1.0 / radius)
    weight = 1.0 - ratio if definition.falloff == "linear" else 1.0 - ratio * ratio
    return dr.select(under, 0.0, 1.0 - dr.select(pi.is_valid(), dr.maximum(weight, 0.0), 0.0))
