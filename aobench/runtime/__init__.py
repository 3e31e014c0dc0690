"""Runtime environment: the one place that creates the GL context and picks the Mitsuba variant."""

from aobench.runtime.gl import create_gl_context, gl_renderer, shared_gl_context
from aobench.runtime.llvm import find_libllvm
from aobench.runtime.mitsuba_variant import select_mitsuba_variant

__all__ = ["create_gl_context", "find_libllvm", "gl_renderer", "select_mitsuba_variant", "shared_gl_context"]
