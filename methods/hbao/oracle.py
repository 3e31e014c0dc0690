"""NumPy oracle of hbao.frag.glsl: the same arithmetic in float32, vectorised over pixels.

Used by the tests to check the shader pixel by pixel. It works in GL's bottom-first pixel
coordinates (as gl_FragCoord) on the texture data the shader sees, and returns rows top-first
with NaN on background, as the method does. Each line mirrors a line of the shader.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import numpy as np

from aobench.gbuffer import GBuffer
from aobench.methods.api import gl_texture_data
from aobench.scene import Camera

f32 = np.float32
TWO_PI = f32(6.28318530717958647692)
RISE_EPSILON = f32(1e-4)


def pcg3d_unit(x: np.ndarray, y: np.ndarray, z: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """aobench/glsl/pcg3d.glsl in uint32 NumPy (Jarzynski and Olano 2020)."""
    with np.errstate(over="ignore"):
        v = [np.asarray(c, dtype=np.uint32) * np.uint32(1664525) + np.uint32(1013904223) for c in (x, y, z)]
        v[0] = v[0] + v[1] * v[2]
        v[1] = v[1] + v[2] * v[0]
        v[2] = v[2] + v[0] * v[1]
        v = [c ^ (c >> np.uint32(16)) for c in v]
        v[0] = v[0] + v[1] * v[2]
        v[1] = v[1] + v[2] * v[0]
        v[2] = v[2] + v[0] * v[1]
    scale = f32(1.0 / 16777216.0)
    ux, uy, uz = ((c >> np.uint32(8)).astype(f32) * scale for c in v)
    return ux, uy, uz


def _fract(x: np.ndarray) -> np.ndarray:
    return x - np.floor(x)


def jitter(xs: np.ndarray, ys: np.ndarray, mode: str, seed: int, frame: int = 0) -> tuple[np.ndarray, np.ndarray]:
    """aobench/glsl/jitter.glsl's rotation and step jitter; ``frame`` (u_frame) only moves spatiotemporal."""
    if mode == "none":
        return np.zeros(xs.shape, f32), np.full(xs.shape, f32(0.5))
    if mode in ("hash", "spatiotemporal"):
        hx, hy, _ = pcg3d_unit(xs, ys, np.full(xs.shape, seed))
        if mode == "spatiotemporal":  # the hash rotated along Roberts' R2 sequence by frame
            k = f32(frame)
            return _fract(hx + k * f32(0.7548776662466927)), _fract(hy + k * f32(0.5698402909980532))
        return hx, hy
    x, y = xs & 3, ys & 3
    cell = x + 4 * y
    bayer = (((x ^ y) & 1) << 3) | ((y & 1) << 2) | ((((x ^ y) >> 1) & 1) << 1) | ((y >> 1) & 1)
    sx, sy, _ = pcg3d_unit(np.zeros(1), np.zeros(1), np.full(1, seed))
    rot = _fract((cell.astype(f32) + f32(0.5)) / f32(16.0) + sx[0])
    step = _fract((bayer.astype(f32) + f32(0.5)) / f32(16.0) + sy[0])
    return rot.astype(f32), step.astype(f32)


def hbao_oracle(gbuffer: GBuffer, camera: Camera, params: Mapping[str, Any], trace: dict | None = None) -> np.ndarray:
    """Accessibility as the shader computes it. ``trace``, when given, receives ``margin``: per pixel
    the smallest distance (pixels) of an unsnapped sample position to a texel boundary, where one
    rounding step in either implementation can pick a neighbouring texel."""
    depth = gl_texture_data(gbuffer.view_depth)
    normal = gl_texture_data(gbuffer.view_normal)
    h, w = depth.shape
    res = np.array([w, h], f32)
    tan_half = np.array([camera.tan_half_fov_y * camera.aspect, camera.tan_half_fov_y], f32)
    focal = f32(camera.focal_px)
    radius = f32(params["radius"])
    directions, steps = params["directions"], params["steps"]
    falloff = params["falloff"]

    ys, xs = np.mgrid[0:h, 0:w]
    frag_x, frag_y = xs.astype(f32) + f32(0.5), ys.astype(f32) + f32(0.5)

    def view_position(fx, fy, z):
        ndc_x = fx / res[0] * f32(2.0) - f32(1.0)
        ndc_y = fy / res[1] * f32(2.0) - f32(1.0)
        return ndc_x * tan_half[0] * z, ndc_y * tan_half[1] * z, -z

    def is_background(z):
        return ~(z > 0) | np.isinf(z)

    def weight(r):
        if falloff == "none":
            return np.ones_like(r)
        x = r / radius
        return f32(1.0) - x if falloff == "linear" else f32(1.0) - x * x

    z = depth
    hit = ~is_background(z)
    px, py, pz = view_position(frag_x, frag_y, z)
    nx, ny, nz = normal[..., 0], normal[..., 1], normal[..., 2]
    n2 = nx * nx + ny * ny + nz * nz
    ok = (n2 > f32(1e-12)) & ~np.isinf(n2)
    with np.errstate(divide="ignore", invalid="ignore"):
        inv = np.where(ok, f32(1.0) / np.sqrt(n2), f32(0.0))
    nx, ny, nz = np.where(ok, nx * inv, f32(0)), np.where(ok, ny * inv, f32(0)), np.where(ok, nz * inv, f32(1))

    with np.errstate(divide="ignore", invalid="ignore"):
        radius_px = np.minimum(radius * focal / z, f32(params["max_radius_px"]))
    step_px = radius_px / f32(steps)
    rot, step_jitter = jitter(xs, ys, params["jitter"], params["seed"], params.get("frame", 0))
    margin = np.full((h, w), np.inf, f32)
    cos_bias, sin_bias = np.cos(f32(params["tangent_bias"])), np.sin(f32(params["tangent_bias"]))

    occlusion = np.zeros((h, w), f32)
    for k in range(directions):
        theta = TWO_PI * (f32(k) + rot) / f32(directions)
        dx, dy = np.cos(theta), np.sin(theta)
        snap = params["snap_texels"]
        if snap:
            step_x = np.floor(dx * (step_px * (f32(0.5) + step_jitter)) + f32(0.5))
            step_y = np.floor(dy * (step_px * (f32(0.5) + step_jitter)) + f32(0.5))
            zero = (step_x == 0) & (step_y == 0)
            step_x = np.where(zero, np.floor(dx + f32(0.5)), step_x)
            step_y = np.where(zero, np.floor(dy + f32(0.5)), step_y)
            with np.errstate(divide="ignore", invalid="ignore"):
                inv_len = f32(1.0) / np.sqrt(step_x * step_x + step_y * step_y)
            mx, my = step_x * inv_len, step_y * inv_len
        else:
            mx, my = dx, dy
        # tangent = n x slice normal, the slice normal (sin, -cos, sz) of the march angle
        sx_, sy_ = my, -mx
        with np.errstate(divide="ignore", invalid="ignore"):
            sz_ = (px * my - py * mx) / z if params["tangent"] == "perspective" else np.zeros_like(z)
        tx, ty, tz = ny * sz_ - nz * sy_, nz * sx_ - nx * sz_, nx * sy_ - ny * sx_
        inv_t = f32(1.0) / np.sqrt(np.maximum(tx * tx + ty * ty + tz * tz, f32(1e-30)))
        sin_t, cos_t = tz * inv_t, np.sqrt(tx * tx + ty * ty) * inv_t
        sin_tangent = np.minimum(sin_t * cos_bias + cos_t * sin_bias, f32(1.0))
        sin_horizon = sin_tangent.copy()
        direction_occlusion = np.zeros((h, w), f32)
        horizon_weight = np.zeros((h, w), f32)
        marching = hit.copy()
        for j in range(steps):
            if snap:
                pos_x, pos_y = frag_x + step_x * f32(j + 1), frag_y + step_y * f32(j + 1)
            else:
                offset = step_px * (f32(j) + f32(0.5) + step_jitter)
                pos_x, pos_y = frag_x + dx * offset, frag_y + dy * offset
                frac_x, frac_y = pos_x - np.floor(pos_x), pos_y - np.floor(pos_y)
                edge = np.minimum(np.minimum(frac_x, f32(1) - frac_x), np.minimum(frac_y, f32(1) - frac_y))
                margin = np.where(marching, np.minimum(margin, edge), margin)
            tx_i, ty_i = np.floor(pos_x), np.floor(pos_y)
            inside = (tx_i >= 0) & (ty_i >= 0) & (tx_i < w) & (ty_i < h)
            marching &= inside  # leaving the screen ends the march (the shader's break)
            ti_x = np.clip(np.nan_to_num(tx_i), 0, w - 1).astype(np.int64)
            ti_y = np.clip(np.nan_to_num(ty_i), 0, h - 1).astype(np.int64)
            zs = depth[ti_y, ti_x]
            sx, sy, sz = view_position(pos_x, pos_y, zs)
            ddx, ddy, ddz = sx - px, sy - py, sz - pz
            r = np.sqrt(ddx * ddx + ddy * ddy + ddz * ddz)
            valid = marching & ~is_background(zs) & (r > 0) & (r < radius)
            with np.errstate(divide="ignore", invalid="ignore"):
                s = ddz / r
            rises = valid & (s > sin_horizon + RISE_EPSILON)
            if params["attenuation"] == "per_sample":
                direction_occlusion = np.where(
                    rises, direction_occlusion + weight(r) * (s - sin_horizon), direction_occlusion
                )
            else:
                horizon_weight = np.where(rises, weight(r), horizon_weight)
            sin_horizon = np.where(rises, s, sin_horizon)
        if params["attenuation"] == "horizon":
            direction_occlusion = horizon_weight * (sin_horizon - sin_tangent)
        occlusion = occlusion + direction_occlusion
    a = np.clip(f32(1.0) - occlusion / f32(directions), f32(0.0), f32(1.0))
    a = np.where(hit, a, np.nan).astype(f32)[::-1].copy()
    if trace is not None:
        trace["margin"] = margin[::-1].copy()
    return a
