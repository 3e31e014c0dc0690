"""Pick the Mitsuba 3 variant for this machine: cuda where a GPU works, else llvm, else scalar."""

from __future__ import annotations

import functools
import os
import warnings

from aobench.errors import EnvironmentError_
from aobench.runtime.llvm import INSTALL_HINT, MIN_LLVM_MAJOR, find_libllvm, llvm_major

PREFERRED = ("cuda_ad_rgb", "llvm_ad_rgb", "scalar_rgb")
VARIANT_ENV = "AOBENCH_MITSUBA_VARIANT"  # forces a variant (docs/definition.md, "The path-traced reference")

SCALAR_REFUSED = (
    "aobench traces whole arrays of rays at once (the reference, its certification and the Mitsuba methods "
    "are written against drjit's JIT arrays); a scalar variant traces one ray per call and cannot run them: "
    "use a llvm_* or cuda_* variant"
)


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


def select_mitsuba_variant(allow_scalar: bool = False) -> str:
    """Set and return the Mitsuba variant: ``cuda_ad_rgb`` where a GPU works, else ``llvm_ad_rgb``.

    ``AOBENCH_MITSUBA_VARIANT`` forces one (check_forced_variant: a llvm_* or cuda_* variant of this
    build), read at every call. Without a libLLVM >= 16 this raises a clear error (drjit would otherwise
    abort the process) unless ``allow_scalar`` is true, in which case it falls back to ``scalar_rgb``
    with a :class:`SlowVariantWarning`.
    """
    return _select(os.environ.get(VARIANT_ENV) or None, allow_scalar)


@functools.cache
def _select(forced: str | None, allow_scalar: bool) -> str:
    if forced:
        _checked(forced)
    have_llvm = _ensure_llvm_path(allow_scalar or bool(forced))  # a forced one was checked

    import drjit as dr
    import mitsuba as mi

    available = set(mi.variants())
    if forced:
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
                stacklevel=3,
            )
        mi.set_variant(variant)
        return variant
    raise EnvironmentError_(f"no usable Mitsuba variant among {PREFERRED} (this build has {sorted(available)})")


@functools.cache
def _checked(forced: str) -> None:
    problem = _variant_problem(forced)
    if problem:
        raise EnvironmentError_(f"{VARIANT_ENV}={forced}: {problem}")


def _variant_problem(forced: str) -> str | None:
    if forced.startswith("scalar_"):
        return SCALAR_REFUSED
    # a llvm variant without a libLLVM >= 16 would make drjit abort the process: a clear error first
    _ensure_llvm_path(allow_scalar=not forced.startswith("llvm_"))

    import drjit as dr
    import mitsuba as mi

    usable = [v for v in mi.variants() if v.startswith(("llvm_", "cuda_"))]
    if forced not in usable:
        return f"not a variant of this Mitsuba build that aobench can run (those are {usable})"
    if forced.startswith("cuda_") and not dr.has_backend(dr.JitBackend.CUDA):
        return "drjit finds no usable CUDA device on this machine: use a llvm_* variant"
    return None


def check_forced_variant() -> str | None:
    """The variant ``AOBENCH_MITSUBA_VARIANT`` forces (None when it is unset), after checking that this
    Mitsuba build has it and aobench can run it: an EnvironmentError_ (exit 1) otherwise. Called where a
    verb starts (the experiment planner, the reference), so a bad value is one message before any work,
    not one failure per row; mitsuba is imported only when a variant is forced."""
    forced = os.environ.get(VARIANT_ENV)
    if not forced:
        return None
    _checked(forced)
    return forced
