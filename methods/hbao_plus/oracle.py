"""NumPy oracle of hbao_plus.frag.glsl: the same arithmetic in float32, vectorised over pixels.

It starts from the texture data the shader sees (bottom-first, non-finite texels 0), works in GL's
pixel coordinates (as gl_FragCoord) and returns rows top-first with NaN on background, as the
method does. Each line mirrors a line of the shader.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import numpy as np

from aobench.gbuffer import GBuffer
from aobench.scene import Camera

from ..hbao.oracle import TWO_PI, pcg3d_unit
from ..screen_oracle import finish, screen_inputs, texel_margin

f32 = np.float32


def hbao_plus_oracle(
    gbuffer: GBuffer, camera: Camera, params: Mapping[str, Any], trace: dict | None = None
) -> np.ndarray:
    """Accessibility as the shader computes it. ``trace``, when given, receives ``margin``: per pixel
    the smallest distance (pixels) of a sample position to a texel boundary (rows top-first)."""
    with np.errstate(all="ignore"):
        return _run(gbuffer, camera, params, {} if trace is None else trace)


def _run(gbuffer: GBuffer, camera: Camera, params: Mapping[str, Any], trace: dict) -> np.ndarray:
    depth, xs, ys, hit, p, n, view_position = screen_inputs(gbuffer, camera)
    h, w = depth.shape
    radius, bias = f32(params["radius"]), f32(params["bias"])
    directions, steps = params["directions"], params["steps"]
    inv_r2 = f32(1.0) / (radius * radius)
    span = f32(0.8) / f32(steps)
    near_steps = f32(0.25) * f32(steps)
    norm = f32(1.0) / (f32(directions * steps) * (f32(1.0) - bias))
    near_weight = f32(params["small_scale_ao"]) * norm
    far_weight = f32(params["large_scale_ao"]) * norm
    z = depth
    frag_x, frag_y = xs.astype(f32) + f32(0.5), ys.astype(f32) + f32(0.5)

    radius_px = np.minimum(radius * f32(camera.focal_px) / z, f32(params["max_radius_px"]))
    step_px = radius_px * span
    if params["deinterleave"]:
        hx, hy, _ = pcg3d_unit(xs & 3, ys & 3, np.full(xs.shape, params["seed"]))
    else:
        hx, hy, _ = pcg3d_unit(xs, ys, np.full(xs.shape, params["seed"]))
    occlusion = np.zeros((h, w), f32)
    margin = np.full((h, w), np.inf, f32)
    for k in range(directions):
        theta = TWO_PI * (f32(k) + hx) / f32(directions)
        dx, dy = np.cos(theta), np.sin(theta)
        ray_px = f32(1.0) + hy * step_px
        for j in range(steps):
            tx, ty = np.floor(frag_x + dx * ray_px), np.floor(frag_y + dy * ray_px)
            margin = np.minimum(margin, texel_margin(frag_x + dx * ray_px, frag_y + dy * ray_px))
            ray_px = ray_px + step_px
            inside = (tx >= 0) & (ty >= 0) & (tx < w) & (ty < h)
            ix = np.clip(np.nan_to_num(tx), 0, w - 1).astype(np.int64)
            iy = np.clip(np.nan_to_num(ty), 0, h - 1).astype(np.int64)
            zs = depth[iy, ix]
            sx, sy, sz = view_position(tx + f32(0.5), ty + f32(0.5), zs)
            vx, vy, vz = sx - p[0], sy - p[1], sz - p[2]
            vv = vx * vx + vy * vy + vz * vz
            ndotv = (n[0] * vx + n[1] * vy + n[2] * vz) * (f32(1.0) / np.sqrt(np.maximum(vv, f32(1e-30))))
            a = np.clip(ndotv - bias, f32(0), f32(1)) * np.clip(f32(1.0) - vv * inv_r2, f32(0), f32(1))
            weight = np.where(f32(j) + hy < near_steps, near_weight, far_weight).astype(f32)
            valid = inside & (zs > 0) & ~np.isinf(zs)
            occlusion = np.where(valid, occlusion + weight * a, occlusion).astype(f32)
    trace["margin"] = margin[::-1].copy()
    accessibility = np.clip(f32(1.0) - f32(2.0) * occlusion, f32(0), f32(1))
    return finish(np.power(accessibility, f32(params["power_exponent"])).astype(f32), hit)
