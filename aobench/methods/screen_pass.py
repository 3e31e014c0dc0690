"""A base class for methods that are one full-screen GLSL fragment pass over the G-buffer.

The subclass names its fragment shader (``shader``, a file beside its module) and may
override :meth:`GLScreenMethod.defines`; every parameter becomes a ``#define`` by default
(str choices as an index, with one ``NAME_CHOICE`` constant per choice), so Python is the
single source of shader constants. The pass renders to an R32F target; reading flips it
to rows top-first and writes NaN on background pixels.

:meth:`GLScreenMethod.uniforms` may set extra uniforms. Each name it returns must be declared
``uniform`` in the shader or one of its includes (docs/plugins.md, "Methods as plugins"), else the pass
refuses to run: GL ignores a write to a name the program lacks, so a misspelt uniform would stay
0 unnoticed. A declared uniform the compiler optimised away (it does not affect the output) is
skipped. A shader that does not compile is a :class:`MethodError` naming file and line.
"""

from __future__ import annotations

import math
from collections.abc import Iterator, Mapping
from contextlib import contextmanager
from typing import Any, ClassVar, NamedTuple

import numpy as np

from aobench.definition import FALLOFFS, WEIGHTINGS
from aobench.errors import MethodError
from aobench.glsl import load_shader
from aobench.glsl.source import declared_uniforms, locate_compile_log
from aobench.methods.api import Frame, Method, Pass
from aobench.runtime.gl import cpu_rasterizer, release_gl

_VERTEX = """#version 430
// One triangle covering the screen; no vertex buffer needed.
void main() {
    vec2 p = vec2(float((gl_VertexID << 1) & 2), float(gl_VertexID & 2));
    gl_Position = vec4(p * 2.0 - 1.0, 0.0, 1.0);
}
"""


def param_defines(params: Mapping[str, Any], declared) -> dict[str, object]:
    """``#define``s for parameters: numbers and bools as they are, str choices as indices."""
    out: dict[str, object] = {}
    for p in declared:
        value = params[p.name]
        key = p.name.upper()
        if p.choices:
            for i, choice in enumerate(p.choices):
                out[f"{key}_{choice.upper()}"] = i
            out[key] = p.choices.index(value)
        elif isinstance(value, bool | int | float):
            out[key] = value
    return out


class _Program(NamedTuple):
    program: Any
    uniforms: frozenset[str]  # declared in the source, used or not


class GLScreenMethod(Method):
    backend: ClassVar[str] = "gl"
    shader: ClassVar[str]
    # defines every program gets besides defines()'s, set only inside compiled_with
    _extra_defines: Mapping[str, object] = {}

    def __init__(self) -> None:
        self._programs: dict[tuple, Any] = {}

    def defines(self, frame: Frame, params: Mapping[str, Any]) -> dict[str, object]:
        d = param_defines(params, self.params)
        d.update({f"AO_FALLOFF_{f.upper()}": i for i, f in enumerate(FALLOFFS)})
        d.update({f"AO_WEIGHTING_{w.upper()}": i for i, w in enumerate(WEIGHTINGS)})
        d["AO_FALLOFF"] = FALLOFFS.index(frame.definition.falloff)
        d["AO_WEIGHTING"] = WEIGHTINGS.index(frame.definition.weighting)
        for c in self.channels:
            d[f"HAS_{c.upper()}"] = None
        # 1 on llvmpipe and other CPU rasterizers, 0 on a GPU: the variant of a shader shaped for
        # llvmpipe (docs/methods.md, "Shaders on llvmpipe and on a GPU")
        d["AOB_CPU_RASTERIZER"] = int(cpu_rasterizer(frame.ctx)) if frame.ctx is not None else 1
        return d

    def uniforms(self, frame: Frame, params: Mapping[str, Any]) -> dict[str, Any]:
        """Extra uniforms beyond the screen-pass ones (override to add)."""
        return {}

    def program(self, frame: Frame, params: Mapping[str, Any]):
        return self._compiled(frame, params).program

    def _compiled(self, frame: Frame, params: Mapping[str, Any], extra: Mapping[str, object] | None = None) -> _Program:
        import moderngl

        defines = {**self.defines(frame, params), **self._extra_defines, **(extra or {})}
        key = (id(frame.ctx), tuple(sorted((k, repr(v)) for k, v in defines.items())))
        if key not in self._programs:
            path = self.source_dir() / self.shader
            source = self.shader_source(path, defines)
            try:
                program = frame.ctx.program(vertex_shader=_VERTEX, fragment_shader=source)
            except moderngl.Error as exc:
                log = locate_compile_log(str(exc), path).strip()
                raise MethodError(f"method {self.name!r}: its shader does not compile:\n{log}") from None
            self._programs[key] = _Program(program, frozenset(declared_uniforms(source)))
        return self._programs[key]

    @contextmanager
    def compiled_with(self, defines: Mapping[str, object]) -> Iterator[None]:
        """Every program the method compiles inside the block (its own prepare, its extra passes) gets
        ``defines`` too: a build of its own shader, such as the fetch-counting one (aobench/cost.py).
        Programs are cached by their defines, so the plain build is untouched."""
        previous = self._extra_defines
        self._extra_defines = {**previous, **defines}
        try:
            yield
        finally:
            self._extra_defines = previous

    def shader_source(self, path, defines: Mapping[str, object]) -> str:
        """The fragment shader's source as compiled: the file with its includes and defines (a
        benchmark overrides it to compile a variant of the method's own shader)."""
        return load_shader(path, defines)

    def prepare(self, frame: Frame, params: Mapping[str, Any]) -> Pass:
        return ScreenPass(self, frame, params)

    def _set_uniforms(self, program, compiled: _Program, frame: Frame, params: Mapping[str, Any]) -> None:
        """The screen-pass uniforms, the G-buffer samplers' units, and :meth:`uniforms`' extras."""
        cam = frame.camera
        extra = self.uniforms(frame, params)
        undeclared = sorted(set(extra) - compiled.uniforms)
        if undeclared:
            raise MethodError(
                f"method {self.name!r}: uniforms() sets {undeclared[0]!r}, which "
                f"{self.source_dir() / self.shader} and its includes do not declare "
                f"(declared uniforms: {', '.join(sorted(compiled.uniforms)) or 'none'})"
            )
        uniforms = {
            "u_resolution": (float(cam.width), float(cam.height)),
            "u_tan_half_fov": (cam.tan_half_fov_y * cam.aspect, cam.tan_half_fov_y),
            "u_focal_px": cam.focal_px,
            "u_near": cam.near,
            "u_far": cam.far,
            "u_frame": frame.frame_index,  # set where a shader declares it (aobench/glsl/jitter.glsl)
            **extra,
        }
        for unit, channel in enumerate(self.channels):
            uniforms[f"u_{channel}"] = unit
        for name, value in uniforms.items():
            if name in program:  # declared but unused: the compiler optimised it away
                program[name].value = value


class ScreenPass(Pass):
    def __init__(self, method: GLScreenMethod, frame: Frame, params: Mapping[str, Any]) -> None:
        ctx = frame.ctx
        if ctx is None:
            raise ValueError(f"method {method.name!r} needs a GL context in its frame")
        cam = frame.camera
        self.frame = frame
        compiled = method._compiled(frame, params)
        self.program = compiled.program
        method._set_uniforms(self.program, compiled, frame, params)
        self.textures = [(unit, c) for unit, c in enumerate(method.channels) if f"u_{c}" in self.program]
        for _unit, channel in self.textures:
            frame.texture(channel)  # uploaded now, untimed
        self.target = ctx.texture(cam.resolution, 1, dtype="f4")
        self.fbo = ctx.framebuffer(color_attachments=[self.target])
        self.vao = ctx.vertex_array(self.program, [])

    def execute(self) -> None:
        for unit, channel in self.textures:
            self.frame.texture(channel).use(location=unit)
        self.fbo.use()
        self.frame.ctx.viewport = (0, 0, *self.frame.camera.resolution)
        self.frame.ctx.disable(self.frame.ctx.DEPTH_TEST)
        self.vao.render(vertices=3)

    def finish(self) -> None:
        self.frame.ctx.finish()

    @property
    def texture(self):
        return self.target

    def read(self) -> np.ndarray:
        w, h = self.frame.camera.resolution
        a = np.frombuffer(self.target.read(alignment=1), dtype="f4").reshape(h, w)[::-1].copy()
        a[~self.frame.gbuffer.mask] = math.nan
        return a

    def release(self) -> None:
        release_gl(self.frame.ctx, self.fbo, self.vao, self.target)
