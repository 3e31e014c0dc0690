"""gtao: ground-truth-based ambient occlusion (Jimenez, Wu, Pesce and Jarabo 2016), one GLSL pass.

Per pixel, SLICES screen directions over half a turn, rotated by the jitter; each slice is the
plane through the eye holding the pixel's view ray and that direction (aobench/glsl/horizon_slice.glsl).
Along each side of it, STEPS snapped steps up to the radius projected to pixels (R * focal_px / z,
clamped to max_radius_px) find the horizon: the highest sample within R, as an angle from the view
vector, clamped to the hemisphere of the normal projected into the slice. The paper's analytic
inner integral of cos(theta - gamma) |sin theta| between the two horizons, times the projected
normal's length, is the slice's cosine-weighted visibility; A is its mean over the slices.

With falloff_range 0 (the default) a sample counts fully up to R and not beyond: the AO definition
with no falloff and cosine weighting. ``oracle.py`` is the same arithmetic in NumPy float32.
"""

from __future__ import annotations

from typing import ClassVar

from aobench.methods import Estimate, GLScreenMethod, Param, register_method
from aobench.methods.params import jitter_params, max_radius_px_param, radius_param


class GTAOMethod(GLScreenMethod):
    name = "gtao"
    description = "ground-truth-based AO (Jimenez, Wu, Pesce and Jarabo 2016), GLSL"
    # the slice integral is of cos(theta) times visibility; a hard cut at R (falloff_range 0)
    estimates = Estimate(weighting="cosine", falloff="none")
    paper = (
        "Jimenez, Wu, Pesce and Jarabo, Practical Realtime Strategies for Accurate Indirect Occlusion, "
        "SIGGRAPH 2016 course Physically Based Shading in Theory and Practice (ATVI-TR-16-01)"
    )
    channels = ("view_depth", "view_normal")
    shader = "gtao.frag.glsl"
    # how it samples, not what it estimates (docs/plugins.md, "Sample parameters"): slices and steps per pixel, and
    # the jitter's pattern and seed (every pattern converges to the same slice integral)
    sample_params = ("slices", "steps", "jitter", "seed")
    params = (
        Param("slices", int, 4, "slice directions per pixel (each marched both ways)", range=(1, 64)),
        Param("steps", int, 8, "samples on each side of a slice", range=(1, 64)),
        radius_param(),
        max_radius_px_param(),
        Param(
            "falloff_range",
            float,
            0.0,
            "fraction of R over which a sample's weight fades to 0 at R (0: a hard cut at R)",
            range=(0.0, 1.0),
        ),
        Param(
            "thickness",
            float,
            0.0,
            "thickness heuristic: fraction by which a lower sample pulls the horizon down (0: off)",
            range=(0.0, 1.0),
        ),
        *jitter_params("per-pixel slice rotation and step jitter"),
    )
    # chosen by `aobench tune` on the training views of experiments/tune_gtao.yaml (128 x 96, rmse_native): the
    # setting of least training error among the trials timed within 5 ms, 5..10 ms and 10..20 ms (docs/measurements.md,
    # "The presets' errors and times", where their held-out errors are)
    presets: ClassVar[dict] = {
        "low": {
            "falloff_range": 0.0971,
            "jitter": "hash",
            "max_radius_px": 2880.0,
            "slices": 1,
            "steps": 2,
            "thickness": 0.223,
        },
        "medium": {
            "falloff_range": 0.0971,
            "jitter": "hash",
            "max_radius_px": 4.02,
            "slices": 1,
            "steps": 11,
            "thickness": 0.132,
        },
        "high": {
            "falloff_range": 0.0602,
            "jitter": "none",
            "max_radius_px": 871.0,
            "slices": 6,
            "steps": 7,
            "thickness": 0.667,
        },
    }


register_method(GTAOMethod)
