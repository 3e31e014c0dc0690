"""The reference AO integrator: progressive, noise-aware, pixel-aligned with the G-buffer.

1. Primary rays through pixel centres (aobench.mitsuba), in row chunks; only hit pixels are
   kept (their position and facing geometric and shading normals).
2. Passes of ``spp_per_pass`` AO samples for every hit pixel (sampling.py, estimator.py),
   traced in batches of at most ``ray_budget`` rays so memory stays bounded at any resolution.
3. After each pass the per-pixel mean and variance of the pass means are updated (Welford);
   the standard error of a pixel is sqrt(var / passes + 1 / N^2) with N samples in all. The
   second term is the one-sigma analogue of the rule of three: a pixel whose samples all
   agree (an occluder too rare to be hit yet) must not claim zero error. Passes stop when the mean standard
   error over hit pixels is at most ``target_stderr`` (after ``min_passes``, enough for the
   variance to be trusted) or when the next pass would exceed ``max_spp`` samples.
"""

from __future__ import annotations

import math
import time
import warnings
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from aobench.definition import AODefinition
from aobench.reference.estimator import facing_normals, sample_accessibility
from aobench.reference.sampling import hemisphere, unit_square
from aobench.scene import Camera, Scene

DEFAULT_TARGET_STDERR = 0.002
DEFAULT_MAX_SPP = 16384
DEFAULT_SPP_PER_PASS = 8
DEFAULT_MIN_PASSES = 16
NUDGE_PX = (1e-3, 7e-4)  # pixels: far below any AO variation, far above a ray's rounding
DEFAULT_RAY_BUDGET = 1 << 22  # rays per batch: about 200 MB of ray data in the llvm variant


class NoGeometryWarning(UserWarning):
    """The camera sees no geometry: the reference is all background."""


@dataclass(eq=False)
class ReferenceResult:
    """Per-pixel reference, rows top-first: accessibility and stderr NaN on background, spp 0 there."""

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

    @property
    def mean_stderr(self) -> float:
        return float(np.mean(self.stderr[self.mask])) if self.mask.any() else 0.0


@dataclass(eq=False)
class PrimaryHits:
    """Hit pixels of one camera as resident drjit arrays (the AO passes gather from them)."""

    pixel: object  # mi.UInt32, row-major pixel index of each hit
    p: object  # mi.Point3f
    n_geo: object  # mi.Normal3f, facing the camera
    n_shading: object  # mi.Normal3f, facing the camera
    count: int
    mask: np.ndarray


def trace_primary(mi_scene, camera: Camera, ray_budget: int = DEFAULT_RAY_BUDGET) -> PrimaryHits:
    import drjit as dr
    import mitsuba as mi

    from aobench.mitsuba.scene import pixel_centre_rays_range

    w, h = camera.resolution
    parts: dict[str, list[np.ndarray]] = {"pixel": [], "p": [], "ng": [], "ns": []}
    rows = max(1, ray_budget // (4 * w))  # a SurfaceInteraction is much larger than a ray
    for y0 in range(0, h, rows):
        first, count = y0 * w, min(rows, h - y0) * w
        ray = pixel_centre_rays_range(mi_scene, camera, first, count)
        si = mi_scene.ray_intersect(ray)
        # Mitsuba's ray-triangle test is not watertight: a ray through a shared vertex or along a
        # shared edge can pass between the triangles (the stress suite: 2 of 9 rays around an
        # icosphere vertex, seen from the sphere's centre, where the G-buffer has a hit). A miss is
        # tried once more with the pixel position moved by NUDGE_PX; true background misses again.
        nudged = pixel_centre_rays_range(mi_scene, camera, first, count, offset=NUDGE_PX)
        missed = ~si.is_valid()
        si_nudged = mi_scene.ray_intersect(nudged, active=missed)
        retry = missed & si_nudged.is_valid()
        si = dr.select(retry, si_nudged, si)
        ray = dr.select(retry, nudged, ray)
        ng, ns = facing_normals(si, ray)
        hit = dr.compress(si.is_valid())
        if dr.width(hit) == 0:
            continue
        idx = hit + first
        values = [
            idx,
            dr.gather(mi.Point3f, si.p, hit),
            dr.gather(mi.Normal3f, ng, hit),
            dr.gather(mi.Normal3f, ns, hit),
        ]
        dr.eval(*values)
        for key, v in zip(parts, values, strict=True):
            parts[key].append(np.asarray(v))
    pixel = np.concatenate(parts["pixel"]).astype(np.uint32) if parts["pixel"] else np.zeros(0, np.uint32)
    mask = np.zeros(w * h, bool)
    mask[pixel] = True

    def vec(key: str, cls):
        if not parts[key]:
            return dr.zeros(cls, 0)
        a = np.concatenate([x.T for x in parts[key]])  # drjit vectors convert to (3, N)
        return cls(a[:, 0], a[:, 1], a[:, 2])

    hits = PrimaryHits(
        mi.UInt32(pixel),
        vec("p", mi.Point3f),
        vec("ng", mi.Normal3f),
        vec("ns", mi.Normal3f),
        len(pixel),
        mask.reshape(h, w),
    )
    dr.eval(hits.pixel, hits.p, hits.n_geo, hits.n_shading)
    return hits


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
    # Varying scalars are opaque so every batch and pass reuses one compiled kernel.
    pass_seed = dr.opaque(mi.UInt32, (seed * 0x9E3779B1 + pass_index) & 0xFFFFFFFF)
    first_sample = dr.opaque(mi.UInt32, (pass_index * spp) & 0xFFFFFFFF)
    for start in range(0, hits.count, batch_pixels):
        count = min(batch_pixels, hits.count - start)
        j = dr.arange(mi.UInt32, count * spp)
        local = j // spp
        hit = local + dr.opaque(mi.UInt32, start)
        pixel_id = dr.gather(mi.UInt32, hits.pixel, hit)
        u = unit_square(first_sample + (j - local * spp), pixel_id, pass_seed)
        value = sample_accessibility(
            mi_scene,
            dr.gather(mi.Point3f, hits.p, hit),
            dr.gather(mi.Normal3f, hits.n_geo, hit),
            dr.gather(mi.Normal3f, hits.n_shading, hit),
            hemisphere(u, definition.weighting),
            definition,
        )
        sums = dr.block_sum(value, spp)
        out[start : start + count] = np.asarray(sums, dtype=np.float64) / spp
    return out, hits.count * spp


def _stderr(m2: np.ndarray, passes: int, spp_per_pass: int) -> np.ndarray:
    samples = passes * spp_per_pass
    return np.sqrt(m2 / (passes - 1) / passes + 1.0 / (samples * samples))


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
) -> ReferenceResult:
    """The reference accessibility of ``scene`` seen by ``camera`` under ``definition``.

    ``progress(passes, mean_stderr)`` is called after every pass.
    """
    from aobench.mitsuba import mitsuba_scene
    from aobench.runtime import select_mitsuba_variant

    if not (isinstance(target_stderr, int | float) and math.isfinite(target_stderr) and target_stderr > 0):
        raise ValueError(f"target standard error must be a number > 0, got {target_stderr!r}")
    if not (isinstance(max_spp, int) and max_spp >= 1):
        raise ValueError(f"max_spp must be an integer >= 1, got {max_spp!r}")
    if not (isinstance(spp_per_pass, int) and spp_per_pass >= 1):
        raise ValueError(f"spp_per_pass must be an integer >= 1, got {spp_per_pass!r}")
    variant = select_mitsuba_variant()
    t0 = time.perf_counter()
    mi_scene = mi_scene if mi_scene is not None else mitsuba_scene(scene, camera, radius=definition.radius)
    hits = trace_primary(mi_scene, camera, ray_budget)
    w, h = camera.resolution
    if hits.count == 0:
        warnings.warn(
            f"camera {camera.name!r} of scene {scene.name!r} sees no geometry", NoGeometryWarning, stacklevel=2
        )

    spp_per_pass = min(spp_per_pass, max_spp)
    max_passes = max(1, max_spp // spp_per_pass)
    mean = np.zeros(hits.count)
    m2 = np.zeros(hits.count)
    passes, rays = 0, 0
    mean_stderr = math.inf
    while passes < max_passes and hits.count:
        values, traced = ao_pass(mi_scene, hits, definition, spp_per_pass, passes, seed, ray_budget)
        passes += 1
        rays += traced
        delta = values - mean
        mean += delta / passes
        m2 += delta * (values - mean)
        if passes >= 2:
            mean_stderr = float(np.mean(_stderr(m2, passes, spp_per_pass)))
        if progress:
            progress(passes, mean_stderr)
        if passes >= min(min_passes, max_passes) and mean_stderr <= target_stderr:
            break

    def image(values: np.ndarray, fill, dtype) -> np.ndarray:
        a = np.full(w * h, fill, dtype)
        a[np.asarray(hits.pixel, dtype=np.int64)] = values
        return a.reshape(h, w)

    stderr = _stderr(m2, passes, spp_per_pass) if passes >= 2 else np.full(hits.count, np.nan)
    return ReferenceResult(
        accessibility=image(mean, np.nan, np.float32),
        stderr=image(stderr, np.nan, np.float32),
        spp=image(np.full(hits.count, passes * spp_per_pass), 0, np.int32),
        mask=hits.mask,
        definition=definition,
        camera=camera,
        time_s=time.perf_counter() - t0,
        passes=passes,
        spp_per_pass=spp_per_pass,
        rays=rays,
        variant=variant,
    )
