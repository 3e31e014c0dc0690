"""NumPy oracle of alchemy.frag.glsl: the same arithmetic in float32, vectorised over pixels
(texture data as the shader sees it, GL pixel coordinates; rows top-first, NaN on background)."""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import numpy as np

from aobench.gbuffer import GBuffer
from aobench.scene import Camera

from ..hbao.oracle import TWO_PI, pcg3d_unit
from ..screen_oracle import finish, screen_inputs, texel_margin

f32 = np.float32
GOLDEN_ANGLE = f32(2.39996322972865332223)


def alchemy_oracle(
    gbuffer: GBuffer, camera: Camera, params: Mapping[str, Any], trace: dict | None = None
) -> np.ndarray:
    """Accessibility as the shader computes it. ``trace``, when given, receives ``margin``: per pixel
    the smallest distance (pixels) of a sample position to a texel boundary (rows top-first)."""
    with np.errstate(all="ignore"):
        return _run(gbuffer, camera, params, {} if trace is None else trace)


def _run(gbuffer: GBuffer, camera: Camera, params: Mapping[str, Any], trace: dict) -> np.ndarray:
    depth, xs, ys, hit, c, n, view_position = screen_inputs(gbuffer, camera)
    h, w = depth.shape
    z = depth
    inv_r = f32(1.0) / f32(params["radius"])
    samples = params["samples"]
    frag_x, frag_y = xs.astype(f32) + f32(0.5), ys.astype(f32) + f32(0.5)
    radius_px = np.minimum(f32(params["radius"]) * f32(camera.focal_px) / z, f32(params["max_radius_px"]))
    rotation = TWO_PI * pcg3d_unit(xs, ys, np.full(xs.shape, params["seed"]))[0]
    bias = -z * inv_r * f32(params["beta"])
    total = np.zeros((h, w), f32)
    margin = np.full((h, w), np.inf, f32)
    for i in range(samples):
        rho = radius_px * np.sqrt((f32(i) + f32(0.5)) / f32(samples))
        theta = f32(i) * GOLDEN_ANGLE + rotation
        tx, ty = np.floor(frag_x + rho * np.cos(theta)), np.floor(frag_y + rho * np.sin(theta))
        margin = np.minimum(margin, texel_margin(frag_x + rho * np.cos(theta), frag_y + rho * np.sin(theta)))
        inside = (tx >= 0) & (ty >= 0) & (tx < w) & (ty < h)
        ix = np.clip(np.nan_to_num(tx), 0, w - 1).astype(np.int64)
        iy = np.clip(np.nan_to_num(ty), 0, h - 1).astype(np.int64)
        zq = depth[iy, ix]
        q = view_position(tx + f32(0.5), ty + f32(0.5), zq)
        v = tuple((q[j] - c[j]) * inv_r for j in range(3))
        vv = v[0] * v[0] + v[1] * v[1] + v[2] * v[2]
        term = np.maximum(f32(0), v[0] * n[0] + v[1] * n[1] + v[2] * n[2] + bias) / (vv + f32(params["epsilon"]))
        valid = inside & (zq > 0) & ~np.isinf(zq) & (vv <= 1)
        total = np.where(valid, total + term, total).astype(f32)
    a = np.maximum(f32(0), f32(1) - (f32(2) * f32(params["sigma"]) / f32(samples)) * total)
    trace["margin"] = margin[::-1].copy()
    return finish(np.clip(a ** f32(params["k"]), f32(0), f32(1)), hit)
