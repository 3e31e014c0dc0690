"""The AO definition as a Mitsuba 3 integrator plugin, ``aobench_ao``, for use with ``mi.render``.

    mi.load_dict({"type": "aobench_ao", "radius": 1.0, "falloff": "linear", "weighting": "uniform"})

It shares the per-sample estimator with the wavefront reference (estimator.py) but draws its
hemisphere directions from the scene's Mitsuba sampler, so it fits any sensor and film. The
benchmark's own reference (integrator.py) adds pixel-centre rays, the randomised R2 directions,
per-pixel standard errors and the stopping rule; this plugin is the same quantity for people
who already render with Mitsuba.
"""

from __future__ import annotations

import functools

from aobench.definition import DEFAULT_FALLOFF, DEFAULT_RADIUS, DEFAULT_WEIGHTING, AODefinition
from aobench.mitsuba.hits import facing_normals
from aobench.reference.estimator import ray_offset, sample_accessibility
from aobench.reference.sampling import hemisphere

PLUGIN_NAME = "aobench_ao"


@functools.cache
def register_mitsuba_plugin(variant: str) -> str:
    """Register ``aobench_ao`` for the active variant (the class must subclass that variant's integrator)."""
    import drjit as dr
    import mitsuba as mi

    class AOIntegrator(mi.SamplingIntegrator):
        def __init__(self, props):
            super().__init__(props)
            self.definition = AODefinition(
                radius=float(props.get("radius", DEFAULT_RADIUS)),
                falloff=str(props.get("falloff", DEFAULT_FALLOFF)),
                weighting=str(props.get("weighting", DEFAULT_WEIGHTING)),
            )

        def sample(self, scene, sampler, ray, medium=None, active=True):
            si = scene.ray_intersect(mi.Ray3f(ray), active)
            valid = si.is_valid() & active
            n_geo, n_shading = facing_normals(si, ray)
            local = hemisphere(sampler.next_2d(valid), self.definition.weighting)
            value = sample_accessibility(scene, si.p, n_geo, n_shading, ray_offset(si), local, self.definition)
            return mi.Spectrum(dr.select(valid, value, 0.0)), valid, []

        def to_string(self):
            d = self.definition
            return f"AOIntegrator[radius={d.radius}, falloff={d.falloff}, weighting={d.weighting}]"

    mi.register_integrator(PLUGIN_NAME, lambda props: AOIntegrator(props))
    return PLUGIN_NAME
