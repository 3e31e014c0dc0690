"""Pixels whose AO is known exactly without sampling: nothing lies within R on their open side.

A reference pixel whose hemisphere reaches no geometry within R reads 1 - (the weighted fraction
of the hemisphere under the geometric surface), exactly: 1 for a face-normal surface, and for a
vertex normal at angle a to the geometric normal 1 - a/pi (uniform: the lune between the two
hemispheres has solid angle 2a) or (1 + cos a)/2 (cosine: the lune's projection on the shading
disk is half the disk less half an ellipse of semi-axes 1 and cos a). Such pixels need no rays
and have no error; sampling them only to conclude that every sample agreed is what made the old
stopping rule need N >= 1/target samples (docs/definition.md, "The AO definition and the ground truth").

The test is conservative: a pixel is certified only when no triangle can hold a point within
R + offset of it at a height of at least offset/2 above its geometric plane, the only points its
AO rays (from offset above the plane, at most R long, leaving on the upper side) can reach:

- its own mesh: every vertex of the mesh lies at most offset/2 above the plane of the triangle
  the pixel is on (a plane, or a convex mesh seen from outside), a triangle's highest point being
  a corner;
- every other mesh: each of its triangles is farther than R + offset or lies wholly at most
  offset/2 above that plane (meshes of at most EXACT_TRIANGLES triangles, a floor say, whose
  axis-aligned box in view space is loose when it is tilted); for larger meshes the same of their
  bounding box (a box's highest point is a corner).

It reads the float32 triangles Mitsuba traces (mi.traverse), so it tests the geometry the rays
see. Vertex heights over all faces cost faces x vertices; a mesh above OWN_MESH_PAIRS is never
certified free of itself (its pixels are sampled as before).
"""

from __future__ import annotations

import numpy as np

OWN_MESH_PAIRS = 3e8
EXACT_TRIANGLES = 64
_CHUNK = 1 << 22


def _face_height_range(vertices: np.ndarray, faces: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Per face, bounds on the highest and lowest vertex of the whole mesh above the face's plane (+n side).

    Computed in float32 about the mesh's centre (half the memory traffic of float64 on the F x V
    products), then widened by 8 float32 ulps of the largest centred coordinate, which bounds the
    rounding of a 3-term dot product and its subtraction."""
    centre = 0.5 * (vertices.min(axis=0) + vertices.max(axis=0))
    v = vertices - centre
    corners = v[faces]
    n = np.cross(corners[:, 1] - corners[:, 0], corners[:, 2] - corners[:, 0])
    n /= np.maximum(np.linalg.norm(n, axis=1, keepdims=True), 1e-300)
    base = np.einsum("ij,ij->i", n, corners[:, 0]).astype(np.float32)
    n32, vt = n.astype(np.float32), np.ascontiguousarray(v.T, dtype=np.float32)
    hi, lo = np.empty(len(faces)), np.empty(len(faces))
    rows = max(1, _CHUNK // max(1, len(v)))
    for s in range(0, len(faces), rows):
        h = n32[s : s + rows] @ vt
        hi[s : s + rows] = h.max(axis=1) - base[s : s + rows]
        lo[s : s + rows] = h.min(axis=1) - base[s : s + rows]
    margin = 8 * 2.0**-24 * float(np.abs(v).max(initial=0.0)) * 3
    return hi + margin, lo - margin


def _triangle_distance(p: np.ndarray, tri: np.ndarray) -> np.ndarray:
    """Distance from each point of ``p`` (n x 3) to the triangle ``tri`` (3 x 3): to its plane where the
    point projects inside it, else to the nearest of its edges."""
    a, b, c = tri
    n = np.cross(b - a, c - a)
    n /= np.linalg.norm(n)
    h = (p - a) @ n
    q = p - h[:, None] * n
    inside = np.ones(len(p), bool)
    for u, v in ((a, b), (b, c), (c, a)):
        inside &= np.cross(v - u, q - u) @ n >= 0
    best = np.where(inside, np.abs(h), np.inf)
    for u, v in ((a, b), (b, c), (c, a)):
        e = v - u
        t = np.clip((p - u) @ e / (e @ e), 0.0, 1.0)
        best = np.minimum(best, np.linalg.norm(p - (u + t[:, None] * e), axis=1))
    return best


def _mesh_arrays(mi_scene) -> list[tuple[np.ndarray, np.ndarray]]:
    import mitsuba as mi

    out = []
    for shape in mi_scene.shapes():
        params = mi.traverse(shape)
        v = np.asarray(params["vertex_positions"], dtype=np.float64).reshape(-1, 3)
        f = np.asarray(params["faces"], dtype=np.int64).reshape(-1, 3)
        out.append((v, f))
    return out


def certify_open(mi_scene, hits, definition) -> tuple[np.ndarray, np.ndarray]:
    """(certified, value) per hit: which hits reach no geometry within R, and their exact accessibility."""
    radius = definition.radius
    p = hits.points.astype(np.float64)
    n = hits.normals_geo.astype(np.float64)
    ns = hits.normals_shading.astype(np.float64)
    half = 0.5 * hits.offsets.astype(np.float64)
    reach = radius + 2.0 * half
    certified = np.ones(len(p), bool)
    for i, (v, f) in enumerate(_mesh_arrays(mi_scene)):
        on = hits.shape == i
        if on.any():
            if len(f) * len(v) > OWN_MESH_PAIRS:
                certified[on] = False
            else:
                hosts, host_of = np.unique(hits.prim[on], return_inverse=True)  # only faces that hold hits
                hi, lo = _face_height_range(v, f[hosts])
                hi, lo = hi[host_of], lo[host_of]
                corners = v[f[hits.prim[on]]]
                face_n = np.cross(corners[:, 1] - corners[:, 0], corners[:, 2] - corners[:, 0])
                up = np.einsum("ij,ij->i", face_n, n[on]) >= 0  # the pixel sees the face's +n side
                certified[on] &= np.where(up, hi, -lo) <= half[on]
        off = ~on & certified
        if not off.any():
            continue
        q, m = p[off], n[off]
        if len(f) <= EXACT_TRIANGLES:
            free = np.ones(len(q), bool)
            for tri in v[f]:
                top = ((tri[None, :, :] - q[:, None, :]) * m[:, None, :]).sum(axis=2).max(axis=1)
                free &= (top <= half[off]) | (_triangle_distance(q, tri) >= reach[off])
            certified[off] = free
            continue
        lo_box, hi_box = v.min(axis=0), v.max(axis=0)
        gap = np.linalg.norm(np.maximum(np.maximum(lo_box - q, q - hi_box), 0.0), axis=1)
        box = np.array(np.meshgrid(*zip(lo_box, hi_box, strict=True), indexing="ij")).reshape(3, -1).T
        top = ((box[None, :, :] - q[:, None, :]) * m[:, None, :]).sum(axis=2).max(axis=1)
        certified[off] = (gap >= reach[off]) | (top <= half[off])
    cos_a = np.einsum("ij,ij->i", ns, n)
    a = np.arctan2(np.linalg.norm(np.cross(ns, n), axis=1), cos_a)  # exactly 0 for face normals
    value = 1.0 - a / np.pi if definition.weighting == "uniform" else 0.5 * (1.0 + np.cos(a))
    return certified, value
