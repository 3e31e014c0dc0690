"""The reference AO integrator: progressive, noise-aware, pixel-aligned with the G-buffer.

1. Primary rays through pixel centres (aobench.mitsuba.hits.pixel_centre_hits), in row chunks;
   only hit pixels are kept (their position, facing geometric and shading normals, AO ray offset).
2. Hits whose hemisphere reaches no geometry within R are certified (certify.py): their exact
   value is known and they trace no AO rays.
3. Passes of ``spp_per_pass`` AO samples for every other hit pixel (sampling.py, estimator.py),
   traced in batches of at most ``ray_budget`` rays so memory stays bounded at any resolution.
4. After each pass the per-pixel mean and variance of the pass means are updated (Welford). The
   standard error of a pixel is sqrt(var / passes); a pixel whose pass means all agree (no
   occluder hit yet, or every sample blocked) gets instead the standard deviation of the
   Jeffreys posterior Beta(1/2, N + 1/2) of the fraction of its hemisphere that disagrees with
   its N samples, about 0.71 / N. Certified pixels have standard error 0. Passes stop when the
   mean standard error over hit pixels is at most ``target_stderr`` (after ``min_passes``,
   enough for the variance to be trusted) or when the next pass would exceed ``max_spp`` samples.
"""

from __future__ import annotations

import math
import time
import warnings
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from aobench.definition import DEFAULT_MAX_SPP, DEFAULT_TARGET_STDERR, AODefinition
from aobench.mitsuba import facing_normals, mitsuba_scene, pixel_centre_hits
from aobench.reference.certify import certify_open
from aobench.reference.estimator import ray_offset, sample_accessibility
from aobench.reference.sampling import hemisphere, pass_unit_square
from aobench.scene import Camera, Scene

DEFAULT_SPP_PER_PASS = 8
DEFAULT_MIN_PASSES = 16
DEFAULT_RAY_BUDGET = 1 << 22  # rays per batch: about 200 MB of ray data in the llvm variant
OFFSET_WARNING = 1e-3
"""Largest AO ray offset over R above which a reference warns: the offset then hides geometry that
close to the surface (docs/definition.md, "The AO definition and the ground truth")."""


class NoGeometryWarning(UserWarning):
    """The camera sees no geometry: the reference is all background."""


class RayOffsetWarning(UserWarning):
    """The AO ray offset is a noticeable fraction of R: geometry that close to a surface is not seen."""


@dataclass(eq=False)
class ReferenceResult:
    """Per-pixel reference, rows top-first: accessibility and stderr NaN on background, spp 0 there
    and on certified pixels (``certified``: their hemisphere reaches no geometry within R)."""

    accessibility: np.ndarray
    stderr: np.ndarray
    spp: np.ndarray
    mask: np.ndarray
    definition: AODefinition
    camera: Camera
    time_s: float
    passes: int
    spp_per_pass: int
    rays: int
    variant: str
    extra: dict = field(default_factory=dict)
    certified: np.ndarray | None = None
    max_offset_over_r: float = 0.0

    @property
    def mean_stderr(self) -> float:
        return float(np.mean(self.stderr[self.mask])) if self.mask.any() else 0.0

    @property
    def certified_pixels(self) -> int:
        return int(self.certified.sum()) if self.certified is not None else 0


@dataclass(eq=False)
class PrimaryHits:
    """Hit pixels of one camera: resident drjit arrays the AO passes gather from, host copies."""

    pixel: object  # mi.UInt32, row-major pixel index of each hit
    p: object  # mi.Point3f
    n_geo: object  # mi.Normal3f, facing the camera
    n_shading: object  # mi.Normal3f, facing the camera
    offset: object  # mi.Float, the AO ray offset (estimator.ray_offset)
    count: int
    mask: np.ndarray
    points: np.ndarray  # (count, 3) float32, host copies of p, n_geo, n_shading, offset
    normals_geo: np.ndarray
    normals_shading: np.ndarray
    offsets: np.ndarray
    shape: np.ndarray  # int32: index of the hit shape in mi_scene.shapes()
    prim: np.ndarray  # int64: index of the hit triangle in that shape

    def subset(self, keep: np.ndarray) -> PrimaryHits:
        """The hits where ``keep`` (bool per hit) holds; ``mask`` stays that of every hit."""
        host = {k: getattr(self, k)[keep] for k in ("points", "normals_geo", "normals_shading", "offsets", "shape", "prim")}
        pixel = np.asarray(self.pixel, dtype=np.uint32)[keep]
        return _device_hits(pixel, self.mask, host)


def _device_hits(pixel: np.ndarray, mask: np.ndarray, host: dict) -> PrimaryHits:
    import drjit as dr
    import mitsuba as mi

    def vec(a, cls):
        return cls(a[:, 0], a[:, 1], a[:, 2]) if len(a) else dr.zeros(cls, 0)

    hits = PrimaryHits(
        mi.UInt32(pixel),
        vec(host["points"], mi.Point3f),
        vec(host["normals_geo"], mi.Normal3f),
        vec(host["normals_shading"], mi.Normal3f),
        mi.Float(host["offsets"]),
        len(pixel),
        mask,
        **host,
    )
    dr.eval(hits.pixel, hits.p, hits.n_geo, hits.n_shading, hits.offset)
    return hits


def given_hits(
    pixel: np.ndarray,
    mask: np.ndarray,
    points: np.ndarray,
    normals_geo: np.ndarray,
    normals_shading: np.ndarray,
    offsets: np.ndarray,
) -> PrimaryHits:
    """Primary hits given instead of traced (the height-field reference's G-buffer pixels: its
    surface's vertices, aobench/reference/heightfield.py), for ao_pass; shape and prim are 0."""
    host = {
        "points": np.ascontiguousarray(points, np.float32),
        "normals_geo": np.ascontiguousarray(normals_geo, np.float32),
        "normals_shading": np.ascontiguousarray(normals_shading, np.float32),
        "offsets": np.ascontiguousarray(offsets, np.float32),
        "shape": np.zeros(len(pixel), np.int32),
        "prim": np.zeros(len(pixel), np.int64),
    }
    return _device_hits(np.asarray(pixel, np.uint32), mask, host)


def trace_primary(mi_scene, camera: Camera, ray_budget: int = DEFAULT_RAY_BUDGET) -> PrimaryHits:
    import drjit as dr
    import mitsuba as mi

    w, h = camera.resolution
    keys = ("pixel", "points", "normals_geo", "normals_shading", "offsets", "shape", "prim")
    parts: dict[str, list[np.ndarray]] = {k: [] for k in keys}
    shapes = mi_scene.shapes()
    rows = max(1, ray_budget // (4 * w))  # a SurfaceInteraction is much larger than a ray
    for y0 in range(0, h, rows):
        first, count = y0 * w, min(rows, h - y0) * w
        si, ray = pixel_centre_hits(mi_scene, camera, first, count)
        ng, ns = facing_normals(si, ray)
        shape = dr.zeros(mi.UInt32, count)
        for i, s in enumerate(shapes):
            shape = dr.select(si.shape == mi.ShapePtr(s), i, shape)
        hit: Any = dr.compress(si.is_valid())  # a UInt32 of hit lanes (drjit's stubs return object)
        if dr.width(hit) == 0:
            continue
        values = [
            hit + first,
            dr.gather(mi.Point3f, si.p, hit),
            dr.gather(mi.Normal3f, ng, hit),
            dr.gather(mi.Normal3f, ns, hit),
            dr.gather(mi.Float, ray_offset(si), hit),
            dr.gather(mi.UInt32, shape, hit),
            dr.gather(mi.UInt32, si.prim_index, hit),
        ]
        dr.eval(*values)
        for key, v in zip(keys, values, strict=True):
            a = np.asarray(v)
            parts[key].append(a.T if a.ndim == 2 else a)  # drjit vectors convert to (3, N)
    host = {
        k: np.concatenate(parts[k]) if parts[k] else np.zeros((0, 3) if k.startswith(("points", "normals")) else 0)
        for k in keys
    }
    pixel = host.pop("pixel").astype(np.uint32)
    host = {k: v.astype(np.float32) for k, v in host.items() if k not in ("shape", "prim")} | {
        "shape": host["shape"].astype(np.int32),
        "prim": host["prim"].astype(np.int64),
    }
    mask = np.zeros(w * h, bool)
    mask[pixel] = True
    return _device_hits(pixel, mask.reshape(h, w), host)


def ao_pass(
    mi_scene,
    hits: PrimaryHits,
    definition: AODefinition,
    spp: int,
    pass_index: int,
    seed: int,
    ray_budget: int = DEFAULT_RAY_BUDGET,
) -> tuple[np.ndarray, int]:
    """Mean of ``spp`` AO samples per hit pixel for one pass; (pass means float64, rays traced)."""
    import drjit as dr
    import mitsuba as mi

    out = np.empty(hits.count, np.float64)
    batch_pixels = max(1, ray_budget // spp)
    for start in range(0, hits.count, batch_pixels):
        count = min(batch_pixels, hits.count - start)
        j = dr.arange(mi.UInt32, count * spp)
        local = j // spp
        hit = local + dr.opaque(mi.UInt32, start)
        pixel_id = dr.gather(mi.UInt32, hits.pixel, hit)
        u = pass_unit_square(pixel_id, j - local * spp, spp, pass_index, seed)
        value = sample_accessibility(
            mi_scene,
            dr.gather(mi.Point3f, hits.p, hit),
            dr.gather(mi.Normal3f, hits.n_geo, hit),
            dr.gather(mi.Normal3f, hits.n_shading, hit),
            dr.gather(mi.Float, hits.offset, hit),
            hemisphere(u, definition.weighting),
            definition,
        )
        sums = dr.block_sum(value, spp)
        out[start : start + count] = np.asarray(sums, dtype=np.float64) / spp
    return out, hits.count * spp


def _stderr(m2: np.ndarray, passes: int, spp_per_pass: int) -> np.ndarray:
    """sqrt(var / passes) of the pass means; where they all agree, the Jeffreys posterior's
    standard deviation of the fraction of the hemisphere that no sample of N saw: Beta(a, b) with
    a = 1/2, b = N + 1/2 has variance ab / ((a + b)^2 (a + b + 1))."""
    samples = passes * spp_per_pass
    a, b = 0.5, samples + 0.5
    floor = math.sqrt(a * b / ((a + b) ** 2 * (a + b + 1)))
    return np.where(m2 > 0, np.sqrt(m2 / (passes - 1) / passes), floor)


def check_stopping_rule(target_stderr, max_spp, spp_per_pass) -> None:
    """ValueError unless the stopping rule's settings are usable (before any expensive work)."""
    if not (isinstance(target_stderr, int | float) and math.isfinite(target_stderr) and target_stderr > 0):
        raise ValueError(f"target standard error must be a number > 0, got {target_stderr!r}")
    if not (isinstance(max_spp, int) and max_spp >= 1):
        raise ValueError(f"max_spp must be an integer >= 1, got {max_spp!r}")
    if not (isinstance(spp_per_pass, int) and spp_per_pass >= 1):
        raise ValueError(f"spp_per_pass must be an integer >= 1, got {spp_per_pass!r}")


def progressive_passes(
    trace_pass: Callable[[int, int], tuple[np.ndarray, int]],
    count: int,
    hit_pixels: int,
    *,
    target_stderr: float,
    max_spp: int,
    spp_per_pass: int = DEFAULT_SPP_PER_PASS,
    min_passes: int = DEFAULT_MIN_PASSES,
    progress: Callable[[int, float], None] | None = None,
) -> tuple[np.ndarray, np.ndarray, int, int, int]:
    """Passes of ``trace_pass(spp, pass_index) -> (pass means of the count sampled pixels, rays)``
    until the stopping rule of the module docstring holds; the mean standard error is taken over
    ``hit_pixels`` (sampled pixels and those known exactly, whose standard error is 0). Shared by
    every estimator of the reference's kind (this one, reference/heightfield.py), so all stop alike.

    Returns (mean, stderr, passes, rays, spp_per_pass), float64 per sampled pixel.
    """
    spp_per_pass = min(spp_per_pass, max_spp)
    max_passes = max(1, max_spp // spp_per_pass)
    mean = np.zeros(count)
    m2 = np.zeros(count)
    passes, rays = 0, 0
    mean_stderr = math.inf if count else 0.0
    while passes < max_passes and count:
        values, traced = trace_pass(spp_per_pass, passes)
        passes += 1
        rays += traced
        delta = values - mean
        mean += delta / passes
        m2 += delta * (values - mean)
        if passes >= 2:
            mean_stderr = float(np.sum(_stderr(m2, passes, spp_per_pass))) / hit_pixels
        if progress:
            progress(passes, mean_stderr)
        if passes >= min(min_passes, max_passes) and mean_stderr <= target_stderr:
            break
    stderr = _stderr(m2, passes, spp_per_pass) if passes >= 2 else np.full(count, np.nan)
    return mean, stderr, passes, rays, spp_per_pass


def trace_reference(
    scene: Scene,
    camera: Camera,
    definition: AODefinition,
    *,
    target_stderr: float = DEFAULT_TARGET_STDERR,
    max_spp: int = DEFAULT_MAX_SPP,
    spp_per_pass: int = DEFAULT_SPP_PER_PASS,
    min_passes: int = DEFAULT_MIN_PASSES,
    seed: int = 0,
    ray_budget: int = DEFAULT_RAY_BUDGET,
    progress: Callable[[int, float], None] | None = None,
    mi_scene=None,
    certify: bool = True,
) -> ReferenceResult:
    """The reference accessibility of ``scene`` seen by ``camera`` under ``definition``.

    ``progress(passes, mean_stderr)`` is called after every pass. ``certify=False`` samples every
    hit pixel, certified or not (for tests of the estimator itself).
    """
    from aobench.runtime import select_mitsuba_variant

    check_stopping_rule(target_stderr, max_spp, spp_per_pass)
    variant = select_mitsuba_variant()
    t0 = time.perf_counter()
    mi_scene = mi_scene if mi_scene is not None else mitsuba_scene(scene, camera, radius=definition.radius)
    hits = trace_primary(mi_scene, camera, ray_budget)
    w, h = camera.resolution
    if hits.count == 0:
        warnings.warn(
            f"camera {camera.name!r} of scene {scene.name!r} sees no geometry", NoGeometryWarning, stacklevel=2
        )
    max_offset_over_r = float(hits.offsets.max()) / definition.radius if hits.count else 0.0
    if max_offset_over_r > OFFSET_WARNING:
        warnings.warn(
            f"scene {scene.name!r}, camera {camera.name!r}: the AO ray offset reaches {max_offset_over_r:.2g} of "
            f"R = {definition.radius:g} (above {OFFSET_WARNING:g}): geometry that close to a surface is missed; "
            "move the camera closer to what it sees or raise R",
            RayOffsetWarning,
            stacklevel=2,
        )
    if certify:
        certified, exact = certify_open(mi_scene, hits, definition)
    else:
        certified, exact = np.zeros(hits.count, bool), np.zeros(hits.count)
    sampled = hits.subset(~certified) if certified.any() else hits

    mean, stderr, passes, rays, spp_per_pass = progressive_passes(
        lambda spp, index: ao_pass(mi_scene, sampled, definition, spp, index, seed, ray_budget),
        sampled.count,
        hits.count,
        target_stderr=target_stderr,
        max_spp=max_spp,
        spp_per_pass=spp_per_pass,
        min_passes=min_passes,
        progress=progress,
    )
    all_mean, all_stderr, all_spp = exact.copy(), np.zeros(hits.count), np.zeros(hits.count, np.int64)
    all_mean[~certified], all_stderr[~certified], all_spp[~certified] = mean, stderr, passes * spp_per_pass

    def image(values: np.ndarray, fill, dtype) -> np.ndarray:
        a = np.full(w * h, fill, dtype)
        a[np.asarray(hits.pixel, dtype=np.int64)] = values
        return a.reshape(h, w)

    return ReferenceResult(
        accessibility=image(all_mean, np.nan, np.float32),
        stderr=image(all_stderr, np.nan, np.float32),
        spp=image(all_spp, 0, np.int32),
        mask=hits.mask,
        definition=definition,
        camera=camera,
        time_s=time.perf_counter() - t0,
        passes=passes,
        spp_per_pass=spp_per_pass,
        rays=rays,
        variant=variant,
        certified=image(certified, False, bool),
        max_offset_over_r=max_offset_over_r,
    )
