"""The AO definition every method estimates (README "The AO definition and the ground truth"): radius, falloff and weighting.

    A(x) = 1 - (1/Z) * integral over the hemisphere of V(x,w) * W(d(x,w)) * k(w) dw

V: the ray from x along w hits geometry within R; W: the falloff of the hit distance d;
k: the weighting, uniform (k = 1, Z = 2 pi, the HBAO paper's solid angle) or cosine
(k = cos theta, Z = pi, GTAO's definition).
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass
from typing import TYPE_CHECKING, Literal

if TYPE_CHECKING:  # numpy is imported where it is used: the command line's parser reads the names below
    import numpy as np

FALLOFFS = ("none", "linear", "quadratic")
WEIGHTINGS = ("uniform", "cosine")

# The path-traced reference's default stopping rule (README "The AO definition and the ground truth"):
# a mean standard error over hit pixels of at most 0.002, or 16384 samples per pixel.
DEFAULT_TARGET_STDERR = 0.002
DEFAULT_MAX_SPP = 16384

Falloff = Literal["none", "linear", "quadratic"]
Weighting = Literal["uniform", "cosine"]


@dataclass(frozen=True)
class AODefinition:
    radius: float = 1.0
    falloff: Falloff = "linear"
    weighting: Weighting = "uniform"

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
