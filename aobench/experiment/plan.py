"""Plan an experiment: validate everything, expand the sweeps, and key every task by its inputs.

The whole plan is made and checked before anything renders (fail early, with the
file and the key path). One G-buffer per scene and camera with the union of the channels the
experiment's methods read; one reference per scene, camera and AO definition; one method run
per scene, camera, method and parameter setting (seeds and jitter modes are parameters).
"""

from __future__ import annotations

import dataclasses
import itertools
import os
from dataclasses import dataclass, field
from functools import cache
from pathlib import Path
from typing import Any

from aobench.definition import AODefinition
from aobench.errors import ConfigError, UserError
from aobench.experiment.schema import ExperimentFile, MethodSpec
from aobench.experiment.store import ArtifactStore, content_key
from aobench.gbuffer import CHANNELS
from aobench.provenance import machine, versions
from aobench.results import view_folder
from aobench.runtime.mitsuba_variant import VARIANT_ENV
from aobench.scene import Camera, Scene, load_scene, parse_yaml

PACKAGE = Path(__file__).resolve().parent.parent


@cache
def code_hash(*folders: str) -> str:
    """Hash of the Python and GLSL sources under the named folders of the aobench package."""
    files = []
    for folder in folders:
        base = PACKAGE / folder
        paths = [base] if base.is_file() else sorted(base.rglob("*"))
        files += [p for p in paths if p.suffix in (".py", ".glsl") and "__pycache__" not in p.parts]
    return content_key(*[(str(p.relative_to(PACKAGE)), p.read_bytes().hex()) for p in files])


@dataclass(frozen=True, eq=False)
class View:
    """One scene seen by one camera (with the experiment's resolution override applied)."""

    scene: Scene
    camera: Camera
    resolution_override: tuple[int, int] | None

    @property
    def label(self) -> str:
        return f"{self.scene.name}/{self.camera.name}"

    @property
    def folder(self) -> str:
        """The view's folder in a run folder (its identity for a reader: scene, camera, resolution)."""
        return view_folder(self.scene.name, self.camera.name, self.camera.width, self.camera.height)

    def record(self) -> dict[str, Any]:
        """What the run folder's manifest says of the view (a path's frame: its path and frame index)."""
        return {
            "view": self.folder,
            "scene": self.scene.name,
            "camera": self.camera.name,
            "width": self.camera.width,
            "height": self.camera.height,
            "scene_file": str(self.scene.path),
            "scene_hash": self.scene.content_hash,
            "path": self.camera.path,
            "frame": self.camera.frame,
        }


@dataclass(frozen=True, eq=False)
class GBufferJob:
    view: View
    channels: tuple[str, ...]
    key: str


@dataclass(frozen=True, eq=False)
class ReferenceJob:
    view: View
    definition: AODefinition
    target_stderr: float
    max_spp: int
    seed: int
    key: str


@dataclass(frozen=True, eq=False)
class Setting:
    """One planned setting of a method entry: the method's parameters and its post passes'."""

    cls: type
    params: dict[str, Any]
    post: tuple[tuple[type, dict[str, Any]], ...] = ()

    @property
    def name(self) -> str:
        """The pipeline's name, the rows' ``method``: ``hbao``, or ``hbao+bilateral`` with a post pass."""
        return "+".join([self.cls.name, *(c.name for c, _ in self.post)])

    def row_params(self) -> dict[str, Any]:
        """Every parameter of the pipeline, a post pass's as ``<pass>.<name>`` (its position when a
        pass repeats)."""
        out = dict(self.params)
        names = [c.name for c, _ in self.post]
        for i, (c, params) in enumerate(self.post):
            prefix = c.name if names.count(c.name) == 1 else f"{c.name}{i + 1}"
            out.update({f"{prefix}.{k}": v for k, v in params.items()})
        return out


@dataclass(frozen=True, eq=False)
class MethodJob:
    view: View
    method: str  # the pipeline's name (Setting.name)
    backend: str
    params: dict[str, Any]  # the method's own
    key: str
    gbuffer: GBufferJob
    reference: ReferenceJob
    score_key: str
    base_method: str = ""
    post: tuple[tuple[str, dict[str, Any]], ...] = ()  # (post pass, its parameters), in order
    row_params: dict[str, Any] = field(default_factory=dict)
    stage_key: str | None = None  # with post passes: the run key of the method's own output
    native: ReferenceJob | None = None  # the reference of the definition the method estimates, if not the experiment's
    calibrate: bool = False  # an obscurance method: also score after the best power remap
    heightfield: dict[str, Any] | None = None  # the height-field reference's key and settings
    definition: AODefinition | None = None  # the AO definition it is scored against
    # a temporal pipeline on a camera path: the previous frame's run (its key, G-buffer key and channels,
    # camera name), whose stored output is this frame's history; None on a path's first frame
    history: dict[str, Any] | None = None


@dataclass(eq=False)
class Plan:
    name: str
    path: Path | None
    spec: ExperimentFile
    definition: AODefinition
    views: list[View]
    gbuffers: list[GBufferJob]
    references: list[ReferenceJob]
    runs: list[MethodJob]
    metrics: tuple[str, ...]
    store: ArtifactStore
    output: Path
    plugin_paths: tuple[Path, ...]
    renderer: str
    environment: dict[str, Any] = field(default_factory=dict)
    definitions: list[AODefinition] = field(default_factory=list)  # every definition scored; [0] = definition
    methods: dict[str, dict[str, Any]] = field(default_factory=dict)  # name: backend, defaults, settings
    heightfields: dict[str, dict[str, Any]] = field(default_factory=dict)  # reference key: its height field

    def counts(self) -> dict[str, tuple[int, int]]:
        """(total, already cached) per kind of artifact."""

        def cached(kind, jobs):
            return sum(self.store.has(kind, j.key) for j in jobs)

        return {
            "gbuffers": (len(self.gbuffers), cached("gbuffer", self.gbuffers)),
            "references": (len(self.references), cached("reference", self.references)),
            "method runs": (len(self.runs), cached("run", self.runs)),
        }


def expand_sweep(params: dict[str, Any], zipped: list[list[str]], where: str) -> list[dict[str, Any]]:
    """Every parameter setting of a sweep: a list value sweeps; ``zipped`` groups advance together;
    the groups and the other swept parameters form a cartesian product."""
    swept = {k: v for k, v in params.items() if isinstance(v, list)}
    fixed = {k: v for k, v in params.items() if not isinstance(v, list)}
    for k, v in swept.items():
        if not v:
            raise ConfigError(f"{where}.params.{k}: empty sweep (give at least one value)")
    axes: list[list[dict[str, Any]]] = []
    grouped: set[str] = set()
    for i, group in enumerate(zipped):
        missing = [k for k in group if k not in swept]
        if missing:
            raise ConfigError(f"{where}.zip[{i}]: {missing} are not swept parameters (lists) of this method")
        if grouped & set(group):
            raise ConfigError(f"{where}.zip[{i}]: a parameter is in two zip groups")
        lengths = {k: len(swept[k]) for k in group}
        if len(set(lengths.values())) > 1:
            raise ConfigError(f"{where}.zip[{i}]: zipped lists must have equal lengths, got {lengths}")
        grouped |= set(group)
        axes.append([dict(zip(group, values, strict=True)) for values in zip(*(swept[k] for k in group), strict=True)])
    for k, v in swept.items():
        if k not in grouped:
            axes.append([{k: value} for value in v])
    settings = []
    for combo in itertools.product(*axes):
        setting = dict(fixed)
        for part in combo:
            setting.update(part)
        settings.append(setting)
    return settings


def load_experiment(source: str | Path | dict) -> tuple[ExperimentFile, Path | None]:
    if isinstance(source, dict):
        from pydantic import ValidationError

        from aobench.scene.loader import _validation_message

        try:
            return ExperimentFile.model_validate(source), None
        except ValidationError as exc:
            raise ConfigError(_validation_message("<experiment>", exc, source, None)) from None
    path = Path(source)
    spec, _ = parse_yaml(path, ExperimentFile)
    return spec, path


def make_plan(
    source: str | Path | dict,
    out: str | Path | None = None,
    renderer: str | None = None,
    methods: list[dict[str, Any]] | None = None,
) -> Plan:
    """Validate the experiment and every task it implies; nothing renders here. ``methods``, when
    given, replaces the file's ``methods:`` (a study's trial setting, aobench/tune/). ``renderer``: the
    GL renderer's name for the keys, else this machine's, read from a GL context made while the
    experiment is read (aobench/runtime/gl.py, RendererProbe)."""
    if renderer is not None:
        return _make_plan(source, out, lambda: renderer, methods)
    from aobench.runtime.gl import RendererProbe

    probe = RendererProbe()
    try:
        return _make_plan(source, out, probe.result, methods)
    finally:
        probe.join()  # also when the experiment is refused: no thread is left inside Mesa


def _make_plan(source, out, renderer_of, methods) -> Plan:
    from aobench.methods import discover
    from aobench.metrics import METRIC_COLUMNS

    spec, path = load_experiment(source)
    if methods is not None:
        spec = spec.model_copy(update={"methods": [MethodSpec.model_validate(m) for m in methods]})
    label = str(path) if path else "<experiment>"
    base = path.parent if path else Path.cwd()
    definitions = spec.definitions()
    definition = definitions[0]  # the primary one: the manifest's defaults, the run folder's reference.npz

    plugin_paths = tuple((base / p).resolve() for p in spec.plugin_paths)
    for i, p in enumerate(plugin_paths):
        if not p.is_dir():
            raise ConfigError(f"{label}: plugin_paths[{i}]: {p} is not a folder")
    registry = discover(plugin_paths)

    metrics = tuple(spec.metrics) if spec.metrics is not None else METRIC_COLUMNS
    unknown = [m for m in metrics if m not in METRIC_COLUMNS]
    if unknown:
        raise ConfigError(f"{label}: metrics: unknown {unknown} (known: {list(METRIC_COLUMNS)})")

    # methods and their settings first: cheap, and most mistakes are here; per definition, since
    # parameters may take their defaults from it
    settings_by_definition = {d: _method_settings(spec, registry, d, label) for d in definitions}
    method_settings = settings_by_definition[definition]
    heightfield = spec.reference.heightfield.enabled and any(cls.backend == "gl" for cls, _ in method_settings)
    traced = ("view_depth", "view_normal") if heightfield else ()  # what the height-field reference reads
    channels = tuple(
        c
        for c in CHANNELS
        if c in traced
        or any(
            c in cls.channels or any(c in pc.channels for s in ss for pc, _ in s.post) for cls, ss in method_settings
        )
    )

    views: list[View] = []
    seen: dict[str, tuple[View, str]] = {}  # view folder: the view and where it was planned
    for i, entry in enumerate(spec.scenes):
        where = f"{label}: scenes[{i}]"
        scene_path = entry.scene_file(base, where)  # a path or a shipped name (README "Scene files")
        # cameras and the content hash are all a plan needs; the worker builds the geometry
        scene = load_scene(scene_path, geometry=False)
        names = entry.cameras or [c.name for c in scene.cameras]
        for j, name in enumerate(names):
            try:
                frames = entry.selected(scene.frames(name))  # a camera path: one view per frame
            except UserError as exc:
                raise ConfigError(f"{where}.cameras[{j}]: {exc}") from None
            if not frames:
                raise ConfigError(f"{where}.frames: no frame of the path {name!r} is selected (frames, every)")
            for cam in frames:
                if entry.resolution:
                    cam = dataclasses.replace(cam, resolution=tuple(entry.resolution))
                view = View(scene, cam, tuple(entry.resolution) if entry.resolution else None)
                _check_view_identity(view, f"{where}.cameras[{j}]" if entry.cameras else where, seen)
                views.append(view)

    output = Path(out) if out is not None else (base / spec.output)
    store = ArtifactStore(output / ".store")
    problem = _unwritable(output)
    if problem:
        raise ConfigError(f"{label}: output: cannot write to {output} ({problem})")

    renderer = renderer_of()
    env = {"versions": versions(), "machine": machine(), "renderer": renderer}
    # a Mitsuba variant forced by the environment keys what Mitsuba computes (references, height-field
    # references, Mitsuba methods); the variant picked by default goes with the machine and versions
    forced_variant = os.environ.get(VARIANT_ENV)
    variant_part = [{"mitsuba_variant": forced_variant}] if forced_variant else []

    gbuffers, references, runs = [], [], []
    heightfields: dict[str, dict[str, Any]] = {}  # reference key: the height-field reference traced with it
    planned: set[str] = set()
    hashes: dict[type, str] = {}
    chains: dict[str, MethodJob] = {}  # a temporal pipeline's path: the run of its latest frame planned

    def source_hash(cls: type) -> str:  # once per plugin and plan: it reads every file of the plugin
        if cls not in hashes:
            hashes[cls] = cls.source_hash()
        return hashes[cls]

    for view in views:
        cam = view.camera.summary()
        g = GBufferJob(
            view,
            channels,
            content_key(
                "gbuffer",
                view.scene.content_hash,
                cam,
                channels,
                code_hash("gbuffer", "scene", "glsl"),
                versions()["moderngl"],
                renderer,
            ),
        )

        def reference(d: AODefinition) -> ReferenceJob:
            job = ReferenceJob(
                view,  # noqa: B023 (called in this iteration only)
                d,
                spec.reference.target_stderr,
                spec.reference.max_spp,
                spec.reference.seed,
                content_key(
                    "reference",
                    view.scene.content_hash,  # noqa: B023
                    cam,  # noqa: B023
                    d.as_dict(),
                    spec.reference.model_dump(exclude={"time_limit_s"}),
                    code_hash("reference", "mitsuba", "scene"),
                    versions()["mitsuba"],
                    versions()["drjit"],
                    *variant_part,
                ),
            )
            if not any(other.key == job.key for other in references):
                references.append(job)
            return job

        gbuffers.append(g)
        for definition in definitions:  # each definition: its own references and runs of this view
            method_settings = settings_by_definition[definition]
            r = reference(definition)
            hf = None
            if heightfield:
                hf_spec = spec.reference.model_dump(exclude={"time_limit_s"})
                hf = {
                    "key": content_key(
                        "heightfield",
                        g.key,
                        definition.as_dict(),
                        hf_spec,
                        code_hash("reference"),
                        versions()["drjit"],
                        *variant_part,
                    ),
                    "thickness": spec.reference.heightfield.thickness,
                    "border": spec.reference.heightfield.border,
                    "target_stderr": spec.reference.target_stderr,
                    "max_spp": spec.reference.max_spp,
                    "seed": spec.reference.seed,
                    "gbuffer_key": g.key,
                    "channels": list(g.channels),
                }
                heightfields[r.key] = hf  # traced by the reference's task, under its time limit
            for cls, settings in method_settings:
                for setting in settings:
                    # a bare method's key has no post part, so adding post passes elsewhere changes nothing
                    method_part = (cls.name, source_hash(cls), code_hash("methods", "glsl"), setting.params)
                    common = (definition.as_dict(), g.key, spec.timing.measured(), env)
                    if cls.backend == "mitsuba":
                        common += tuple(variant_part)
                    post_part = [(c.name, source_hash(c), p) for c, p in setting.post]
                    chain = previous = None
                    if (
                        setting.post
                        and getattr(setting.post[-1][0], "temporal", False)
                        and view.camera.path is not None
                    ):
                        # frames in order: each frame's key holds the one before, so it covers every earlier frame
                        camera_path = (view.scene.content_hash, view.camera.path, view.camera.resolution)
                        chain = content_key("chain", camera_path, method_part, post_part, definition.as_dict())
                        previous = chains.get(chain)
                    history_part = [{"history": previous.key}] if previous else []
                    key = content_key("run", *method_part, *common, *([post_part] if post_part else []), *history_part)
                    stage_key = content_key("run", *method_part, *common) if post_part else None
                    if key in planned:  # the same setting listed twice: render, time and score it once
                        continue
                    planned.add(key)
                    # also scored against the definition the method estimates, where it differs
                    native_definition = cls.estimates.definition(definition)
                    native = reference(native_definition) if native_definition not in (None, definition) else None
                    calibrate = cls.estimates.obscurance
                    job_hf = hf if cls.backend == "gl" else None  # the decomposition is of screen-space error
                    score = content_key(
                        "score",
                        key,
                        r.key,
                        native.key if native else None,
                        calibrate,
                        job_hf["key"] if job_hf else None,
                        code_hash("metrics.py"),
                    )
                    post = tuple((c.name, p) for c, p in setting.post)
                    row_params = setting.row_params()
                    runs.append(
                        MethodJob(
                            view,
                            setting.name,
                            cls.backend,
                            setting.params,
                            key,
                            g,
                            r,
                            score,
                            cls.name,
                            post,
                            row_params,
                            stage_key,
                            native,
                            calibrate,
                            job_hf,
                            definition,
                            _history(previous),
                        )
                    )
                    if chain is not None:
                        chains[chain] = runs[-1]
    definition = definitions[0]
    methods: dict[str, dict[str, Any]] = {}
    every = [pair for d in definitions for pair in settings_by_definition[d]]  # the primary's first
    for cls, settings in every:
        for setting in settings:
            defaults = Setting(
                cls, cls.resolve({}, definition), tuple((c, c.resolve({}, definition)) for c, _ in setting.post)
            )
            info = methods.setdefault(
                setting.name,
                {
                    "backend": cls.backend,
                    "estimates": cls.estimates.text(),
                    "paper": cls.paper,
                    "post": [c.name for c, _ in setting.post],
                    "defaults": defaults.row_params(),
                    "settings": [],
                },
            )
            if setting.row_params() not in info["settings"]:
                info["settings"].append(setting.row_params())
    return Plan(
        spec.name,
        path,
        spec,
        definition,
        views,
        gbuffers,
        references,
        runs,
        metrics,
        store,
        output,
        plugin_paths,
        renderer,
        environment=env,
        definitions=definitions,
        methods=methods,
        heightfields=heightfields,
    )


def _method_settings(spec: ExperimentFile, registry, definition: AODefinition, label: str) -> list:
    """Every method entry's (class, settings), each setting with its post passes, resolved for ``definition``."""
    method_settings: list[tuple[type, list[Setting]]] = []
    for i, m in enumerate(spec.methods):
        where = f"{label}: methods[{i}]"
        cls = _plugin(registry, m.name, "method", f"{where}.name")
        settings = _settings(cls, m.params, m.zip, definition, where)
        chains: list[tuple[tuple[type, dict], ...]] = [()]
        for j, post in enumerate(m.post):
            post_where = f"{where}.post[{j}]"
            post_cls = _plugin(registry, post.name, "post", f"{post_where}.name")
            if cls.backend != "gl":
                raise ConfigError(
                    f"{post_where}: post passes run on a GL method's output; {cls.name!r} is {cls.backend}"
                )
            if getattr(post_cls, "temporal", False) and j != len(m.post) - 1:
                raise ConfigError(
                    f"{post_where}: {post.name!r} reads its own previous output: it must be the last pass"
                )
            post_settings = _settings(post_cls, post.params, post.zip, definition, post_where)
            chains = [(*chain, (post_cls, p)) for chain in chains for p in post_settings]
        method_settings.append((cls, [Setting(cls, p, chain) for p in settings for chain in chains]))
    return method_settings


def _history(previous: MethodJob | None) -> dict[str, Any] | None:
    """What a worker needs of the previous frame's run to read it as history."""
    if previous is None:
        return None
    g = previous.gbuffer
    return {"key": previous.key, "gbuffer_key": g.key, "channels": list(g.channels), "camera": g.view.camera.name}


def _plugin(registry, name: str, kind: str, where: str) -> type:
    """The registered plugin ``name`` of ``kind`` ("method" or "post"), or a ConfigError at ``where``."""
    try:
        cls = registry.get(name)
    except UserError as exc:
        raise ConfigError(f"{where}: {exc}") from None
    if cls.kind != kind:
        what = "a post pass (list it under a method's post:)" if cls.kind == "post" else "a method, not a post pass"
        raise ConfigError(f"{where}: {name!r} is {what}")
    return cls


def _settings(cls: type, params: dict, zipped: list, definition: AODefinition, where: str) -> list[dict]:
    """Every resolved parameter setting of one entry's sweep."""
    out = []
    for setting in expand_sweep(dict(params), [list(g) for g in zipped], where):
        try:
            resolved = cls.canonical(cls.resolve(setting, definition))
        except UserError as exc:
            raise ConfigError(f"{where}.params: {exc}") from None
        if resolved not in out:  # settings that differ only in a parameter without effect: once
            out.append(resolved)
    return out


def _check_view_identity(view: View, where: str, seen: dict[str, tuple[View, str]]) -> None:
    """A view is (scene content, camera, resolution): two different views may not share a run
    folder's image folder, and one view is not planned twice."""
    folder = view.folder
    if folder not in seen:
        seen[folder] = (view, where)
        return
    other, other_where = seen[folder]
    if other.scene.content_hash == view.scene.content_hash and other.camera.summary() == view.camera.summary():
        raise ConfigError(f"{where}: view {folder} is already planned by {other_where}")
    raise ConfigError(
        f"{where}: view {folder} ({view.scene.path}) has the name of a different view planned by "
        f"{other_where} ({other.scene.path}): give the scenes different names"
    )


def _unwritable(output: Path) -> str | None:
    """Why nothing can be written under ``output`` (None if it can), creating nothing: a dry run
    leaves no trace."""
    probe = output
    while not probe.exists():
        if probe.parent == probe:
            return "no existing parent folder"
        probe = probe.parent
    if not probe.is_dir():
        return f"{probe} is a file, not a folder"
    if not os.access(probe, os.W_OK | os.X_OK):
        return f"{probe} is not writable"
    return None
