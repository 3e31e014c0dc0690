"""vbao: visibility-bitmask AO (Therrien, Levesque and Gilet 2023), one GLSL full-screen pass.

The slices and the march are GTAO's (methods/gtao, aobench/glsl/horizon_slice.glsl): SLICES screen
directions over half a turn, STEPS snapped samples on each side up to the radius projected to
pixels. Instead of one horizon per side, each slice keeps a 32-bit mask of sectors over the half
circle of the normal's hemisphere in the slice. A sample within R stands for a surface of constant
``thickness`` behind it along its view ray; the sectors whose central directions lie between the
angles of its front and of its back are occluded. A is the measure of the unoccluded sectors,
each with its exact solid angle (``weighting: uniform``) or projected solid angle (``cosine``)
in the slice, averaged over the slices.

Unlike a horizon, the mask lets light pass behind thin occluders. With the thickness much larger
than the scene it is a height field, as GTAO. ``oracle.py`` is the same arithmetic in NumPy float32.
"""

from __future__ import annotations

from typing import ClassVar

from aobench.definition import WEIGHTINGS
from aobench.methods import Estimate, GLScreenMethod, Param, register_method
from aobench.methods.params import jitter_params, max_radius_px_param, radius_param


class VBAOMethod(GLScreenMethod):
    name = "vbao"
    description = "visibility-bitmask AO (Therrien, Levesque and Gilet 2023), GLSL"
    # a sample counts fully within R and not beyond; the weighting is the parameter's, which
    # defaults to the experiment's
    estimates = Estimate(falloff="none")
    paper = (
        "Therrien, Levesque and Gilet, Screen Space Indirect Lighting with Visibility Bitmask, "
        "The Visual Computer 39 (2023)"
    )
    channels = ("view_depth", "view_normal")
    shader = "vbao.frag.glsl"
    # how it samples, not what it estimates (docs/plugins.md, "Sample parameters"): slices and steps per pixel, and
    # the jitter's pattern and seed (every pattern converges to the same slice integral)
    sample_params = ("slices", "steps", "jitter", "seed")
    params = (
        Param("slices", int, 4, "slice directions per pixel (each marched both ways)", range=(1, 64)),
        Param("steps", int, 8, "samples on each side of a slice", range=(1, 64)),
        radius_param(),
        max_radius_px_param(),
        Param(
            "thickness",
            float,
            0.5,
            "thickness of the surface behind every sample, as a fraction of R",
            range=(0.0, 1000.0),
            exclusive_min=True,
        ),
        Param(
            "weighting",
            str,
            None,
            "measure of a sector: solid angle (uniform) or projected solid angle (cosine)",
            choices=WEIGHTINGS,
            from_definition="weighting",
        ),
        *jitter_params("per-pixel slice rotation and step jitter"),
    )
    # chosen by `aobench tune` on the training views of experiments/tune_vbao.yaml (128 x 96, rmse_native): no
    # trial was timed within 10 ms, so `low` is the fastest trial and medium and high are the settings of least
    # training error timed within 10..20 ms and 20..40 ms (docs/measurements.md, "The presets' errors and times", with held-out errors)
    presets: ClassVar[dict] = {
        "low": {"jitter": "hash", "max_radius_px": 13.0, "slices": 2, "steps": 2, "thickness": 4.12},
        "medium": {"jitter": "interleaved4x4", "max_radius_px": 13.1, "slices": 2, "steps": 10, "thickness": 0.24},
        "high": {"jitter": "hash", "max_radius_px": 35.8, "slices": 3, "steps": 4, "thickness": 3.87},
    }


register_method(VBAOMethod)
