"""The height-field reference: the AO definition traced against the G-buffer instead of the scene.

Every screen-space method estimates AO from the depth buffer alone, so against the path-traced
reference its error mixes two things: how well it estimates AO *from that buffer* (its sampling,
its horizon search) and what no buffer holds (geometry hidden behind the visible surface, thin
occluders, occluders off the screen). This reference computes the same definition (radius R,
falloff, weighting), with the same hemisphere sampler and stopping rule as the Mitsuba reference
(sampling.pass_unit_square, sampling.hemisphere, integrator.progressive_passes), but traces each
hemisphere ray against the G-buffer as a surface. A method's error against it is its estimator
error; this reference's own error against the path-traced one is the representation error
(docs/definition.md, "The height-field reference").

**The surface the buffer describes.** Pixel k holds a view position P_k (its depth along its
pixel-centre ray) and a unit normal n_k facing the camera. The surface joins neighbouring pixel
centres: the quad of pixels (i, j), (i+1, j), (i, j+1), (i+1, j+1) is split along its diagonal
(i, j)-(i+1, j+1) into two triangles with those view positions as corners, a depth mesh whose
vertices are the stored points. A triangle projects onto the screen triangle of its corners' pixel
centres, so the triangles tile the screen between the centres. A planar mesh is reproduced exactly
(every corner lies on its plane), and a mesh's facets are followed to within a pixel. The G-buffer's
tangent plane per pixel (a plane through P_k with normal n_k over the pixel's cell) is exact for
planes too, but with vertex normals it is not the mesh's facet, and it breaks the surface into
steps at every cell edge that grazing rays catch or slip past: on ``terrain`` seen from above that
biased the reference by +0.005 to +0.007, and by -0.02 where a facet spans 10 pixels (docs/definition.md, "Surface").

A quad is joined only where its four corners are one smooth surface: all four hit, their normals
within CREASE_DEG of each other, and each corner's tangent plane meeting the others' pixel rays
within a pixel's footprint of their depths (tangent_planes_agree). Across a crease (a V-groove's
bottom) the two triangles would be a chord over it, and across a silhouette a wall from the near
surface to the far one; there each corner's tangent plane covers the quarter of the quad nearest to
it instead (the quarters meet at the pixel edges, where the crease or the silhouette then lies).
Beyond the outermost centres (the half-pixel ring at the border, and past the screen with
``border: clamp``) the nearest quad's planes are extended. A view-space point q over a plane
n . q = c (n towards the camera) is

- behind the surface when n . q < c;
- occluded when behind the surface (``thickness`` infinite: what HBAO and GTAO assume) or, for a
  finite thickness, also in front of the back plane, the plane scaled about the camera by
  1 + thickness / depth (the corners' mean depth for a triangle, the pixel's for a tangent plane):
  a slab about ``thickness`` of view depth thick, what visibility-bitmask AO assumes (Therrien,
  Levesque and Gilet 2023). The surface is the same at every thickness, so a finite thickness
  never reads darker than an infinite one.

Background quarters hold nothing. The ray starts at P_k, on the planes through P_k (its triangles
and its tangent plane): on those its offset is exactly 0, so a direction below one of them is
occluded at distance 0 and one above it is open, without rounding deciding either. As in the
path-traced reference, a direction under the surface's own plane at P_k enters the solid at
distance 0 (W(0) = 1): with vertex normals the shading normal is not the facet's; that plane is
reconstructed from the depths (facet_normals).

**The traversal.** A ray q(t) = P + t w, 0 <= t <= R (clipped where it would come nearer than the
camera's near plane, in front of which no stored surface lies) projects to a straight segment in
screen space. It visits, in order, every quad that segment crosses, and in each quad the pieces
between its diagonal and the pixel edges through it (u = k, v = k): the t of each crossing of a
line through pixel centres (u = k + 1/2, v = k + 1/2), of a pixel edge or of a quad's diagonal
(u - v = k) is solved exactly from the projection (u = W/2 + f q_x / z is a ratio of linear
functions of t, so u(t) = k is linear in t; the depth along the ray is that of the 3D point, so it
is perspective-correct by construction), and over each piece n . q(t) is linear in t, so the first
occluded t is found exactly. The hit distance for the falloff is that first occluded t. Rays that
leave the screen are open from there (``border: open``, the built-in methods' rule), or keep
reading the extended edge planes (``border: clamp``).

**Hierarchical skipping (exact).** A triangle's points are convex combinations of its corners,
and a tangent plane's quarter is the convex quadrilateral where the quarter's corner rays meet it,
so for any direction n the largest n . q over a quad's surface is at one of those points. A chain of
such bounds over blocks of quads (level l: the max in each 2^l x 2^l block), for a few directions
(bound_directions: the view axis, whose bound is the least depth, and the commonest G-buffer
normals), says when a ray passes in front of a whole block: n . q(t) is linear in t, so when it
exceeds the block's bound at the block's entry and exit for one direction, it does so throughout,
and no plane there can occlude it. The block is then skipped in one step: the min-max depth (Hi-Z)
traversal of screen-space ray marching (Uludag, "Hi-Z Screen-Space Cone-Traced Reflections", GPU
Pro 5, 2014; McGuire and Mara, "Efficient GPU Screen-Space Ray Tracing", JCGT 2014) with bounding
planes beside the depth bound, because a ray rising from a slanted floor stays behind the least
depth of every block around it but in front of the floor's own plane. The level climbs after a skip
and falls after a refusal, and a refused block costs one ordinary quad step, so the hits are those
of the quad-by-quad traversal.

Compiled with numba, one ray at a time in float64 (heightfield_kernel.py; docs/definition.md,
"Speed of the height-field tracer"); the rays' directions come from the Mitsuba reference's own sampler in drjit.
``trace_rays_numpy`` is the same surface traced independently (all crossings solved up front and
sorted, the plane of each piece found from its midpoint, no skipping) in float64 NumPy, for the
tests.
"""

from __future__ import annotations

import itertools
import math
import time
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from aobench.definition import FALLOFFS, AODefinition
from aobench.gbuffer import GBuffer
from aobench.reference.integrator import (
    DEFAULT_MAX_SPP,
    DEFAULT_MIN_PASSES,
    DEFAULT_RAY_BUDGET,
    DEFAULT_SPP_PER_PASS,
    DEFAULT_TARGET_STDERR,
    check_stopping_rule,
    progressive_passes,
)
from aobench.reference.sampling import hemisphere, pass_unit_square
from aobench.scene import Camera

BORDERS = ("open", "clamp")
MAX_LEVEL = 8  # blocks of up to 256 x 256 quads
# Neighbouring G-buffer normals further apart than this mark a crease inside the quad (module docstring)
CREASE_DEG = 20.0
# Rounding: the stored depths are float32, interpolated by the rasterizer, so a plane's triangles
# are tilted against each other and against the G-buffer's normal by a few ulps. A point is behind
# another pixel's plane only when more than BEHIND_TOLERANCE of its ray's starting depth behind it
# (without it, a ray leaving an open plane at a grazing angle dipped behind a neighbour: one pixel of
# a 64 x 48 view read 0.993), and a ray goes below a plane through its own pixel (offset exactly 0)
# only when its direction points more than GRAZING_TOLERANCE (a sine) below it. Both are far below
# what the definition can see: the lune between the shading normal and the surface (docs/definition.md,
# "The path-traced reference") is degrees wide.
BEHIND_TOLERANCE = 2.0**-20
GRAZING_TOLERANCE = 2.0**-16
BOUNDS_PER_BLOCK = 4  # the view axis and bound_directions' three commonest normals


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
    max_offset_over_r: float = 0.0  # rays start on the stored point: no offset
    certified_pixels: int = 0  # every hit pixel is sampled

    @property
    def mean_stderr(self) -> float:
        return float(np.mean(self.stderr[self.mask])) if self.mask.any() else 0.0


@dataclass(frozen=True, eq=False)
class DepthSurface:
    """The surface of the module docstring as host arrays. Quad (i, j) of the (W-1) x (H-1) quads
    between pixel centres is row-major index q = j (W-1) + i. Its planes: triangles 2q (corners
    (i, j), (i+1, j), (i+1, j+1)) and 2q + 1 (corners (i, j), (i, j+1), (i+1, j+1)) when the quad is
    ``joined``; otherwise pixel k's tangent plane, index 2Q + k, over the quarter nearest pixel k. A
    point q is occluded by plane p when back_p <= n_p . q - c_p < 0; a plane that holds nothing
    has n = 0, c = -1 (never behind)."""

    width: int
    height: int
    focal_px: float
    near: float
    pixel: np.ndarray  # uint32: row-major index of each hit pixel
    position: np.ndarray  # (H*W, 3) float64 view positions (0 on background)
    normal: np.ndarray  # (H*W, 3) float64 G-buffer normals (the hemisphere's)
    joined: np.ndarray  # (Q,) bool
    plane: np.ndarray  # (2Q + H*W, 3) float64 unit normals, towards the camera
    offset: np.ndarray  # (2Q + H*W,) float64 c
    back: np.ndarray  # (2Q + H*W,) float64 the back plane relative to the front one (<= 0; -inf: infinite)
    bound_normal: np.ndarray  # (K, 3) float64 unit directions of the bounding planes (bound_directions)
    quad_bound: np.ndarray  # (K, H-1, W-1) float64 max of n_k . q over the quad's surface (-inf: none)
    facet_normal: np.ndarray  # (H*W, 3) float64 the surface's own plane at each pixel (facet_normals)


def depth_surface(gbuffer: GBuffer, camera: Camera, thickness: float) -> DepthSurface:
    if gbuffer.view_depth is None or gbuffer.view_normal is None:
        raise ValueError("the height-field reference needs the G-buffer's view_depth and view_normal")
    h, w = gbuffer.mask.shape
    if (w, h) != tuple(camera.resolution):
        raise ValueError(f"G-buffer is {w}x{h} but camera {camera.name!r} is {camera.width}x{camera.height}")
    if w < 2 or h < 2:
        raise ValueError(f"the height-field reference joins neighbouring pixels: needs at least 2x2, got {w}x{h}")
    mask = gbuffer.mask & np.isfinite(gbuffer.view_depth) & (gbuffer.view_depth > 0)
    mask &= np.all(np.isfinite(gbuffer.view_normal), axis=2)
    depth = np.where(mask, gbuffer.view_depth, 0.0).astype(np.float64)
    pos = camera.pixel_rays() * depth[..., None]
    normal = np.where(mask[..., None], gbuffer.view_normal, 0.0).astype(np.float64)

    def corner(di: int, dj: int, a: np.ndarray) -> np.ndarray:
        return a[dj : h - 1 + dj, di : w - 1 + di]

    corners = ((0, 0), (1, 0), (0, 1), (1, 1))
    p = [corner(*c, pos) for c in corners]
    z = np.stack([corner(*c, depth) for c in corners])
    n = [corner(*c, normal) for c in corners]
    joined = np.all(np.stack([corner(*c, mask) for c in corners]), axis=0)
    for a, b in itertools.combinations(range(4), 2):
        joined &= np.einsum("...i,...i->...", n[a], n[b]) >= math.cos(math.radians(CREASE_DEG))
    joined &= tangent_planes_agree(p, n, z, camera.focal_px)

    planes, offsets, backs = [], [], []
    for far in (1, 2):  # triangle 2q: corners 0, 1, 3; triangle 2q + 1: corners 0, 2, 3
        tn = np.cross(p[far] - p[0], p[3] - p[0])
        tn = tn / np.maximum(np.linalg.norm(tn, axis=-1, keepdims=True), 1e-300)
        c = np.einsum("...i,...i->...", tn, p[0])
        flip = c > 0  # the camera (the origin) on the positive side: n . 0 - c > 0
        tn, c = np.where(flip[..., None], -tn, tn), np.where(flip, -c, c)
        mean_depth = np.where(joined, (z[0] + z[far] + z[3]) / 3, 1.0)
        planes.append(np.where(joined[..., None], tn, 0.0))
        offsets.append(np.where(joined, c, -1.0))
        backs.append(np.where(joined, _back(c, thickness, mean_depth), -np.inf))
    cell_c = np.where(mask, np.einsum("...i,...i->...", normal, pos), -1.0)
    plane = np.concatenate([np.stack(planes, axis=2).reshape(-1, 3), normal.reshape(-1, 3)])
    offset = np.concatenate([np.stack(offsets, axis=2).reshape(-1), cell_c.reshape(-1)])
    cell_back = np.where(mask, _back(cell_c, thickness, np.where(mask, depth, 1.0)), -np.inf)
    back = np.concatenate([np.stack(backs, axis=2).reshape(-1), cell_back.reshape(-1)])

    # the surface's points that bound it: a triangle's points are convex combinations of its
    # corners; a tangent plane's quarter is the quadrilateral its corner rays meet the plane in
    # (convex), unless the plane turns edge-on to some ray there (then no bound: +inf)
    directions = bound_directions(normal, mask)
    dots = [lambda q, v=v: q @ v for v in directions]
    bounds = np.stack([np.where(joined, np.max([f(c) for c in p], axis=0), -np.inf) for f in dots])
    rays = camera.pixel_rays()
    for k, (di, dj) in enumerate(corners):
        ok = corner(di, dj, mask) & ~joined
        centre = corner(di, dj, rays)
        mid = 0.5 * (centre + corner(1 - di, 1 - dj, rays))  # the quad's centre
        for du, dv in itertools.product((0, 1), repeat=2):
            r = centre.copy()
            if du:
                r[..., 0] = mid[..., 0]
            if dv:
                r[..., 1] = mid[..., 1]
            along = np.einsum("...i,...i->...", n[k], r)
            with np.errstate(divide="ignore", invalid="ignore"):
                d = np.where(along < 0, np.einsum("...i,...i->...", n[k], p[k]) / along, np.nan)
            point = r * d[..., None]
            for i, f in enumerate(dots):
                value = np.where(np.isnan(d), np.inf, f(point))
                bounds[i] = np.where(ok, np.maximum(bounds[i], value), bounds[i])
    return DepthSurface(
        w,
        h,
        camera.focal_px,
        camera.near,
        np.flatnonzero(mask.reshape(-1)).astype(np.uint32),
        pos.reshape(-1, 3),
        normal.reshape(-1, 3),
        joined.reshape(-1),
        plane,
        offset,
        back,
        directions,
        bounds,
        facet_normals(pos, depth, mask, normal).reshape(-1, 3),
    )


def facet_normals(pos: np.ndarray, depth: np.ndarray, mask: np.ndarray, fallback: np.ndarray) -> np.ndarray:
    """The plane of the surface at each pixel centre, from the depth buffer alone: the cross product
    of one-sided differences towards the neighbour, left or right (up or down), whose side
    extrapolates best back to the pixel (|2 z_(k-1) - z_(k-2) - z_k| against the right's), so a
    facet edge or a silhouette next to the pixel is not differenced across (Turanszki, "Improved
    normal reconstruction from depth", 2021). A pixel with neither neighbour keeps ``fallback``.
    Why: with vertex normals the shading normal is not the surface's, and the directions between
    them enter the solid at distance 0 (docs/definition.md, "The path-traced reference"); a triangle joining the pixel to a
    neighbour across a facet edge averages the two facets, nearer the smooth shading normal, and
    so under-counts those directions wherever a pixel lies next to an edge."""

    def side(axis: int, step: int):
        near, far = np.roll(depth, -step, axis), np.roll(depth, -2 * step, axis)
        ok1, ok2 = np.roll(mask, -step, axis), np.roll(mask, -2 * step, axis)
        index = np.arange(depth.shape[axis]).reshape((-1, 1) if axis == 0 else (1, -1))
        inside1 = (index + step >= 0) & (index + step < depth.shape[axis])
        inside2 = (index + 2 * step >= 0) & (index + 2 * step < depth.shape[axis])
        ok1, ok2 = ok1 & inside1, ok2 & inside2
        error = np.where(ok2, np.abs(2 * near - far - depth), 1e300)
        error = np.where(ok1, error, np.inf)
        return error, (np.roll(pos, -step, axis) - pos) * step

    def difference(axis: int):
        (e_lo, d_lo), (e_hi, d_hi) = side(axis, -1), side(axis, 1)
        return np.where((e_hi < e_lo)[..., None], d_hi, d_lo), np.isfinite(np.minimum(e_lo, e_hi))

    (dx, okx), (dy, oky) = difference(1), difference(0)
    n = np.cross(dx, dy)
    length = np.linalg.norm(n, axis=-1, keepdims=True)
    ok = mask & okx & oky & (length[..., 0] > 0)
    n = n / np.where(length > 0, length, 1.0)
    n = np.where((np.einsum("...i,...i->...", n, pos) > 0)[..., None], -n, n)  # towards the camera
    return np.where(ok[..., None], n, fallback)


def _back(c: np.ndarray, thickness: float, depth: np.ndarray) -> np.ndarray:
    """The back plane of the plane n . q = c, as an offset from it: the plane scaled about the camera
    by s = 1 + thickness / depth (n . (s q) = s c), so ``depth`` moves back by exactly ``thickness``."""
    if math.isinf(thickness):
        return np.full(np.shape(c), -np.inf)
    return c * thickness / depth


def tangent_planes_agree(p: list, n: list, z: np.ndarray, focal_px: float) -> np.ndarray:
    """Whether every corner's tangent plane (through p_a with the G-buffer's normal n_a) meets every
    other corner's pixel ray within one pixel's footprint (depth / focal length) of that corner's
    depth: where it does not, the buffer holds two surfaces there, not one. A plane agrees exactly
    at any slope; a smooth surface to within its curvature times the pixel spacing."""
    ok = np.ones(z.shape[1:], bool)
    for a, b in itertools.permutations(range(len(p)), 2):
        ray = p[b] / np.where(z[b] > 0, z[b], 1.0)[..., None]  # the pixel ray at depth 1
        along = np.einsum("...i,...i->...", n[a], ray)
        with np.errstate(divide="ignore", invalid="ignore"):
            predicted = np.einsum("...i,...i->...", n[a], p[a]) / along
        ok &= (along < 0) & (np.abs(predicted - z[b]) <= z[b] / focal_px)
    return ok


def bound_directions(normal: np.ndarray, mask: np.ndarray, count: int = 3) -> np.ndarray:
    """The view axis (0, 0, 1), whose bound is the least depth, and the ``count`` commonest
    G-buffer normals (binned to 0.25 per component): a floor's own normal bounds it tightly, so a
    ray rising from it skips blocks of the floor that a depth bound would make it step through."""
    out = [np.array([0.0, 0.0, 1.0])]
    hits = normal[mask]
    if len(hits):
        _keys, inverse, counts = np.unique(np.round(hits * 4), axis=0, return_inverse=True, return_counts=True)
        for b in np.argsort(-counts)[: count + 1]:
            v = hits[inverse.reshape(-1) == b].mean(axis=0)
            v = v / max(np.linalg.norm(v), 1e-300)
            if all(abs(v @ u) < 0.99 for u in out) and len(out) <= count:
                out.append(v)
    return np.array(out)


def bound_chain(quad_bound: np.ndarray, levels: int) -> list[np.ndarray]:
    """Level l = 1 .. levels: the max of each 2^l x 2^l block of quads (-inf-padded), per direction."""
    chain, a = [], quad_bound
    for _ in range(levels):
        _k, hq, wq = a.shape
        a = np.pad(a, ((0, 0), (0, hq % 2), (0, wq % 2)), constant_values=-np.inf)
        a = a.reshape(a.shape[0], a.shape[1] // 2, 2, a.shape[2] // 2, 2).max(axis=(2, 4))
        chain.append(a)
    return chain


class HeightfieldTracer:
    """The traversal of the module docstring, compiled (heightfield_kernel.trace_rays), over the
    surface's float64 planes and its bound chain (``levels`` of it; 0 traces quad by quad); the
    rays' directions from the Mitsuba reference's sampler in drjit."""

    def __init__(self, surface: DepthSurface, definition: AODefinition, border: str, levels: int | None = None):
        import mitsuba as mi

        self.surface, self.definition, self.border = surface, definition, border
        wq, hq = surface.width - 1, surface.height - 1
        if levels is None:
            levels = min(MAX_LEVEL, max(0, math.ceil(math.log2(max(wq, hq)))))
        self.levels = levels
        # the chain flattened, level after level, one row of BOUNDS_PER_BLOCK bounds per block (one
        # cache line); directions beyond the surface's have bound +inf (never skip), and a block with
        # no surface (-inf) bounds -1e300: the kernel scales a - c by 1 + s d_z, where -inf would
        # give inf - inf
        chain = bound_chain(surface.quad_bound, levels)
        self.level_start = np.cumsum([0] + [a[0].size for a in chain])[:-1].astype(np.int64)
        k = len(surface.bound_normal)
        if k > BOUNDS_PER_BLOCK:
            raise ValueError(f"at most {BOUNDS_PER_BLOCK} bounding directions, got {k}")
        flat = np.concatenate([a.reshape(k, -1) for a in chain], axis=1) if chain else np.zeros((k, 1))
        self.chain = np.full((flat.shape[1], BOUNDS_PER_BLOCK), np.inf)
        self.chain[:, :k] = np.maximum(flat.T, -1e300)
        self.bounds = np.zeros((BOUNDS_PER_BLOCK, 3))
        self.bounds[:k] = surface.bound_normal
        # a plane's n, c and back plane side by side: one fetch per piece
        self.planes = np.ascontiguousarray(np.column_stack([surface.plane, surface.offset, surface.back]))
        self.pixels = mi.UInt32(surface.pixel)
        n = np.ascontiguousarray(surface.normal[surface.pixel], dtype=np.float32)
        self.hit_normal = mi.Vector3f(n[:, 0], n[:, 1], n[:, 2])

    def pass_rays(self, start: int, count: int, spp: int, pass_index: int, seed: int) -> tuple[np.ndarray, np.ndarray]:
        """(pixel (N,) uint32, view-space directions (3, N) float32) of the ``spp`` samples of pass
        ``pass_index`` of hit pixels start .. start + count - 1: the Mitsuba reference's sampler (the
        same pixel ids, pass seeds and warps), turned into view space by Mitsuba's own frame of the
        G-buffer's normal."""
        import drjit as dr
        import mitsuba as mi

        j = dr.arange(mi.UInt32, count * spp)
        local = j // spp
        hit_index = local + dr.opaque(mi.UInt32, start)
        pixel = dr.gather(mi.UInt32, self.pixels, hit_index)
        n = dr.gather(mi.Vector3f, self.hit_normal, hit_index)
        u = pass_unit_square(pixel, j - local * spp, spp, pass_index, seed)
        d = mi.Frame3f(n).to_world(hemisphere(u, self.definition.weighting))
        return np.asarray(pixel), np.asarray(d)

    def trace(self, pixel: np.ndarray, d: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(hit distance, hit) of rays from the centre of row-major ``pixel`` along unit ``d`` (3, N),
        traced in float64 (the directions are exact in it: float32 from the sampler); t = inf where
        nothing is hit."""
        return self.trace_samples(pixel, d, 1)[:2]

    def trace_samples(self, pixel: np.ndarray, d: np.ndarray, spp: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """trace's (hit distance, hit), and the mean of 1 - V W(t) over each run of ``spp`` rays
        (1 where nothing is hit)."""
        from aobench.reference.heightfield_kernel import trace_rays

        s = self.surface
        frame = np.array([s.width, s.height, s.focal_px, s.near, self.definition.radius, self.border == "open"], float)
        t, hit, mean = np.empty(len(pixel)), np.empty(len(pixel), bool), np.empty(len(pixel) // spp)
        trace_rays(
            np.ascontiguousarray(pixel, dtype=np.int64),
            np.ascontiguousarray(d),
            spp,
            FALLOFFS.index(self.definition.falloff),
            s.position,
            s.facet_normal,
            self.planes,
            s.joined,
            self.bounds,
            self.chain,
            self.level_start,
            self.levels,
            frame,
            np.array([BEHIND_TOLERANCE, GRAZING_TOLERANCE]),
            t,
            hit,
            mean,
        )
        return t, hit, mean

    def ao_pass(self, spp: int, pass_index: int, seed: int, ray_budget: int) -> tuple[np.ndarray, int]:
        """Mean of ``spp`` samples per hit pixel for one pass (as integrator.ao_pass)."""
        count = len(self.surface.pixel)
        out = np.empty(count, np.float64)
        batch_pixels = max(1, ray_budget // spp)
        for start in range(0, count, batch_pixels):
            n = min(batch_pixels, count - start)
            out[start : start + n] = self.trace_samples(*self.pass_rays(start, n, spp, pass_index, seed), spp)[2]
        return out, count * spp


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
    cells = depth_surface(gbuffer, camera, float(thickness))
    tracer = HeightfieldTracer(cells, definition, border)
    count = len(cells.pixel)
    mean, stderr, passes, rays, spp_per_pass = progressive_passes(
        lambda spp, index: tracer.ao_pass(spp, index, seed, ray_budget),
        count,
        count,
        target_stderr=target_stderr,
        max_spp=max_spp,
        spp_per_pass=spp_per_pass,
        min_passes=min_passes,
        progress=progress,
    )
    w, h = camera.resolution

    def image(values, fill, dtype) -> np.ndarray:
        a = np.full(w * h, fill, dtype)
        a[cells.pixel] = values
        return a.reshape(h, w)

    return HeightfieldResult(
        accessibility=image(mean, np.nan, np.float32),
        stderr=image(stderr, np.nan, np.float32),
        spp=image(passes * spp_per_pass, 0, np.int32),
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
    )


# ---------------------------------------------------------------- the NumPy oracle


def trace_rays_numpy(surface: DepthSurface, radius: float, border: str, pixel: np.ndarray, d: np.ndarray):
    """(hit distance, hit) per ray, float64: the surface traced independently of HeightfieldTracer.

    Every crossing in [0, t_end] of a line through pixel centres or pixel edges (the screen's
    edges among them) and of a quad diagonal is solved up front (the projection of the ray at
    t = 0 and t = t_end bounds the lines crossed: u(t) and u(t) - v(t) are monotone along it), the
    crossings are sorted, and the plane of each piece between consecutive crossings is the one
    under its midpoint (clamped to the quads); no block is skipped.
    """
    w, h, f = surface.width, surface.height, surface.focal_px
    wq, hq = w - 1, h - 1
    t_out = np.full(len(pixel), np.inf)
    hit_out = np.zeros(len(pixel), bool)
    for r, (k0, dv) in enumerate(zip(pixel, d, strict=True)):
        o = surface.position[k0]
        kx, ky = int(k0) % w, int(k0) // w
        depth = -o[2]
        t_end = min(radius, (depth - surface.near) / dv[2]) if dv[2] > 0 else radius
        if surface.facet_normal[k0] @ dv < -GRAZING_TOLERANCE:  # into the solid at once
            t_out[r], hit_out[r] = 0.0, True
            continue

        def project(t, o=o, dv=dv):
            q = o + t * dv
            return w / 2 + f * q[0] / -q[2], h / 2 - f * q[1] / -q[2]

        # the ray starts on its pixel's centre exactly (project(0) would round off it)
        (u0, v0), (u1, v1) = (kx + 0.5, ky + 0.5), project(t_end)

        def solve(lo, hi, values, oc, dc, o=o, dv=dv, depth=depth):
            # f (oc + t dc) = m (depth - t d_z), m the line's offset from the screen centre
            return [(m * depth - f * oc) / (f * dc + m * dv[2]) for m in values if lo < m < hi]

        # lines through pixel centres (quad edges) and pixel edges (quarter edges): u = j / 2
        cols = [j / 2 - w / 2 for j in range(2 * math.floor(min(u0, u1)) - 2, 2 * math.ceil(max(u0, u1)) + 3)]
        rows = [h / 2 - j / 2 for j in range(2 * math.floor(min(v0, v1)) - 2, 2 * math.ceil(max(v0, v1)) + 3)]
        e0, e1 = u0 - v0, u1 - v1
        diagonals = [k - w / 2 + h / 2 for k in range(math.floor(min(e0, e1)) - 1, math.ceil(max(e0, e1)) + 2)]
        ts = [0.0, t_end]
        ts += solve(min(u0, u1) - w / 2, max(u0, u1) - w / 2, cols, o[0], dv[0])
        ts += solve(h / 2 - max(v0, v1), h / 2 - min(v0, v1), rows, o[1], dv[1])
        ts += solve(min(e0, e1) - w / 2 + h / 2, max(e0, e1) - w / 2 + h / 2, diagonals, o[0] + o[1], dv[0] + dv[1])
        ts = np.clip(np.sort(ts), 0.0, t_end)
        for ta, tb in itertools.pairwise(ts):
            if tb <= ta:
                continue
            u, v = project(0.5 * (ta + tb))
            if not (0 <= u <= w and 0 <= v <= h) and border == "open":
                break
            i, j = min(max(math.floor(u - 0.5), 0), wq - 1), min(max(math.floor(v - 0.5), 0), hq - 1)
            a, b = min(max(u - 0.5 - i, 0.0), 1.0), min(max(v - 0.5 - j, 0.0), 1.0)
            if surface.joined[j * wq + i]:
                far = (i + 1, j) if a > b else (i, j + 1)
                k = 2 * (j * wq + i) + (0 if a > b else 1)
                own = (kx, ky) in ((i, j), far, (i + 1, j + 1))
            else:  # the quarter of the nearest corner pixel
                px, py = i + (a >= 0.5), j + (b >= 0.5)
                k = 2 * wq * hq + py * w + px
                own = (kx, ky) == (px, py)
            n, c, back = surface.plane[k], surface.offset[k], surface.back[k]
            # the ray starts on its own planes
            g = 0.0 if own else n @ o - c + depth * BEHIND_TOLERANCE
            back = back + (0.0 if own else depth * BEHIND_TOLERANCE)
            slope = n @ dv
            slope = 0.0 if own and slope >= -GRAZING_TOLERANCE else slope
            ga, gb = g + slope * ta, g + slope * tb
            if back <= ga < 0:
                t_out[r], hit_out[r] = ta, True
                break
            if ga >= 0 > gb or ga < back <= gb:
                edge = 0.0 if ga >= 0 else back
                t_out[r], hit_out[r] = ta + (edge - ga) / (gb - ga) * (tb - ta), True
                break
    return t_out, hit_out
