"""hbao_plus: HBAO+ obscurance as NVIDIA's HBAO+ SDK defines it (one GLSL full-screen pass).

Not the 2008 horizon integral (that is ``hbao``): HBAO+ marches the same image-space directions
but scores every sample on its own, with no horizon, "a simpler AO approximation than HBAO,
similar to Scalable Ambient Obscurance" (NVIDIA HBAO+ documentation, "Overview":
https://docs.nvidia.com/gameworks/content/gameworkslibrary/visualfx/hbao/product.html, and the SDK
at https://github.com/NVIDIAGameWorks/HBAOPlus, whose header GFSDK_SSAO.h documents
GFSDK_SSAO_Parameters: Radius, Bias 0.1, SmallScaleAO 1, LargeScaleAO 1, PowerExponent 2).
For the view-space position P and unit normal N of a pixel and each sample's view-space
position S (V = S - P, d = |V|):

    a(S) = clamp(dot(N, V / d) - bias, 0, 1) * clamp(1 - d^2 / R^2, 0, 1)

("AO Bias": it weights the contributions of samples towards the normal more strongly and hides
low-tessellation self-occlusion; "AO Radius": a sample beyond R is ignored). Two scales: the
samples within the SDK's first step of each direction (the nearest fifth of R) are the
small-scale AO, the others the large-scale AO, and "the final occlusion is a weighted sum of 2
occlusion contributions; the SmallScaleAO and LargeScaleAO parameters are the weights"
(GFSDK_SSAO.h; the 2.x page: "the 8 nearest samples to the center pixel are weighted by the NearAO
parameter, the other samples by the FarAO parameter"). Both are divided by 1 - bias, as the SDK
does, so that a sample along the normal at the pixel counts fully:

    O = (small_scale_ao sum_small a + large_scale_ao sum_large a) / ((1 - bias) directions steps)
    A = clamp(1 - 2 O, 0, 1) ^ power_exponent

("Power Exponent": FinalAO = pow(AO, PowerExponent), typical values 2 to 3, the SDK clamps it to
1..4). Blur-free: the SDK's cross-bilateral blur is a separate, optional pass ("AO Blur");
aobench's post passes (docs/methods.md, "Post passes") are that.

The weights are the parameters, as documented, so the defaults (1 and 1) weight every sample
alike, as the public single-scale GLSL ports of HBAO+ do (nvpro-samples/gl_ssao); the SDK's
library also doubles the small-scale amount internally (its ConstantBuffers.cpp), which
``small_scale_ao: 2`` reproduces. Measured on the shipped scenes that doubling lowers the
calibrated error a little but raises the raw error on most views, by up to 0.024
(docs/methods.md, "hbao_plus").

The march. The SDK takes 8 directions of 4 steps of R_px / (4 + 1) pixels (R_px = R * focal_px / z,
here clamped to ``max_radius_px``), the first a jittered fraction of a step out, so its samples
cover the nearest four fifths of R. Here ``steps`` steps of (4/5) R_px / steps pixels cover that
same span at any step count, the first at 1 px plus the jittered fraction (so no sample is the
pixel itself), and a sample is small-scale when it lies in the first fifth of R (step index plus
jitter below steps / 4): at the SDK's 4 steps that is exactly its march and its first sample per
direction, and at any other count the same integral over the same span with the same two-scale
weights, so more steps or directions only refine the estimate. (Dividing by steps + 1 at every
count, as the SDK's fixed 4 steps read when generalised, moves the span out towards R as steps
grow and brightens the output: the raw error rose from 8 x 4 to 8 x 8 on all five shipped views
measured, docs/methods.md, "hbao_plus".) Each sample is snapped to the centre of the texel it falls in, so
its position is a real G-buffer surface point.

Deinterleaving. HBAO+ renders 16 quarter-resolution layers (Bavoil, "Deinterleaved texturing for
cache-efficient interleaved sampling", NVIDIA white paper 2014), one per position in a 4 x 4 tile,
each with one rotation and step jitter for all its pixels, then interleaves them.
``deinterleave: on`` emulates that in one full-resolution pass: each pixel takes the rotation and
jitter of its position in the 4 x 4 tile (pcg3d of (x mod 4, y mod 4, seed)), as the layer it would
belong to; its samples still read the full-resolution depth from 1 px out (the SDK's layers start 4
full-resolution pixels out on a 4-pixel grid; their cache benefit is not emulated). Off: a
per-pixel hash (pcg3d of (x, y, seed)).

Samples off the screen, on background or with non-finite depth count as open (a = 0) and still
count in the mean. ``oracle.py`` is the same arithmetic in NumPy float32. The output is an
obscurance (no AO definition): the benchmark also scores it after a fitted power remap.
"""

from __future__ import annotations

from typing import ClassVar

from aobench.methods import Estimate, GLScreenMethod, Param, register_method
from aobench.methods.params import max_radius_px_param, radius_param


class HBAOPlusMethod(GLScreenMethod):
    name = "hbao_plus"
    description = (
        "HBAO+ obscurance (NVIDIA's SDK): clamp(N.V - bias) * (1 - d^2/R^2) per sample, small- and"
        " large-scale weights, a power exponent, 4x4 deinterleaved jitter"
    )
    estimates = Estimate(obscurance=True)
    paper = "NVIDIA, HBAO+ SDK (GameWorks, GFSDK_SSAO, 2014-2017); after Bavoil, Sainz and Dimitrov 2008"
    channels = ("view_depth", "view_normal")
    shader = "hbao_plus.frag.glsl"
    # how it samples, not what it estimates (docs/plugins.md, "Sample parameters"): directions and steps per pixel,
    # and the rotations' and jitters' pattern (deinterleaved or per pixel) and seed
    sample_params = ("directions", "steps", "deinterleave", "seed")
    # defaults and ranges: GFSDK_SSAO_Parameters (GFSDK_SSAO.h) and the SDK's 8 directions x 4 steps
    params = (
        Param("directions", int, 8, "image-space directions per pixel", range=(1, 64)),
        Param("steps", int, 4, "samples along each direction (over the nearest 4/5 of R)", range=(1, 64)),
        radius_param(),
        Param("bias", float, 0.1, "the SDK's Bias: NdotV a sample must exceed to occlude", range=(0.0, 0.5)),
        Param(
            "small_scale_ao",
            float,
            1.0,
            "the SDK's SmallScaleAO: weight of the samples in the nearest fifth of R",
            range=(0.0, 2.0),
        ),
        Param(
            "large_scale_ao",
            float,
            1.0,
            "the SDK's LargeScaleAO: weight of the other samples",
            range=(0.0, 2.0),
        ),
        Param(
            "power_exponent",
            float,
            2.0,
            "the SDK's PowerExponent: the output is pow(AO, power_exponent)",
            range=(1.0, 4.0),
        ),
        max_radius_px_param(),
        Param("deinterleave", bool, True, "rotation and jitter from the pixel's place in a 4x4 tile (HBAO+'s layers)"),
        Param("seed", int, 0, "seed of the rotations and step jitters", range=(0, 2**31 - 1)),
    )
    # `medium` is the SDK's defaults. `low` and `high` keep the sample counts that `aobench tune` chose on
    # experiments/tune_hbao_plus.yaml for the 5 ms and 10..20 ms budgets before the SDK's weights and power
    # exponent were added, with the SDK's defaults for the rest: not yet re-tuned (docs/tuning.md).
    presets: ClassVar[dict] = {
        "low": {"directions": 11, "steps": 1},
        "medium": {"directions": 8, "steps": 4},
        "high": {"directions": 9, "steps": 10},
    }


register_method(HBAOPlusMethod)
