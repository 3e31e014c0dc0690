"""Pick the Mitsuba 3 variant for this machine: cuda where a GPU works, else llvm, else scalar."""

from __future__ import annotations

import functools
import os
import warnings

from aobench.errors import EnvironmentError_
from aobench.runtime.llvm import INSTALL_HINT, MIN_LLVM_MAJOR, find_libllvm, llvm_major

PREFERRED = ("cuda_ad_rgb", "llvm_ad_rgb", "scalar_rgb")
VARIANT_ENV = "AOBENCH_MITSUBA_VARIANT"  # forces a variant (README "The AO definition and the ground truth")


class SlowVariantWarning(UserWarning):
    """Mitsuba fell back to the scalar variant (about 100x slower than llvm)."""


def _ensure_llvm_path(allow_scalar: bool) -> bool:
    """Point DRJIT_LIBLLVM_PATH at a libLLVM >= 16 before drjit is imported; False if there is none."""
    current = os.environ.get("DRJIT_LIBLLVM_PATH")
    if current and os.path.isfile(current) and (llvm_major(current) or MIN_LLVM_MAJOR) >= MIN_LLVM_MAJOR:
        return True
    path = find_libllvm()
    if path is None:
        if current:
            # drjit would load this too-old library and abort the process: hide it.
            del os.environ["DRJIT_LIBLLVM_PATH"]
        if not allow_scalar:
            raise EnvironmentError_(
                f"Mitsuba's llvm variant needs libLLVM >= {MIN_LLVM_MAJOR} and none was found"
                + (f" (DRJIT_LIBLLVM_PATH={current} is unusable)" if current else "")
                + f"; {INSTALL_HINT}, or set DRJIT_LIBLLVM_PATH to its libLLVM-*.so"
            )
        return False
    os.environ["DRJIT_LIBLLVM_PATH"] = path
    return True


@functools.cache
def select_mitsuba_variant(allow_scalar: bool = False) -> str:
    """Set and return the Mitsuba variant: ``cuda_ad_rgb`` where a GPU works, else ``llvm_ad_rgb``.

    ``AOBENCH_MITSUBA_VARIANT`` forces one. Without a libLLVM >= 16 this raises a clear
    error (drjit would otherwise abort the process) unless ``allow_scalar`` is true, in
    which case it falls back to ``scalar_rgb`` with a :class:`SlowVariantWarning`.
    """
    forced = os.environ.get(VARIANT_ENV)
    have_llvm = _ensure_llvm_path(allow_scalar or (forced or "").startswith("scalar"))

    import drjit as dr
    import mitsuba as mi

    available = set(mi.variants())
    if forced:
        if forced not in available:
            raise EnvironmentError_(
                f"{VARIANT_ENV}={forced} is not in this Mitsuba build ({sorted(available)})"
            )
        mi.set_variant(forced)
        return forced
    for variant in PREFERRED:
        if variant not in available:
            continue
        if variant.startswith("cuda") and not dr.has_backend(dr.JitBackend.CUDA):
            continue
        if variant.startswith("llvm") and not (have_llvm and dr.has_backend(dr.JitBackend.LLVM)):
            continue
        if variant.startswith("scalar"):
            warnings.warn(
                "Mitsuba runs the scalar_rgb variant, about 100x slower than llvm_ad_rgb; "
                f"{INSTALL_HINT} to get the llvm variant",
                SlowVariantWarning,
                stacklevel=2,
            )
        mi.set_variant(variant)
        return variant
    raise EnvironmentError_(f"no usable Mitsuba variant among {PREFERRED} (this build has {sorted(available)})")
