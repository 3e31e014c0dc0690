"""temporal: exponential history over a camera path's frames with reprojection (docs/methods.md, "Post passes")."""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import numpy as np

from aobench.methods import Param, register_method
from aobench.methods.api import Frame, Pass
from aobench.methods.post import PostPass, PostScreenPass, source_texture
from aobench.runtime.gl import release_gl

HISTORY_UNIT, PREVIOUS_DEPTH_UNIT = 5, 6  # between the G-buffer channels' units and u_source's (7)


class TemporalAccumulation(PostPass):
    name = "temporal"
    description = "exponential history of the previous frame reprojected through depth, disocclusion-tested, GLSL"
    paper = "Karis, High-quality temporal supersampling, SIGGRAPH 2014 Advances in Real-Time Rendering courses"
    channels = ("view_depth",)
    shader = "temporal.frag.glsl"
    temporal = True
    params = (
        Param(
            "alpha",
            float,
            0.1,
            "weight of this frame's input: out = mix(history, input, alpha); 1 keeps no history",
            range=(0.0, 1.0),
            exclusive_min=True,
        ),
        Param(
            "depth_tolerance",
            float,
            0.05,
            "relative view-depth difference above which the reprojected history is a disocclusion",
            range=(0.0, 1.0),
            exclusive_min=True,
        ),
        Param("clamp", bool, False, "clamp the history to the min and max of the input's 3x3 neighbourhood"),
    )

    def uniforms(self, frame: Frame, params: Mapping[str, Any]) -> dict[str, Any]:
        history = frame.history
        if history is None:  # a path's first frame, or a fixed camera: the input passes through
            return {"u_has_history": 0}
        previous = history.camera
        # this frame's view space to the previous frame's, in float64 (both relative to their eyes)
        m = previous.view_matrix @ np.linalg.inv(frame.camera.view_matrix)
        return {
            "u_has_history": 1,
            "u_reproject": tuple(float(v) for v in m.T.flatten()),  # GLSL matrices are column-major
            "u_prev_tan_half_fov": (previous.tan_half_fov_y * previous.aspect, previous.tan_half_fov_y),
            "u_prev_resolution": (float(previous.width), float(previous.height)),
            "u_history": HISTORY_UNIT,
            "u_prev_depth": PREVIOUS_DEPTH_UNIT,
        }

    def prepare(self, frame: Frame, params: Mapping[str, Any]) -> Pass:
        if frame.source is None:
            raise ValueError(f"post pass {self.name!r} needs the upstream output (frame.source)")
        return TemporalPass(self, frame, params)


class TemporalPass(PostScreenPass):
    """The draw with the previous frame's output and depth bound as two more textures (uploaded here,
    untimed)."""

    def __init__(self, post: TemporalAccumulation, frame: Frame, params: Mapping[str, Any]) -> None:
        super().__init__(post, frame, params)
        h = frame.history
        self.previous = []
        if h is not None:
            self.previous = [
                (HISTORY_UNIT, source_texture(frame.ctx, h.accessibility)),
                (PREVIOUS_DEPTH_UNIT, source_texture(frame.ctx, h.view_depth)),
            ]

    def execute(self) -> None:
        for unit, tex in self.previous:
            tex.use(location=unit)
        super().execute()

    def release(self) -> None:
        super().release()
        release_gl(self.frame.ctx, *(tex for _, tex in self.previous))


register_method(TemporalAccumulation)
