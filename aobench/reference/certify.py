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

The triangle-by-triangle test decides, for every pixel and triangle, what the exhaustive test
(_exact_free: every pixel against every triangle, in float64) decides, without evaluating it for
most pairs (_free_of_triangles). A pair is settled from bounds only where they clear the
threshold by a margin, _MARGIN_ULPS float64 ulps of the coordinates involved, times the
triangle's conditioning (its two longest edges over twice its area, which scales the rounding of
its unit normal): far wider than the few ulps by which the exhaustive test's float64 values can
differ from the exact ones (Higham, "Accuracy and Stability of Numerical Algorithms", 2nd ed.,
sec. 3.1: a sum of n products is off by at most n u times the sum of the products' magnitudes),
so a settled decision is the exhaustive test's own. Bounds, cheapest first: the mesh's bounding
box (only the pixels within the largest reach and margin of it are looked at, found by bisection
in the pixels sorted along x, so a small mesh costs what the pixels near it cost), the sphere
about the box's centre, then per triangle the height of its highest corner over the pixel's
plane, the sphere about its centroid and its plane's distance; a pair these leave open gets the
point-triangle distance; a pair within the margin of either threshold (and any ill-conditioned
or degenerate triangle) is left to the exhaustive test of that triangle against all the pixels,
as before.
"""

from __future__ import annotations

from typing import Any

import numpy as np

OWN_MESH_PAIRS = 3e8
EXACT_TRIANGLES = 64
_CHUNK = 1 << 22
# pixel-triangle pairs bounded at once (_free_of_triangles): a few MiB of float64 temporaries; open
# pairs are measured a triangle at a time where they average this many per triangle (the per-pair
# gather of triangles costs more than it saves there), else all at once
_PAIRS = 1 << 15
_PER_TRIANGLE = 2048
# the margin, in float64 ulps (2^-52) of the coordinates' scale, by which a bound must clear a
# threshold to settle a pair: the exhaustive test's rounding is a few tens of ulps of that scale
# (times the conditioning), so 2^12 ulps (about 1e-12 of the scene's size) leaves a factor of 100
_MARGIN_ULPS = 2.0**12
# triangles whose conditioning exceeds this (slivers, degenerate ones) are always tested exhaustively
_CONDITION_MAX = 1e4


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


def _exact_free(tri: np.ndarray, q: np.ndarray, m: np.ndarray, half: np.ndarray, reach: np.ndarray) -> np.ndarray:
    """Per point, the exhaustive test against one triangle: its highest corner lies at most ``half`` above
    the point's plane (normal ``m``), or the triangle lies at least ``reach`` away."""
    top = ((tri[None, :, :] - q[:, None, :]) * m[:, None, :]).sum(axis=2).max(axis=1)
    return (top <= half) | (_triangle_distance(q, tri) >= reach)


def _dot(x: np.ndarray, y: np.ndarray) -> np.ndarray:
    return np.einsum("...j,...j->...", x, y)


class _Points:
    """The hits in float64 with what _free_of_triangles' bounds read, computed once per certify_open:
    |m|, max |p| per point, the order of the points along x (to find those near a box by bisection)
    and the largest of each, which bound every point's margin."""

    def __init__(self, p: np.ndarray, m: np.ndarray, half: np.ndarray, reach: np.ndarray):
        self.p, self.m, self.half, self.reach = p, m, half, reach
        self.m_len = np.linalg.norm(m, axis=1)
        self.p_inf = np.abs(p).max(axis=1, initial=0.0)
        self.finite = bool(
            np.isfinite(p).all() and np.isfinite(m).all() and np.isfinite(half).all() and np.isfinite(reach).all()
        )
        # sorted at the second box: one box costs a pass anyway (None: no box yet, (): one box seen)
        self.x_order: Any = None
        self.x_sorted: Any = None
        self.worst = [float(a.max(initial=0.0)) for a in (self.m_len, self.p_inf, np.abs(reach), np.abs(half))]

    def margin(self, condition: float, scale: float, i=slice(None)) -> np.ndarray:
        """Per point (``i``), the margin a bound must clear: _MARGIN_ULPS ulps of every magnitude a pair's
        arithmetic meets (coordinates of point and triangle, reach, half), times the conditioning."""
        factor = _MARGIN_ULPS * 2.0**-52 * condition
        return (
            factor
            * (1.0 + self.m_len[i])
            * (4.0 * (self.p_inf[i] + scale) + np.abs(self.reach[i]) + np.abs(self.half[i]))
        )

    def near_box(self, lo: np.ndarray, hi: np.ndarray, condition: float, scale: float, among: np.ndarray) -> np.ndarray:
        """Indices of the points of ``among`` within reach plus margin of the box [lo, hi] (a superset: the
        largest reach and margin of all points); every other point is farther from the box than that."""
        if not self.finite:
            return np.flatnonzero(among)
        m_len, p_inf, reach, half = self.worst
        e = reach + _MARGIN_ULPS * 2.0**-52 * condition * (1.0 + m_len) * (4.0 * (p_inf + scale) + reach + half)
        if self.x_order is None:
            self.x_order = ()
            idx = np.flatnonzero(among)
            p = self.p[idx]
            return idx[((p >= lo - e) & (p <= hi + e)).all(axis=1)]
        if not len(self.x_order):
            self.x_order = np.argsort(self.p[:, 0], kind="stable")
            self.x_sorted = self.p[self.x_order, 0]
        first = np.searchsorted(self.x_sorted, lo[0] - e, side="left")
        last = np.searchsorted(self.x_sorted, hi[0] + e, side="right")
        idx = self.x_order[first:last]
        yz = self.p[idx, 1:]
        keep = among[idx] & ((yz >= lo[1:] - e) & (yz <= hi[1:] + e)).all(axis=1)
        return np.sort(idx[keep])


def _free_of_triangles(tris: np.ndarray, points: _Points, among: np.ndarray) -> np.ndarray:
    """Per point of ``among`` (a mask over ``points``, in their order), whether every triangle of ``tris``
    (T x 3 x 3) passes _exact_free: the same decisions, bounds first (module docstring). A pair is settled
    only where a bound clears its threshold by the margin; a triangle with a pair left open, or
    ill-conditioned, is tested exhaustively (_exact_free) against every point of ``among``."""
    count = int(among.sum())
    free = np.ones(count, bool)
    if not count or not len(tris):
        return free
    a, b, c = tris[:, 0], tris[:, 1], tris[:, 2]
    edges = np.stack([b - a, c - b, a - c], axis=1)  # T x 3 x 3: edge j runs from corner j
    lengths = np.sort(np.linalg.norm(edges, axis=2), axis=1)
    normal = np.cross(edges[:, 0], -edges[:, 2])
    area2 = np.linalg.norm(normal, axis=1)
    with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
        condition = lengths[:, 2] * lengths[:, 1] / area2
    good = np.isfinite(condition) & (condition <= _CONDITION_MAX) & np.isfinite(tris).all(axis=(1, 2))
    exhaustive = np.flatnonzero(~good)
    if good.any():
        g = np.flatnonzero(good)
        corners = tris[g].reshape(-1, 3)
        worst, scale = float(condition[g].max()), float(np.abs(corners).max())
        # the triangles' bounding box and the sphere about its centre: no point of the triangles is nearer
        lo, hi = corners.min(axis=0), corners.max(axis=0)
        near = points.near_box(lo, hi, worst, scale, among)
        q, m, half, reach = points.p[near], points.m[near], points.half[near], points.reach[near]
        margin = points.margin(worst, scale, near)
        centre = 0.5 * (lo + hi)
        sphere = float(np.linalg.norm(corners - centre, axis=1).max())
        gap = np.linalg.norm(np.maximum(np.maximum(lo - q, q - hi), 0.0), axis=1)
        near_bound = np.maximum(np.linalg.norm(q - centre, axis=1) - sphere, gap)
        top_bound = _dot(centre - q, m) + sphere * points.m_len[near]
        open_ = np.flatnonzero(~((near_bound >= reach + margin) | (top_bound <= half - margin)))
        if len(open_):
            unit = normal[g] / area2[g, None]
            free_near = np.ones(len(near), bool)
            unsettled = _settle_pairs(tris[g], edges[g], unit, q, m, half, reach, margin, open_, free_near)
            exhaustive = np.union1d(exhaustive, g[unsettled])
            free[(np.cumsum(among) - 1)[near]] = free_near
    if len(exhaustive):
        q, m, half, reach = points.p[among], points.m[among], points.half[among], points.reach[among]
        for t in exhaustive:
            free &= _exact_free(tris[t], q, m, half, reach)
    return free


def _settle_pairs(tris, edges, unit, q, m, half, reach, margin, points, free) -> np.ndarray:
    """Clears ``free`` for each of ``points`` (indices into q) that some triangle certainly fails
    (its highest corner more than half above the point's plane and nearer than reach, both beyond the
    margin); returns the triangles (indices into tris) with a pair the margin leaves unsettled."""
    count = len(tris)
    centroid = tris.mean(axis=1)
    radius = np.linalg.norm(tris - centroid[:, None, :], axis=2).max(axis=1)
    plane = _dot(unit, tris[:, 0])
    corners_t = tris.reshape(-1, 3).T  # 3 x 3T, corner k of triangle t in column 3t + k
    unsettled = np.zeros(count, bool)
    rows = max(1, _PAIRS // count)
    for s in range(0, len(points), rows):
        idx = points[s : s + rows]
        idx = idx[free[idx]]  # a point that already failed cannot fail again
        if not len(idx):
            continue
        qc, mc, hc, rc, gc = q[idx], m[idx], half[idx][:, None], reach[idx][:, None], margin[idx][:, None]
        # height of each triangle's highest corner above the point's plane
        top = (mc @ corners_t).reshape(len(idx), count, 3).max(axis=2) - _dot(qc, mc)[:, None]
        low = top <= hc - gc
        d = np.linalg.norm(qc[:, None, :] - centroid[None], axis=2) - radius
        d = np.maximum(d, np.abs(qc @ unit.T - plane))  # a triangle is no nearer than its plane
        far = d >= rc + gc
        open_ = ~(low | far)
        opened = np.flatnonzero(open_.any(axis=0))
        if not len(opened):
            continue
        if open_.sum() >= _PER_TRIANGLE * len(opened):  # many points per triangle: one triangle at a time
            groups: list[tuple[Any, Any]] = [(np.flatnonzero(open_[:, t]), t) for t in opened]
        else:  # a few points per triangle: all pairs at once
            groups = [np.nonzero(open_)]
        for pi, ti in groups:
            if np.ndim(ti):
                dist = _pair_distance(qc[pi], tris[ti], edges[ti], unit[ti])
            else:
                dist = _triangle_distance(qc[pi], tris[ti])
            tp, hp, rp, gp = top[pi, ti], hc[pi, 0], rc[pi, 0], gc[pi, 0]
            settled_free = (tp <= hp - gp) | (dist >= rp + gp)
            fails = (tp > hp + gp) & (dist < rp - gp)
            free[idx[pi[fails]]] = False
            unsettled[np.broadcast_to(ti, pi.shape)[~(settled_free | fails)]] = True
    return np.flatnonzero(unsettled)


def _pair_distance(p: np.ndarray, tri: np.ndarray, edges: np.ndarray, unit: np.ndarray) -> np.ndarray:
    """_triangle_distance pair by pair: the distance from point p[i] (k x 3) to triangle tri[i] (k x 3 x 3),
    whose edges (k x 3 x 3, edge j from corner j) and unit normal (k x 3) are given."""
    rel = p[:, None, :] - tri  # k x 3 x 3: the point from each corner
    h = _dot(rel[:, 0], unit)
    inside = (_dot(np.cross(edges, rel - h[:, None, None] * unit[:, None, :]), unit[:, None, :]) >= 0).all(axis=1)
    t = np.clip(_dot(rel, edges) / _dot(edges, edges), 0.0, 1.0)
    edge = np.linalg.norm(rel - t[:, :, None] * edges, axis=2).min(axis=1)
    return np.where(inside, np.minimum(np.abs(h), edge), edge)


def _mesh_arrays(mi_scene) -> list[tuple[np.ndarray, np.ndarray]]:
    import mitsuba as mi

    out = []
    for shape in mi_scene.shapes():
        params = mi.traverse(shape)
        v = np.asarray(params["vertex_positions"], dtype=np.float64).reshape(-1, 3)
        f = np.asarray(params["faces"], dtype=np.int64).reshape(-1, 3)
        out.append((v, f))
    return out


def certify_open(mi_scene, hits, definition, *, exhaustive: bool = False) -> tuple[np.ndarray, np.ndarray]:
    """(certified, value) per hit: which hits reach no geometry within R, and their exact accessibility.

    ``exhaustive`` tests every hit against every triangle of the small meshes (_exact_free), the
    definition _free_of_triangles reproduces decision for decision (for tests and benchmarks)."""
    radius = definition.radius
    p = hits.points.astype(np.float64)
    n = hits.normals_geo.astype(np.float64)
    ns = hits.normals_shading.astype(np.float64)
    half = 0.5 * hits.offsets.astype(np.float64)
    reach = radius + 2.0 * half
    certified = np.ones(len(p), bool)
    points = None  # _Points, once a mesh needs them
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
        if len(f) <= EXACT_TRIANGLES:
            if exhaustive:
                q, m = p[off], n[off]
                free = np.ones(len(q), bool)
                for tri in v[f]:
                    free &= _exact_free(tri, q, m, half[off], reach[off])
            else:
                points = points or _Points(p, n, half, reach)
                free = _free_of_triangles(v[f], points, off)
            certified[off] = free
            continue
        q, m = p[off], n[off]
        lo_box, hi_box = v.min(axis=0), v.max(axis=0)
        gap = np.linalg.norm(np.maximum(np.maximum(lo_box - q, q - hi_box), 0.0), axis=1)
        box = np.array(np.meshgrid(*zip(lo_box, hi_box, strict=True), indexing="ij")).reshape(3, -1).T
        top = ((box[None, :, :] - q[:, None, :]) * m[:, None, :]).sum(axis=2).max(axis=1)
        certified[off] = (gap >= reach[off]) | (top <= half[off])
    cos_a = np.einsum("ij,ij->i", ns, n)
    a = np.arctan2(np.linalg.norm(np.cross(ns, n), axis=1), cos_a)  # exactly 0 for face normals
    value = 1.0 - a / np.pi if definition.weighting == "uniform" else 0.5 * (1.0 + np.cos(a))
    return certified, value
