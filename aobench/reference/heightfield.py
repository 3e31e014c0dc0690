"""The height-field reference: the AO definition traced against the G-buffer instead of the scene.

Every screen-space method estimates AO from the depth buffer alone, so against the path-traced
reference its error mixes two things: how well it estimates AO *from that buffer* (its sampling,
its horizon search) and what no buffer holds (geometry hidden behind the visible surface, thin
occluders, occluders off the screen). This reference computes the same definition (radius R,
falloff, weighting) with the Mitsuba reference's own integrator: the surface the buffer describes is
built as triangles (heightfield_mesh.py: neighbouring pixel centres joined, so a height field
rendered from a mesh is traced as that mesh; depth jumps closed by walls along the view rays; a
finite ``thickness`` as slabs) and traced by integrator.ao_pass, with the same sampler, passes and
stopping rule (integrator.progressive_passes) and the ray offset's terms (a smaller point term:
HeightfieldTracer). The primary hits are the G-buffer's
pixels: each pixel's view position P_k is a vertex of the surface, its G-buffer normal the shading
normal, the rasterized triangle's plane there (the G-buffer's view_normal_geo) the geometric one. A
method's error against it is its estimator error; this reference's own error against the
path-traced one is the representation error (docs/definition.md, "The height-field reference").

Pixels whose hemisphere reaches nothing within R are certified by the Mitsuba reference's rule
(certify_planes): integrator's certify_open tests a pixel against whole meshes and their bounding
boxes, and the buffer's surface is one mesh in view space, so the rule is applied to the pixels on
the surface's large planes, against the triangles' bounding spheres.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from aobench.definition import AODefinition
from aobench.gbuffer import GBuffer
from aobench.reference.estimator import OFFSET_EDGE
from aobench.reference.heightfield_mesh import DepthMesh, depth_mesh, mitsuba_mesh_scene
from aobench.reference.integrator import (
    DEFAULT_MAX_SPP,
    DEFAULT_MIN_PASSES,
    DEFAULT_RAY_BUDGET,
    DEFAULT_SPP_PER_PASS,
    DEFAULT_TARGET_STDERR,
    PrimaryHits,
    ao_pass,
    check_stopping_rule,
    given_hits,
    progressive_passes,
)
from aobench.scene import Camera

BORDERS = ("open", "clamp")
MAX_PLANES = 4  # planes of planar blocks certify_planes tests pixels on
MIN_PLANE_PIXELS = 0.02  # ... each holding at least this fraction of the hit pixels
# certify_planes certifies no pixel of a plane whose other triangles need more bounding spheres than
# this per hit pixel and MAX_SPHERES (foliage: a wall at every leaf edge; splitting them took a minute).
# 2^19 spheres hold every plane the default experiment's views certify (the same passes as 2^20) and
# keep the split's transient arrays (float64 triangles, four children each) within the default run's
# memory (docs/measurements.md, "The height-field reference as a mesh (2026-12-24)")
MAX_SPHERES_PER_PIXEL = 4
MAX_SPHERES = 1 << 19
HIT_POINT_ULPS = 8  # float32 ulps of max|p|: the AO rays' offset off a stored point (HeightfieldTracer)


@dataclass(eq=False)
class HeightfieldResult:
    """Per-pixel height-field reference, rows top-first, in the Mitsuba reference's fields
    (accessibility and stderr NaN on background, spp 0 there), so store.save_reference writes it."""

    accessibility: np.ndarray
    stderr: np.ndarray
    spp: np.ndarray
    mask: np.ndarray
    definition: AODefinition
    camera: Camera
    thickness: float
    border: str
    time_s: float
    passes: int
    spp_per_pass: int
    rays: int
    variant: str
    extra: dict = field(default_factory=dict)
    max_offset_over_r: float = 0.0  # the AO rays' offset off the stored point (integrator's rule)
    certified_pixels: int = 0  # known exactly (certify_planes): spp 0, stderr 0

    @property
    def mean_stderr(self) -> float:
        return float(np.mean(self.stderr[self.mask])) if self.mask.any() else 0.0


class HeightfieldTracer:
    """The G-buffer's surface in Mitsuba (heightfield_mesh.depth_mesh) and its pixels as primary
    hits, for integrator.ao_pass; ``sampled`` the hits certify_planes does not know exactly."""

    def __init__(
        self,
        gbuffer: GBuffer,
        camera: Camera,
        definition: AODefinition,
        thickness: float,
        border: str,
        certify: bool = True,
    ):
        self.definition = definition
        self.mesh: DepthMesh = depth_mesh(gbuffer, camera, float(thickness), border, definition.radius)
        self.mi_scene = mitsuba_mesh_scene(self.mesh)
        m = self.mesh
        # the AO ray offset (estimator.ray_offset's terms): a pixel's point is a vertex of the
        # surface, exact in float32, so no intersection's rounding is covered (the Mitsuba reference's
        # OFFSET_POINT of max|p|), only the float32 sum p + offset n (HIT_POINT_ULPS ulps of max|p|)
        # and Embree's test against the triangles at the vertex (OFFSET_EDGE of their longest edge).
        # With OFFSET_POINT the rays start 8 times higher, and on terrain from above read +0.0009
        # lighter than the same rays from 1/10 of it, which agree with an exact float64 traversal of
        # the same surface (docs/definition.md, "The height-field reference").
        scale = np.abs(m.points.astype(np.float64)).max(axis=1, initial=0.0)
        offsets = HIT_POINT_ULPS * 2.0**-23 * scale + OFFSET_EDGE * m.edge
        normals_geo = m.normals_geo.astype(np.float64)
        count = len(m.pixel)
        self.certified, self.exact = np.zeros(count, bool), np.zeros(count)
        if certify and count:
            self.certified, self.exact, normals_geo = certify_planes(m, definition, offsets, normals_geo)
        self.hits: PrimaryHits = given_hits(m.pixel, m.mask, m.points, normals_geo, m.normals_shading, offsets)
        self.sampled = self.hits.subset(~self.certified) if self.certified.any() else self.hits

    def ao_pass(self, spp: int, pass_index: int, seed: int, ray_budget: int = DEFAULT_RAY_BUDGET):
        """integrator.ao_pass over the buffer's surface for the sampled hits: (pass means, rays)."""
        return ao_pass(self.mi_scene, self.sampled, self.definition, spp, pass_index, seed, ray_budget)


def _sphere_count_exceeds(tri: np.ndarray, largest: float, most: int) -> bool:
    """Whether _bounding_spheres(tri, largest, most) is certain to make more than ``most`` spheres,
    told without splitting: the four children of a midpoint split are the parent scaled by 1/2 (about
    a corner, or about the centroid by -1/2 for the middle one), so in exact arithmetic a triangle of
    radius r about its centroid ends as 4^k spheres, k the least with r 2^-k <= largest. Its float64
    children deviate from r 2^-k by a few ulps of its coordinates per split; with that much slack
    (``slack``) k is a lower bound of the splits made, and the sum of 4^k one of the spheres."""
    if not len(tri):
        return False
    centre = tri.mean(axis=1)
    radius = np.linalg.norm(tri - centre[:, None, :], axis=2).max(axis=1)
    slack = 2.0**-20 + 2.0**-40 * np.abs(tri).max(axis=(1, 2)) / largest
    with np.errstate(divide="ignore"):
        k = np.ceil(np.log2(np.maximum(radius, 1e-300) / (largest * (1.0 + slack))))
    k = np.clip(k, 0, 31).astype(np.int64)
    return float(np.sum(4.0**k)) > most


def _bounding_spheres(tri: np.ndarray, largest: float, most: int, near=None):
    """(radius, centre, triangle) of spheres that together hold the triangles ``tri`` (N, 3, 3): each
    triangle's about its centroid, a triangle wider than ``largest`` split at its edges' midpoints
    into four first (a long wall's sphere would hold far more than the wall); None past ``most``
    (the count only grows with the splits, so None exactly when the finished set would hold more).

    With ``near`` (boxes -> whether a pixel may be near them, _near_grid), a triangle still to split
    that no pixel comes near is not split where its count and size are certain without it: split k
    more times it makes 4^k spheres of radius r 2^-k (the children of a midpoint split are the
    parent scaled by 1/2; r its radius about its centroid, k the least with r 2^-k <= largest),
    exactly in count where r 2^-k lies clear of ``largest`` by more than the children's rounding
    (a few float64 ulps of the coordinates a split). Those are returned as a fourth value, (their
    vertices, triangle, k, r 2^-k, that slack), and counted towards ``most``."""
    if _sphere_count_exceeds(tri, largest, most):
        return None
    out_r, out_c, out_t = [], [], []
    parent = np.arange(len(tri))
    magnitude = np.abs(tri).max(axis=(1, 2))
    counted: list = []
    made, held = 0, 0.0
    while len(tri):
        if made + len(tri) + held > most:
            return None
        centre = tri.mean(axis=1)
        radius = np.linalg.norm(tri - centre[:, None, :], axis=2).max(axis=1)
        small = radius <= largest
        out_r.append(radius[small])
        out_c.append(centre[small])
        out_t.append(parent[small])
        made += int(small.sum())
        t, parent = tri[~small], parent[~small]
        if near is not None and len(t):
            rt = radius[~small]
            slack = 2.0**-20 + 2.0**-40 * magnitude[parent] / largest
            k = np.clip(np.ceil(np.log2(rt / largest)), 1, 31)
            child = rt * 2.0**-k
            far = (child <= largest * (1.0 - slack)) & (2.0 * child > largest * (1.0 + slack))
            far[far] = ~near(t[far].min(axis=1), t[far].max(axis=1))
            if far.any():
                counted.append((t[far], parent[far], k[far], child[far], slack[far]))
                held += float(np.sum(4.0 ** k[far]))
                t, parent = t[~far], parent[~far]
        a, b, c = t[:, 0], t[:, 1], t[:, 2]
        ab, bc, ca = 0.5 * (a + b), 0.5 * (b + c), 0.5 * (c + a)
        tri = np.empty((4, len(t), 3, 3))  # the four children of each, child by child
        for x, corners in enumerate(((a, ab, ca), (ab, b, bc), (ca, bc, c), (ab, bc, ca))):
            for y, corner in enumerate(corners):
                tri[x, :, y] = corner
        tri = tri.reshape(-1, 3, 3)
        parent = np.tile(parent, 4)
    if made + held > most:
        return None
    spheres = np.concatenate(out_r), np.concatenate(out_c), np.concatenate(out_t)
    if near is None:
        return spheres
    if counted:
        counted = [np.concatenate(x) for x in zip(*counted, strict=True)]
    else:
        counted = [np.zeros((0, 3, 3)), np.zeros(0, np.int64), np.zeros(0), np.zeros(0), np.zeros(0)]
    return (*spheres, counted)


def _near_grid(points: np.ndarray, cell: float):
    """A function of boxes [lo, hi] (N, 3): False where every one of ``points`` is farther than
    ``cell`` from the box (told on a grid of at least that cell size: no point in the box's cells
    or the ring around them), True where one may be nearer."""
    origin = points.min(axis=0)
    extent = points.max(axis=0) - origin
    cell = max(cell, float(extent.max()) / 256, 1e-300)  # at most 257 cells a side
    dims = np.floor(extent / cell).astype(np.int64) + 1
    occupied = np.zeros(dims, np.int64)
    pc = np.minimum(np.floor((points - origin) / cell).astype(np.int64), dims - 1)
    occupied[pc[:, 0], pc[:, 1], pc[:, 2]] = 1
    table = np.zeros(dims + 1, np.int64)  # summed volume table: table[x, y, z] = cells below x, y, z
    table[1:, 1:, 1:] = occupied.cumsum(0).cumsum(1).cumsum(2)

    def near(lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
        first = np.clip(np.floor((lo - origin) / cell) - 1, 0, dims).astype(np.int64)  # the box's cells
        last = np.clip(np.floor((hi - origin) / cell) + 2, 0, dims).astype(np.int64)  # and the ring, exclusive
        last = np.maximum(last, first)
        total = np.zeros(len(lo), np.int64)
        for corner in range(8):
            c = [last[:, d] if corner >> d & 1 else first[:, d] for d in range(3)]
            total += (-1) ** (3 - bin(corner).count("1")) * table[c[0], c[1], c[2]]
        return total > 0

    return near


def _plane_spheres(tri, height, q, reach_max, tau, largest, most):
    """The bounding spheres (_bounding_spheres) of the triangles ``tri`` that matter to the pixels
    ``q`` of one plane, in classes: a list of (centres, largest radius, level) per class of radii
    (a factor 4 below ``largest``) and heights above the plane (``height``; a factor 2 between the
    least and the largest ``tau``, a class mattering to the pixels whose tau lies below 2^level),
    the largest classes first; None where _bounding_spheres would make more than ``most``.

    Only spheres a pixel may come near enter a class's centres (a query of _near_centres looks no
    farther than 1.25 (reach + r_max), less than the grid's cell), but each class's largest radius
    is that of all its spheres, as if all were made: the parts no pixel comes near are counted, not
    split (_bounding_spheres), and split only where their children could be the largest."""
    cell = 1.25 * (reach_max + largest) * (1.0 + 2.0**-20)
    near = _near_grid(q, cell)
    spheres = _bounding_spheres(tri, largest, most, near)
    if spheres is None:
        return None
    r, cen, parent, (held, held_parent, k, child, slack) = spheres
    bottom = math.floor(math.log2(tau.min()))
    top = math.ceil(math.log2(tau.max())) + 1

    def classes(radii, heights):
        bucket = np.clip(np.ceil(np.log2(np.maximum(radii, 1e-30) / largest) / 2), -3, 0)
        level = np.clip(np.ceil(np.log2(heights)), bottom, top)
        return (bucket.astype(np.int64) + 8) * 4096 + (level.astype(np.int64) + 2048)

    key = classes(r, height[parent])
    keep = near(cen, cen)  # the centres a query can find
    key_held = classes(child, height[held_parent])
    out = []
    for c in np.unique(np.concatenate([key, key_held])):
        mine = key == c
        r_max = float(r[mine].max(initial=-np.inf))
        # the parts counted in this class whose children could be larger: split them
        maybe = (key_held == c) & (child * (1.0 + slack) >= r_max)
        if maybe.any():
            r_max = max(r_max, float(_bounding_spheres(held[maybe], largest, 1 << 62)[0].max()))
        size = int(mine.sum()) + float(np.sum(4.0 ** k[key_held == c]))
        out.append((size, cen[keep & mine], r_max, int(c % 4096) - 2048))
    out.sort(key=lambda x: -x[0])
    return [x[1:] for x in out]


def _tree(points: np.ndarray):
    """A k-d tree of ``points`` for nearest-neighbour queries: split at sliding midpoints instead of
    medians, which builds several times faster; a query's nearest distance is the same whatever the
    tree's shape (scipy.spatial.cKDTree, balanced_tree, compact_nodes)."""
    from scipy.spatial import cKDTree

    return cKDTree(points, balanced_tree=False, compact_nodes=False)


# _near_centres: the coarsest spacing (pixels) of the grid whose pixels are queried first
COARSEST_SPACING = 16


def _near_centres(tree, centres, q, ij, reach, r_max, bound, shape) -> np.ndarray:
    """Per point q (a pixel on the image grid at ``ij``): whether its nearest centre in ``tree``
    lies closer than reach + r_max, as ``tree.query(q, distance_upper_bound=bound)`` tells it
    (``dist - r_max < reach``), with the k-d query made only where the answer is not already known.

    The distance to the nearest centre is 1-Lipschitz in q, so a pixel's answer follows from a
    pixel near it whose distance d is known: d(q) <= |q - c| for that pixel's nearest centre c, and
    d(q) >= d - |q - q'|. The pixels are visited coarse to fine (every COARSEST_SPACING-th pixel
    queried, then each finer grid's new pixels bounded by the corners of their cell on the grid
    above); a pixel whose bounds lie clear of reach + r_max (by far more than the rounding of the
    distances) takes that answer and is not queried, the others are. Where many centres lie at
    about the same distance (the floor under a dome of radius R) a nearest-neighbour query visits
    most of the tree, so querying a fraction of the pixels is what makes such a plane affordable."""
    n = len(q)
    out = np.zeros(n, bool)
    if not n:
        return out
    h, w = shape
    thresh = reach + r_max
    margin = 2.0**-30 * (thresh + bound)
    query_bound = 1.25 * bound  # a little past what decides a pixel: a lower bound for its neighbours
    lo = np.full(n, -np.inf)
    witness = np.full(n, -1, np.int64)  # a centre within reach: the nearest of a queried pixel
    done = np.zeros(n, bool)
    index = np.full((h, w), -1, np.int64)
    jj, ii = ij
    index[jj, ii] = np.arange(n)
    spacing = COARSEST_SPACING
    while spacing >= 1:
        level = np.flatnonzero(~done & (ii % spacing == 0) & (jj % spacing == 0))
        if spacing < COARSEST_SPACING and len(level):
            step = 2 * spacing
            i0, j0 = (ii[level] // step) * step, (jj[level] // step) * step
            lo_l = np.full(len(level), -np.inf)
            hi_l = np.full(len(level), np.inf)
            wit_l = np.full(len(level), -1, np.int64)
            ql = q[level]
            for di, dj in ((0, 0), (step, 0), (0, step), (step, step)):
                ci, cj = i0 + di, j0 + dj
                ok = (ci < w) & (cj < h)
                k = np.where(ok, index[np.minimum(cj, h - 1), np.minimum(ci, w - 1)], -1)
                ok &= k >= 0
                ok[ok] = done[k[ok]]
                if not ok.any():
                    continue
                sel, kk = np.flatnonzero(ok), k[ok]
                delta = np.linalg.norm(ql[sel] - q[kk], axis=1)
                lo_l[sel] = np.maximum(lo_l[sel], lo[kk] - delta)
                has = witness[kk] >= 0
                if has.any():
                    s2, wk = sel[has], witness[kk[has]]
                    dw = np.linalg.norm(ql[s2] - centres[wk], axis=1)
                    better = dw < hi_l[s2]
                    hi_l[s2[better]], wit_l[s2[better]] = dw[better], wk[better]
            yes = hi_l < thresh[level] - margin[level]
            no = lo_l >= thresh[level] + margin[level]
            out[level[yes]] = True
            lo[level] = np.maximum(lo_l, 0.0)
            witness[level[yes]] = wit_l[yes]
            done[level[yes | no]] = True
            level = level[~(yes | no)]
        if len(level):
            dist, nearest = tree.query(q[level], k=1, distance_upper_bound=query_bound)
            out[level] = dist - r_max < reach[level]
            found = np.isfinite(dist)
            lo[level] = np.where(found, dist, query_bound)
            witness[level] = np.where(found, nearest, -1)
            done[level] = True
        spacing //= 2
    return out


def certify_planes(mesh: DepthMesh, definition: AODefinition, offsets: np.ndarray, normals_geo: np.ndarray):
    """(certified, exact value, geometric normals) per hit pixel: integrator's certification rule
    (certify.py: a pixel is known exactly when nothing within R + offset of it lies more than
    offset / 2 above its geometric plane, and reads 1 minus the weighted lune under that plane)
    for the pixels on the planes of the surface's large planar blocks.

    A pixel whose four quads are joined and which lies on such a plane (within 2^-23 of max|p|,
    an eighth of the point term of its offset) has that plane's triangles as its surface, so the
    plane is its geometric plane (its normal replaces the reconstructed one). Triangles whose
    corners all lie at most tau = 2^-22 |p| above the plane (and all below it: walls and back
    faces behind it) can hold no point an AO ray from such a pixel reaches: the ray starts at least
    offset - 2^-23 |p| >= 7 2^-23 |p| above the plane and climbs. Every other triangle is bounded
    by spheres about the centroids of its parts (_bounding_spheres), and a pixel is certified when
    each is farther than R + offset: per class of radii and heights (_plane_spheres) a k-d tree of
    the centres a pixel may come near, the class's largest radius for all, and the nearest centre
    queried for the pixels whose answer their neighbours do not already give (_near_centres)."""
    count = len(mesh.pixel)
    certified, exact = np.zeros(count, bool), np.zeros(count)
    if not mesh.planes:
        return certified, exact, normals_geo
    h, w = mesh.mask.shape
    j, i = np.divmod(mesh.pixel.astype(np.int64), w)
    inside = (i > 0) & (i < w - 1) & (j > 0) & (j < h - 1)
    own = np.zeros(count, bool)
    jq = mesh.joined
    ii, jj = np.clip(i, 1, w - 2), np.clip(j, 1, h - 2)
    own = inside & jq[jj - 1, ii - 1] & jq[jj - 1, ii] & jq[jj, ii - 1] & jq[jj, ii]
    points = mesh.points.astype(np.float64)
    scale = np.abs(points).max(axis=1)
    tri = mesh.vertices.astype(np.float64).reshape(-1, 3, 3)
    shading = mesh.normals_shading.astype(np.float64)
    taken = np.zeros(count, bool)
    clusters: list[tuple[np.ndarray, float]] = []
    for n, c, _quads in sorted(mesh.planes, key=lambda x: -x[2]):
        if len(clusters) == MAX_PLANES:
            break
        if any(np.abs(n - m).max() <= 1e-6 and abs(c - d) <= 1e-6 * max(abs(d), 1e-30) for m, d in clusters):
            continue
        clusters.append((n, c))
        # the plane fitted to the pixels near it (least squares, float64): three float32 corners
        # tilt it by their rounding, which far from them lifts the plane's own points above tau
        near = own & ~taken & (np.abs(points @ n - c) <= 2.0**-16 * scale)
        if near.sum() >= 3:
            centre = points[near].mean(axis=0)
            n = np.linalg.svd(points[near] - centre, full_matrices=False)[2][2]
            n = -n if n @ centre > 0 else n  # towards the camera
            c = float(n @ centre)
        on = own & ~taken & (np.abs(points @ n - c) <= 2.0**-23 * scale)
        if on.sum() < MIN_PLANE_PIXELS * count:
            continue
        taken |= on
        normals_geo[on] = n
        # a triangle matters to a pixel when a corner lies more than tau = 2^-22 |p| above the plane
        height = (tri @ n - c).max(axis=1)
        tau = 2.0**-22 * scale[on]
        harmful = height > tau.min()
        reach = definition.radius + offsets[on]
        free = np.ones(int(on.sum()), bool)
        q = points[on]
        on_idx = np.flatnonzero(on)
        if harmful.any():
            # first the pixels nearer than reach to a corner of a triangle of their height class:
            # the sphere of the part holding that corner holds the corner too (its radius is its
            # farthest corner's distance), so such a pixel is not certified whatever the classes'
            # radii, and the spheres need be made only near the others
            bottom, top = math.floor(math.log2(tau.min())), math.ceil(math.log2(tau.max())) + 1
            level_t = np.clip(np.ceil(np.log2(height[harmful])), bottom, top)
            for top_level in np.unique(level_t)[::-1]:
                test = free & (tau < 2.0**top_level)
                if not test.any():
                    continue
                corners = tri[harmful][level_t == top_level][:, 0]  # one each: most are shared by six
                idx = np.flatnonzero(test)
                near = _near_centres(
                    _tree(corners), corners, q[test], (j[on_idx[idx]], i[on_idx[idx]]),
                    reach[test] * (1.0 - 2.0**-30), 0.0, float(reach[test].max()), (h, w),
                )
                free[idx[near]] = False
            if not free.any():
                continue
            spheres = _plane_spheres(
                tri[harmful], height[harmful], q[free], float(reach[free].max()), tau, definition.radius / 2,
                max(MAX_SPHERES_PER_PIXEL * count, MAX_SPHERES),
            )
            if spheres is None:  # too costly to test: none of this plane's pixels certified
                continue
            for cen, r_max, top_level in spheres:  # the largest classes first: they rule out the most pixels
                test = free & (tau < 2.0**top_level)
                if not test.any() or not len(cen):
                    continue
                bound = float(reach[test].max()) + r_max  # farther: no matter
                idx = np.flatnonzero(test)
                near = _near_centres(
                    _tree(cen), cen, q[test], (j[on_idx[idx]], i[on_idx[idx]]), reach[test], r_max, bound, (h, w)
                )
                free[idx[near]] = False
        certified[on_idx[free]] = True
    # the lune between the shading hemisphere and the geometric plane (certify.certify_open's value)
    cos_a = np.einsum("ij,ij->i", shading, normals_geo)
    a = np.arctan2(np.linalg.norm(np.cross(shading, normals_geo), axis=1), cos_a)
    value = 1.0 - a / np.pi if definition.weighting == "uniform" else 0.5 * (1.0 + np.cos(a))
    exact = np.where(certified, value, 0.0)
    return certified, exact, normals_geo


def check_heightfield_args(thickness, border) -> None:
    """ValueError unless ``thickness`` is a number > 0 (inf allowed) and ``border`` one of BORDERS."""
    if not (isinstance(thickness, int | float) and not math.isnan(thickness) and thickness > 0):
        raise ValueError(f"thickness must be a number > 0 (inf: infinitely thick), got {thickness!r}")
    if border not in BORDERS:
        raise ValueError(f"border must be one of {BORDERS}, got {border!r}")


def trace_heightfield(
    gbuffer: GBuffer,
    camera: Camera,
    definition: AODefinition,
    *,
    thickness: float = math.inf,
    border: str = "open",
    target_stderr: float = DEFAULT_TARGET_STDERR,
    max_spp: int = DEFAULT_MAX_SPP,
    spp_per_pass: int = DEFAULT_SPP_PER_PASS,
    min_passes: int = DEFAULT_MIN_PASSES,
    seed: int = 0,
    ray_budget: int = DEFAULT_RAY_BUDGET,
    progress: Callable[[int, float], None] | None = None,
) -> HeightfieldResult:
    """The height-field reference of ``gbuffer`` (seen by ``camera``) under ``definition``.

    Same sampler, passes and stopping rule as trace_reference; ``progress(passes, mean_stderr)``
    after every pass. Hit pixels are the G-buffer's (``mask`` with finite depth and normal).
    """
    from aobench.runtime import select_mitsuba_variant

    check_stopping_rule(target_stderr, max_spp, spp_per_pass)
    check_heightfield_args(thickness, border)
    variant = select_mitsuba_variant()
    t0 = time.perf_counter()
    tracer = HeightfieldTracer(gbuffer, camera, definition, thickness, border)
    count = tracer.hits.count
    mean, stderr, passes, rays, spp_per_pass = progressive_passes(
        lambda spp, index: tracer.ao_pass(spp, index, seed, ray_budget),
        tracer.sampled.count,
        count,
        target_stderr=target_stderr,
        max_spp=max_spp,
        spp_per_pass=spp_per_pass,
        min_passes=min_passes,
        progress=progress,
    )
    w, h = camera.resolution
    certified = tracer.certified
    all_mean, all_stderr, all_spp = tracer.exact.copy(), np.zeros(count), np.zeros(count, np.int64)
    all_mean[~certified], all_stderr[~certified], all_spp[~certified] = mean, stderr, passes * spp_per_pass

    def image(values, fill, dtype) -> np.ndarray:
        a = np.full(w * h, fill, dtype)
        a[tracer.mesh.pixel] = values
        return a.reshape(h, w)

    return HeightfieldResult(
        accessibility=image(all_mean, np.nan, np.float32),
        stderr=image(all_stderr, np.nan, np.float32),
        spp=image(all_spp, 0, np.int32),
        mask=image(True, False, bool),
        definition=definition,
        camera=camera,
        thickness=float(thickness),
        border=border,
        time_s=time.perf_counter() - t0,
        passes=passes,
        spp_per_pass=spp_per_pass,
        rays=rays,
        variant=variant,
        extra={
            "reference_kind": "heightfield",
            "thickness": "inf" if math.isinf(thickness) else float(thickness),
            "border": border,
        },
        max_offset_over_r=float(tracer.hits.offsets.max()) / definition.radius if count else 0.0,
        certified_pixels=int(certified.sum()),
    )
