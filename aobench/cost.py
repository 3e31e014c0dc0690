"""Cost that travels between machines: texture fetches per pixel, counted by the shader itself, and
the compiled shader's instruction count, beside the time (docs/timing.md, "Counted cost").

:func:`count_fetches` renders a GL screen method once more, untimed, in its fetch-counting build
(aobench/glsl/fetch_count.py): the method's own prepare, uniforms and textures, the same output,
and one counter per sampler written to extra outputs. :func:`shader_instructions` compiles the
method's timed source (not the counting build) to SPIR-V with glslang and counts the instructions in
its functions. :func:`cost_columns` gives a run row's columns (COST_COLUMNS), NaN with a stated
reason (``cost_note``) where a figure cannot be had.
"""

from __future__ import annotations

import functools
import json
import math
import shutil
import subprocess
import tempfile
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from aobench.glsl.fetch_count import COUNT_DEFINE, outputs, samplers
from aobench.results.contract import RUN_COLUMNS

COST_COLUMNS = {
    c: RUN_COLUMNS[c]
    for c in (
        "fetches_px_mean",
        "fetches_px_max",
        "fetches_px_depth",
        "fetches_px_normal",
        "fetches_px_textures",
        "shader_instructions",
        "shader_instructions_how",
        "cost_note",
    )
}
"""The run row's counted-cost columns, with their dtypes (declared in aobench/results/contract.py RUN_COLUMNS)."""

GLSLANG = "glslangValidator"
SPIRV_OPT = "spirv-opt"
_FUNCTION, _FUNCTION_END = 54, 56  # OpFunction, OpFunctionEnd (SPIR-V specification, 3.52.8)
_SPIRV_MAGIC = 0x07230203


class CostUnavailable(Exception):
    """A counted cost that cannot be had for this method or machine; the text says why."""


@dataclass(frozen=True)
class FetchCounts:
    """Per hit pixel: the fetches of each sampler, and of them all (``total``)."""

    per_sampler: dict[str, np.ndarray]  # sampler name -> (H, W) counts, rows top-first
    mask: np.ndarray  # the hit pixels

    @property
    def total(self) -> np.ndarray:
        return sum(self.per_sampler.values(), np.zeros(self.mask.shape, np.float64))

    def mean(self, sampler: str | None = None) -> float:
        a = self.total if sampler is None else self.per_sampler.get(sampler)
        if a is None or not self.mask.any():
            return math.nan
        return float(np.mean(a[self.mask]))

    def max(self) -> float:
        return float(np.max(self.total[self.mask])) if self.mask.any() else math.nan


def _source(method: Any, frame: Any, params: Mapping[str, Any]) -> str:
    """The method's fragment shader as compiled for ``frame`` and ``params`` (the timed build)."""
    return method.shader_source(method.source_dir() / method.shader, method.defines(frame, params))


def count_fetches(method: Any, frame: Any, params: Mapping[str, Any], source: str | None = None) -> FetchCounts:
    """The fetches per pixel of ``method`` (a GLScreenMethod) at resolved ``params`` on ``frame``,
    from one untimed render of its fetch-counting build; ``source``: its shader's source as compiled,
    when the caller has it."""
    from aobench.methods.screen_pass import GLScreenMethod
    from aobench.runtime.gl import release_gl

    if not isinstance(method, GLScreenMethod):
        raise CostUnavailable(f"{method.name!r} is not a GLSL screen pass: its fetches are not counted")
    if source is None:
        source = _source(method, frame, params)
    names = samplers(source)
    if not names:
        raise CostUnavailable(f"{method.name!r}'s shader declares no sampler2D")
    # the method's own prepare (its textures, uniforms, extra passes such as SAO's mip chain)
    # compiles the counting build
    with method.compiled_with({COUNT_DEFINE: None}):
        p = method.prepare(frame, params)
    ctx = frame.ctx
    try:
        if not hasattr(p, "fbo") or not hasattr(p, "target"):
            raise CostUnavailable(f"{method.name!r}'s pass is not a ScreenPass: its fetches are not counted")
        targets = [ctx.texture(frame.camera.resolution, 4, dtype="f4") for _ in range(outputs(len(names)))]
        fbo = ctx.framebuffer(color_attachments=[p.target, *targets])
        plain_fbo, p.fbo = p.fbo, fbo
        try:
            p.execute()
            p.finish()
            w, h = frame.camera.resolution
            counts = np.concatenate(
                [np.frombuffer(t.read(alignment=1), dtype="f4").reshape(h, w, 4)[::-1] for t in targets], axis=2
            )
        finally:
            p.fbo = plain_fbo
            release_gl(ctx, fbo, *targets)
    finally:
        p.release()
    per = {name: counts[:, :, i].astype(np.float64) for i, name in enumerate(names)}
    return FetchCounts(per, np.asarray(frame.gbuffer.mask, dtype=bool))


def spirv_function_instructions(words: np.ndarray) -> int:
    """The instructions between OpFunction and OpFunctionEnd (both counted) of a SPIR-V module:
    the code, without the declarations, types and decorations (SPIR-V specification, 2.3 and 2.4)."""
    if words.size < 5 or int(words[0]) != _SPIRV_MAGIC:
        raise CostUnavailable("not a SPIR-V module")
    i, count, inside = 5, 0, False
    while i < words.size:
        word = int(words[i])
        length, opcode = word >> 16, word & 0xFFFF
        if length == 0:
            raise CostUnavailable("a malformed SPIR-V module (an instruction of length 0)")
        inside = inside or opcode == _FUNCTION
        count += inside
        inside = inside and opcode != _FUNCTION_END
        i += length
    return count


@functools.lru_cache(maxsize=256)
def shader_instructions(source: str) -> tuple[int, str]:
    """SPIR-V instructions in the functions of fragment shader ``source``, and how they were counted.

    Mesa 22.3 as Debian builds it prints no NIR or LLVM statistics (NIR_DEBUG and GALLIVM_DEBUG are
    read by debug builds only; checked with NIR_DEBUG=print_fs on llvmpipe), so the count is of the
    same source compiled for OpenGL by glslang (``glslangValidator -G``) and, where spirv-tools is
    installed, optimised by ``spirv-opt -O`` (inlining, dead code removed, loops kept as written): a
    size that does not depend on the machine, not what a driver finally runs. Raises CostUnavailable
    without glslang or when it rejects the source. Kept per source: a sweep's seeds and views compile
    the same text."""
    glslang = shutil.which(GLSLANG)
    if glslang is None:
        raise CostUnavailable(
            f"{GLSLANG} is not installed (Debian: glslang-tools; tools/install-system-packages.sh), "
            "so shader_instructions is NaN"
        )
    with tempfile.TemporaryDirectory(prefix="aobench-spirv-") as tmp:
        src, spv, opt = Path(tmp, "shader.frag"), Path(tmp, "shader.spv"), Path(tmp, "opt.spv")
        src.write_text(source)
        # -G: OpenGL SPIR-V; --aml/--amb: locations and bindings for the loose uniforms GL allows
        run = subprocess.run(
            [glslang, "-G", "--aml", "--amb", "-S", "frag", "-o", str(spv), str(src)],
            capture_output=True,
            text=True,
            timeout=120,
        )
        if run.returncode != 0 or not spv.is_file():
            first = next((line for line in run.stdout.splitlines() if "ERROR" in line), run.stdout.strip()[:200])
            raise CostUnavailable(f"{GLSLANG} rejected the shader: {first}")
        how, path = "glslang", spv
        tool = shutil.which(SPIRV_OPT)
        if tool is not None:
            done = subprocess.run([tool, "-O", str(spv), "-o", str(opt)], capture_output=True, text=True, timeout=300)
            if done.returncode == 0 and opt.is_file():
                how, path = "spirv-opt -O", opt
        return spirv_function_instructions(np.fromfile(path, dtype="<u4")), how


def unavailable(reason: str) -> dict[str, Any]:
    """COST_COLUMNS all missing (NaN, None), ``cost_note`` saying why."""
    out: dict[str, Any] = {c: (None if dtype == "object" else math.nan) for c, dtype in COST_COLUMNS.items()}
    out["cost_note"] = reason
    return out


def cost_columns(method: Any, frame: Any, params: Mapping[str, Any]) -> dict[str, Any]:
    """COST_COLUMNS for one run of ``method``: counted fetches and the shader's instructions, each
    NaN where it cannot be had, ``cost_note`` saying why (a failure here never fails the run)."""
    from aobench.methods.screen_pass import GLScreenMethod

    out = unavailable("")
    notes = []
    source = _source(method, frame, params) if isinstance(method, GLScreenMethod) else None
    try:
        counts = count_fetches(method, frame, params, source)
        out["fetches_px_mean"] = counts.mean()
        out["fetches_px_max"] = counts.max()
        out["fetches_px_depth"] = counts.mean("u_view_depth")
        out["fetches_px_normal"] = counts.mean("u_view_normal")
        out["fetches_px_textures"] = json.dumps({n: counts.mean(n) for n in counts.per_sampler}, sort_keys=True)
    except CostUnavailable as exc:
        notes.append(str(exc))
    except Exception as exc:  # the counting build failed (a sampler passed as a function argument, say)
        notes.append(f"the fetch-counting build of {method.name!r} failed ({type(exc).__name__}: {exc})")
    if source is None:
        notes.append(f"{method.name!r} is not a GLSL screen pass: no shader to count")
    else:
        try:
            out["shader_instructions"], out["shader_instructions_how"] = shader_instructions(source)
        except CostUnavailable as exc:  # no glslang here
            notes.append(str(exc))
    out["cost_note"] = "; ".join(notes) or None
    return out
