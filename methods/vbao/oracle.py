"""NumPy oracle of vbao.frag.glsl: the same arithmetic in float32, vectorised over pixels.

The slice set-up and the march are GTAO's oracle's (methods/gtao/oracle.py), as the shader shares
aobench/glsl/horizon_slice.glsl. Bottom-first pixel coordinates as gl_FragCoord; the result is rows
top-first with NaN on background, as the method returns it.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import numpy as np

from aobench.gbuffer import GBuffer
from aobench.scene import Camera

from ..gtao.oracle import HALF_PI, PI, f32, side_samples, slice_geometry, slice_setup

SECTORS = 32
SECTOR_ANGLE = PI / f32(SECTORS)


def _angle(d, v, ortho, side):
    dot_o = d[0] * ortho[0] + d[1] * ortho[1] + d[2] * ortho[2]
    dot_v = d[0] * v[0] + d[1] * v[1] + d[2] * v[2]
    return side * np.arctan2(np.maximum(side * dot_o, f32(0.0)), dot_v)


def _sectors(lo, hi):
    """vbao_sectors: the bits of the sectors whose centres lie in [lo, hi]."""
    first = np.ceil(lo * f32(SECTORS) - f32(0.5)).astype(np.int64)
    last = np.minimum(np.floor(hi * f32(SECTORS) - f32(0.5)).astype(np.int64), SECTORS - 1)
    count = np.maximum(last - first + 1, 0)
    run = (np.uint64(1) << count.astype(np.uint64)) - np.uint64(1)  # count <= 32 fits in 64 bits
    return np.where(count > 0, (run << np.clip(first, 0, SECTORS).astype(np.uint64)) & np.uint64(0xFFFFFFFF), 0)


def _tie(t):
    """Distance, in sectors, of an interval end to a sector centre: how near a rounding step is to
    moving a sector in or out."""
    x = t * f32(SECTORS) - f32(0.5)
    return np.abs(x - np.round(x))


def _measure(theta, gamma, weighting):
    if weighting == "uniform":
        return np.sign(theta) * (f32(1.0) - np.cos(theta))
    return (
        np.sign(theta)
        * f32(0.25)
        * (-np.cos(f32(2.0) * theta - gamma) + np.cos(gamma) + f32(2.0) * theta * np.sin(gamma))
    )


def vbao_oracle(gbuffer: GBuffer, camera: Camera, params: Mapping[str, Any], trace: dict | None = None) -> np.ndarray:
    """Accessibility as vbao.frag.glsl computes it. ``trace``, when given, receives ``tie``: per pixel
    the smallest distance (in sectors) of an occluded interval's end to a sector centre, where one
    rounding step in either implementation can add or drop a sector (an end clamped to the half
    circle's border is never near one)."""
    s = slice_setup(gbuffer, camera, params)
    radius = f32(params["radius"])
    thickness = f32(params["thickness"]) * radius
    weighting = params["weighting"]
    tie = np.full(s.depth.shape, np.inf, f32)
    visibility = np.zeros(s.depth.shape, f32)
    hemisphere = np.zeros(s.depth.shape, f32)
    for k in range(params["slices"]):
        sl = slice_geometry(s, k, params["slices"])
        start = sl.gamma - HALF_PI
        occluded = np.zeros(s.depth.shape, np.uint64)
        for side in (f32(1), f32(-1)):
            for valid, front, _, zs, pos in side_samples(
                s, side * sl.step_x, side * sl.step_y, params["steps"], radius
            ):
                bx, by, bz = s.view_position(pos[0], pos[1], zs + thickness)
                back = (bx - s.p[0], by - s.p[1], bz - s.p[2])
                with np.errstate(invalid="ignore"):
                    t_front = np.clip((_angle(front, s.v, sl.ortho, side) - start) / PI, f32(0), f32(1))
                    t_back = np.clip((_angle(back, s.v, sl.ortho, side) - start) / PI, f32(0), f32(1))
                lo, hi = np.minimum(t_front, t_back), np.maximum(t_front, t_back)
                bits = _sectors(np.nan_to_num(lo), np.nan_to_num(hi))
                occluded = np.where(valid, occluded | bits.astype(np.uint64), occluded)
                tie = np.where(valid, np.minimum(tie, np.minimum(_tie(lo), _tie(hi))), tie)
        below = bottom = _measure(start, sl.gamma, weighting)
        visible = np.zeros(s.depth.shape, f32)
        for b in range(SECTORS):
            above = _measure(start + f32(b + 1) * SECTOR_ANGLE, sl.gamma, weighting)
            clear = (occluded >> np.uint64(b)) & np.uint64(1) == 0
            visible = np.where(clear, visible + (above - below), visible)
            below = above
        if weighting == "uniform":
            visibility, hemisphere = visibility + visible, hemisphere + f32(2.0)
        else:
            visibility = visibility + sl.normal_length * visible
            hemisphere = hemisphere + sl.normal_length * (below - bottom)
    with np.errstate(divide="ignore", invalid="ignore"):
        a = np.where(hemisphere > 0, np.clip(visibility / hemisphere, f32(0.0), f32(1.0)), f32(1.0))
    if trace is not None:
        trace["tie"] = tie[::-1].copy()
    return np.where(s.hit, a, np.nan).astype(f32)[::-1].copy()
