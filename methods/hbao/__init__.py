"""hbao: horizon-based ambient occlusion (Bavoil, Sainz and Dimitrov 2008), one GLSL full-screen pass.

For each pixel, DIRECTIONS image-space directions evenly spaced over 2 pi and rotated by the
jitter; along each, STEPS steps up to the AO radius projected to pixels (R * focal_px / z,
clamped to max_radius_px), the first step jittered. Angles are elevations above the image
plane (the paper's V = -e_z). The horizon is the highest sample within R above the tangent
t = n x (sin theta, -cos theta, 0) plus tangent_bias; each direction contributes
W * (sin h - sin t), and A = 1 - sum / DIRECTIONS. HBAO estimates the uniform (solid-angle)
weighting of the AO definition.

Samples that leave the screen end the march along their direction (the border is treated as
open); background samples are skipped. ``oracle.py`` is the same arithmetic in NumPy float32.
"""

from __future__ import annotations

import math
from typing import ClassVar

from aobench.definition import FALLOFFS
from aobench.methods import Estimate, GLScreenMethod, Param, register_method
from aobench.methods.params import jitter_params, max_radius_px_param, radius_param


class HBAOMethod(GLScreenMethod):
    name = "hbao"
    description = "horizon-based AO (Bavoil, Sainz and Dimitrov 2008), GLSL"
    # the horizon integral is of the uniform (not cosine-weighted) visibility; W follows the experiment
    estimates = Estimate(weighting="uniform")
    paper = "Bavoil, Sainz and Dimitrov, Image-space horizon-based ambient occlusion, SIGGRAPH 2008 talks"
    channels = ("view_depth", "view_normal")
    shader = "hbao.frag.glsl"
    # how it samples, not what it estimates (docs/plugins.md, "Sample parameters"): directions and steps per pixel,
    # and the jitter's pattern and seed (every pattern converges to the same horizon integral)
    sample_params = ("directions", "steps", "jitter", "seed")
    params = (
        Param("directions", int, 8, "image-space directions per pixel", range=(1, 64)),
        Param("steps", int, 8, "steps along each direction", range=(1, 64)),
        radius_param(),
        max_radius_px_param(),
        Param(
            "tangent",
            str,
            "perspective",
            "slice of the tangent: the perspective slice the samples lie in, "
            "or the orthographic n x (sin, -cos, 0) of the seed report",
            choices=("perspective", "orthographic"),
        ),
        Param(
            "tangent_bias",
            float,
            0.0,
            "angle added to the tangent (radians) against self-occlusion",
            range=(0.0, math.pi / 2),
        ),
        Param(
            "attenuation",
            str,
            "per_sample",
            "W per horizon rise (the paper) or of the final horizon (seed)",
            choices=("per_sample", "horizon"),
        ),
        Param(
            "falloff",
            str,
            None,
            "W(r): none, linear or quadratic",
            choices=FALLOFFS,
            from_definition="falloff",
        ),
        *jitter_params("per-pixel rotation and first-step jitter"),
        Param("snap_texels", bool, True, "snap sample positions to texel centres before reconstructing them"),
    )
    # chosen by `aobench tune` on the training views of experiments/tune_hbao.yaml (128 x 96): the setting of
    # least training RMSE among every trial timed within 5 ms, within 5..10 ms and within 10..20 ms
    # (docs/measurements.md, "The presets' errors and times", where their held-out errors are)
    presets: ClassVar[dict] = {
        "low": {"directions": 4, "steps": 6, "jitter": "interleaved4x4", "max_radius_px": 114.0},
        "medium": {"directions": 7, "steps": 13, "jitter": "none", "max_radius_px": 1410.0},
        "high": {"directions": 8, "steps": 16, "jitter": "interleaved4x4", "max_radius_px": 45.6},
    }


register_method(HBAOMethod)
