"""Load a GLSL file with ``#include "name.glsl"`` resolved and ``#define``s injected from Python.

Python is the single source of shader constants (STYLE.md): a method passes its parameters
as defines; the .glsl files never repeat them. Includes are looked up beside the including
file first, then in this folder (aobench/glsl: hash functions, position reconstruction),
and each file is included once.
"""

from __future__ import annotations

import re
from collections.abc import Mapping
from pathlib import Path

SHARED_DIR = Path(__file__).parent
_INCLUDE = re.compile(r'^\s*#\s*include\s+"([^"]+)"\s*$')


class ShaderSourceError(ValueError):
    """A missing include or a bad define."""


def _format_value(value: object) -> str:
    if isinstance(value, bool):
        return "1" if value else "0"
    if isinstance(value, int):
        return str(value)
    if isinstance(value, float):
        return repr(float(value)) if value == value else "(0.0/0.0)"
    raise ShaderSourceError(f"define values must be bool, int or float, got {value!r}")


def load_shader(path: Path, defines: Mapping[str, object] | None = None) -> str:
    """Source text of ``path`` with includes expanded and ``defines`` placed after ``#version``."""
    path = Path(path)
    seen: set[Path] = set()
    body = _expand(path, seen)
    lines = body.splitlines()
    if not lines or not lines[0].startswith("#version"):
        raise ShaderSourceError(f"{path}: the first line must be #version")
    header = [
        f"#define {k} {_format_value(v)}" if v is not None else f"#define {k}" for k, v in (defines or {}).items()
    ]
    return "\n".join([lines[0], *header, "#line 2", *lines[1:]]) + "\n"


def source_files(path: Path) -> list[Path]:
    """Every file the shader at ``path`` reads, itself first (for content hashes of a method)."""
    seen: set[Path] = set()
    _expand(Path(path), seen)
    return sorted(seen, key=lambda p: (p != Path(path).resolve(), str(p)))


def _expand(path: Path, seen: set[Path]) -> str:
    path = path.resolve()
    if path in seen:
        return ""
    seen.add(path)
    try:
        text = path.read_text()
    except OSError as exc:
        raise ShaderSourceError(f"{path}: cannot read shader ({exc.strerror})") from None
    out = []
    for line in text.splitlines():
        m = _INCLUDE.match(line)
        if not m:
            out.append(line)
            continue
        name = m.group(1)
        for candidate in (path.parent / name, SHARED_DIR / name):
            if candidate.is_file():
                out.append(_expand(candidate, seen))
                break
        else:
            raise ShaderSourceError(f'{path}: #include "{name}" not found beside it or in {SHARED_DIR}')
    return "\n".join(out)
