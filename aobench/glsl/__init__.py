"""Shared GLSL snippets and the shader source loader (#include and injected #defines)."""

from aobench.glsl.source import ShaderSourceError, load_shader

__all__ = ["ShaderSourceError", "load_shader"]
