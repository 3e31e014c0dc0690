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

import contextlib
import functools
import hashlib
import inspect
import math
import sys
import traceback
from abc import ABC, abstractmethod
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, ClassVar

import numpy as np

from aobench.definition import FALLOFFS, WEIGHTINGS, AODefinition, Falloff, Weighting
from aobench.errors import MethodError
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
    """What a method's output converges to (docs/methods.md, "Built-in methods").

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


# ---------------------------------------------------------------- what plugin code may not do
#
# A plugin's code runs in aobench's processes: at import, in its class's constructor, in prepare and
# in its pass. Two things it does there would change what others see (docs/plugins.md, "What a
# plugin's code may not do"): printing, which lands in the stdout that holds only results (`run -q`'s
# line, `list --json`'s document), and writing into the G-buffer, which every method of a view and
# the scoring read. So every call into plugin code runs with sys.stdout pointed at sys.stderr
# (plugin_output), and the G-buffer's arrays are read-only views (aobench.gbuffer.GBuffer), whose
# numpy ValueError becomes a MethodError naming the method (_guarded).

PLUGIN_HOOKS = {"method": ("__init__", "prepare"), "pass": ("__init__", "execute", "finish", "read", "release")}
"""The functions of a Method or Pass subclass that run under :func:`plugin_output` and the
read-only check, wherever they are called from (the worker, `aobench render`, the contract)."""


def plugin_output() -> contextlib.AbstractContextManager:
    """Around a call into plugin code: what it prints through ``sys.stdout`` goes to stderr.

    Python-level (contextlib.redirect_stdout): a plugin is Python, and its ``print`` and
    ``sys.stdout.write`` are what reach stdout. A write to file descriptor 1 itself (``os.write(1,
    ...)``, a C library's printf) is not caught in the command line's own process; the experiment's
    worker, a process of its own, points descriptor 1 at stderr for its whole life
    (aobench/experiment/execute/worker.py, main)."""
    if sys.stdout is sys.stderr:  # already redirected (an enclosing call, the worker): nothing to swap
        return contextlib.nullcontext()
    return contextlib.redirect_stdout(sys.stderr)


def _is_read_only_write(exc: ValueError) -> bool:
    # numpy's messages: "assignment destination is read-only" (a[...] = x, np.copyto, fill), "output
    # array is read-only" (a *= x, out=a), "sort array is read-only" (a.sort())
    return str(exc).endswith("is read-only")


def read_only_error(method: str, exc: ValueError) -> MethodError:
    """The error of a method that wrote into a read-only array, naming it and where it wrote (the
    innermost line outside numpy: a write through np.put or np.place fails inside numpy's own code)."""
    numpy_dir = str(Path(np.__file__).parent)
    frames = [f for f in traceback.extract_tb(exc.__traceback__) if not f.filename.startswith(numpy_dir)]
    where = f" at {Path(frames[-1].filename).name}:{frames[-1].lineno}" if frames else ""
    return MethodError(
        f"method {method!r} wrote into a read-only array{where} ({exc}): its G-buffer input "
        "(frame.gbuffer, frame.history) is read-only, as is an array np.frombuffer returns; copy an "
        'array (np.array(a)) before changing it (docs/plugins.md, "Inputs are read-only")'
    )


def _guarded(fn: Callable, label: Callable[[Any], str | None]) -> Callable:
    """``fn`` (a hook of PLUGIN_HOOKS) under plugin_output, a write into a read-only array raised as
    read_only_error naming ``label(self)`` (left as it is while the method is not known yet: a
    pass's constructor runs inside its method's prepare, whose guard names the method)."""
    if getattr(fn, "_aobench_guarded", False):
        return fn

    @functools.wraps(fn)
    def call(self, *args, **kwargs):
        with plugin_output():
            try:
                return fn(self, *args, **kwargs)
            except ValueError as exc:
                name = label(self)
                if name is None or not _is_read_only_write(exc):
                    raise
                raise read_only_error(name, exc) from exc

    call._aobench_guarded = True  # type: ignore[attr-defined]
    return call


def _method_name(obj: Any) -> str:
    return getattr(type(obj), "name", type(obj).__name__)


def _pass_method_name(obj: Any) -> str | None:
    return getattr(obj, "_aobench_method", None)


def _guard_hooks(cls: type, hooks: tuple[str, ...], label: Callable[[Any], str | None]) -> None:
    for hook in hooks:
        fn = cls.__dict__.get(hook)
        if inspect.isfunction(fn):
            setattr(cls, hook, _guarded(fn, label))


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
    """One prepared render of a method with fixed parameters.

    A subclass's hooks (PLUGIN_HOOKS) run under plugin_output, and a write into a read-only array in
    them is an error naming the method whose prepare returned the pass."""

    def __init_subclass__(cls, **kwargs: Any) -> None:
        super().__init_subclass__(**kwargs)
        _guard_hooks(cls, PLUGIN_HOOKS["pass"], _pass_method_name)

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
    # the parameters that set how the method samples, not what it estimates: its sample counts (int
    # parameters whose range starts at 1 or above), its sampling pattern (a jitter mode) and its seeds; the
    # converged limit changes only these (docs/plugins.md, "Sample parameters"; docs/metrics.md, "The error split")
    sample_params: ClassVar[tuple[str, ...]] = ()

    def __init_subclass__(cls, **kwargs: Any) -> None:
        """A subclass's constructor and prepare run under plugin_output; a write into a read-only
        array there is an error naming the method; the pass prepare returns is told the method's name."""
        super().__init_subclass__(**kwargs)
        _guard_hooks(cls, PLUGIN_HOOKS["method"], _method_name)
        prepare = cls.__dict__.get("prepare")
        if inspect.isfunction(prepare) and not getattr(prepare, "__isabstractmethod__", False):
            cls.prepare = _labelling(prepare)  # type: ignore[method-assign]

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
    def sample_counts(cls) -> tuple[str, ...]:
        """The sample counts among ``sample_params``: int parameters whose range starts at 1 or above."""
        by_name = {p.name: p for p in cls.params}
        return tuple(n for n in cls.sample_params if _is_count(by_name[n]))

    @classmethod
    def sample_seeds(cls, params: Mapping[str, Any]) -> tuple[str, ...]:
        """The seeds among ``sample_params`` that have an effect in the resolved ``params`` (HBAO's seed
        has none with ``jitter: none``, its ``unused_when``)."""
        by_name = {p.name: p for p in cls.params}
        out = []
        for n in cls.sample_params:
            p = by_name[n]
            if _is_count(p) or p.kind is not int:
                continue
            if p.unused_when is not None and params.get(p.unused_when[0]) == p.unused_when[1]:
                continue
            out.append(n)
        return tuple(out)

    @classmethod
    def at_sample_scale(cls, params: Mapping[str, Any], scale: int, seed: int = 0) -> dict[str, Any]:
        """The resolved ``params`` with every sample count at ``scale`` times its declared default
        (clamped to its range's maximum), every seed of ``sample_params`` (an int that is no count) at its
        default plus ``seed`` and every other one (a pattern) at its default; the other parameters as given,
        so two settings that differ only in sample parameters give the same result (docs/plugins.md,
        "Sample parameters"). A method whose sample
        parameters constrain each other overrides this to keep the constraint (SAO: turns co-prime to
        samples)."""
        by_name = {p.name: p for p in cls.params}
        out = dict(params)
        for n in cls.sample_params:
            p = by_name[n]
            if _is_count(p):
                assert p.range is not None  # _is_count: a count has a range
                out[n] = int(min(p.default * scale, p.range[1]))
            elif p.kind is int and p.default is not None:
                hi = p.range[1] if p.range is not None else math.inf
                out[n] = int(min(p.default + seed, hi))
            else:
                out[n] = p.default
        return out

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


def _is_count(p: Param) -> bool:
    """A sample count: an int parameter whose range starts at 1 or above (a seed's starts at 0)."""
    return p.kind is int and p.range is not None and p.range[0] >= 1


def _labelling(prepare: Callable) -> Callable:
    """``prepare`` that tells the pass it returns which method it belongs to (for _pass_method_name)."""
    if getattr(prepare, "_aobench_labelling", False):
        return prepare

    @functools.wraps(prepare)
    def call(self, frame, params):
        p = prepare(self, frame, params)
        if getattr(p, "_aobench_method", None) is None:
            with contextlib.suppress(AttributeError, TypeError):  # a pass with __slots__ stays unnamed
                p._aobench_method = _method_name(self)
        return p

    call._aobench_guarded = True  # type: ignore[attr-defined]
    call._aobench_labelling = True  # type: ignore[attr-defined]
    return call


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
    sample = getattr(cls, "sample_params", ())
    if not isinstance(sample, tuple) or not set(sample) <= set(names) or len(set(sample)) != len(sample):
        raise DeclarationError(
            f"method {name!r}: sample_params must be a tuple of distinct parameter names, got {sample!r}"
        )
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
