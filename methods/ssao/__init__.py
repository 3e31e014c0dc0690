"""ssao: the naive screen-space AO baseline (docs/methods.md, "Built-in methods"), one GLSL full-screen pass.

For each pixel, SAMPLES kernel points around its view-space position P are each projected
to the screen and tested against the depth buffer there (Mittring, "Finding Next Gen:
CryEngine 2", SIGGRAPH 2007 course; the hemisphere form as in de Vries, LearnOpenGL,
"SSAO"). With the per-pixel frame TBN (from the normal and a noise vector, Gram-Schmidt):

    s_i = P + TBN k_i R
    occluded_i = z_surface(s_i) < view depth of s_i - bias
    z_surface(s_i) = max(z_texel, the depth where s_i's view ray meets the plane through the
                     texel's point with P's normal; s_i's own depth where it meets it nowhere in
                     front of the camera), or z_texel with ``texel_plane`` off
    w_i = smoothstep(0, 1, R / |z_P - z_stored|) with the range check, else 1
    A = 1 - sum(occluded_i w_i) / SAMPLES

Samples off-screen, behind the camera or on background texels count as open (w = 0) and
still count in SAMPLES. SSAO estimates no integral of the AO definition exactly (it uses
only the definition's radius); that is why it is the baseline.

Kernels. ``hemisphere``: k_i in the unit hemisphere around the normal (z >= 0 in the TBN
frame), so an open plane reads 1. ``sphere``: the original Crytek full sphere, oriented by
the same TBN frame (a rotation, so it is the same set of offsets up to the per-pixel
rotation); about half of it lies below the surface, so an open plane reads about 0.5 and
every value is darker than the hemisphere kernel's. Both kernels are the same random
points (the hemisphere folds the sphere's z to |z|), scaled by lerp(0.1, 1, (i/N)^2) so more
lie near P.

Constants. The kernel and the 4x4 noise tile are made here, in Python, from
``numpy.random.default_rng(seed)`` (:func:`ssao_constants`) and uploaded as uniform arrays, as
are the radius and the bias; the tile size and the Gram-Schmidt threshold are #defines from this
module. The shader repeats no value. ``oracle.py`` is the same arithmetic in NumPy float32.

Robustness. A depth texel that is not in (0, far] is treated as background: the background's
0, NaN and infinite texels (which the upload, aobench.methods.api.gl_texture_data, turns into
0), negative depths, and depths beyond the far plane, which the rasterizer cannot have drawn.
A normal of zero, non-finite or overflowing length falls back to the view direction (0, 0, 1).
A hit pixel whose own depth is invalid reads 1 (nothing is known about it).
"""

from __future__ import annotations

import functools
from typing import ClassVar

import numpy as np

from aobench.methods import Estimate, GLScreenMethod, Param, register_method

NOISE_TILE = 4
"""Side of the square tile of noise rotations (the ``4x4`` noise mode)."""

MIN_TANGENT_LENGTH2 = 1e-4
"""Below this squared length the Gram-Schmidt tangent (noise vector minus its normal part) is
too short to normalise well (noise vector within 0.6 degrees of the normal); the shader then
uses the noise vector turned by 90 degrees in the xy plane, whose tangent part is then longer
than 1 - 1e-4."""


@functools.lru_cache(maxsize=64)
def _constants(samples: int, kernel: str, noise: str, seed: int) -> tuple[np.ndarray, np.ndarray]:
    rng = np.random.default_rng(seed)
    # The noise tile is drawn first, so it does not depend on the kernel, and the kernel does
    # not depend on the noise mode (the draws are made for "none" too).
    angles = rng.random(NOISE_TILE * NOISE_TILE) * (2.0 * np.pi)
    if noise == "4x4":
        rotations = np.stack([np.cos(angles), np.sin(angles), np.zeros_like(angles)], axis=1)
    else:  # "none": the same reference vector everywhere, so the frame depends on the normal only
        rotations = np.tile([1.0, 0.0, 0.0], (NOISE_TILE * NOISE_TILE, 1))
    directions = rng.standard_normal((samples, 3))
    directions /= np.linalg.norm(directions, axis=1, keepdims=True)
    if kernel == "hemisphere":
        directions[:, 2] = np.abs(directions[:, 2])
    lengths = rng.random(samples)
    # LearnOpenGL's accelerating scale: more points near P, where occluders matter most.
    scale = 0.1 + 0.9 * (np.arange(samples) / samples) ** 2
    points = directions * (lengths * scale)[:, None]
    points, rotations = points.astype(np.float32), rotations.astype(np.float32)
    points.flags.writeable = rotations.flags.writeable = False
    return points, rotations


def ssao_constants(params) -> tuple[np.ndarray, np.ndarray]:
    """The kernel points (SAMPLES x 3) and the noise rotations (16 x 3, row-major 4x4 tile), float32.

    Deterministic in (samples, kernel, noise, seed); read-only arrays.
    """
    return _constants(params["samples"], params["kernel"], params["noise"], params["seed"])


class SSAOMethod(GLScreenMethod):
    name = "ssao"
    description = "naive screen-space AO: kernel points around P tested against the depth buffer (Crytek 2007)"
    # the fraction of kernel points in front of the depth buffer: a volumetric obscurance, no AO definition
    estimates = Estimate(obscurance=True)
    paper = "Mittring, Finding next gen: CryEngine 2, SIGGRAPH 2007 course notes"
    channels = ("view_depth", "view_normal")
    shader = "ssao.frag.glsl"
    # how it samples, not what it estimates (docs/plugins.md, "Sample parameters"): kernel points per pixel, and the
    # rotation noise and the seed of the kernel and the noise tile
    sample_params = ("samples", "noise", "seed")
    params = (
        Param("samples", int, 16, "kernel points per pixel", range=(1, 256)),
        Param(
            "radius",
            float,
            None,
            "kernel radius R (scene units)",
            range=(0.0, float("inf")),
            exclusive_min=True,
            from_definition="radius",
            allow_inf=True,  # a kernel at infinity lands off-screen and reads open (test_ssao.py)
        ),
        # No upper bound: the bias is a length, so a scene modelled 1000 times larger needs a bias 1000
        # times larger (the stress suite's scale invariance found the former cap of 10 refusing 25).
        # inf is its limit: every hit pixel reads 1 (tests/test_stress.py). The default is a fraction of
        # the definition's radius, not a fixed length: a fixed 0.025 exceeded R = 0.02 (every sample
        # open) and was too small beside large radii; 0.1 R, where the calibrated error on
        # sphere_on_plane falls with samples and 0.025 R's does not (test_ssao.py).
        Param(
            "bias",
            float,
            None,
            "depth bias (scene units) an occluder must exceed",
            range=(0.0, float("inf")),
            allow_inf=True,
            from_definition="radius",
            definition_factor=0.1,
            scales_with_scene=True,
        ),
        Param(
            "kernel",
            str,
            "hemisphere",
            "hemisphere around the normal, or Crytek's full sphere (an open plane reads about 0.5)",
            choices=("hemisphere", "sphere"),
        ),
        Param(
            "noise",
            str,
            "4x4",
            "per-pixel kernel rotation from a 4x4 tile of random rotations",
            choices=("none", "4x4"),
        ),
        Param("range_check", bool, True, "fade occluders by smoothstep(0, 1, R / |z_P - z_occluder|)"),
        Param(
            "texel_plane",
            bool,
            True,
            "extend a sample's texel along P's plane to the sample's own ray, which only clears occlusion "
            "(off: the texel's depth alone, Mittring's test, which darkens planes at grazing angles and at R of a pixel)",
        ),
        Param("seed", int, 0, "seed of the kernel points and the noise tile", range=(0, 2**31 - 1)),
    )
    # chosen by `aobench tune` on the training views of experiments/tune_ssao.yaml (128 x 96, rmse): the
    # setting of least training error among the trials timed within 5 ms, 5..10 ms and 10..20 ms (docs/measurements.md,
    # "The presets' errors and times", where their held-out errors are)
    presets: ClassVar[dict] = {
        "low": {
            "bias": 0.00235,
            "kernel": "hemisphere",
            "noise": "none",
            "range_check": True,
            "samples": 17,
            "texel_plane": False,
        },
        "medium": {
            "bias": 0.207,
            "kernel": "hemisphere",
            "noise": "none",
            "range_check": True,
            "samples": 21,
            "texel_plane": True,
        },
        "high": {
            "bias": 0.207,
            "kernel": "hemisphere",
            "noise": "none",
            "range_check": True,
            "samples": 63,
            "texel_plane": True,
        },
    }

    def defines(self, frame, params):
        d = super().defines(frame, params)
        # The radius and the bias are uniforms: a sweep of either reuses one program, and any value
        # the declaration allows (up to inf) is valid there, where a #define would need a GLSL literal.
        del d["RADIUS"], d["BIAS"]
        d["SSAO_NOISE_TILE"] = NOISE_TILE
        d["SSAO_MIN_TANGENT_LENGTH2"] = MIN_TANGENT_LENGTH2
        return d

    def uniforms(self, frame, params):
        points, rotations = ssao_constants(params)
        # Python floats of float32 values: moderngl stores them back as the same float32.
        return {
            "u_ssao_radius": params["radius"],
            "u_ssao_bias": params["bias"],
            "u_ssao_kernel": [tuple(p) for p in points.tolist()],
            "u_ssao_noise": [tuple(r) for r in rotations.tolist()],
        }


register_method(SSAOMethod)
