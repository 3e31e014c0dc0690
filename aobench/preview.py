"""Depth and normal previews (PNG) of scenes: what `make run` writes until the runner exists."""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path
from typing import BinaryIO

import numpy as np

from aobench.fileio import atomic_write, contained
from aobench.gbuffer import GBuffer, GBufferRenderer
from aobench.gbuffer.raster import warn_if_empty
from aobench.scene import Scene


def depth_image(g: GBuffer) -> np.ndarray:
    """8-bit grey: near is bright, far is dark (log of view depth over the hit range); background black."""
    out = np.zeros(g.shape, np.uint8)
    if g.mask.any():
        if g.view_depth is None:
            raise ValueError("a depth preview needs the G-buffer's view_depth channel")
        z = np.log(g.view_depth[g.mask].astype(np.float64))
        lo, hi = z.min(), z.max()
        t = (z - lo) / (hi - lo) if hi > lo else np.zeros_like(z)
        out[g.mask] = np.round(255 * (1.0 - 0.85 * t)).astype(np.uint8)
    return out


def normal_image(g: GBuffer) -> np.ndarray:
    """8-bit RGB of the view-space normal mapped from [-1, 1] to [0, 255]; background black."""
    out = np.zeros((*g.shape, 3), np.uint8)
    if g.view_normal is None:
        raise ValueError("a normal preview needs the G-buffer's view_normal channel")
    out[g.mask] = np.round((g.view_normal[g.mask] * 0.5 + 0.5) * 255).clip(0, 255).astype(np.uint8)
    return out


def write_previews(scenes: list[Scene], out_dir: Path, ctx) -> list[Path]:
    views = [(scene, cam) for scene in scenes for cam in scene.cameras]
    # the loader checks names, but a Scene made in code was never loaded: check every path first
    for scene, cam in views:
        for kind in ("depth", "normal"):
            contained(out_dir, _preview_path(out_dir, scene, cam, kind))
    out_dir.mkdir(parents=True, exist_ok=True)
    renderer = GBufferRenderer(ctx)
    written = []
    for scene, cam in views:
        g = renderer.render(scene, cam, ("view_depth", "view_normal"))
        warn_if_empty(g, scene)
        for kind, image in (("depth", depth_image(g)), ("normal", normal_image(g))):
            path = _preview_path(out_dir, scene, cam, kind)
            atomic_write(path, _png_writer(image))
            written.append(path)
    return written


def _png_writer(image: np.ndarray) -> Callable[[BinaryIO], object]:
    import imageio.v3 as iio

    return lambda fh: iio.imwrite(fh, image, extension=".png")


def _preview_path(out_dir: Path, scene: Scene, cam, kind: str) -> Path:
    return out_dir / f"{scene.name}_{cam.name}_{kind}.png"
