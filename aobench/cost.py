"""Cost that travels between machines: texture fetches per pixel, counted by the shader itself, and
the compiled shaders' instruction count, beside the time (docs/timing.md, "Counted cost").

:func:`count_fetches` renders a GL screen method once more, untimed, in its fetch-counting build
(aobench/glsl/fetch_count.py): the method's own prepare, uniforms and textures, the same output,
and one counter per sampler written to extra outputs; then each post pass of the pipeline on that
output, every draw of it in its own counting build, so a pipeline row counts what all its passes
read. A pass that runs more than its fragment draw (SAO's depth MIP chain, compute dispatches)
counts those reads through :meth:`extra_reads` where it has one, and is named in ``cost_note``
where it has not. :func:`shader_instructions` compiles a timed source (not the counting build) to
SPIR-V with glslang and counts the instructions in its functions. :func:`cost_columns` gives a
run row's columns (COST_COLUMNS), NaN with a stated reason (``cost_note``) where a figure cannot
be had.
"""

from __future__ import annotations

import functools
import json
import math
import shutil
import subprocess
import tempfile
from collections.abc import Mapping, Sequence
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


STAGE = ": "
"""Between a stage and a sampler in a pipeline's counter names: ``bilateral: u_source`` is the post pass
bilateral's reads of its source; the method's own samplers have no stage."""


@dataclass(frozen=True)
class FetchCounts:
    """Per hit pixel: the fetches of each sampler, and of them all (``total``); ``uncounted``: the
    passes whose reads are not in them, each with why."""

    per_sampler: dict[str, np.ndarray]  # sampler name (``stage: sampler`` past the method) -> (H, W), rows top-first
    mask: np.ndarray  # the hit pixels
    uncounted: tuple[str, ...] = ()
    others: tuple[str, ...] = ()  # the passes that run programs besides their fragment draws (SAO's chain)
    stages: tuple[str, ...] = ()  # the post passes added (:meth:`then`), in order

    def method_only(self) -> FetchCounts:
        """The method's own counts, without the post passes' (its extra passes', SAO's chain, kept)."""
        prefixes = tuple(f"{stage}{STAGE}" for stage in self.stages)
        per = {k: a for k, a in self.per_sampler.items() if not (prefixes and k.startswith(prefixes))}
        return FetchCounts(per, self.mask)

    @property
    def total(self) -> np.ndarray:
        return sum(self.per_sampler.values(), np.zeros(self.mask.shape, np.float64))

    def mean(self, sampler: str | None = None) -> float:
        """The mean over hit pixels of every fetch, or of those of ``sampler`` in every stage (the
        method's ``u_view_depth`` and a post pass's ``bilateral: u_view_depth`` alike)."""
        if not self.mask.any():
            return math.nan
        if sampler is None:
            return float(np.mean(self.total[self.mask]))
        found = [a for k, a in self.per_sampler.items() if k == sampler or k.endswith(STAGE + sampler)]
        return float(sum(np.mean(a[self.mask]) for a in found)) if found else math.nan

    def max(self) -> float:
        return float(np.max(self.total[self.mask])) if self.mask.any() else math.nan

    def by_counter(self) -> dict[str, float]:
        """The mean over hit pixels of each counter as named (a post pass's apart from the method's)."""
        return {n: float(np.mean(a[self.mask])) if self.mask.any() else math.nan for n, a in self.per_sampler.items()}

    def then(self, stage: str, other: FetchCounts) -> FetchCounts:
        """These counts and a later stage's (its samplers named ``stage: sampler``), added per pixel."""
        per = dict(self.per_sampler)
        for name, a in other.per_sampler.items():
            key = f"{stage}{STAGE}{name}"
            per[key] = per[key] + a if key in per else a
        return FetchCounts(
            per,
            self.mask,
            (*self.uncounted, *other.uncounted),
            (*self.others, *other.others),
            (*self.stages, stage),
        )


def _source(method: Any, frame: Any, params: Mapping[str, Any], extra: Mapping[str, object] | None = None) -> str:
    """The method's fragment shader as compiled for ``frame`` and ``params`` (the timed build), with a
    draw's ``extra`` defines (a post pass's, :meth:`PostPass.draws`)."""
    return method.shader_source(method.source_dir() / method.shader, {**method.defines(frame, params), **(extra or {})})


def _draws(method: Any, params: Mapping[str, Any]) -> list[dict[str, object]]:
    """The extra defines of each draw of a pass: a post pass's draws, one plain draw otherwise."""
    draws = getattr(method, "draws", None)
    return list(draws(params)) if draws is not None and getattr(method, "kind", None) == "post" else [{}]


def _counted(ctx, frame: Any, target: Any, n_samplers: int, run) -> np.ndarray:
    """Run ``run(fbo)`` into a framebuffer of ``target`` and the counters' outputs; the counts, (H, W, k)."""
    from aobench.runtime.gl import release_gl

    targets = [ctx.texture(frame.camera.resolution, 4, dtype="f4") for _ in range(outputs(n_samplers))]
    fbo = ctx.framebuffer(color_attachments=[target, *targets])
    try:
        run(fbo)
        ctx.finish()
        w, h = frame.camera.resolution
        return np.concatenate(
            [np.frombuffer(t.read(alignment=1), dtype="f4").reshape(h, w, 4)[::-1] for t in targets], axis=2
        )
    finally:
        release_gl(ctx, fbo, *targets)


def _extra(p: Any, method: Any, mask: np.ndarray, base: type | None) -> tuple[dict[str, np.ndarray], tuple[str, ...]]:
    """The reads of what a pass runs besides its counted draws (``p.extra_reads()``: texels read per
    frame, by name), spread evenly over the hit pixels, so that the mean stays the frame's reads per
    hit pixel; or why they are not counted: a pass whose ``execute`` is not ``base``'s may dispatch
    more. ``base`` None: a post pass, whose extra draws are its ``draws`` (counted) by the plugin
    contract (aobench/methods/post.py), its own execute only binding more textures (a temporal pass's
    history, which its fragment shader's fetches count)."""
    reads = getattr(p, "extra_reads", None)
    if reads is not None:
        hits = int(mask.sum())
        per = {}
        for name, texels in reads().items():
            a = np.zeros(mask.shape, np.float64)
            a[mask] = float(texels) / hits if hits else 0.0
            per[name] = a
        return per, ()
    if base is not None and type(p).execute is not getattr(base, "execute", None):
        return {}, (
            f"{method.name!r}'s pass ({type(p).__name__}.execute) may run draws or dispatches besides its "
            "fragment shader, and says nothing of their reads: those are not counted",
        )
    return {}, ()


def _count_method(method: Any, frame: Any, params: Mapping[str, Any], source: str) -> tuple[FetchCounts, Any]:
    """The method's own pass in its counting build, run once: its counts, and the pass (its output in
    ``texture``, for a post pass to read; the caller releases it)."""
    from aobench.methods.screen_pass import ScreenPass

    names = samplers(source)
    if not names:
        raise CostUnavailable(f"{method.name!r}'s shader declares no sampler2D")
    # the method's own prepare (its textures, uniforms, extra passes such as SAO's mip chain)
    # compiles the counting build
    with method.compiled_with({COUNT_DEFINE: None}):
        p = method.prepare(frame, params)
    try:
        if not hasattr(p, "fbo") or not hasattr(p, "target"):
            raise CostUnavailable(f"{method.name!r}'s pass is not a ScreenPass: its fetches are not counted")

        def run(fbo):
            plain_fbo, p.fbo = p.fbo, fbo
            try:
                p.execute()
            finally:
                p.fbo = plain_fbo

        counts = _counted(frame.ctx, frame, p.target, len(names), run)
    except BaseException:
        p.release()
        raise
    mask = np.asarray(frame.gbuffer.mask, dtype=bool)
    per = {name: counts[:, :, i].astype(np.float64) for i, name in enumerate(names)}
    extra, uncounted = _extra(p, method, mask, ScreenPass)
    others = (method.name,) if extra or uncounted else ()
    return FetchCounts({**per, **extra}, mask, uncounted, others), p


def _count_post(post: Any, frame: Any, params: Mapping[str, Any]) -> tuple[FetchCounts, Any]:
    """A post pass on ``frame.source``, each of its draws in its counting build on the previous draw's
    output (:class:`aobench.methods.post.PostScreenPass`): its counts, its draws summed, and the pass."""
    from aobench.methods.post import PostScreenPass

    draws = _draws(post, params)
    names = [samplers(_source(post, frame, params, extra)) for extra in draws]
    mask = np.asarray(frame.gbuffer.mask, dtype=bool)
    with post.compiled_with({COUNT_DEFINE: None}):
        p = post.prepare(frame, params)
    try:
        if not isinstance(p, PostScreenPass) or len(p.draws) != len(draws):
            return FetchCounts(
                {}, mask, (f"post pass {post.name!r} is not a PostScreenPass: its fetches are not counted",)
            ), p
        every, fbos, source = list(p.draws), p.fbos, p.source
        per: dict[str, np.ndarray] = {}
        try:
            for i, ((vao, target), found) in enumerate(zip(every, names, strict=True)):
                if not found:
                    continue
                # one draw at a time through the pass's own execute (its bindings, a temporal pass's
                # history), reading what the draw before it wrote
                p.source = source if i == 0 else p.targets[every[i - 1][1]]

                def run(fbo, vao=vao):
                    p.draws, p.fbos = [(vao, 0)], [fbo]
                    p.execute()

                counts = _counted(frame.ctx, frame, p.targets[target], len(found), run)
                for k, name in enumerate(found):
                    a = counts[:, :, k].astype(np.float64)
                    per[name] = per[name] + a if name in per else a
        finally:
            p.draws, p.fbos, p.source = every, fbos, source
    except BaseException:
        p.release()
        raise
    extra, uncounted = _extra(p, post, mask, None)
    others = (post.name,) if extra or uncounted else ()
    return FetchCounts({**per, **extra}, mask, uncounted, others), p


def count_fetches(
    method: Any,
    frame: Any,
    params: Mapping[str, Any],
    source: str | None = None,
    post: Sequence[tuple[Any, Mapping[str, Any]]] = (),
) -> FetchCounts:
    """The fetches per pixel of ``method`` (a GLScreenMethod) at resolved ``params`` on ``frame``,
    from one untimed render of its fetch-counting build; ``source``: its shader's source as compiled,
    when the caller has it. ``post``: the pipeline's post passes (instance, resolved params), each
    counted on the output before it: the counts are then the pipeline's, a post pass's samplers named
    ``name: sampler`` (``name#2`` for its second use)."""
    from aobench.methods.screen_pass import GLScreenMethod

    if not isinstance(method, GLScreenMethod):
        raise CostUnavailable(f"{method.name!r} is not a GLSL screen pass: its fetches are not counted")
    if source is None:
        source = _source(method, frame, params)
    counts, p = _count_method(method, frame, params, source)
    passes, upstream, stages = [p], frame.source, []
    try:
        for post_method, post_params in post:
            frame.source = passes[-1].texture
            stage = post_method.name
            stages.append(stage)
            if stages.count(stage) > 1:
                stage = f"{stage}#{stages.count(stage)}"
            if frame.source is None or not isinstance(post_method, GLScreenMethod):
                counts = counts.then(stage, FetchCounts({}, counts.mask, (f"post pass {stage!r}: not counted",)))
                break
            try:
                found, q = _count_post(post_method, frame, post_params)
            except Exception as exc:  # its counting build failed: the pipeline's counts stop here, said
                note = f"post pass {stage!r}: its fetch-counting build failed ({type(exc).__name__}: {exc})"
                counts = counts.then(stage, FetchCounts({}, counts.mask, (note,)))
                break
            passes.append(q)
            counts = counts.then(stage, found)
    finally:
        frame.source = upstream
        for q in reversed(passes):
            q.release()
    return counts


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


def cost_columns(
    method: Any, frame: Any, params: Mapping[str, Any], post: Sequence[tuple[Any, Mapping[str, Any]]] = ()
) -> dict[str, Any]:
    """COST_COLUMNS for one run of ``method``: counted fetches and the shader's instructions, each
    NaN where it cannot be had, ``cost_note`` saying why (a failure here never fails the run).

    ``post``: the pipeline's post passes (instance, resolved params): the row is then the pipeline's,
    its fetches every pass's (:func:`count_fetches`) and its instructions the sum over every
    fragment program a pixel runs (the method's and each draw of each post pass)."""
    return pipeline_cost_columns(method, frame, params, post)[0]


def pipeline_cost_columns(
    method: Any, frame: Any, params: Mapping[str, Any], post: Sequence[tuple[Any, Mapping[str, Any]]] = ()
) -> tuple[dict[str, Any], dict[str, Any]]:
    """COST_COLUMNS of the pipeline (the method and ``post``) and of the method alone (the two rows a
    run with post passes stores), from one counting render; the same dict twice without ``post``."""
    from aobench.methods.screen_pass import GLScreenMethod

    source = _source(method, frame, params) if isinstance(method, GLScreenMethod) else None
    pipeline_notes: list[str] = []
    own_notes: list[str] = []
    counts = own = None
    try:
        counts = count_fetches(method, frame, params, source, post)
        own = counts.method_only()
        own_notes += [u for u in counts.uncounted if u.startswith(f"{method.name!r}")]
        pipeline_notes += list(counts.uncounted)
    except CostUnavailable as exc:
        pipeline_notes.append(str(exc))
    except Exception as exc:  # the counting build failed (a sampler passed as a function argument, say)
        pipeline_notes.append(f"the fetch-counting build of {method.name!r} failed ({type(exc).__name__}: {exc})")
    if own is None:
        own_notes = list(pipeline_notes)
    out_pipeline, out_own = unavailable(""), unavailable("")
    # a post pass left uncounted would make the pipeline's count a part of it: none rather than too few
    partial = counts is not None and any(u.startswith("post pass") for u in counts.uncounted)
    for out, found in ((out_pipeline, None if partial else counts), (out_own, own)):
        if found is not None:
            out["fetches_px_mean"] = found.mean()
            out["fetches_px_max"] = found.max()
            out["fetches_px_depth"] = found.mean("u_view_depth")
            out["fetches_px_normal"] = found.mean("u_view_normal")
            out["fetches_px_textures"] = json.dumps(found.by_counter(), sort_keys=True)
    if source is None:
        note = f"{method.name!r} is not a GLSL screen pass: no shader to count"
        pipeline_notes.append(note)
        own_notes.append(note)
    else:
        try:
            n, how = shader_instructions(source)
            out_own["shader_instructions"], out_own["shader_instructions_how"] = n, how
            if counts is not None and method.name in counts.others:
                own_notes.append(
                    f"shader_instructions: the fragment shader of {method.name!r} only, not the other programs "
                    "its pass runs (compute dispatches)"
                )
            total, hows = n, {how}
            for post_method, post_params in post:
                if not isinstance(post_method, GLScreenMethod):
                    raise CostUnavailable(
                        f"post pass {post_method.name!r} is not a GLSL screen pass: no shader to count"
                    )
                for extra in _draws(post_method, post_params):
                    k, h = shader_instructions(_source(post_method, frame, post_params, extra))
                    total, hows = total + k, hows | {h}
            out_pipeline["shader_instructions"] = total
            out_pipeline["shader_instructions_how"] = " + ".join(sorted(hows))
        except CostUnavailable as exc:  # no glslang here
            pipeline_notes.append(str(exc))
            if math.isnan(out_own["shader_instructions"]):
                own_notes.append(str(exc))
        if any("shader_instructions:" in x for x in own_notes):
            pipeline_notes.append(next(x for x in own_notes if "shader_instructions:" in x))
    out_pipeline["cost_note"] = "; ".join(dict.fromkeys(pipeline_notes)) or None
    out_own["cost_note"] = "; ".join(dict.fromkeys(own_notes)) or None
    if not post:
        return out_pipeline, out_pipeline
    return out_pipeline, out_own
