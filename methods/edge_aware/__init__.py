"""edge_aware: a depth-edge-aware spatial denoiser as a post pass (docs/methods.md, "Post passes")."""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

from aobench.methods import Param, register_method
from aobench.methods.post import PostPass

KERNELS = {"3x3": 1, "5x5": 2}


class EdgeAwareFilter(PostPass):
    name = "edge_aware"
    description = "binomial 3x3 or 5x5 filter that stops at depth edges, iterated (after XeGTAO's denoiser), GLSL"
    paper = "Intel, XeGTAO (2021): the spatial denoiser of its GTAO implementation"
    channels = ("view_depth",)
    shader = "edge_aware.frag.glsl"
    params = (
        Param("iterations", int, 2, "times the filter runs, each on the previous output", range=(1, 8)),
        Param("kernel", str, "3x3", "kernel size", choices=tuple(KERNELS)),
        Param(
            "edge_threshold",
            float,
            0.05,
            "relative depth difference |dz/z| at which a tap's weight reaches 0",
            range=(0.0, 10.0),
            exclusive_min=True,
        ),
    )

    def defines(self, frame, params: Mapping[str, Any]) -> dict[str, object]:
        return {**super().defines(frame, params), "KERNEL_RADIUS": KERNELS[params["kernel"]]}

    def draws(self, params: Mapping[str, Any]) -> list[dict[str, object]]:
        return [{} for _ in range(params["iterations"])]


register_method(EdgeAwareFilter)
