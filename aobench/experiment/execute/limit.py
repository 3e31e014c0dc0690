"""The converged limit of a method setting: the same method, every parameter but its sample parameters
fixed, at sample counts high enough that doubling them changes the image by less than the reference's
noise (docs/metrics.md, "The error split").

The ladder starts from the method's declared sample counts (``Method.at_sample_scale`` at scale 1:
the declared defaults, the seeds at theirs), so every setting that differs from another only in
sample parameters gets the same limit. Each rung doubles the counts (clamped to their ranges); once
no count can grow, a rung doubles the number of seeds averaged instead (the mean of renders with the
seeds default + 0, 1, ..., the same estimator with twice the samples, for methods whose seeds have
an effect). The ladder stops at the first rung whose RMS change from the one below is under the
view's noise floor (``converged``), or when neither can grow (the counts at their range maximum and
MAX_SEEDS averaged, or a seed with no effect: ``converged`` false, the last rung is the limit).
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

import numpy as np

if TYPE_CHECKING:
    from aobench.methods.api import Method

# Seeds averaged at most once the counts are at their range maximum: 8 renders at the maximum counts
# (about 1.6 s for HBAO 64 x 64 at 128 x 96 on llvmpipe), which bounds what the limits add to the
# default experiment (docs/measurements.md, "The error split").
MAX_SEEDS = 8

# Rungs at most (a guard: doubling counts below 2^16 and MAX_SEEDS stop well before it).
MAX_RUNGS = 24


@dataclass
class Limit:
    """A converged limit and how it was reached."""

    accessibility: np.ndarray  # H x W float32, the last rung's image (a mean over ``seeds`` renders)
    params: dict[str, Any]  # the method's parameters at the last rung (its first seed)
    scale: int  # the sample counts' factor over the declared defaults (before clamping to the ranges)
    seeds: int  # renders averaged at the last rung
    converged: bool  # the last doubling changed the image by less than the noise floor
    change: float  # the RMS change of the last doubling over the scored pixels (NaN with one rung)
    noise_floor: float
    rungs: list[dict[str, Any]] = field(default_factory=list)

    def metadata(self) -> dict[str, Any]:
        return {
            "params": self.params,
            "scale": self.scale,
            "seeds": self.seeds,
            "converged": self.converged,
            "change": self.change,
            "noise_floor": self.noise_floor,
            "rungs": self.rungs,
        }

    @classmethod
    def from_entry(cls, accessibility: np.ndarray, meta: Mapping[str, Any]) -> Limit:
        return cls(
            accessibility,
            dict(meta["params"]),
            int(meta["scale"]),
            int(meta["seeds"]),
            bool(meta["converged"]),
            float(meta["change"]),
            float(meta["noise_floor"]),
            list(meta.get("rungs", [])),
        )


def rms_change(a: np.ndarray, b: np.ndarray, mask: np.ndarray) -> float:
    """RMS of a - b over the mask pixels where both are finite (NaN when there are none)."""
    both = mask & np.isfinite(a) & np.isfinite(b)
    if not np.any(both):
        return math.nan
    d = a[both].astype(np.float64) - b[both]
    return float(np.sqrt(np.mean(d * d)))


def converged_limit(
    cls: type[Method],
    params: Mapping[str, Any],
    render: Callable[[dict[str, Any]], np.ndarray],
    mask: np.ndarray,
    noise_floor: float,
) -> Limit:
    """The limit of ``params`` (resolved) for ``cls``; ``render(params)`` renders the pipeline once
    (the method with those parameters and the setting's post passes) and returns its image; ``mask``:
    the pixels the change is measured over (the scored pixels of the view)."""
    # the seeds that have an effect at the ladder's own sampling pattern (its jitter mode is the default)
    seeded = bool(cls.sample_seeds(cls.at_sample_scale(params, 1)))
    scale, seeds = 1, 1
    at = cls.at_sample_scale(params, scale)
    t0 = time.perf_counter()
    total = render(at).astype(np.float64)  # the sum of the rung's renders
    current = total
    rungs = [{"scale": scale, "seeds": seeds, "change": math.nan, "s": time.perf_counter() - t0}]
    converged, change = False, math.nan
    # no pixel to measure a change over (an empty view): no rung could converge, so climb none
    rungs_left = MAX_RUNGS if math.isfinite(noise_floor) and np.any(mask) else 0
    for _ in range(rungs_left):
        t0 = time.perf_counter()
        if cls.at_sample_scale(params, scale * 2) != at:
            scale, seeds = scale * 2, 1
            at = cls.at_sample_scale(params, scale)
            total = render(at).astype(np.float64)
            candidate = total
        elif seeded and seeds < MAX_SEEDS:
            # the mean over 2 x seeds renders: the rung's renders plus as many with the next seeds
            for k in range(seeds, 2 * seeds):
                total = total + render(cls.at_sample_scale(params, scale, seed=k))
            seeds *= 2
            candidate = total / seeds
        else:
            break  # the counts at their maximum, no seed left to average: not converged
        change = rms_change(candidate, current, mask)
        current = candidate
        rungs.append({"scale": scale, "seeds": seeds, "change": change, "s": time.perf_counter() - t0})
        if change < noise_floor:
            converged = True
            break
    image = current.astype(np.float32)
    return Limit(image, at, scale, seeds, converged, change, noise_floor, rungs)
