"""The AO definition every method estimates (docs/definition.md, "The AO definition and the ground truth"): radius, falloff and weighting.

    A(x) = 1 - (1/Z) * integral over the hemisphere of V(x,w) * W(d(x,w)) * k(w) dw

V: the ray from x along w hits geometry within R; W: the falloff of the hit distance d;
k: the weighting, uniform (k = 1, Z = 2 pi, the HBAO paper's solid angle) or cosine
(k = cos theta, Z = pi, GTAO's definition).
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass
from typing import TYPE_CHECKING, Literal, get_args

if TYPE_CHECKING:  # numpy is imported where it is used: the command line's parser reads the names below
    import numpy as np

# The one declaration of the definition's vocabulary and defaults: the experiment schema, the command
# line, the methods' declarations, the shaders' codes and the report read them from here.
Falloff = Literal["none", "linear", "quadratic"]
Weighting = Literal["uniform", "cosine"]
# The names in order: a shader's AO_FALLOFF / AO_WEIGHTING code is an index into these
# (aobench/methods/screen_pass.py).
FALLOFFS: tuple[Falloff, ...] = get_args(Falloff)
WEIGHTINGS: tuple[Weighting, ...] = get_args(Weighting)

# What each name means (docs/definition.md, "The AO definition"): W of the hit distance d, and the
# weighting k with its normalisation Z.
FALLOFF_MEANINGS: dict[Falloff, str] = {
    "none": "W = 1",
    "linear": "W = max(0, 1 - d/R), the HBAO paper's",
    "quadratic": "W = max(0, 1 - d^2/R^2), HBAO+'s",
}
WEIGHTING_MEANINGS: dict[Weighting, str] = {
    "uniform": "k = 1, Z = 2 pi: solid angle, the HBAO paper's",
    "cosine": "k = cos theta, Z = pi: GTAO's",
}

# The default definition: the HBAO paper's (Bavoil, Sainz and Dimitrov 2008), with R in scene units.
DEFAULT_RADIUS = 1.0
DEFAULT_FALLOFF: Falloff = "linear"
DEFAULT_WEIGHTING: Weighting = "uniform"

# The path-traced reference's default stopping rule (docs/definition.md, "The AO definition and the ground truth"):
# a mean standard error over hit pixels of at most 0.002, or 16384 samples per pixel.
DEFAULT_TARGET_STDERR = 0.002
DEFAULT_MAX_SPP = 16384


@dataclass(frozen=True)
class AODefinition:
    radius: float = DEFAULT_RADIUS
    falloff: Falloff = DEFAULT_FALLOFF
    weighting: Weighting = DEFAULT_WEIGHTING

    def __post_init__(self) -> None:
        if not (isinstance(self.radius, int | float) and math.isfinite(self.radius) and self.radius > 0):
            raise ValueError(f"AO radius must be a finite number > 0, got {self.radius!r}")
        if self.falloff not in FALLOFFS:
            raise ValueError(f"AO falloff must be one of {FALLOFFS}, got {self.falloff!r}")
        if self.weighting not in WEIGHTINGS:
            raise ValueError(f"AO weighting must be one of {WEIGHTINGS}, got {self.weighting!r}")

    def falloff_weight(self, distance: np.ndarray | float) -> np.ndarray:
        """W(d): none 1; linear max(0, 1 - d/R) (the paper's); quadratic max(0, 1 - d^2/R^2) (HBAO+)."""
        import numpy as np

        d = np.asarray(distance, dtype=np.float64) / self.radius
        inside = d < 1.0
        if self.falloff == "none":
            return inside.astype(np.float64)
        w = 1.0 - d if self.falloff == "linear" else 1.0 - d * d
        return np.where(inside, w, 0.0)

    def as_dict(self) -> dict:
        return asdict(self)
