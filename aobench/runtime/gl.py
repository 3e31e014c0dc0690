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
    EGL device (an index into ``eglQueryDevicesEXT``'s list; default: ``AOBENCH_GL_DEVICE``, which
    ``aobench --gl-device`` sets, else EGL's first). Raises a clear :class:`EnvironmentError_` naming
    what is missing when no GL context can be had, or which devices there are when the one asked for
    is not one of them.
    """
    if device_index is None:
        device_index = requested_gl_device()
    if device_index is not None:
        check_gl_device(device_index)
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


GL_DEVICE_ENV = "AOBENCH_GL_DEVICE"
"""The environment variable that picks the EGL device (an index, as ``aobench --gl-device``)."""
EGL_CUDA_DEVICE_NV = 0x323A  # EGL_NV_device_cuda: the CUDA device ordinal of an EGL device
EGL_EXTENSIONS = 0x3055
EGL_DRM_DEVICE_FILE_EXT = 0x3233  # EGL_EXT_device_drm


def requested_gl_device() -> int | None:
    """The EGL device index ``AOBENCH_GL_DEVICE`` asks for, or None when it is unset or empty."""
    text = os.environ.get(GL_DEVICE_ENV, "").strip()
    return parse_gl_device(text) if text else None


def parse_gl_device(text: str) -> int:
    """An EGL device index as ``--gl-device`` / ``AOBENCH_GL_DEVICE`` give it, or one clear error."""
    text = text.strip()
    try:
        index = int(text)
    except ValueError:
        index = -1
    if index < 0:
        raise EnvironmentError_(
            f"--gl-device / {GL_DEVICE_ENV}: {text!r} is not an EGL device index (a whole number >= 0; "
            f"this machine's devices: {_listed(egl_devices())})"
        )
    return index


def check_gl_device(index: int) -> None:
    """Refuse an EGL device index this machine does not have, listing the ones it has (when EGL can
    list them: without EGL_EXT_device_enumeration moderngl's own error stands)."""
    devices = egl_devices()
    if devices is None or 0 <= index < len(devices):
        return
    raise EnvironmentError_(
        f"--gl-device / {GL_DEVICE_ENV}: no EGL device {index}; this machine has {len(devices)} ({_listed(devices)})"
    )


def _listed(devices: list[str] | None) -> str:
    if devices is None:
        return "EGL cannot list them"
    return "; ".join(f"{i}: {d}" for i, d in enumerate(devices)) or "none"


def _egl():
    """(eglQueryDevicesEXT, eglQueryDeviceAttribEXT, eglQueryDeviceStringEXT) through ctypes, or None."""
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
    query_string = egl.eglGetProcAddress(b"eglQueryDeviceStringEXT")
    if not query_devices or not query_attrib or not query_string:
        return None
    devices_fn = ctypes.CFUNCTYPE(
        ctypes.c_uint, ctypes.c_int, ctypes.POINTER(ctypes.c_void_p), ctypes.POINTER(ctypes.c_int)
    )(query_devices)
    attrib_fn = ctypes.CFUNCTYPE(ctypes.c_uint, ctypes.c_void_p, ctypes.c_int, ctypes.POINTER(ctypes.c_ssize_t))(
        query_attrib
    )
    string_fn = ctypes.CFUNCTYPE(ctypes.c_char_p, ctypes.c_void_p, ctypes.c_int)(query_string)
    return devices_fn, attrib_fn, string_fn


def _egl_device_handles() -> tuple[Any, list] | None:
    import ctypes

    fns = _egl()
    if fns is None:
        return None
    devices_fn = fns[0]
    count = ctypes.c_int(0)
    if not devices_fn(0, None, ctypes.byref(count)) or count.value < 0:
        return None
    devices = (ctypes.c_void_p * max(count.value, 1))()
    if count.value and not devices_fn(count.value, devices, ctypes.byref(count)):
        return None
    return fns, [devices[i] for i in range(count.value)]


def egl_devices() -> list[str] | None:
    """A short description of each EGL device, in ``eglQueryDevicesEXT``'s order (the index
    ``--gl-device`` takes): "software (Mesa)", "drm /dev/dri/card0", "cuda 0", ...; None when EGL
    cannot enumerate its devices."""
    import ctypes

    found = _egl_device_handles()
    if found is None:
        return None
    (_, attrib_fn, string_fn), devices = found
    out = []
    for device in devices:
        extensions = (string_fn(device, EGL_EXTENSIONS) or b"").decode(errors="replace").split()
        parts = []
        if "EGL_MESA_device_software" in extensions:
            parts.append("software (Mesa)")
        if "EGL_EXT_device_drm" in extensions:
            drm = string_fn(device, EGL_DRM_DEVICE_FILE_EXT)
            parts.append(f"drm {drm.decode(errors='replace') if drm else '?'}")
        value = ctypes.c_ssize_t(-1)
        if "EGL_NV_device_cuda" in extensions and attrib_fn(device, EGL_CUDA_DEVICE_NV, ctypes.byref(value)):
            parts.append(f"cuda {value.value}")
        out.append(", ".join(parts) or "unknown")
    return out


def egl_device_for_cuda(ordinal: int) -> int | None:
    """The index of the EGL device that is CUDA device ``ordinal``, or None (no NVIDIA EGL, no match).

    Compares each device's ``EGL_CUDA_DEVICE_NV`` attribute with the ordinal, as NVIDIA's
    nvdiffrast does; the attribute numbers devices as this process's CUDA runtime does, after
    ``CUDA_VISIBLE_DEVICES`` (so a process that Ray gave one GPU asks for ordinal 0). Devices
    without the extension (Mesa's) are skipped.
    """
    import ctypes

    found = _egl_device_handles()
    if found is None:
        return None
    (_, attrib_fn, _), devices = found
    for index, device in enumerate(devices):
        value = ctypes.c_ssize_t(-1)
        if attrib_fn(device, EGL_CUDA_DEVICE_NV, ctypes.byref(value)) and value.value == ordinal:
            return index
    return None


SOFTWARE_RENDERERS = ("llvmpipe", "softpipe", "swrast", "lavapipe")
"""Renderer-string words of CPU rasterizers (aobench/timing.py choose_clock uses the wall clock there)."""


def is_software_renderer(renderer: str | None) -> bool:
    """Whether a GL renderer string names a CPU rasterizer (Mesa's llvmpipe and the like)."""
    return renderer is not None and any(word in renderer.lower() for word in SOFTWARE_RENDERERS)


def cpu_rasterizer(ctx) -> bool:
    """Whether ``ctx`` renders on a CPU rasterizer (:func:`is_software_renderer` of its renderer),
    asked once per context: the shaders' ``AOB_CPU_RASTERIZER`` define (docs/methods.md, "Shaders on
    llvmpipe and on a GPU")."""
    extra = ctx.extra if isinstance(ctx.extra, dict) else {}
    if "cpu_rasterizer" not in extra:
        extra["cpu_rasterizer"] = is_software_renderer(gl_renderer(ctx))
        ctx.extra = extra
    return bool(extra["cpu_rasterizer"])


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
