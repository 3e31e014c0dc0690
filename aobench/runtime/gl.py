"""The one function that creates the headless OpenGL context (EGL, Mesa llvmpipe on CPU machines)."""

from __future__ import annotations

import os

from aobench.errors import EnvironmentError_

GL_VERSION = 430  # compute shaders and explicit uniform locations


def create_gl_context(threads: int | None = None, require: int = GL_VERSION):
    """A standalone moderngl context through EGL.

    ``threads`` sets ``LP_NUM_THREADS`` (llvmpipe's rasterizer threads), which Mesa reads
    when the context is created, so it must be set before this call; it defaults to the
    environment's value (llvmpipe's own default is the core count). Raises a clear
    :class:`EnvironmentError_` naming what is missing when no GL context can be had.
    """
    if threads is not None:
        if threads < 1:
            raise EnvironmentError_(f"LP_NUM_THREADS must be >= 1, got {threads}")
        os.environ["LP_NUM_THREADS"] = str(threads)
    try:
        import moderngl
    except ImportError as exc:  # pragma: no cover - a broken install
        raise EnvironmentError_(f"moderngl is not installed ({exc}); run `make test` or pip install moderngl") from exc
    try:
        ctx = moderngl.create_standalone_context(require=require, backend="egl")
    except Exception as exc:
        raise EnvironmentError_(
            f"no headless OpenGL {require // 100}.{require % 100 // 10} context through EGL ({exc}); "
            "install Mesa's EGL and GL drivers (Debian: libegl1 libegl-mesa0 libgl1-mesa-dri)"
        ) from exc
    return ctx


def gl_renderer(ctx) -> str:
    """The renderer string recorded beside every GL timing (e.g. 'llvmpipe (LLVM 15.0.6, 256 bits)')."""
    return str(ctx.info.get("GL_RENDERER", "unknown"))


_SHARED = None


def shared_gl_context():
    """One context per process for callers that do not manage their own (CLI verbs, the contract)."""
    global _SHARED
    if _SHARED is None:
        _SHARED = create_gl_context()
    return _SHARED


def release_gl(ctx, *objects) -> None:
    """Release GL objects, first binding a persistent 1x1 framebuffer if one of them is bound.

    moderngl re-binds the context's current framebuffer after creating a new one; if that
    framebuffer was released, the re-bind is GL_INVALID_OPERATION. Parking on a framebuffer
    that lives as long as the context avoids it.
    """
    if ctx.fbo is not None and any(ctx.fbo is o for o in objects):
        extra = ctx.extra if isinstance(ctx.extra, dict) else {}
        if "parking_fbo" not in extra:
            extra["parking_fbo"] = ctx.framebuffer(color_attachments=[ctx.renderbuffer((1, 1))])
            ctx.extra = extra
        extra["parking_fbo"].use()
    for o in objects:
        o.release()
