"""NumPy oracle of methods/sao: the rotated-grid depth MIP chain and sao.frag.glsl in float32,
vectorised over pixels (texture data as the shader sees it; rows top-first, NaN on background)."""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import numpy as np

from aobench.gbuffer import GBuffer
from aobench.scene import Camera

from ..hbao.oracle import TWO_PI, pcg3d_unit
from ..screen_oracle import finish, screen_inputs, texel_margin
from . import LOG_Q, MAX_MIP_LEVEL

f32 = np.float32


def _level_size(w: int, h: int, m: int) -> tuple[int, int]:
    return max(w >> m, 1), max(h >> m, 1)


def _parent(tx, ty, size):
    """The texel of the finer level (of ``size``) a texel was taken from: the rotated grid."""
    return (
        np.minimum(2 * tx + ((ty & 1) ^ 1), size[0] - 1),
        np.minimum(2 * ty + ((tx & 1) ^ 1), size[1] - 1),
    )


def depth_mip_chain(depth: np.ndarray) -> list[np.ndarray]:
    """Levels 0..MAX_MIP_LEVEL of the chain, bottom-first like the texture ([y, x])."""
    h, w = depth.shape
    chain = [depth]
    for m in range(1, MAX_MIP_LEVEL + 1):
        lw, lh = _level_size(w, h, m)
        ty, tx = np.mgrid[0:lh, 0:lw]
        sx, sy = _parent(tx, ty, _level_size(w, h, m - 1))
        chain.append(chain[-1][sy, sx])
    return chain


def sao_oracle(gbuffer: GBuffer, camera: Camera, params: Mapping[str, Any], trace: dict | None = None) -> np.ndarray:
    """Accessibility as the shader computes it. ``trace``, when given, receives ``margin``: per pixel
    the smallest distance (pixels) of a sample position to a texel boundary (rows top-first)."""
    with np.errstate(all="ignore"):
        return _run(gbuffer, camera, params, {} if trace is None else trace)


def _run(gbuffer: GBuffer, camera: Camera, params: Mapping[str, Any], trace: dict) -> np.ndarray:
    depth, xs, ys, hit, c, n, view_position = screen_inputs(gbuffer, camera)
    h, w = depth.shape
    chain = depth_mip_chain(depth)
    z = depth
    inv_r = f32(1.0) / f32(params["radius"])
    samples, turns = params["samples"], params["turns"]
    frag_x, frag_y = xs.astype(f32) + f32(0.5), ys.astype(f32) + f32(0.5)
    radius_px = np.minimum(f32(params["radius"]) * f32(camera.focal_px) / z, f32(params["max_radius_px"]))
    phi = TWO_PI * pcg3d_unit(xs, ys, np.full(xs.shape, params["seed"]))[0]
    total = np.zeros((h, w), f32)
    margin = np.full((h, w), np.inf, f32)
    for i in range(samples):
        alpha = (f32(i) + f32(0.5)) / f32(samples)
        hp = alpha * radius_px
        theta = TWO_PI * alpha * f32(turns) + phi
        qx = np.floor(frag_x + hp * np.cos(theta))
        margin = np.minimum(margin, texel_margin(frag_x + hp * np.cos(theta), frag_y + hp * np.sin(theta)))
        qy = np.floor(frag_y + hp * np.sin(theta))
        inside = (qx >= 0) & (qy >= 0) & (qx < w) & (qy < h)
        qx = np.nan_to_num(qx).astype(np.int64)
        qy = np.nan_to_num(qy).astype(np.int64)
        hint = np.nan_to_num(hp).astype(np.int64)
        msb = np.where(hint > 0, np.floor(np.log2(np.maximum(hint, 1))), -1).astype(np.int64)
        level = np.clip(msb - LOG_Q, 0, MAX_MIP_LEVEL)
        zq = np.zeros((h, w), f32)
        tx, ty = np.zeros_like(qx), np.zeros_like(qy)
        for m in range(MAX_MIP_LEVEL + 1):
            at = level == m
            lw, lh = _level_size(w, h, m)
            mx, my = np.clip(qx >> m, 0, lw - 1), np.clip(qy >> m, 0, lh - 1)
            zq = np.where(at, chain[m][my, mx], zq)
            for k in range(m, 0, -1):  # down the rotated grid to the full-resolution pixel
                mx, my = _parent(mx, my, _level_size(w, h, k - 1))
            tx, ty = np.where(at, mx, tx), np.where(at, my, ty)
        q = view_position(tx.astype(f32) + f32(0.5), ty.astype(f32) + f32(0.5), zq)
        v = tuple((q[j] - c[j]) * inv_r for j in range(3))
        vv = v[0] * v[0] + v[1] * v[1] + v[2] * v[2]
        f = np.maximum(f32(0), f32(1) - vv)
        vn = v[0] * n[0] + v[1] * n[1] + v[2] * n[2]
        term = f * f * f * np.maximum(f32(0), (vn - f32(params["beta"])) / (vv + f32(params["epsilon"])))
        valid = inside & (zq > 0) & ~np.isinf(zq)
        total = np.where(valid, total + term, total).astype(f32)
    a = np.maximum(f32(0), f32(1) - (f32(5) * f32(params["sigma"]) / f32(samples)) * total)
    trace["margin"] = margin[::-1].copy()
    return finish(np.clip(a ** f32(params["k"]), f32(0), f32(1)), hit)
