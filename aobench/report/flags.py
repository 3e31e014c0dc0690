"""What a reader must know before trusting a time: a run whose machine was busy, a row whose
interval is wide, times from different renderers side by side, and two runs whose machines ran at
different speeds (docs/timing.md, "Timing": the calibration kernel, the median's 95% interval, rel_ci).

Each check returns plain text (or None) that the report puts in a warning box beside the numbers.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

# DEFAULT_REL_CI: the protocol's default (docs/timing.md): a run folder whose experiment omits it used this
from aobench.timing import DEFAULT_REL_CI, median_ci

# Two runs' calibration kernels agree when their ratio's 95% interval reaches within this of 1: the
# same 10% the runner allows the kernel to spread within one run before it calls the run unreliable.
DRIFT_TOLERANCE = 0.10

SOFTWARE_RENDERERS = ("llvmpipe", "softpipe", "swrast", "llvm_", "scalar_")


def rel_ci(spec: dict) -> float:
    value = (spec.get("timing") or {}).get("rel_ci", DEFAULT_REL_CI)
    return float(value) if isinstance(value, int | float) and not isinstance(value, bool) else DEFAULT_REL_CI


def unreliable_run(manifest: dict) -> str | None:
    """'timings unreliable: the machine was busy' with the numbers, when the manifest says so."""
    cal = manifest.get("calibration") or {}
    if not cal.get("unreliable"):
        return None
    parts = [
        f"the calibration kernel spread {cal.get('spread', math.nan):.0%} over {cal.get('tasks', '?')} tasks "
        f"({_ms(cal.get('min_ms'))} to {_ms(cal.get('max_ms'))}, median {_ms(cal.get('median_ms'))}; spread: "
        + (f"(p90 - p10) / median with p10 {_ms(cal['p10_ms'])} and p90 {_ms(cal['p90_ms'])}" if "p10_ms" in cal else "(max - min) / median")
        + "; the runner allows 10%)"
    ]
    before, after = manifest.get("load_avg_before"), manifest.get("load_avg_after")
    if before is not None or after is not None:
        parts.append(f"1-minute load average {_num(before)} before the run and {_num(after)} after it")
    return "timings unreliable: the machine was busy (" + "; ".join(parts) + ")"


def _ms(value) -> str:
    return f"{value:.3g} ms" if isinstance(value, int | float) and math.isfinite(value) else "? ms"


def _num(value) -> str:
    return f"{value:.2f}" if isinstance(value, int | float) and math.isfinite(value) else "?"


def relative_half_width(rows) -> np.ndarray:
    """Per row: the wider side of the median's 95% interval over the median (NaN without one)."""
    median = rows["time_ms_median"].to_numpy(float)
    low = rows["time_ms_ci_low"].to_numpy(float) if "time_ms_ci_low" in rows else np.full(len(rows), np.nan)
    high = rows["time_ms_ci_high"].to_numpy(float) if "time_ms_ci_high" in rows else np.full(len(rows), np.nan)
    with np.errstate(invalid="ignore", divide="ignore"):
        return np.maximum(median - low, high - median) / median


def wide_rows(rows, limit: float):
    """The rows whose interval's half-width exceeds ``limit`` of the median, with that half-width."""
    width = relative_half_width(rows)
    wide = np.isfinite(width) & (width > limit)
    return rows[wide], width[wide]


# ---------------------------------------------------------------------------------------------------
# Renderers
# ---------------------------------------------------------------------------------------------------


def renderer_groups(rows) -> dict[str, list[str]]:
    """renderer -> the methods timed on it, in order of appearance."""
    out: dict[str, list[str]] = {}
    if "renderer" not in rows:
        return out
    for method, renderer in zip(rows["method"], rows["renderer"], strict=True):
        if renderer is None or (isinstance(renderer, float) and math.isnan(renderer)):
            continue
        methods = out.setdefault(str(renderer), [])
        if method not in methods:
            methods.append(method)
    return out


def renderer_warning(rows) -> str | None:
    """When the rows' times come from more than one renderer: that their ratios compare renderers."""
    groups = renderer_groups(rows)
    if len(groups) < 2:
        return None
    which = "; ".join(f"{', '.join(methods)} on {renderer}" for renderer, methods in groups.items())
    text = f"these times compare renderers, not algorithms: {which}."
    if all(any(s in r.lower() for s in SOFTWARE_RENDERERS) for r in groups):
        text += (
            " On this CPU-only machine both are software renderers sharing the same cores (a rasterizer and "
            "a ray tracer): a time ratio says how they compare here, not how the methods would on a GPU."
        )
    return text


# ---------------------------------------------------------------------------------------------------
# Two runs: did their machines run at the same speed?
# ---------------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class Drift:
    """B's calibration kernel time over A's, with its 95% interval."""

    ratio: float
    low: float
    high: float
    basis: str  # what the ratio was taken over

    @property
    def known(self) -> bool:
        return all(math.isfinite(v) for v in (self.ratio, self.low, self.high))

    @property
    def flagged(self) -> bool:
        """The interval lies beyond DRIFT_TOLERANCE of 1: the machines ran at different speeds."""
        return self.known and (self.low > 1 + DRIFT_TOLERANCE or self.high < 1 / (1 + DRIFT_TOLERANCE))

    def text(self) -> str:
        if not self.known:
            return f"the calibration kernels do not compare ({self.basis})"
        return (
            f"B's calibration kernel took {self.ratio:.3g}x [{self.low:.3g}, {self.high:.3g}] A's time ({self.basis})"
        )


def calibration_drift(rows_a, rows_b, key: list[str]) -> Drift:
    """B's calibration_ms over A's. Over the settings both runs timed (matched by ``key``): the
    median of the per-setting ratios and its bootstrap interval, so a setting B reused from the
    same cache entry (the very same measurement) gives exactly 1. Without two such settings: the
    ratio of the runs' medians, its interval from the two medians' intervals."""
    import pandas as pd

    if "calibration_ms" not in rows_a or "calibration_ms" not in rows_b:
        return Drift(math.nan, math.nan, math.nan, "a run has no calibration_ms column")
    merged = pd.merge(rows_a[[*key, "calibration_ms"]], rows_b[[*key, "calibration_ms"]], on=key, suffixes=("_a", "_b"))
    ca, cb = merged["calibration_ms_a"].to_numpy(float), merged["calibration_ms_b"].to_numpy(float)
    usable = np.isfinite(ca) & np.isfinite(cb) & (ca > 0) & (cb > 0)
    if usable.sum() >= 2:
        ratios = cb[usable] / ca[usable]
        low, high = median_ci(list(ratios))
        return Drift(
            float(np.median(ratios)), low, high, f"median over the {int(usable.sum())} settings both runs timed"
        )
    va = rows_a["calibration_ms"].to_numpy(float)
    vb = rows_b["calibration_ms"].to_numpy(float)
    va, vb = va[np.isfinite(va) & (va > 0)], vb[np.isfinite(vb) & (vb > 0)]
    if not len(va) or not len(vb):
        return Drift(math.nan, math.nan, math.nan, "a run has no calibration times")
    lo_a, hi_a = median_ci(list(va))
    lo_b, hi_b = median_ci(list(vb))
    return Drift(
        float(np.median(vb) / np.median(va)), lo_b / hi_a, hi_b / lo_a, "ratio of the runs' medians over all their rows"
    )


def calibration_text(tag: str, manifest: dict) -> str:
    cal = manifest.get("calibration") or {}
    if not cal.get("tasks"):
        return f"{tag}: no task timed in this run (every row cached, or a run folder from before calibration)"
    return (
        f"{tag}: calibration kernel median {_ms(cal.get('median_ms'))} ({_ms(cal.get('min_ms'))} to "
        f"{_ms(cal.get('max_ms'))} over {cal.get('tasks')} tasks, spread {cal.get('spread', math.nan):.0%})"
    )
