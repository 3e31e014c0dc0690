"""alchemy: the Alchemy screen-space ambient obscurance estimator (McGuire, Osman, Bukowski and
Hennessy, HPG 2011), one GLSL full-screen pass.

The paper's estimator, for the pixel's view-space position C with unit normal n and s samples
Q_i (v_i = Q_i - C) on a disk around C:

    A = max(0, 1 - (2 sigma / s) * sum max(0, v_i . n + z_C beta) / (v_i . v_i + epsilon)) ^ k

z_C is C's camera-space z, negative in front of the camera, so z_C beta is a bias that grows with
depth (beta: the paper's bias); epsilon keeps the division finite; sigma (intensity) and k
(contrast) are the paper's two aesthetic parameters. Lengths are measured in units of the radius R
(v / R, z_C / R, epsilon in R^2): at R = 1 that is the paper's formula as printed, and at any
other R the same parameter values give the same image of a scene scaled with R (the printed
estimator is not scale-free: its sum has units of 1 / length). Only samples inside the ball of
radius R count (v . v <= R^2), the domain of the paper's obscurance integral.

Samples. s points on the disk of the radius projected to pixels (R * focal_px / z, clamped to
``max_radius_px``), uniform in area on a Vogel spiral (radius sqrt((i + 0.5) / s), golden-angle
turns), rotated per pixel by pcg3d of (x, y, seed): the paper leaves the pattern to the engine.
Each sample is snapped to the centre of the texel it falls in, so Q_i is a G-buffer surface point;
samples off the screen or on background read open and still count in s.

An open plane reads exactly 1: every v_i . n is 0 up to rounding and z_C beta is negative.
``oracle.py`` is the same arithmetic in NumPy float32.
"""

from __future__ import annotations

from typing import ClassVar

from aobench.methods import Estimate, GLScreenMethod, Param, register_method


class AlchemyMethod(GLScreenMethod):
    name = "alchemy"
    description = "Alchemy AO: sum of max(0, v.n + z beta) / (v.v + epsilon) over disk samples (HPG 2011)"
    estimates = Estimate(obscurance=True)
    paper = "McGuire, Osman, Bukowski and Hennessy, The Alchemy screen-space ambient obscurance algorithm, HPG 2011"
    channels = ("view_depth", "view_normal")
    shader = "alchemy.frag.glsl"
    # how it samples, not what it estimates (docs/plugins.md, "Sample parameters"): disk samples per pixel, and the
    # seed of the rotation
    sample_params = ("samples", "seed")
    params = (
        Param("samples", int, 12, "disk samples per pixel (s)", range=(1, 256)),
        Param(
            "radius",
            float,
            None,
            "world-space radius R of the disk and the ball (scene units)",
            range=(0.0, 1e9),
            exclusive_min=True,
            from_definition="radius",
        ),
        Param("beta", float, 1e-4, "bias, times the depth z_C (in units of R) subtracted from v.n", range=(0.0, 1.0)),
        Param("epsilon", float, 1e-4, "added to v.v (in units of R^2) against division by zero", range=(1e-9, 1.0)),
        Param("sigma", float, 1.0, "intensity", range=(0.0, 16.0)),
        Param("k", float, 1.0, "contrast: the power of the result", range=(0.0, 16.0), exclusive_min=True),
        Param("max_radius_px", float, 128.0, "clamp of the radius projected to pixels", range=(1.0, 16384.0)),
        Param("seed", int, 0, "seed of the per-pixel rotation", range=(0, 2**31 - 1)),
    )
    # chosen by `aobench tune` on the training views of experiments/tune_alchemy.yaml (128 x 96, rmse): the
    # setting of least training error among the trials timed within 5 ms, 5..10 ms and 10..20 ms (docs/measurements.md,
    # "The presets' errors and times", where their held-out errors are)
    presets: ClassVar[dict] = {
        "low": {"beta": 0.021, "k": 0.768, "max_radius_px": 34.1, "samples": 6, "sigma": 0.733},
        "medium": {"beta": 0.00202, "k": 0.476, "max_radius_px": 4640.0, "samples": 24, "sigma": 1.2},
        "high": {"beta": 0.021, "k": 1.43, "max_radius_px": 34.1, "samples": 43, "sigma": 0.733},
    }


register_method(AlchemyMethod)
