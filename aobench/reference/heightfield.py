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
normal, the surface's own plane there (heightfield_mesh.facet_normals) the geometric one. A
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


def _bounding_spheres(tri: np.ndarray, largest: float, most: int):
    """(radius, centre, triangle) of spheres that together hold the triangles ``tri`` (N, 3, 3): each
    triangle's about its centroid, a triangle wider than ``largest`` split at its edges' midpoints
    into four first (a long wall's sphere would hold far more than the wall); None past ``most``."""
    out_r, out_c, out_t = [], [], []
    parent = np.arange(len(tri))
    made = 0
    while len(tri):
        if made + len(tri) > most:
            return None
        centre = tri.mean(axis=1)
        radius = np.linalg.norm(tri - centre[:, None, :], axis=2).max(axis=1)
        small = radius <= largest
        out_r.append(radius[small])
        out_c.append(centre[small])
        out_t.append(parent[small])
        made += int(small.sum())
        t, parent = tri[~small], parent[~small]
        a, b, c = t[:, 0], t[:, 1], t[:, 2]
        ab, bc, ca = 0.5 * (a + b), 0.5 * (b + c), 0.5 * (c + a)
        tri = np.concatenate([np.stack(x, axis=1) for x in ((a, ab, ca), (ab, b, bc), (ca, bc, c), (ab, bc, ca))])
        parent = np.tile(parent, 4)
    return np.concatenate(out_r), np.concatenate(out_c), np.concatenate(out_t)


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
    by a sphere about its centroid, and a pixel is certified when each is farther than R + offset
    (k-d trees of the centroids, one per power of two of the radii)."""
    from scipy.spatial import cKDTree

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
        if harmful.any():
            spheres = _bounding_spheres(
                tri[harmful], definition.radius / 2, max(MAX_SPHERES_PER_PIXEL * count, MAX_SPHERES)
            )
            if spheres is None:  # too costly to test: none of this plane's pixels certified
                continue
            r, cen, parent = spheres
            hh = height[harmful][parent]
            # radii in classes of a factor 4 below R / 2, heights in classes of a factor 2 between the
            # least and the largest tau (a class matters to the pixels whose tau lies below its top)
            bucket = np.clip(np.ceil(np.log2(np.maximum(r, 1e-30) / (definition.radius / 2)) / 2), -3, 0)
            top = math.ceil(math.log2(tau.max())) + 1
            level = np.clip(np.ceil(np.log2(hh)), math.floor(math.log2(tau.min())), top)
            key = (bucket.astype(np.int64) + 8) * 4096 + (level.astype(np.int64) + 2048)
            order = np.argsort(key, kind="stable")
            key, r, cen, level = key[order], r[order], cen[order], level[order]
            starts = np.flatnonzero(np.r_[True, key[1:] != key[:-1]])
            segments = sorted(zip(starts, np.r_[starts[1:], len(key)], strict=True), key=lambda x: x[0] - x[1])
            for a, b in segments:  # the largest classes first: they rule out the most pixels
                test = free & (tau < 2.0 ** level[a])
                if not test.any():
                    continue
                r_max = float(r[a:b].max())
                bound = float(reach[test].max()) + r_max  # farther: no matter
                dist, _ = cKDTree(cen[a:b]).query(q[test], k=1, distance_upper_bound=bound)
                idx = np.flatnonzero(test)
                free[idx[dist - r_max < reach[test]]] = False
        on_idx = np.flatnonzero(on)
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
