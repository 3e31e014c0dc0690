"""bilateral: the HBAO paper's separable cross-bilateral blur as a post pass (docs/methods.md, "Post passes")."""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

from aobench.methods import Param, register_method
from aobench.methods.post import PostPass


class BilateralBlur(PostPass):
    name = "bilateral"
    description = "separable depth-aware Gaussian blur (the HBAO paper's cross-bilateral filter), GLSL"
    paper = "Bavoil, Sainz and Dimitrov, Image-space horizon-based ambient occlusion, SIGGRAPH 2008 talks"
    channels = ("view_depth",)
    shader = "bilateral.frag.glsl"
    params = (
        Param(
            "radius",
            int,
            4,
            "taps on each side of the pixel, per axis (the Gaussian's sigma is (radius+1)/2)",
            range=(1, 16),
        ),
        Param(
            "sharpness",
            float,
            16.0,
            "depth weight exp(-(sharpness * dz / z)^2): larger keeps edges sharper, 0 is a plain Gaussian",
            range=(0.0, 1e4),
        ),
    )

    def draws(self, params: Mapping[str, Any]) -> list[dict[str, object]]:
        return [{"DIRECTION": 0}, {"DIRECTION": 1}]  # x, then y: separable


register_method(BilateralBlur)
