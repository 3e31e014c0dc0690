"""sao: scalable ambient obscurance (McGuire, Mara and Luebke, HPG 2012): a depth MIP chain, then
one full-screen pass of spiral samples with the Alchemy-style estimator and SAO's falloff.

Estimator (the paper's, lengths in units of R as in methods/alchemy: v = (Q - C) / R, epsilon in
R^2, beta in R; at R = 1 the printed formula):

    A = max(0, 1 - (5 sigma / s) * sum max(0, 1 - v . v)^3 * max(0, (v . n - beta) / (v . v + epsilon))) ^ k

The falloff (R^2 - v . v)^3 / R^6 is SAO's: smooth, zero at R. beta is the bias distance
subtracted from v . n, epsilon keeps the division finite, sigma is the intensity and k the contrast.

Samples on the paper's spiral: for i < s, alpha_i = (i + 0.5) / s, the sample lies h_i = alpha_i
R_px pixels away (R_px = R * focal_px / z clamped to ``max_radius_px``) at the angle
2 pi alpha_i ``turns`` + phi, phi a per-pixel rotation (pcg3d of (x, y, seed), where the paper
uses a small integer hash); the paper picks turns co-prime to s (7 for 11 samples, the defaults).

The depth MIP chain: level 0 is the G-buffer's view depth, level m + 1 takes from level m the
texel (2x + (y & 1 ^ 1), 2y + (x & 1 ^ 1)), the paper's rotated-grid subsample (no averaging, so
every texel of every level is a real surface depth). A sample h_i pixels out reads level
clamp(floor(log2 h_i) - LOG_Q, 0, MAX_MIP_LEVEL) (the paper's q' = 8 texels per level). Where the
paper reconstructs Q at the sample's own pixel with that level's depth, here Q is reconstructed at
the full-resolution pixel that texel was taken from (followed back down the rotated grid), so Q is
a surface point and an open plane reads exactly 1 at any level; the MIP fetch keeps the paper's
cache behaviour. The paper reconstructs normals from depth derivatives; the G-buffer's normal is
used here.

**The chain is timed**: it is built in ``Pass.execute`` (one compute dispatch per level, from the
view depth each frame), as an engine pays for it every frame; ``prepare`` only allocates it.

Samples off the screen or on background read open and still count in s. ``oracle.py`` is the
same arithmetic (chain included) in NumPy float32.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import Any, ClassVar

from aobench.methods import Estimate, GLScreenMethod, Param, register_method
from aobench.methods.api import Frame, Pass
from aobench.methods.screen_pass import ScreenPass
from aobench.runtime.gl import release_gl

MAX_MIP_LEVEL = 5
"""Finest to coarsest level read (the paper's chain is as deep; beyond, samples are far apart anyway)."""

LOG_Q = 3
"""log2 of the paper's q': a sample h pixels out reads level floor(log2 h) - LOG_Q."""

_GROUP = 8  # compute work-group side

_LEVEL0 = f"""#version 430
// Level 0 of SAO's depth MIP chain: the G-buffer's view depth (an engine converts its hardware
// depth here; ours is linear already).
layout(local_size_x = {_GROUP}, local_size_y = {_GROUP}) in;
uniform sampler2D u_view_depth;
layout(r32f, binding = 0) writeonly uniform image2D u_dst;
void main() {{
    ivec2 t = ivec2(gl_GlobalInvocationID.xy);
    if (any(greaterThanEqual(t, imageSize(u_dst)))) return;
    imageStore(u_dst, t, vec4(texelFetch(u_view_depth, t, 0).r));
}}
"""

_DOWNSAMPLE = f"""#version 430
// Level m + 1 of SAO's chain from level m: the rotated-grid subsample of the paper (methods/sao).
layout(local_size_x = {_GROUP}, local_size_y = {_GROUP}) in;
layout(r32f, binding = 0) readonly uniform image2D u_src;
layout(r32f, binding = 1) writeonly uniform image2D u_dst;
void main() {{
    ivec2 t = ivec2(gl_GlobalInvocationID.xy);
    if (any(greaterThanEqual(t, imageSize(u_dst)))) return;
    ivec2 s = min(2 * t + ivec2((t.y & 1) ^ 1, (t.x & 1) ^ 1), imageSize(u_src) - 1);
    imageStore(u_dst, t, imageLoad(u_src, s));
}}
"""


class SAOMethod(GLScreenMethod):
    name = "sao"
    description = "scalable ambient obscurance: spiral samples on a rotated-grid depth MIP chain (HPG 2012)"
    estimates = Estimate(obscurance=True)
    paper = "McGuire, Mara and Luebke, Scalable ambient obscurance, HPG 2012"
    channels = ("view_depth", "view_normal")
    shader = "sao.frag.glsl"
    # how it samples, not what it estimates (docs/plugins.md, "Sample parameters"): spiral samples and turns (turns
    # follow samples, co-prime to them), and the seed of the rotation
    sample_params = ("samples", "turns", "seed")
    params = (
        Param("samples", int, 11, "spiral samples per pixel (s)", range=(1, 256)),
        Param("turns", int, 7, "turns of the spiral (tau; co-prime to samples)", range=(1, 256)),
        Param(
            "radius",
            float,
            None,
            "world-space radius R (scene units)",
            range=(0.0, 1e9),
            exclusive_min=True,
            from_definition="radius",
        ),
        Param("beta", float, 0.01, "bias distance (in units of R) subtracted from v.n", range=(0.0, 1.0)),
        Param("epsilon", float, 0.01, "added to v.v (in units of R^2) against division by zero", range=(1e-9, 1.0)),
        Param("sigma", float, 1.0, "intensity", range=(0.0, 16.0)),
        Param("k", float, 1.0, "contrast: the power of the result", range=(0.0, 16.0), exclusive_min=True),
        Param("max_radius_px", float, 256.0, "clamp of the radius projected to pixels", range=(1.0, 16384.0)),
        Param("seed", int, 0, "seed of the per-pixel rotation", range=(0, 2**31 - 1)),
    )
    # chosen by `aobench tune` on the training views of experiments/tune_sao.yaml (128 x 96, rmse): the
    # setting of least training error among the trials timed within 5 ms (the defaults, the only one), 5..10 ms
    # and 10..20 ms (docs/measurements.md, "The presets' errors and times", where their held-out errors are)
    presets: ClassVar[dict] = {
        "low": {"beta": 0.01, "k": 1.0, "max_radius_px": 256.0, "samples": 11, "sigma": 1.0, "turns": 7},
        "medium": {"beta": 0.148, "k": 2.0, "max_radius_px": 3230.0, "samples": 17, "sigma": 0.577, "turns": 13},
        "high": {"beta": 0.131, "k": 2.0, "max_radius_px": 3230.0, "samples": 37, "sigma": 0.577, "turns": 5},
    }

    @classmethod
    def at_sample_scale(cls, params: Mapping[str, Any], scale: int, seed: int = 0) -> dict[str, Any]:
        """Turns follow samples: with turns fixed, more samples only crowd one spiral curve and never
        cover the disk, so turns keep the defaults' ratio to samples (7 / 11), as the integer nearest
        it that is co-prime to samples, the paper's rule (docs/plugins.md, "Sample parameters")."""
        out = super().at_sample_scale(params, scale, seed)
        samples, target = out["samples"], out["samples"] * 7 / 11
        candidates = [t for t in range(1, 257) if math.gcd(t, samples) == 1]
        out["turns"] = min(candidates, key=lambda t: (abs(t - target), t))
        return out

    def __init__(self) -> None:
        super().__init__()
        self._compute: dict[int, tuple[Any, Any]] = {}

    def defines(self, frame, params):
        return {**super().defines(frame, params), "SAO_MAX_MIP_LEVEL": MAX_MIP_LEVEL, "SAO_LOG_Q": LOG_Q}

    def compute_programs(self, ctx) -> tuple[Any, Any]:
        if id(ctx) not in self._compute:
            self._compute[id(ctx)] = (ctx.compute_shader(_LEVEL0), ctx.compute_shader(_DOWNSAMPLE))
        return self._compute[id(ctx)]

    def prepare(self, frame: Frame, params: Mapping[str, Any]) -> Pass:
        return SAOPass(self, frame, params)


class SAOPass(ScreenPass):
    """The AO pass with the depth MIP chain built before it, inside the timed ``execute``."""

    def __init__(self, method: SAOMethod, frame: Frame, params: Mapping[str, Any]) -> None:
        super().__init__(method, frame, params)
        ctx = frame.ctx
        self.level0, self.downsample = method.compute_programs(ctx)
        # untimed: storage for the chain (glGenerateMipmap allocates the levels; execute overwrites them)
        self.mips = ctx.texture(frame.camera.resolution, 1, dtype="f4")
        self.mips.build_mipmaps(0, MAX_MIP_LEVEL)
        self.mips.filter = (ctx.NEAREST_MIPMAP_NEAREST, ctx.NEAREST)
        self.mips.repeat_x = self.mips.repeat_y = False
        self.mip_unit = len(method.channels)
        self.program["u_sao_depth_mips"].value = self.mip_unit
        w, h = frame.camera.resolution
        self.sizes = [(max(w >> m, 1), max(h >> m, 1)) for m in range(MAX_MIP_LEVEL + 1)]

    def execute(self) -> None:
        ctx = self.frame.ctx
        groups = [((w + _GROUP - 1) // _GROUP, (h + _GROUP - 1) // _GROUP) for w, h in self.sizes]
        self.frame.texture("view_depth").use(location=0)
        self.level0["u_view_depth"].value = 0
        self.mips.bind_to_image(0, read=False, write=True, level=0)
        self.level0.run(*groups[0])
        for m in range(1, MAX_MIP_LEVEL + 1):
            ctx.memory_barrier()
            self.mips.bind_to_image(0, read=True, write=False, level=m - 1)
            self.mips.bind_to_image(1, read=False, write=True, level=m)
            self.downsample.run(*groups[m])
        ctx.memory_barrier()
        self.mips.use(location=self.mip_unit)
        super().execute()

    def extra_reads(self) -> dict[str, int]:
        """The texels the chain's compute passes read per frame (aobench/cost.py counts them with the
        AO pass's fetches): _LEVEL0 and _DOWNSAMPLE have no loop and one read per invocation inside
        the level they write, so level 0 reads the view depth once per texel and level m + 1 reads
        level m once per texel of its own."""
        w, h = self.sizes[0]
        return {
            "depth mip chain: u_view_depth": w * h,
            "depth mip chain: levels": sum(lw * lh for lw, lh in self.sizes[1:]),
        }

    def release(self) -> None:
        release_gl(self.frame.ctx, self.mips)
        super().release()


register_method(SAOMethod)
