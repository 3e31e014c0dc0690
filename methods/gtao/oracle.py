"""NumPy oracle of gtao.frag.glsl: the same arithmetic in float32, vectorised over pixels.

Used by the tests to check the shader pixel by pixel. It works in GL's bottom-first pixel
coordinates (as gl_FragCoord) on the texture data the shader sees, and returns rows top-first with
NaN on background, as the method does. :class:`SliceSetup`, :func:`slice_geometry` and
:func:`side_samples` mirror aobench/glsl/horizon_slice.glsl and the march, which the visibility
bitmask's oracle (methods/vbao/oracle.py) shares.
"""

from __future__ import annotations

from collections.abc import Iterator, Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np

from aobench.gbuffer import GBuffer
from aobench.methods.api import gl_texture_data
from aobench.scene import Camera

from ..hbao.oracle import jitter

f32 = np.float32
PI = f32(3.14159265358979323846)
HALF_PI = f32(1.57079632679489661923)


def _norm3(x, y, z):
    return np.sqrt(x * x + y * y + z * z)


def aob_acos(c: np.ndarray) -> np.ndarray:
    """horizon_slice.glsl's acos through the two-argument atan."""
    return np.arctan2(np.sqrt(np.maximum(f32(1.0) - c * c, f32(0.0))), c).astype(f32)


def is_background(z: np.ndarray) -> np.ndarray:
    return ~(z > 0) | np.isinf(z)


@dataclass
class SliceSetup:
    """Per-pixel state of a slice-based horizon method before its slice loop (float32 arrays, bottom-first)."""

    depth: np.ndarray
    frag_x: np.ndarray
    frag_y: np.ndarray
    p: tuple[np.ndarray, np.ndarray, np.ndarray]
    n: tuple[np.ndarray, np.ndarray, np.ndarray]
    v: tuple[np.ndarray, np.ndarray, np.ndarray]
    step_px: np.ndarray
    rotation: np.ndarray
    step_jitter: np.ndarray
    hit: np.ndarray
    res: np.ndarray
    tan_half: np.ndarray

    def view_position(self, fx, fy, z):
        return _view_position(self.res, self.tan_half, fx, fy, z)


def _view_position(res: np.ndarray, tan_half: np.ndarray, fx, fy, z):
    ndc_x = fx / res[0] * f32(2.0) - f32(1.0)
    ndc_y = fy / res[1] * f32(2.0) - f32(1.0)
    return ndc_x * tan_half[0] * z, ndc_y * tan_half[1] * z, -z


def slice_setup(gbuffer: GBuffer, camera: Camera, params: Mapping[str, Any]) -> SliceSetup:
    depth = gl_texture_data(gbuffer.view_depth)
    normal = gl_texture_data(gbuffer.view_normal)
    h, w = depth.shape
    res = np.array([w, h], f32)
    tan_half = np.array([camera.tan_half_fov_y * camera.aspect, camera.tan_half_fov_y], f32)
    ys, xs = np.mgrid[0:h, 0:w]
    frag_x, frag_y = xs.astype(f32) + f32(0.5), ys.astype(f32) + f32(0.5)
    z = depth
    hit = ~is_background(z)
    p = _view_position(res, tan_half, frag_x, frag_y, z)
    nx, ny, nz = normal[..., 0], normal[..., 1], normal[..., 2]
    n2 = nx * nx + ny * ny + nz * nz
    ok = (n2 > f32(1e-12)) & ~np.isinf(n2)
    with np.errstate(divide="ignore", invalid="ignore"):
        inv = np.where(ok, f32(1.0) / np.sqrt(n2), f32(0.0))
        n = (np.where(ok, nx * inv, f32(0)), np.where(ok, ny * inv, f32(0)), np.where(ok, nz * inv, f32(1)))
        length = _norm3(*p)
        v = (-p[0] / length, -p[1] / length, -p[2] / length)
        radius_px = np.minimum(f32(params["radius"]) * f32(camera.focal_px) / z, f32(params["max_radius_px"]))
    step_px = radius_px / f32(params["steps"])
    rotation, step_jitter = jitter(xs, ys, params["jitter"], params["seed"], params.get("frame", 0))
    return SliceSetup(depth, frag_x, frag_y, p, n, v, step_px, rotation, step_jitter, hit, res, tan_half)


@dataclass
class Slice:
    step_x: np.ndarray
    step_y: np.ndarray
    ortho: tuple[np.ndarray, np.ndarray, np.ndarray]
    gamma: np.ndarray
    normal_length: np.ndarray


def slice_geometry(s: SliceSetup, k: int, slices: int) -> Slice:
    """aob_slice of the k-th slice direction."""
    phi = PI * (f32(k) + s.rotation) / f32(slices)
    dx, dy = np.cos(phi), np.sin(phi)
    scale = s.step_px * (f32(0.5) + s.step_jitter)
    step_x, step_y = np.floor(dx * scale + f32(0.5)), np.floor(dy * scale + f32(0.5))
    zero = (step_x == 0) & (step_y == 0)
    step_x = np.where(zero, np.floor(dx + f32(0.5)), step_x)
    step_y = np.where(zero, np.floor(dy + f32(0.5)), step_y)
    with np.errstate(divide="ignore", invalid="ignore"):
        inv = f32(1.0) / np.sqrt(step_x * step_x + step_y * step_y)
        mx, my = step_x * inv, step_y * inv
        vx, vy, vz = s.v
        dv = mx * vx + my * vy
        ox, oy, oz = mx - vx * dv, my - vy * dv, -vz * dv
        inv_o = f32(1.0) / _norm3(ox, oy, oz)
        ortho = (ox * inv_o, oy * inv_o, oz * inv_o)
    nx, ny, nz = s.n
    nv = nx * vx + ny * vy + nz * vz
    no = nx * ortho[0] + ny * ortho[1] + nz * ortho[2]
    normal_length = np.sqrt(nv * nv + no * no)
    gamma = np.where(normal_length > f32(1e-20), np.clip(np.arctan2(no, nv), -HALF_PI, HALF_PI), f32(0.0))
    return Slice(step_x, step_y, ortho, gamma.astype(f32), normal_length)


def side_samples(s: SliceSetup, step_x, step_y, steps: int, radius: float | np.float32) -> Iterator[tuple]:
    """The samples of one side, step by step: (valid, d, r, zs, pos) with ``valid`` the pixels whose
    sample is on screen (the march so far), not background, and within R."""
    h, w = s.depth.shape
    marching = s.hit.copy()
    for j in range(1, steps + 1):
        pos_x, pos_y = s.frag_x + step_x * f32(j), s.frag_y + step_y * f32(j)
        tx, ty = np.floor(pos_x), np.floor(pos_y)
        marching &= (tx >= 0) & (ty >= 0) & (tx < w) & (ty < h)  # leaving the screen ends the march
        ix = np.clip(np.nan_to_num(tx), 0, w - 1).astype(np.int64)
        iy = np.clip(np.nan_to_num(ty), 0, h - 1).astype(np.int64)
        zs = s.depth[iy, ix]
        sx, sy, sz = s.view_position(pos_x, pos_y, zs)
        d = (sx - s.p[0], sy - s.p[1], sz - s.p[2])
        r = _norm3(*d)
        valid = marching & ~is_background(zs) & (r > 0) & (r < f32(radius))
        yield valid, d, r, zs, (pos_x, pos_y)


def _arc(h, gamma):
    return f32(0.25) * (-np.cos(f32(2.0) * h - gamma) + np.cos(gamma) + f32(2.0) * h * np.sin(gamma))


def gtao_oracle(gbuffer: GBuffer, camera: Camera, params: Mapping[str, Any]) -> np.ndarray:
    """Accessibility as gtao.frag.glsl computes it."""
    s = slice_setup(gbuffer, camera, params)
    radius = f32(params["radius"])
    fade_range = f32(params["falloff_range"]) * radius
    thickness = f32(params["thickness"])
    vx, vy, vz = s.v
    visibility = np.zeros(s.depth.shape, f32)
    hemisphere = np.zeros(s.depth.shape, f32)
    for k in range(params["slices"]):
        sl = slice_geometry(s, k, params["slices"])
        cosines = []
        for sign in (f32(1), f32(-1)):
            horizon = np.full(s.depth.shape, f32(-1.0))
            for valid, d, r, _, _ in side_samples(s, sign * sl.step_x, sign * sl.step_y, params["steps"], radius):
                with np.errstate(divide="ignore", invalid="ignore"):
                    c = (d[0] * vx + d[1] * vy + d[2] * vz) / r
                    fade = np.clip((radius - r) / fade_range, f32(0), f32(1)) if fade_range > 0 else f32(1.0)
                c = f32(-1.0) + (c - f32(-1.0)) * fade
                new = np.where(c > horizon, c, horizon + (c - horizon) * thickness)
                horizon = np.where(valid, new, horizon).astype(f32)
            cosines.append(horizon)
        h_pos = np.minimum(aob_acos(cosines[0]), sl.gamma + HALF_PI)
        h_neg = np.maximum(-aob_acos(cosines[1]), sl.gamma - HALF_PI)
        visibility = visibility + sl.normal_length * (_arc(h_neg, sl.gamma) + _arc(h_pos, sl.gamma))
        hemisphere = hemisphere + sl.normal_length * (np.cos(sl.gamma) + sl.gamma * np.sin(sl.gamma))
    with np.errstate(divide="ignore", invalid="ignore"):
        a = np.where(hemisphere > 0, np.clip(visibility / hemisphere, f32(0.0), f32(1.0)), f32(1.0))
    return np.where(s.hit, a, np.nan).astype(f32)[::-1].copy()
