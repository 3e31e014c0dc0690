"""Post passes: GLSL passes run on a method's output with the G-buffer (denoisers, blurs).

A post pass is a plugin like a method (declared parameters, registered with
``register_method``, found by the same discovery) whose ``kind`` is ``"post"``. It reads the
upstream accessibility as the sampler ``u_source`` (R32F, bottom-first, the value the upstream
shader wrote; background texels hold whatever it wrote there, so test ``u_view_depth``) and may
draw several full-screen passes in a row (:meth:`PostPass.draws`: one set of extra ``#define``s
per draw; each draw reads the previous one's output as ``u_source``), as a separable blur does.

In an experiment, ``post: [{name: bilateral, params: {...}}]`` after a method makes a pipeline
(docs/methods.md, "Post passes"): the method, then each pass in order, timed apart and together.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any, ClassVar

import numpy as np

from aobench.methods.api import Frame, Method, Pass, gl_texture_data
from aobench.methods.screen_pass import GLScreenMethod
from aobench.runtime.gl import release_gl

SOURCE_UNIT = 7  # texture unit of u_source: above the G-buffer channels' units


@dataclass(frozen=True, eq=False)
class History:
    """The previous frame of a camera path, as a temporal post pass reads it (``Frame.history``): the
    pipeline's stored output there (rows top-first, NaN on background), that frame's G-buffer view
    depth and its camera."""

    accessibility: np.ndarray
    view_depth: np.ndarray
    camera: Any


class PostPass(GLScreenMethod):
    """A post pass: one or more full-screen fragment draws over the upstream output."""

    kind: ClassVar[str] = "post"
    # reads the previous frame's output of the same pipeline (Frame.history): the runner runs a path's
    # frames in order and keys each frame by the one before (docs/methods.md, "Post passes"); the last pass only
    temporal: ClassVar[bool] = False

    def draws(self, params: Mapping[str, Any]) -> list[dict[str, object]]:
        """Extra ``#define``s of each draw, in order (default: one draw)."""
        return [{}]

    def prepare(self, frame: Frame, params: Mapping[str, Any]) -> Pass:
        if frame.source is None:
            raise ValueError(f"post pass {self.name!r} needs the upstream output (frame.source)")
        return PostScreenPass(self, frame, params)


class PostScreenPass(Pass):
    """The draws of a post pass, ping-ponging between two R32F targets."""

    def __init__(self, post: PostPass, frame: Frame, params: Mapping[str, Any]) -> None:
        ctx = frame.ctx
        self.frame = frame
        self.source = frame.source
        self.draws = []
        cam = frame.camera
        self.targets = [ctx.texture(cam.resolution, 1, dtype="f4") for _ in range(2)]
        for t in self.targets:
            t.filter = (ctx.NEAREST, ctx.NEAREST)
            t.repeat_x = t.repeat_y = False
        self.fbos = [ctx.framebuffer(color_attachments=[t]) for t in self.targets]
        for i, extra in enumerate(post.draws(params)):
            compiled = post._compiled(frame, params, extra)
            program = compiled.program
            post._set_uniforms(program, compiled, frame, params)
            if "u_source" in program:
                program["u_source"].value = SOURCE_UNIT
            self.draws.append((ctx.vertex_array(program, []), i % 2))
        self.channels = post.channels
        for channel in self.channels:
            frame.texture(channel)  # uploaded now, untimed

    @property
    def texture(self):
        """The final draw's target (what a following pass reads)."""
        return self.targets[(len(self.draws) - 1) % 2]

    def execute(self) -> None:
        ctx = self.frame.ctx
        ctx.viewport = (0, 0, *self.frame.camera.resolution)
        ctx.disable(ctx.DEPTH_TEST)
        for unit, channel in enumerate(self.channels):
            self.frame.texture(channel).use(location=unit)
        source = self.source
        for vao, target in self.draws:
            source.use(location=SOURCE_UNIT)
            self.fbos[target].use()
            vao.render(vertices=3)
            source = self.targets[target]

    def finish(self) -> None:
        self.frame.ctx.finish()

    def read(self) -> np.ndarray:
        w, h = self.frame.camera.resolution
        a = np.frombuffer(self.texture.read(alignment=1), dtype="f4").reshape(h, w)[::-1].copy()
        a[~self.frame.gbuffer.mask] = math.nan
        return a

    def release(self) -> None:
        release_gl(self.frame.ctx, *self.fbos, *(vao for vao, _ in self.draws), *self.targets)


def source_texture(ctx, accessibility: np.ndarray):
    """An R32F texture of an accessibility image (rows top-first, NaN on background) as a post pass
    reads it: bottom-first, background 0 (:func:`gl_texture_data`)."""
    a = gl_texture_data(accessibility)
    tex = ctx.texture((a.shape[1], a.shape[0]), 1, np.ascontiguousarray(a).tobytes(), dtype="f4")
    tex.filter = (ctx.NEAREST, ctx.NEAREST)
    tex.repeat_x = tex.repeat_y = False
    return tex


def apply_post(post: Method, frame: Frame, params: Mapping[str, Any], accessibility: np.ndarray) -> np.ndarray:
    """Run ``post`` (a method of kind "post", usually a PostPass) once on ``accessibility`` (resolving
    ``params``); its output image."""
    tex = source_texture(frame.ctx, accessibility)
    frame.source = tex
    p = post.prepare(frame, type(post).resolve(params, frame.definition))
    try:
        p.execute()
        p.finish()
        return p.read()
    finally:
        p.release()
        frame.source = None
        tex.release()
