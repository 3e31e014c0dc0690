"""Load a GLSL file with ``#include "name.glsl"`` resolved and ``#define``s injected from Python.

Python is the single source of shader constants: a method passes its parameters
as defines; the .glsl files never repeat them. Includes are looked up beside the including
file first, then in this folder (aobench/glsl: hash functions, position reconstruction),
and each file is included once.

``#line`` directives keep compiler messages in each file's own numbering. Mesa reports the
source-string number of ``#line N S`` only for syntax errors: errors found after parsing carry
string 0 (bison's default location merge drops it; seen with Mesa 22.3 llvmpipe). So the k-th
file read (the shader itself is k = 0) is numbered from ``k * LINE_BLOCK``, ``#line`` also
carries k as its source-string number, and :func:`locate_compile_log` turns Mesa's
``S:LINE(COLUMN)`` back into ``file:line(column)`` from the line number alone. GLSL 3.30 and
later number the line after ``#line N`` as N (the shaders are ``#version 430``).
"""

from __future__ import annotations

import math
import re
from collections.abc import Mapping
from pathlib import Path

from aobench.glsl.fetch_count import COUNT_DEFINE, instrument

SHARED_DIR = Path(__file__).parent
_INCLUDE = re.compile(r'^\s*#\s*include\s+"([^"]+)"\s*$')
LINE_BLOCK = 100_000
"""Line numbers reserved per file: the k-th file's line n compiles as ``k * LINE_BLOCK + n``."""
# Mesa's location prefix of a log line: source string, line, column ("0:12(5): error: ...")
_MESA_LOCATION = re.compile(r"^(\d+):(\d+)\((\d+)\)", re.MULTILINE)
_COMMENT = re.compile(r"//[^\n]*|/\*.*?\*/", re.DOTALL)
_UNIFORM = re.compile(r"\buniform\b([^;{]*)([;{])")  # the declarators, and ";" or a block's "{"
_PARENS = re.compile(r"\([^()]*\)")
_BRACKETS = re.compile(r"\[[^\]]*\]")


class ShaderSourceError(ValueError):
    """A missing include or a bad define."""


def _format_value(value: object) -> str:
    if isinstance(value, bool):
        return "1" if value else "0"
    if isinstance(value, int):
        return str(value)
    if isinstance(value, float):
        if math.isinf(value):  # GLSL has no infinite literal; the IEEE 754 bits are exact
            return "uintBitsToFloat(0x7f800000u)" if value > 0 else "uintBitsToFloat(0xff800000u)"
        return repr(float(value)) if value == value else "(0.0/0.0)"
    raise ShaderSourceError(f"define values must be bool, int or float, got {value!r}")


def load_shader(path: Path, defines: Mapping[str, object] | None = None) -> str:
    """Source text of ``path`` with includes expanded and ``defines`` placed after ``#version``; with
    the ``AOB_COUNT_FETCHES`` define, its fetch-counting build (aobench/glsl/fetch_count.py)."""
    path = Path(path)
    body = _expand(path, {})
    lines = body.splitlines()
    if not lines or not lines[0].startswith("#version"):
        raise ShaderSourceError(f"{path}: the first line must be #version")
    header = [
        f"#define {k} {_format_value(v)}" if v is not None else f"#define {k}" for k, v in (defines or {}).items()
    ]
    source = "\n".join([lines[0], *header, _line_directive(0, 2), *lines[1:]]) + "\n"
    if defines and COUNT_DEFINE in defines:  # the fetch-counting build (aobench/glsl/fetch_count.py)
        source = instrument(source)
    return source


def source_files(path: Path) -> list[Path]:
    """Every file the shader at ``path`` reads, itself first (for content hashes of a method)."""
    return sorted(_files_in_order(path), key=lambda p: (p != Path(path).resolve(), str(p)))


def locate_compile_log(log: str, path: Path) -> str:
    """A Mesa compiler log of the shader at ``path`` with each ``S:LINE(COLUMN)`` prefix replaced
    by ``file:line(column)`` of the file that line came from; other text is kept as it is."""
    files = _files_in_order(path)

    def where(m: re.Match) -> str:
        k, n = divmod(int(m.group(2)), LINE_BLOCK)
        return f"{files[k]}:{n}({m.group(3)})" if k < len(files) else m.group(0)

    return _MESA_LOCATION.sub(where, log)


def declared_uniforms(source: str) -> set[str]:
    """Names declared ``uniform`` in GLSL ``source`` (blocks by their block name), whatever the
    preprocessor would keep: a declaration inside an ``#if`` counts."""
    names: set[str] = set()
    for decl, end in _UNIFORM.findall(_COMMENT.sub(" ", source)):
        while _PARENS.search(decl):  # layout qualifiers, initialisers such as vec2(1, 2)
            decl = _PARENS.sub("", decl)
        decl = _BRACKETS.sub("", decl)  # array sizes
        pieces = [decl] if end == "{" else decl.split(",")
        names.update(words[-1] for piece in pieces if (words := piece.split("=")[0].split()))
    return names


def _files_in_order(path: Path) -> list[Path]:
    """The files the shader at ``path`` reads, in the order of their line blocks."""
    seen: dict[Path, int] = {}
    _expand(Path(path), seen)
    return list(seen)


def _line_directive(k: int, line: int) -> str:
    return f"#line {k * LINE_BLOCK + line} {k}"


def _expand(path: Path, seen: dict[Path, int]) -> str:
    """The text of ``path`` with includes expanded; ``seen`` maps each file read to its block number."""
    path = path.resolve()
    k = seen[path] = len(seen)
    try:
        text = path.read_text()
    except OSError as exc:
        raise ShaderSourceError(f"{path}: cannot read shader ({exc.strerror})") from None
    out = []
    for n, line in enumerate(text.splitlines(), start=1):
        m = _INCLUDE.match(line)
        if not m:
            out.append(line)
            continue
        name = m.group(1)
        for candidate in (path.parent / name, SHARED_DIR / name):
            if candidate.is_file():
                break
        else:
            raise ShaderSourceError(f'{path}: #include "{name}" not found beside it or in {SHARED_DIR}')
        if candidate.resolve() in seen:  # included once; an empty line keeps the numbering
            out.append("")
            continue
        out += [_line_directive(len(seen), 1), _expand(candidate, seen), _line_directive(k, n + 1)]
    return "\n".join(out)
