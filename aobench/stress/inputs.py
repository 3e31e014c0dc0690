"""Stressed G-buffers: depth as a lower-precision storage would hold it, and corrupted texels.

Each function takes a G-buffer and returns a new one (``dataclasses.replace``; the input is never
modified), so a GL method is handed exactly what it would read from such a buffer. Corruptions
also return the mask of the pixels they changed, so the suite can check that the damage stays
where it was done.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from aobench.gbuffer import GBuffer
from aobench.scene import Camera

DEPTH_FORMATS = ("r32f", "r16f", "depth24")
"""r32f: the G-buffer's own float32 view depth. r16f: view depth in a half-float texture (11
significant bits, overflowing to inf above 65504). depth24: the projective window depth of OpenGL's
perspective matrix in a 24-bit unsigned normalised depth buffer, with view depth reconstructed."""

DEPTH24_LEVELS = (1 << 24) - 1


def window_depth(view_depth: np.ndarray, near: float, far: float) -> np.ndarray:
    """OpenGL's window depth in [0, 1] of a view depth z (glDepthRange 0..1), float64:
    NDC z = (f + n) / (f - n) - 2 f n / ((f - n) z), window = (NDC + 1) / 2."""
    z = np.asarray(view_depth, dtype=np.float64)
    with np.errstate(divide="ignore", invalid="ignore"):
        ndc = (far + near) / (far - near) - 2.0 * far * near / ((far - near) * z)
    return 0.5 * ndc + 0.5


def view_depth_from_window(window: np.ndarray, near: float, far: float) -> np.ndarray:
    """The inverse of :func:`window_depth`, float64: z = 2 f n / ((f + n) - NDC (f - n))."""
    ndc = 2.0 * np.asarray(window, dtype=np.float64) - 1.0
    with np.errstate(divide="ignore", invalid="ignore"):
        return 2.0 * far * near / ((far + near) - ndc * (far - near))


def stored_depth(view_depth: np.ndarray, fmt: str, camera: Camera) -> np.ndarray:
    """View depth (float32, NaN kept) after a round trip through the depth storage ``fmt``.

    The reconstruction from depth24 is done in float64, so what is measured is the storage's
    precision, not the arithmetic of one particular reconstruction."""
    z = np.asarray(view_depth, dtype=np.float32)
    if fmt == "r32f":
        return z.copy()
    if fmt == "r16f":
        with np.errstate(over="ignore"):
            return z.astype(np.float16).astype(np.float32)
    if fmt == "depth24":
        w = window_depth(z, camera.near, camera.far)
        q = np.round(np.clip(w, 0.0, 1.0) * DEPTH24_LEVELS) / DEPTH24_LEVELS
        out = view_depth_from_window(q, camera.near, camera.far).astype(np.float32)
        return np.where(np.isfinite(z), out, z)
    raise ValueError(f"unknown depth format {fmt!r} (known: {DEPTH_FORMATS})")


def _required(channel: np.ndarray | None, name: str) -> np.ndarray:
    """A channel a stressor changes: the G-buffer must have been rendered with it."""
    if channel is None:
        raise ValueError(f"the G-buffer was rendered without {name!r}")
    return channel


def with_depth_format(gbuffer: GBuffer, fmt: str) -> GBuffer:
    depth = _required(gbuffer.view_depth, "view_depth")
    return dataclasses.replace(gbuffer, view_depth=stored_depth(depth, fmt, gbuffer.camera))


# ---------------------------------------------------------------- corrupted texels

CORRUPT_FRACTION = 0.02
"""Fraction of the hit pixels a corruption changes (at least one): sparse enough that most pixels
have intact neighbours, so whether the damage spreads can be seen."""

DEPTH_CORRUPTIONS = ("nan", "inf", "neg_inf", "zero", "negative", "huge", "tiny", "all_nan")
NORMAL_CORRUPTIONS = ("zero", "nan", "inf", "tiny", "huge", "back_facing", "tangent")


def corrupted_pixels(mask: np.ndarray, fraction: float = CORRUPT_FRACTION, seed: int = 0) -> np.ndarray:
    """A fixed random subset of the hit pixels (bool H x W)."""
    hit = np.flatnonzero(mask)
    out = np.zeros(mask.size, bool)
    if hit.size:
        k = max(1, round(fraction * hit.size))
        out[np.random.default_rng(seed).choice(hit, size=k, replace=False)] = True
    return out.reshape(mask.shape)


def corrupt_depth(gbuffer: GBuffer, kind: str, seed: int = 0) -> tuple[GBuffer, np.ndarray]:
    """Depth texels set to NaN, +inf, -inf, 0, their negative, 1e30 or 1e-30 on a sparse subset of
    the hit pixels, or NaN on every hit pixel (``all_nan``)."""
    where = gbuffer.mask.copy() if kind == "all_nan" else corrupted_pixels(gbuffer.mask, seed=seed)
    z = _required(gbuffer.view_depth, "view_depth").copy()
    values = {
        "nan": np.nan,
        "all_nan": np.nan,
        "inf": np.inf,
        "neg_inf": -np.inf,
        "zero": 0.0,
        "huge": 1e30,
        "tiny": 1e-30,
    }
    if kind == "negative":
        z[where] = -z[where]
    elif kind in values:
        z[where] = values[kind]
    else:
        raise ValueError(f"unknown depth corruption {kind!r} (known: {DEPTH_CORRUPTIONS})")
    return dataclasses.replace(gbuffer, view_depth=z), where


def corrupt_normals(gbuffer: GBuffer, kind: str, seed: int = 0) -> tuple[GBuffer, np.ndarray]:
    """Normals on a sparse subset of the hit pixels made zero, NaN (one component), infinite (one
    component), of length 1e-30 or 1e30 (direction kept: underflows and overflows a float32 dot
    product), facing away from the camera, or perpendicular to the pixel's view ray."""
    where = corrupted_pixels(gbuffer.mask, seed=seed + 1)
    n = _required(gbuffer.view_normal, "view_normal").copy()
    sel = n[where]
    if kind == "zero":
        sel[:] = 0.0
    elif kind == "nan":
        sel[:, 0] = np.nan
    elif kind == "inf":
        sel[:, 0] = np.inf
    elif kind == "tiny":
        sel *= np.float32(1e-30)
    elif kind == "huge":
        sel *= np.float32(1e30)
    elif kind == "back_facing":
        sel = -sel
    elif kind == "tangent":
        rays = gbuffer.camera.pixel_rays()[where]
        rays /= np.linalg.norm(rays, axis=1, keepdims=True)
        t = sel - np.sum(sel * rays, axis=1, keepdims=True) * rays
        sel = (t / np.maximum(np.linalg.norm(t, axis=1, keepdims=True), 1e-30)).astype(np.float32)
    else:
        raise ValueError(f"unknown normal corruption {kind!r} (known: {NORMAL_CORRUPTIONS})")
    n[where] = sel
    return dataclasses.replace(gbuffer, view_normal=n), where
