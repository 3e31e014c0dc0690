"""Hemisphere directions for the AO estimator: a randomised low-discrepancy sequence.

Sample k of a pixel is point k of Roberts' R2 sequence ("The unreasonable effectiveness of
quasirandom sequences", 2018: x_k = frac(k * (1/g, 1/g^2)), g the plastic number), computed
exactly in 32-bit fixed point, plus a Cranley-Patterson rotation drawn per pixel and per
pass from a TEA hash. The rotation makes every point uniform on the square, so each pass is
an unbiased randomised-QMC estimate, the passes of a pixel are independent, and the spread
of the pass means gives an honest standard error. Different pixels get unrelated rotations,
so their errors are decorrelated (no structured noise).

The square is then warped to the hemisphere: uniformly in solid angle for the ``uniform``
weighting (pdf 1/(2 pi)), cosine-distributed for ``cosine`` (pdf cos(theta)/pi). With either,
the estimator of A is the mean of 1 - V(w) W(d(w)) over the samples (docs/definition.md, "The AO definition and the ground truth": the
pdf cancels the weighting k and the normalisation Z).
"""

from __future__ import annotations

# 2^32 / g and 2^32 / g^2 for the plastic number g = 1.32471795724474602596 (R2's constants)
R2_A1 = 3242174889
R2_A2 = 2447445414
_TO_UNIT = 1.0 / (1 << 24)


def unit_square(sample_index, pixel_id, pass_seed):
    """Point ``sample_index`` of R2, rotated by a hash of (pixel_id, pass_seed): an mi.Point2f in [0, 1)^2."""
    import mitsuba as mi

    shift0, shift1 = mi.sample_tea_32(
        pixel_id, pass_seed, 12
    )  # 12 rounds: no visible correlation between neighbouring pixels
    u = sample_index * R2_A1 + shift0  # uint32 arithmetic wraps: exactly frac() in fixed point
    v = sample_index * R2_A2 + shift1
    return mi.Point2f(mi.Float(u >> 8) * _TO_UNIT, mi.Float(v >> 8) * _TO_UNIT)


def pass_unit_square(pixel_id, sample_in_pass, spp: int, pass_index: int, seed: int):
    """unit_square for sample ``sample_in_pass`` (0 .. spp - 1) of pass ``pass_index`` of each pixel:
    the point index continues across passes and the rotation is drawn per pass from ``seed``.
    The scalars are opaque so every batch and pass reuses one compiled kernel."""
    import drjit as dr
    import mitsuba as mi

    pass_seed = dr.opaque(mi.UInt32, (seed * 0x9E3779B1 + pass_index) & 0xFFFFFFFF)
    first_sample = dr.opaque(mi.UInt32, (pass_index * spp) & 0xFFFFFFFF)
    return unit_square(first_sample + sample_in_pass, pixel_id, pass_seed)


def hemisphere(u, weighting: str):
    """Local direction (z up) from a point of the unit square, for ``weighting`` uniform or cosine."""
    import mitsuba as mi

    if weighting == "uniform":
        return mi.warp.square_to_uniform_hemisphere(u)
    if weighting == "cosine":
        return mi.warp.square_to_cosine_hemisphere(u)
    raise ValueError(f"unknown weighting {weighting!r}")
