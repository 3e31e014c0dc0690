"""What a method is: its declaration, the frame it renders from, and the pass it returns.

A method class declares ``name``, ``description``, ``params`` (tuple of :class:`Param`),
``channels`` (the G-buffer channels it reads), ``backend`` ("gl" or "mitsuba"), what it
``estimates`` (an :class:`Estimate`) and the ``paper`` it implements, and
implements :meth:`Method.prepare`, which does the untimed set-up (compile, allocate,
upload) and returns a :class:`Pass`; ``Pass.execute`` is the work a benchmark times and
``Pass.read`` hands back the accessibility image. Its module ends with one line,
``register_method(TheMethod)``.
"""

from __future__ import annotations

import hashlib
import inspect
from abc import ABC, abstractmethod
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, ClassVar

import numpy as np

from aobench.definition import FALLOFFS, WEIGHTINGS, AODefinition, Falloff, Weighting
from aobench.gbuffer import CHANNELS, GBuffer
from aobench.methods.params import (
    DeclarationError,
    Param,
    canonical_params,
    check_presets,
    check_unused_when,
    resolve_params,
    with_preset,
)
from aobench.scene import Camera, Scene

BACKENDS = ("gl", "mitsuba")
KINDS = ("method", "post")


@dataclass(frozen=True)
class Estimate:
    """What a method's output converges to (README, "Built-in methods").

    ``weighting`` and ``falloff`` of the AO definition it estimates at the experiment's radius,
    each None when it follows the experiment's own (the method reads it from the definition);
    or ``obscurance=True``: an ad-hoc obscurance with no exact match to any definition (SAO,
    Alchemy, HBAO+-style), so only a calibrated error is meaningful for it.
    """

    weighting: Weighting | None = None
    falloff: Falloff | None = None
    obscurance: bool = False

    def definition(self, experiment: AODefinition) -> AODefinition | None:
        """The definition the method estimates in an experiment of ``experiment``'s; None for obscurance."""
        if self.obscurance:
            return None
        return AODefinition(
            experiment.radius, self.falloff or experiment.falloff, self.weighting or experiment.weighting
        )

    def text(self) -> str:
        if self.obscurance:
            return "obscurance (no exact AO definition)"
        weighting = self.weighting or "the experiment's"
        falloff = self.falloff or "the experiment's"
        return f"AO with {weighting} weighting, {falloff} falloff"

    def check(self, owner: str) -> None:
        if self.obscurance and (self.weighting or self.falloff):
            raise DeclarationError(f"method {owner!r}: an obscurance estimate has no weighting or falloff")
        if self.weighting not in (None, *WEIGHTINGS):
            raise DeclarationError(f"method {owner!r}: estimates weighting must be one of {WEIGHTINGS}")
        if self.falloff not in (None, *FALLOFFS):
            raise DeclarationError(f"method {owner!r}: estimates falloff must be one of {FALLOFFS}")


def gl_texture_data(channel: np.ndarray | None) -> np.ndarray:
    """A G-buffer channel as a shader sees it: float32, bottom-first, non-finite values (the NaN
    background included) replaced by 0. NumPy oracles of shaders start from this too. A channel
    the G-buffer was rendered without (None) is a ValueError."""
    if channel is None:
        raise ValueError("the G-buffer was rendered without a channel this method reads")
    a = np.asarray(channel, dtype=np.float32)[::-1]
    return np.where(np.isfinite(a), a, np.float32(0.0))


@dataclass(eq=False)
class Frame:
    """Everything a method may read for one scene, camera and AO definition.

    GL methods get the G-buffer as textures through :meth:`texture` (uploaded once per
    frame and channel, bottom-first as GL expects; background and non-finite texels hold 0,
    see :func:`gl_texture_data`); Mitsuba methods
    read ``scene`` and ``camera`` and trace the geometry themselves.
    """

    scene: Scene
    camera: Camera
    gbuffer: GBuffer
    definition: AODefinition
    ctx: Any = None
    source: Any = None  # a post pass's input: the upstream output as a GL texture (aobench/methods/post.py)
    frame_index: int = 0  # the frame on a camera path (0 for a fixed camera); GLSL reads it as u_frame
    history: Any = None  # a temporal post pass's previous frame (aobench/methods/post.py: History), or None
    _textures: dict[str, Any] = field(default_factory=dict, repr=False)

    def texture(self, channel: str):
        if channel not in self._textures:
            data = getattr(self.gbuffer, channel)
            if data is None:
                raise ValueError(f"the G-buffer was rendered without {channel!r} (it has {self.gbuffer.channels})")
            if self.ctx is None:
                raise ValueError("this frame has no GL context")
            a = gl_texture_data(data)
            if a.ndim == 3:  # RGB32F normals: pad to RGBA for a well-aligned upload
                a = np.concatenate([a, np.zeros((*a.shape[:2], 1), np.float32)], axis=2)
            comps = 1 if a.ndim == 2 else a.shape[2]
            tex = self.ctx.texture(self.camera.resolution, comps, np.ascontiguousarray(a).tobytes(), dtype="f4")
            tex.filter = (self.ctx.NEAREST, self.ctx.NEAREST)
            tex.repeat_x = tex.repeat_y = False
            self._textures[channel] = tex
        return self._textures[channel]

    def release(self) -> None:
        for tex in self._textures.values():
            tex.release()
        self._textures.clear()


class Pass(ABC):
    """One prepared render of a method with fixed parameters."""

    @abstractmethod
    def execute(self) -> None:
        """The work to time: issue the draws or trace the rays (may return before they finish)."""

    def finish(self) -> None:
        """Wait until the work of :meth:`execute` is done (``ctx.finish()`` for GL)."""

    @abstractmethod
    def read(self) -> np.ndarray:
        """Accessibility, H x W float32, rows top-first, NaN on background pixels."""

    def release(self) -> None:
        """Free GPU objects."""

    @property
    def texture(self):
        """The GL texture holding the output after :meth:`execute` (for a post pass to read), or None."""
        return None


class Method(ABC):
    name: ClassVar[str]
    description: ClassVar[str]
    params: ClassVar[tuple[Param, ...]] = ()
    channels: ClassVar[tuple[str, ...]] = ()
    backend: ClassVar[str]
    kind: ClassVar[str] = "method"  # or "post": a pass run on a method's output (aobench/methods/post.py)
    # what the output converges to; the default: the experiment's own definition
    estimates: ClassVar[Estimate] = Estimate()
    paper: ClassVar[str] = ""  # the publication the method implements, as a citation
    # named parameter sets ("low", "medium", "high": three time budgets), used as `params: {preset: ...}`
    presets: ClassVar[dict[str, dict[str, Any]]] = {}

    @abstractmethod
    def prepare(self, frame: Frame, params: Mapping[str, Any]) -> Pass:
        """Untimed set-up for ``params`` (already resolved: every declared parameter present)."""

    # ------------------------------------------------------------------ declaration helpers

    @classmethod
    def resolve(cls, given: Mapping[str, Any] | None = None, definition: AODefinition | None = None) -> dict:
        """Validate ``given`` against the declaration and fill in defaults; a ``preset`` in ``given``
        stands for that preset's values, under the values given explicitly."""
        return resolve_params(cls.name, cls.params, with_preset(cls.name, cls.presets, given or {}), definition)

    @classmethod
    def canonical(cls, params: Mapping[str, Any]) -> dict:
        """Resolved ``params`` with the parameters that have no effect at their defaults (``unused_when``)."""
        return canonical_params(cls.name, cls.params, params)

    @classmethod
    def source_dir(cls) -> Path:
        return Path(inspect.getfile(cls)).resolve().parent

    @classmethod
    def source_files(cls) -> list[Path]:
        """Every file whose content defines this method: its folder's Python and GLSL, and shared includes.

        A method's tests live beside it (docs/plugins.md) but do not define it: ``test_*.py`` and
        ``conftest.py`` are left out, so editing a test recomputes nothing."""
        from aobench.glsl.source import source_files

        folder = cls.source_dir()
        files = {
            p.resolve()
            for p in folder.rglob("*")
            if p.suffix in (".py", ".glsl")
            and "__pycache__" not in p.parts
            and not (p.name.startswith("test_") or p.name == "conftest.py")
        }
        for glsl in [p for p in files if p.suffix == ".glsl"]:
            files.update(source_files(glsl))
        return sorted(files)

    @classmethod
    def source_hash(cls) -> str:
        """SHA-256 of the method's source files (names relative to its folder, and bytes)."""
        h = hashlib.sha256()
        folder = cls.source_dir()
        for p in cls.source_files():
            name = str(p.relative_to(folder)) if p.is_relative_to(folder) else f"shared/{p.name}"
            h.update(name.encode() + b"\0" + p.read_bytes() + b"\0")
        return h.hexdigest()


def check_declaration(cls: type) -> None:
    """Raise DeclarationError unless ``cls`` is a complete, well-formed method declaration."""
    label = getattr(cls, "__name__", repr(cls))
    if not (isinstance(cls, type) and issubclass(cls, Method)):
        raise DeclarationError(f"{label} is not a subclass of aobench.methods.Method")
    for attr in ("name", "description", "backend"):
        if not isinstance(getattr(cls, attr, None), str) or not getattr(cls, attr).strip():
            raise DeclarationError(f"method class {label} must declare {attr!r} as a non-empty string")
    name = cls.name
    if not (name.replace("_", "").isalnum() and name[0].isalpha() and name == name.lower()):
        raise DeclarationError(f"method name {name!r} must be lower case letters, digits and underscores")
    if cls.backend not in BACKENDS:
        raise DeclarationError(f"method {name!r}: backend must be one of {BACKENDS}, got {cls.backend!r}")
    if cls.kind not in KINDS:
        raise DeclarationError(f"method {name!r}: kind must be one of {KINDS}, got {cls.kind!r}")
    if not isinstance(cls.estimates, Estimate):
        raise DeclarationError(f"method {name!r}: estimates must be an aobench.methods.Estimate")
    cls.estimates.check(name)
    if not isinstance(cls.paper, str):
        raise DeclarationError(f"method {name!r}: paper must be a string (a citation)")
    if not isinstance(cls.params, tuple) or not all(isinstance(p, Param) for p in cls.params):
        raise DeclarationError(f"method {name!r}: params must be a tuple of aobench.methods.Param")
    names = [p.name for p in cls.params]
    if len(set(names)) != len(names):
        raise DeclarationError(f"method {name!r}: parameter names repeat: {names}")
    for p in cls.params:
        p.check_declaration(name)
    check_unused_when(name, cls.params)
    check_presets(name, cls.params, cls.presets)
    bad = set(cls.channels) - set(CHANNELS)
    if not isinstance(cls.channels, tuple) or bad:
        raise DeclarationError(f"method {name!r}: channels must be a tuple drawn from {CHANNELS}, got {cls.channels!r}")
    if getattr(cls.prepare, "__isabstractmethod__", False):
        raise DeclarationError(f"method {name!r} does not implement prepare(frame, params)")
    sig = inspect.signature(cls.prepare)
    if len(sig.parameters) != 3:
        raise DeclarationError(f"method {name!r}: prepare must take (self, frame, params), has {sig}")


def render(method: Method, frame: Frame, params: Mapping[str, Any] | None = None) -> np.ndarray:
    """Render ``method`` once (validating ``params``); the accessibility image."""
    resolved = type(method).resolve(params, frame.definition)
    p = method.prepare(frame, resolved)
    try:
        p.execute()
        p.finish()
        return p.read()
    finally:
        p.release()


def make_frame(
    scene: Scene,
    camera: Camera,
    definition: AODefinition,
    channels: tuple[str, ...],
    ctx: Any,
    renderer: Any = None,
) -> Frame:
    """Render the G-buffer with ``channels`` and wrap it in a Frame (``renderer``: a GBufferRenderer to reuse)."""
    from aobench.gbuffer import GBufferRenderer

    renderer = renderer or GBufferRenderer(ctx)
    return Frame(scene, camera, renderer.render(scene, camera, channels), definition, ctx)
