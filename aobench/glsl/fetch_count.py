"""The fetch-counting build of a screen-space shader: every texture read also counts itself.

A shader compiled with the ``AOB_COUNT_FETCHES`` define (:func:`aobench.glsl.load_shader` applies
:func:`instrument` then; without it the source is untouched, so the timed shader is the same text)
routes ``texelFetch``, ``texture`` and ``textureLod`` through macros that add one to the counter of
the sampler read, by name (``AOB_FETCH_ID_<sampler>``, token pasting), and return the value read:
the method's arithmetic and output are unchanged. The method's ``main`` is renamed and a new
``main`` calls it, then writes the counters, as floats (exact to 2^24), to extra outputs from
location 1 on, four samplers per ``vec4``: ``aob_fetch_counts_0`` holds the first four samplers
declared, in :func:`samplers` order. It is the hook of the fetch-only floor
(benchmarks/bench_methods.py ``FETCH_ONLY_PRELUDE``) with a count in place of a sum.

What is counted is the fetches the fragment's own invocation makes: a fetch in a branch the pixel
does not take, or in a loop pass a SIMD rasterizer runs with the pixel's lane masked off
(docs/methods.md, "Loops on llvmpipe"), does not count, so the figure is the method's logical cost
per pixel, the same on every GPU and driver for one variant of the shader (docs/timing.md, "Counted
cost"; the variants: docs/methods.md, "Shaders on llvmpipe and on a GPU").
"""

from __future__ import annotations

import re

COUNT_DEFINE = "AOB_COUNT_FETCHES"
"""The define that turns a shader into its fetch-counting build."""
FIRST_LOCATION = 1
"""The output location of ``aob_fetch_counts_0`` (location 0 is the method's own output)."""
_SAMPLER = re.compile(r"\buniform\s+(?:lowp\s+|mediump\s+|highp\s+)?sampler2D\s+(\w+)\s*;")
_COMMENT = re.compile(r"//[^\n]*|/\*.*?\*/", re.DOTALL)
_FETCHES = ("texelFetch(s, p, lod)", "texture(s, uv)", "textureLod(s, uv, lod)")


def samplers(source: str) -> list[str]:
    """The ``sampler2D`` uniforms ``source`` declares, in order, each once."""
    return list(dict.fromkeys(_SAMPLER.findall(_COMMENT.sub(" ", source))))


def outputs(count: int) -> int:
    """How many ``vec4`` outputs hold ``count`` samplers' counters."""
    return (count + 3) // 4


def instrument(source: str) -> str:
    """``source`` (expanded, defines placed, as load_shader builds it) as its fetch-counting build."""
    names = samplers(source)
    if not names:
        return source
    lines = source.split("\n")
    # after #version and the defines: the macros must precede the first fetch, the #line directive
    # that follows keeps the compiler's numbering of the files
    body = next(i for i, line in enumerate(lines) if not line.startswith(("#version", "#define")))
    n = len(names)
    prelude = [
        f"float aob_fetch_count[{n}] = float[{n}]({', '.join(['0.0'] * n)});",
        "vec4 aob_counted(int id, vec4 v) { aob_fetch_count[id] += 1.0; return v; }",
        *(f"const int AOB_FETCH_ID_{name} = {i};" for i, name in enumerate(names)),
        # a macro's own name is not expanded again inside its expansion (C99 6.10.3.4, which the
        # GLSL preprocessor follows), so the inner call is the built-in
        *(f"#define {call} aob_counted(AOB_FETCH_ID_##s, {call})" for call in _FETCHES),
        "#define main aob_method_main",
    ]
    slots = [f"aob_fetch_count[{i}]" if i < n else "0.0" for i in range(outputs(n) * 4)]
    epilogue = [
        "#undef main",
        *(f"layout(location = {FIRST_LOCATION + k}) out vec4 aob_fetch_counts_{k};" for k in range(outputs(n))),
        "void main() {",
        "    aob_method_main();",
        *(f"    aob_fetch_counts_{k} = vec4({', '.join(slots[4 * k : 4 * k + 4])});" for k in range(outputs(n))),
        "}",
    ]
    return "\n".join([*lines[:body], *prelude, *lines[body:], *epilogue]) + "\n"
