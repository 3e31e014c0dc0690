"""Rasterize the G-buffer with moderngl.

Every array handed out is rows top-first (row 0 is the top of the image as viewed); GL's
own framebuffer is bottom-first, so reads are flipped here and nowhere else. The camera
transform is applied on the CPU in float64 relative to the eye (see Camera.to_view), so
the float32 vertex data stays precise however far the scene lies from the origin.
"""

from __future__ import annotations

import time
from collections.abc import Iterable
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from aobench.glsl import load_shader
from aobench.runtime.gl import release_gl
from aobench.scene import Camera, Scene

CHANNELS = ("view_depth", "view_normal")
"""Channels a method can ask for; the hit mask is always present."""

_HERE = Path(__file__).parent


@dataclass(frozen=True, eq=False)
class GBuffer:
    """Per-pixel surface data of one scene seen by one camera, rows top-first.

    ``view_depth`` is H x W float32, ``view_normal`` H x W x 3 float32 (unit, facing the
    camera); both are NaN on background pixels and None when not asked for.
    """

    camera: Camera
    mask: np.ndarray
    view_depth: np.ndarray | None = None
    view_normal: np.ndarray | None = None
    time_ms: float = float("nan")

    @property
    def channels(self) -> tuple[str, ...]:
        return tuple(c for c in CHANNELS if getattr(self, c) is not None)

    @property
    def shape(self) -> tuple[int, int]:
        return self.mask.shape


def _check_channels(channels: Iterable[str]) -> tuple[str, ...]:
    wanted = tuple(c for c in CHANNELS if c in set(channels))
    unknown = set(channels) - set(CHANNELS)
    if unknown:
        raise ValueError(f"unknown G-buffer channels {sorted(unknown)}; known: {list(CHANNELS)}")
    return wanted


def triangle_soup(scene: Scene, camera: Camera) -> tuple[np.ndarray, np.ndarray]:
    """View-space corners (3M, 3) and their normals (3M, 3), float32, three per triangle.

    Face-normal objects repeat each triangle's geometric normal at its corners; vertex-normal
    objects carry their vertex normals (interpolated and renormalised per pixel, as Mitsuba does).
    """
    positions, normals = [], []
    for obj in scene.objects:
        corners = camera.to_view(obj.vertices)[obj.faces]  # (M, 3, 3) float64
        if obj.vertex_normals is None:
            n = np.cross(corners[:, 1] - corners[:, 0], corners[:, 2] - corners[:, 0])
            n /= np.linalg.norm(n, axis=1, keepdims=True)
            n = np.repeat(n[:, None, :], 3, axis=1)
        else:
            n = camera.directions_to_view(obj.vertex_normals)[obj.faces]
        positions.append(corners.reshape(-1, 3))
        normals.append(n.reshape(-1, 3))
    return np.concatenate(positions).astype(np.float32), np.concatenate(normals).astype(np.float32)


class GBufferRenderer:
    """Renders G-buffers on one GL context, keeping one compiled program per channel set."""

    def __init__(self, ctx) -> None:
        self.ctx = ctx
        self._programs: dict[tuple[str, ...], object] = {}

    def _program(self, channels: tuple[str, ...]):
        if channels not in self._programs:
            defines: dict[str, object] = {}
            for location, c in enumerate(channels):
                defines[f"WITH_{c.upper()}"] = None
                defines[f"{c.upper()}_LOCATION"] = location
            self._programs[channels] = self.ctx.program(
                vertex_shader=load_shader(_HERE / "gbuffer.vert.glsl"),
                fragment_shader=load_shader(_HERE / "gbuffer.frag.glsl", defines),
            )
        return self._programs[channels]

    def render(self, scene: Scene, camera: Camera, channels: Iterable[str] = CHANNELS) -> GBuffer:
        ctx = self.ctx
        import moderngl

        channels = _check_channels(channels)
        w, h = camera.resolution
        positions, normals = triangle_soup(scene, camera)
        prog = self._program(channels)
        prog["u_projection"].write(camera.projection_matrix().T.astype("f4").tobytes())
        vbo_p = ctx.buffer(positions.tobytes())
        vbo_n = ctx.buffer(normals.tobytes())
        content = [(vbo_p, "3f", "in_position")]
        if "in_normal" in prog:  # the normal input is optimised away when normals are not asked for
            content.append((vbo_n, "3f", "in_normal"))
        vao = ctx.vertex_array(prog, content)
        targets = {c: ctx.texture((w, h), 1 if c == "view_depth" else 4, dtype="f4") for c in channels}
        depth = ctx.depth_texture((w, h))
        fbo = ctx.framebuffer(color_attachments=[targets[c] for c in channels], depth_attachment=depth)
        try:
            fbo.use()
            ctx.viewport = (0, 0, w, h)
            ctx.disable(moderngl.CULL_FACE | moderngl.BLEND)
            ctx.enable(moderngl.DEPTH_TEST)
            ctx.depth_func = "<"
            fbo.clear(0.0, 0.0, 0.0, 0.0, depth=1.0)
            t0 = time.perf_counter()
            vao.render(moderngl.TRIANGLES)
            ctx.finish()
            time_ms = (time.perf_counter() - t0) * 1e3
            window_depth = np.frombuffer(depth.read(alignment=1), dtype="f4").reshape(h, w)[::-1]
            mask = window_depth < 1.0
            out: dict[str, np.ndarray] = {}
            for c in channels:
                comps = 1 if c == "view_depth" else 4
                a = np.frombuffer(targets[c].read(alignment=1), dtype="f4").reshape(h, w, comps)[::-1]
                a = a[..., 0].copy() if c == "view_depth" else a[..., :3].copy()
                a[~mask] = np.nan
                out[c] = a
        finally:
            release_gl(ctx, fbo, depth, *targets.values(), vao, vbo_p, vbo_n)
        return GBuffer(camera=camera, mask=mask, time_ms=time_ms, **out)


def render_gbuffer(ctx, scene: Scene, camera: Camera, channels: Iterable[str] = CHANNELS) -> GBuffer:
    """One-off G-buffer render (compiles its program; use GBufferRenderer to render many)."""
    return GBufferRenderer(ctx).render(scene, camera, channels)
