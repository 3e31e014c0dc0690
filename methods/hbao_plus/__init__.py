"""hbao_plus: HBAO+-style obscurance as NVIDIA describes its HBAO+ (one GLSL full-screen pass).

Not the 2008 horizon integral (that is ``hbao``): HBAO+ marches the same image-space directions
but scores every sample on its own, with no horizon. For the view-space position P and unit
normal N of a pixel and each sample's view-space position S (V = S - P, d = |V|):

    a(S) = clamp(dot(N, V / d) - bias, 0, 1) * clamp(1 - d^2 / R^2, 0, 1)
    A = 1 - intensity * sum a / (directions * steps * (1 - bias))

so a sample straight along the normal at the pixel counts fully (the 1 / (1 - bias)) and one in
the tangent plane or beyond R not at all. ``intensity`` 2 is HBAO+'s default weighting of its
small-scale and large-scale terms (1 + 1), both evaluated here at the one radius R. NVIDIA's public description of HBAO+ (ShadowWorks / GameWorks
documentation) gives this per-sample term with the NdotV bias and the quadratic falloff. The march: ``steps`` steps of
R_px / (steps + 1) pixels (R_px = R * focal_px / z, clamped to ``max_radius_px``), the first at
1 px plus a jittered fraction of a step, so no sample is the pixel itself; each sample is snapped
to the centre of the texel it falls in, so its position is a real G-buffer surface point.

Deinterleaving. HBAO+ renders 16 quarter-resolution layers (Bavoil, "Deinterleaved
texturing for cache-efficient interleaved sampling", NVIDIA white paper 2014), one per position in a 4 x 4 tile, each
with one rotation and step jitter for all its pixels, then interleaves them. ``deinterleave: on``
emulates that in one full-resolution pass: each pixel takes the rotation and jitter of its position
in the 4 x 4 tile (pcg3d of (x mod 4, y mod 4, seed)), as the layer it would belong to; its
samples still read the full-resolution depth (the quarter-resolution layers' cache benefit is not
emulated). Off: a per-pixel hash (pcg3d of (x, y, seed)).

Samples off the screen, on background or with non-finite depth count as open (a = 0) and still
count in the mean. ``oracle.py`` is the same arithmetic in NumPy float32. The output is an
obscurance (no AO definition): the benchmark scores it after a fitted power remap.
"""

from __future__ import annotations

from typing import ClassVar

from aobench.methods import Estimate, GLScreenMethod, Param, register_method
from aobench.methods.params import max_radius_px_param, radius_param


class HBAOPlusMethod(GLScreenMethod):
    name = "hbao_plus"
    description = "HBAO+-style obscurance: clamp(N.V - bias) * (1 - d^2/R^2) per sample, 4x4 deinterleaved jitter"
    estimates = Estimate(obscurance=True)
    paper = "NVIDIA, HBAO+ (GameWorks ShadowWorks documentation, 2014); after Bavoil, Sainz and Dimitrov 2008"
    channels = ("view_depth", "view_normal")
    shader = "hbao_plus.frag.glsl"
    params = (
        Param("directions", int, 8, "image-space directions per pixel", range=(1, 64)),
        Param("steps", int, 4, "samples along each direction", range=(1, 64)),
        radius_param(),
        Param("bias", float, 0.1, "NdotV bias: cosine a sample must exceed to occlude", range=(0.0, 0.9)),
        Param(
            "intensity",
            float,
            2.0,
            "scale of the mean obscurance (HBAO+'s small + large scale weights)",
            range=(0.0, 16.0),
        ),
        max_radius_px_param(),
        Param("deinterleave", bool, True, "rotation and jitter from the pixel's place in a 4x4 tile (HBAO+'s layers)"),
        Param("seed", int, 0, "seed of the rotations and step jitters", range=(0, 2**31 - 1)),
    )
    # chosen by `aobench tune` on the training views of experiments/tune_hbao_plus.yaml (128 x 96, rmse): the
    # setting of least training error among the trials timed within 5 ms, 5..10 ms (the defaults) and 10..20 ms
    # (README "Built-in methods", where their held-out errors are)
    presets: ClassVar[dict] = {
        "low": {
            "bias": 0.6,
            "deinterleave": True,
            "directions": 11,
            "intensity": 2.14,
            "max_radius_px": 61.0,
            "steps": 1,
        },
        "medium": {
            "bias": 0.1,
            "deinterleave": True,
            "directions": 8,
            "intensity": 2.0,
            "max_radius_px": 128.0,
            "steps": 4,
        },
        "high": {
            "bias": 0.544,
            "deinterleave": True,
            "directions": 9,
            "intensity": 4.31,
            "max_radius_px": 747.0,
            "steps": 10,
        },
    }


register_method(HBAOPlusMethod)
