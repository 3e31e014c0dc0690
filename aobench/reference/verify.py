"""Check a reference against a second one: a per-pixel z-test and two image-wide tests.

The two references are of one view and one definition: a second seed of the same estimator
(``aobench reference --verify``) or a reference from anywhere else stored in the same format
(``aobench reference --compare A.npz B.npz``, the way to check a reference against another
renderer). d = a - b on the pixels hit in both; v = se_a^2 + se_b^2 (docs/definition.md,
"Checking a reference").

1. **Per-pixel** (unchanged): |d| <= z_c sqrt(v) with z_c Sidak's correction of ``alpha`` over
   the n hit pixels, 1 - (1 - alpha)^(1/n), so that when every standard error is honest all n
   pixels accept together with probability 1 - alpha; it passes when at least ``MIN_ACCEPTED``
   of them accept, which tolerates the few pixels a non-watertight ray-triangle test moves by a
   sample. Certified pixels (standard error 0 in both) accept when both read the same value.
   Corrected for n tests it has no power against a bias that every pixel shares but that is
   small beside one pixel's noise: a radius 10% too large passes it.
2. **Mean difference**: Z = mean(d) / (s_d / sqrt(n)), s_d the *measured* spread of d over the
   pixels hit in both (a paired t-test over pixels, p from Student's t with n - 1 degrees of
   freedom). Pixels are independent (every pixel's sample sequence has its own rotation:
   aobench/reference/sampling.py), so Z has its nominal size whatever the stored standard errors
   are; pixels both read exactly (d = 0) leave Z as it is.
3. **Chi-square of z^2**: X = sum of z_i^2 over the pixels whose variance was measured in at
   least one reference (a standard error from the spread of pass means, not the Jeffreys floor
   nor 0), each z = d / sqrt(v) first mapped to the normal quantile of its Student-t
   probability. The stored standard error is an estimate from P pass means, so z is Student-t,
   not normal (Welch 1947: dof (va + vb)^2 / (va^2 / (Pa - 1) + vb^2 / (Pb - 1))); unmapped, with
   16 passes E z^2 = 1.07 and X drifts by 0.07 n, many times its spread sqrt(2 n). Pixels whose
   standard errors are both the floor (their passes all agreed: no occluder seen, both read 1)
   or 0 carry no measured variance; they are what made the raw z spread 0.76 and are left out.
   Where only one side is the floor (it saw no occluder, the other did), the floor overstates
   that side's variance (measured E z^2 0.002 to 0.11 there): those pixels lean X conservative
   but keep its power where a larger R first reaches geometry the smaller one never saw.
   X is compared with chi-square(m), one-sided (more spread than the noise explains).

The reference passes when all three do; the image-wide tests run at ``IMAGE_ALPHA`` each, so a
correct reference fails either with probability at most 2 IMAGE_ALPHA.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass
from pathlib import Path
from statistics import NormalDist
from typing import Any

import numpy as np

from aobench.errors import UserError

ALPHA = 0.01
MIN_ACCEPTED = 0.9975
IMAGE_ALPHA = 0.001
"""Level of each image-wide test (mean difference, chi-square): 2 x 0.001 for both together."""
FLOOR_RTOL = 1e-5
"""A stored standard error within this of the Jeffreys floor is the floor (float32 storage)."""


@dataclass(frozen=True)
class Estimate:
    """What the tests read from a reference: per-pixel arrays (H x W, rows top-first) and its passes
    (``None`` where unknown, e.g. another renderer's file: its standard errors are then taken as exact)."""

    accessibility: np.ndarray
    stderr: np.ndarray
    mask: np.ndarray
    passes: int | None = None
    spp_per_pass: int | None = None

    @classmethod
    def of(cls, ref) -> Estimate:
        """From a ReferenceResult, a HeightfieldResult or an Estimate."""
        if isinstance(ref, Estimate):
            return ref
        return cls(
            ref.accessibility, ref.stderr, ref.mask, getattr(ref, "passes", None), getattr(ref, "spp_per_pass", None)
        )


def jeffreys_floor(samples: int) -> float:
    """The standard error a pixel gets when all its pass means agree (aobench/reference/integrator.py,
    _stderr): the standard deviation of Beta(1/2, N + 1/2)."""
    a, b = 0.5, samples + 0.5
    return math.sqrt(a * b / ((a + b) ** 2 * (a + b + 1)))


def _measured_variance(e: Estimate, se: np.ndarray) -> tuple[np.ndarray, float]:
    """(bool per pixel: its standard error comes from the spread of pass means, its dof P - 1)."""
    if e.passes is None or e.spp_per_pass is None or e.passes < 2:
        return se > 0, math.inf
    floor = jeffreys_floor(e.passes * e.spp_per_pass)
    return (se > 0) & ~np.isclose(se, floor, rtol=FLOOR_RTOL, atol=0.0), float(e.passes - 1)


def per_pixel_test(a: Estimate, b: Estimate, alpha: float = ALPHA, min_accepted: float = MIN_ACCEPTED) -> dict:
    """Test 1 of the module docstring."""
    mask = a.mask | b.mask
    n = int(mask.sum())
    if n == 0:
        return {
            "alpha": alpha,
            "pixels": 0,
            "accepted_fraction": 1.0,
            "min_accepted_fraction": min_accepted,
            "passed": True,
        }
    both = a.mask & b.mask
    diff = np.abs(a.accessibility.astype(np.float64) - b.accessibility)[both]
    se = np.hypot(a.stderr.astype(np.float64), b.stderr)[both]
    per_pixel = -np.expm1(np.log1p(-alpha) / n)  # 1 - (1 - alpha)^(1/n), accurate for large n
    z_critical = NormalDist().inv_cdf(1.0 - per_pixel / 2.0)
    accepted = np.where(se > 0, diff <= z_critical * se, diff == 0)  # a pixel hit in one only rejects
    fraction = float(accepted.sum()) / n
    return {
        "alpha": alpha,
        "per_pixel_alpha": float(per_pixel),
        "z_critical": z_critical,
        "pixels": n,
        "accepted_fraction": fraction,
        "min_accepted_fraction": min_accepted,
        "passed": bool(fraction >= min_accepted),
    }


def image_tests(a: Estimate, b: Estimate, alpha: float = IMAGE_ALPHA) -> dict:
    """Tests 2 and 3 of the module docstring, each at level ``alpha``."""
    from scipy import special, stats

    both = a.mask & b.mask
    d = (a.accessibility.astype(np.float64) - b.accessibility)[both]
    n = d.size
    out: dict[str, Any] = {"image_alpha": alpha, "image_pixels": n}
    if n >= 2:
        mean = float(d.mean())
        spread = float(d.std(ddof=1))
        z = mean / (spread / math.sqrt(n)) if spread > 0 else (0.0 if mean == 0 else math.copysign(math.inf, mean))
        p_mean = float(2 * stats.t.sf(abs(z), n - 1))
    else:
        mean, spread, z, p_mean = (float(d.mean()) if n else 0.0), 0.0, 0.0, 1.0
    out |= {"mean_difference": mean, "difference_spread": spread, "mean_z": z, "mean_p": p_mean}
    out["mean_passed"] = bool(p_mean >= alpha)

    measured_a, dof_a = _measured_variance(a, a.stderr.astype(np.float64))
    measured_b, dof_b = _measured_variance(b, b.stderr.astype(np.float64))
    ma, mb = measured_a[both], measured_b[both]
    keep = ma | mb
    ma, mb = ma[keep], mb[keep]
    va, vb = (a.stderr.astype(np.float64)[both][keep]) ** 2, (b.stderr.astype(np.float64)[both][keep]) ** 2
    # Welch-Satterthwaite; a floor (or 0, or a file without passes) counts as known: inf, the normal
    with np.errstate(divide="ignore"):
        dof = (va + vb) ** 2 / (np.where(ma, va**2 / dof_a, 0.0) + np.where(mb, vb**2 / dof_b, 0.0))
    z_abs = np.abs(d[keep]) / np.sqrt(va + vb)
    log_tail = np.where(np.isfinite(dof), stats.t.logsf(z_abs, np.minimum(dof, 1e300)), stats.norm.logsf(z_abs))
    q = -special.ndtri_exp(log_tail)  # the normal quantile of the same tail probability, exact far out
    m = int(keep.sum())
    chi2 = float(np.sum(q**2))
    p_chi2 = float(stats.chi2.sf(chi2, m)) if m else 1.0
    out |= {
        "chi2": chi2,
        "chi2_pixels": m,
        "chi2_p": p_chi2,
        "z_rms": math.sqrt(chi2 / m) if m else None,
        "chi2_passed": bool(p_chi2 >= alpha),
    }
    return out


def verify_reference(
    a, b, alpha: float = ALPHA, min_accepted: float = MIN_ACCEPTED, image_alpha: float = IMAGE_ALPHA
) -> dict:
    """All three tests of reference ``a`` against ``b`` (of one view and definition): the per-pixel
    verdict's keys (``alpha``, ``accepted_fraction``, ...), the image-wide ones (``mean_z``,
    ``mean_p``, ``chi2``, ``chi2_p``, ...), ``per_pixel_passed`` and ``passed`` (all three)."""
    ea, eb = Estimate.of(a), Estimate.of(b)
    pixel = per_pixel_test(ea, eb, alpha, min_accepted)
    image = image_tests(ea, eb, image_alpha)
    passed = pixel["passed"] and image["mean_passed"] and image["chi2_passed"]
    return {**pixel, "per_pixel_passed": pixel["passed"], **image, "passed": bool(passed)}


def verdict_text(verdict: dict) -> str:
    """The verdict in two lines, as `aobench reference --verify` and `--compare` print it."""
    v = verdict

    def ok(flag: bool) -> str:
        return "ok" if flag else "FAILS"

    return (
        f"{100 * v['accepted_fraction']:.2f}% of {v['pixels']} hit pixels accept (alpha {v['alpha']:g}, Sidak: |z| <= "
        f"{v.get('z_critical', float('nan')):.2f}; {100 * v['min_accepted_fraction']:.2f}% needed: "
        f"{ok(v['per_pixel_passed'])}); image-wide at alpha {v['image_alpha']:g} each: mean difference "
        f"{v['mean_difference']:+.2e}, z {v['mean_z']:+.2f}, p {v['mean_p']:.2g} ({ok(v['mean_passed'])}); "
        f"chi-square {v['chi2']:.0f} over {v['chi2_pixels']} pixels, p {v['chi2_p']:.2g} ({ok(v['chi2_passed'])}): "
        + ("passed" if v["passed"] else "FAILED")
    )


# ---------------------------------------------------------------- two stored references


def _stored(path: Path) -> tuple[Estimate, dict]:
    from aobench.reference.store import load_reference

    data = load_reference(path)
    meta = data["metadata"]
    passes, spp_per_pass = meta.get("passes"), meta.get("spp_per_pass")
    estimate = Estimate(
        data["accessibility"],
        data["stderr"],
        data["mask"].astype(bool),
        passes if isinstance(passes, int) else None,
        spp_per_pass if isinstance(spp_per_pass, int) else None,
    )
    return estimate, meta


def _what_is_estimated(meta: dict) -> dict:
    """The definition and, for a height-field reference, its thickness and border: what must agree."""
    out = {"definition": meta.get("definition")}
    if meta.get("reference_kind") is not None:
        out |= {k: meta.get(k) for k in ("reference_kind", "thickness", "border")}
    return out


def compare_reference_files(
    path_a: str | Path,
    path_b: str | Path,
    alpha: float = ALPHA,
    min_accepted: float = MIN_ACCEPTED,
    image_alpha: float = IMAGE_ALPHA,
) -> dict:
    """verify_reference of two reference files; UserError when they differ in resolution or in
    what they estimate (definition; thickness and border of a height-field reference)."""
    path_a, path_b = Path(path_a), Path(path_b)
    a, meta_a = _stored(path_a)
    b, meta_b = _stored(path_b)
    if a.mask.shape != b.mask.shape:
        (ha, wa), (hb, wb) = a.mask.shape, b.mask.shape
        raise UserError(
            f"--compare: {path_a} is {wa}x{ha} but {path_b} is {wb}x{hb}: references of different resolution"
        )
    what_a, what_b = _what_is_estimated(meta_a), _what_is_estimated(meta_b)
    if what_a != what_b:
        raise UserError(
            f"--compare: {path_a} and {path_b} estimate different things ({json.dumps(what_a)} against "
            f"{json.dumps(what_b)}): references of different definition"
        )
    verdict = verify_reference(a, b, alpha, min_accepted, image_alpha)
    return {**verdict, "references": [str(path_a), str(path_b)]}
