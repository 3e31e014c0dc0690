"""The one function that creates the headless OpenGL context (EGL, Mesa llvmpipe on CPU machines)."""

from __future__ import annotations

import os
from typing import Any

from aobench.errors import EnvironmentError_

GL_VERSION = 430  # compute shaders and explicit uniform locations


def create_gl_context(threads: int | None = None, require: int = GL_VERSION, device_index: int | None = None):
    """A standalone moderngl context through EGL.

    ``threads`` sets ``LP_NUM_THREADS`` (llvmpipe's rasterizer threads), which Mesa reads
    when the context is created, so it must be set before this call; it defaults to the
    environment's value (llvmpipe's own default is the core count). ``device_index`` picks the
    EGL device (an index into ``eglQueryDevicesEXT``'s list; default: EGL's first, or
    ``GLCONTEXT_DEVICE_INDEX``). Raises a clear :class:`EnvironmentError_` naming what is missing
    when no GL context can be had.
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
        # one Any-valued mapping: moderngl-stubs type each **settings value as Dict[str, Any]
        settings: dict[str, Any] = {"backend": "egl"}
        if device_index is not None:
            settings["device_index"] = device_index
        ctx = moderngl.create_standalone_context(require=require, **settings)
    except Exception as exc:
        raise EnvironmentError_(
            f"no headless OpenGL {require // 100}.{require % 100 // 10} context through EGL ({exc}); "
            "install Mesa's EGL and GL drivers (Debian: libegl1 libegl-mesa0 libgl1-mesa-dri)"
        ) from exc
    return ctx


EGL_CUDA_DEVICE_NV = 0x323A  # EGL_NV_device_cuda: the CUDA device ordinal of an EGL device


def egl_device_for_cuda(ordinal: int) -> int | None:
    """The index of the EGL device that is CUDA device ``ordinal``, or None (no NVIDIA EGL, no match).

    Compares each device's ``EGL_CUDA_DEVICE_NV`` attribute with the ordinal, as NVIDIA's
    nvdiffrast does; the attribute numbers devices as this process's CUDA runtime does, after
    ``CUDA_VISIBLE_DEVICES`` (so a process that Ray gave one GPU asks for ordinal 0). Devices
    without the extension (Mesa's) are skipped.
    """
    import ctypes
    import ctypes.util

    name = ctypes.util.find_library("EGL") or "libEGL.so.1"
    try:
        egl = ctypes.CDLL(name)
    except OSError:
        return None
    egl.eglGetProcAddress.restype = ctypes.c_void_p
    egl.eglGetProcAddress.argtypes = [ctypes.c_char_p]
    query_devices = egl.eglGetProcAddress(b"eglQueryDevicesEXT")
    query_attrib = egl.eglGetProcAddress(b"eglQueryDeviceAttribEXT")
    if not query_devices or not query_attrib:
        return None
    devices_fn = ctypes.CFUNCTYPE(
        ctypes.c_uint, ctypes.c_int, ctypes.POINTER(ctypes.c_void_p), ctypes.POINTER(ctypes.c_int)
    )(query_devices)
    attrib_fn = ctypes.CFUNCTYPE(ctypes.c_uint, ctypes.c_void_p, ctypes.c_int, ctypes.POINTER(ctypes.c_ssize_t))(
        query_attrib
    )
    count = ctypes.c_int(0)
    if not devices_fn(0, None, ctypes.byref(count)) or count.value <= 0:
        return None
    devices = (ctypes.c_void_p * count.value)()
    if not devices_fn(count.value, devices, ctypes.byref(count)):
        return None
    for index in range(count.value):
        value = ctypes.c_ssize_t(-1)
        if attrib_fn(devices[index], EGL_CUDA_DEVICE_NV, ctypes.byref(value)) and value.value == ordinal:
            return index
    return None


def gl_renderer(ctx) -> str:
    """The renderer string recorded beside every GL timing (e.g. 'llvmpipe (LLVM 15.0.6, 256 bits)')."""
    return str(ctx.info.get("GL_RENDERER", "unknown"))


class RendererProbe:
    """The renderer string (:func:`gl_renderer`) of a context like :func:`shared_gl_context`'s, found in
    a thread while the caller goes on: creating the EGL context is mostly Mesa loading its driver, which
    runs outside the GIL, so planning a run reads its files meanwhile (docs/measurements.md, "The default experiment: a cold run and its cached reruns"). The
    thread's context is released in that thread, so it is never current in another one; a process that
    already has the shared context, or has probed before, answers at once (as the shared context,
    made once per process, did)."""

    def __init__(self) -> None:
        self._renderer: str | None = gl_renderer(_SHARED) if _SHARED is not None else _PROBED
        self._error: BaseException | None = None
        self._thread = None
        if self._renderer is None:
            import threading

            self._thread = threading.Thread(target=self._probe, name="aobench-gl-renderer", daemon=True)
            self._thread.start()

    def _probe(self) -> None:
        global _PROBED
        try:
            ctx = create_gl_context()
            try:
                self._renderer = gl_renderer(ctx)
            finally:
                ctx.release()
            _PROBED = self._renderer
        except BaseException as exc:  # raised in the caller's thread by result()
            self._error = exc

    def join(self) -> None:
        """Wait for the thread: a process must not exit while Mesa is still loading in it."""
        if self._thread is not None:
            self._thread.join()

    def result(self) -> str:
        """The renderer string; raises what creating the context raised (EnvironmentError_: no GL)."""
        self.join()
        if self._error is not None:
            raise self._error
        assert self._renderer is not None  # _probe sets either the renderer or the error
        return self._renderer


_SHARED = None
_PROBED: str | None = None  # the renderer a RendererProbe of this process found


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
