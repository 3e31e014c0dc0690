"""Plan an experiment: validate everything, expand the sweeps, and key every task by its inputs.

The whole plan is made and checked before anything renders (fail early, with the file and the key
path): the methods' settings first (aobench/experiment/plan/settings.py), then the views, then the
jobs of each view (:class:`_Jobs`), each keyed by the content of its inputs
(aobench/experiment/store.py).
"""

from __future__ import annotations

import dataclasses
import os
from collections.abc import Callable
from dataclasses import dataclass, field
from functools import cache
from pathlib import Path
from typing import TYPE_CHECKING, Any, cast

from aobench.definition import AODefinition
from aobench.errors import ConfigError, UserError
from aobench.experiment.plan.jobs import GBufferJob, MethodJob, Plan, ReferenceJob, Setting, View, history
from aobench.experiment.plan.schema import ExperimentFile, MethodSpec, SceneEntry
from aobench.experiment.plan.settings import MethodSettings, method_settings, methods_record
from aobench.experiment.store import ArtifactStore, content_key
from aobench.fileio import check_output_path
from aobench.gbuffer import CHANNELS
from aobench.provenance import machine, versions
from aobench.runtime.mitsuba_variant import VARIANT_ENV, check_forced_variant
from aobench.scene import load_scene, parse_yaml

if TYPE_CHECKING:
    from aobench.methods.api import Method

PACKAGE = Path(__file__).resolve().parents[2]  # aobench/


@cache
def code_hash(*folders: str) -> str:
    """Hash of the Python and GLSL sources under the named folders of the aobench package."""
    files = []
    for folder in folders:
        base = PACKAGE / folder
        paths = [base] if base.is_file() else sorted(base.rglob("*"))
        files += [p for p in paths if p.suffix in (".py", ".glsl") and "__pycache__" not in p.parts]
    return content_key(*[(str(p.relative_to(PACKAGE)), p.read_bytes().hex()) for p in files])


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
    return cast(ExperimentFile, spec), path


def make_plan(
    source: str | Path | dict,
    out: str | Path | None = None,
    renderer: str | None = None,
    methods: list[dict[str, Any]] | None = None,
    split: bool | None = None,
) -> Plan:
    """Validate the experiment and every task it implies; nothing renders here. ``methods``, when
    given, replaces the file's ``methods:`` (a study's trial setting, aobench/tune/). ``renderer``: the
    GL renderer's name for the keys, else this machine's, read from a GL context made while the
    experiment is read (aobench/runtime/gl.py, RendererProbe). ``split``: plan the converged limits of
    the error split (docs/metrics.md, "The error split"); by default yes, but not for a study's trial
    (``methods`` given), whose objective is one column and whose every trial would pay a ladder per view."""
    split = methods is None if split is None else split
    if renderer is not None:
        return _make_plan(source, out, lambda: renderer, methods, split)
    from aobench.runtime.gl import RendererProbe

    probe = RendererProbe()
    try:
        return _make_plan(source, out, probe.result, methods, split)
    finally:
        probe.join()  # also when the experiment is refused: no thread is left inside Mesa


def _make_plan(source, out, renderer_of: Callable[[], str], methods, split: bool = True) -> Plan:
    from aobench.methods import discover

    spec, path = load_experiment(source)
    # a forced Mitsuba variant this build lacks, or one aobench cannot run, is one error before any
    # work, not a failure in every row (docs/cli.md, "Errors in input")
    check_forced_variant()
    if methods is not None:
        spec = spec.model_copy(update={"methods": [MethodSpec.model_validate(m) for m in methods]})
    label = str(path) if path else "<experiment>"
    base = path.parent if path else Path.cwd()
    # the first definition is the primary one: the manifest's defaults, the run folder's reference.npz
    definitions = spec.definitions()
    plugin_paths = _plugin_paths(spec, base, label)
    registry = discover(plugin_paths)
    metrics = _metrics(spec, label)
    # methods and their settings first: cheap, and most mistakes are here; per definition, since
    # parameters may take their defaults from it
    by_definition = {d: method_settings(spec, registry, d, label) for d in definitions}
    primary = by_definition[definitions[0]]
    heightfield = spec.reference.heightfield.enabled and any(cls.backend == "gl" for cls, _ in primary)
    views = _views(spec, base, label)
    # refused as every verb's output path is: empty, or inside a store (docs/cli.md, "Errors in input")
    if out is not None:
        output = check_output_path(out, "out")
    else:
        output = check_output_path(spec.output, f"{label}: output", base)
    store = ArtifactStore(output / ".store")
    problem = _unwritable(output)
    if problem:
        raise ConfigError(f"{label}: output: cannot write to {output} ({problem})")
    renderer = renderer_of()
    env = {"versions": versions(), "machine": machine(), "renderer": renderer}
    jobs = _Jobs(spec, definitions, by_definition, _channels(primary, heightfield), heightfield, env, split)
    for view in views:
        jobs.add_view(view)
    return Plan(
        spec.name,
        path,
        spec,
        definitions[0],
        views,
        jobs.gbuffers,
        jobs.references,
        jobs.runs,
        metrics,
        store,
        output,
        plugin_paths,
        renderer,
        environment=env,
        definitions=definitions,
        methods=methods_record(definitions, by_definition),
        heightfields=jobs.heightfields,
        limits=jobs.limits,
        skipped_metrics=_skipped_metrics(spec),
    )


def _plugin_paths(spec: ExperimentFile, base: Path, label: str) -> tuple[Path, ...]:
    """The experiment's plugin folders, resolved against its file's folder; each must be a folder."""
    plugin_paths = tuple((base / p).resolve() for p in spec.plugin_paths)
    for i, p in enumerate(plugin_paths):
        if not p.is_dir():
            raise ConfigError(f"{label}: plugin_paths[{i}]: {p} is not a folder")
    return plugin_paths


def _metrics(spec: ExperimentFile, label: str) -> tuple[str, ...]:
    """The metric columns the experiment asks for (default and ``all``: every metric), each a known one."""
    from aobench.metrics import METRIC_COLUMNS

    metrics = tuple(spec.metrics) if isinstance(spec.metrics, list) else METRIC_COLUMNS
    unknown = [m for m in metrics if m not in METRIC_COLUMNS]
    if unknown:
        raise ConfigError(f"{label}: metrics: unknown {unknown} (known: {list(METRIC_COLUMNS)}, or all)")
    return metrics


def _skipped_metrics(spec: ExperimentFile) -> tuple[str, ...]:
    """The on-request metrics (aobench.metrics.ON_REQUEST: FLIP) the workers leave NaN: every one when
    ``metrics:`` is left out, none for ``all``, those a list does not name (docs/metrics.md, "Metrics")."""
    from aobench.metrics import ON_REQUEST

    if spec.metrics == "all":
        return ()
    return tuple(m for m in ON_REQUEST if spec.metrics is None or m not in spec.metrics)


def _channels(primary: MethodSettings, heightfield: bool) -> tuple[str, ...]:
    """The G-buffer channels the plan renders: the union of what its methods and post passes read,
    and what the height-field reference reads when it is traced, in the G-buffer's order."""
    traced = ("view_depth", "view_normal", "view_normal_geo") if heightfield else ()
    return tuple(
        c
        for c in CHANNELS
        if c in traced
        or any(c in cls.channels or any(c in pc.channels for s in ss for pc, _ in s.post) for cls, ss in primary)
    )


def _views(spec: ExperimentFile, base: Path, label: str) -> list[View]:
    """Every view of the experiment's scene entries, in order; no view twice, no two views in one folder."""
    views: list[View] = []
    seen: dict[str, tuple[View, str]] = {}  # view folder: the view and where it was planned
    for i, entry in enumerate(spec.scenes):
        views += _entry_views(entry, base, f"{label}: scenes[{i}]", seen)
    return views


def _entry_views(entry: SceneEntry, base: Path, where: str, seen: dict[str, tuple[View, str]]) -> list[View]:
    """The views of one scene entry: each selected camera, a camera path's selected frames."""
    scene_path = entry.scene_file(base, where)  # a path or a shipped name (docs/scenes.md, "Scene files")
    # cameras and the content hash are all a plan needs; the worker builds the geometry
    scene = load_scene(scene_path, geometry=False)
    if entry.cameras is not None and not entry.cameras:
        # an empty list selects nothing; leaving the key out selects every camera
        raise ConfigError(f"{where}.cameras: the list is empty (leave cameras out for every camera of the scene)")
    names = entry.cameras or [c.name for c in scene.cameras]
    views = []
    for j, name in enumerate(names):
        try:
            frames = entry.selected(scene.frames(name))  # a camera path: one view per frame
        except UserError as exc:
            raise ConfigError(f"{where}.cameras[{j}]: {exc}") from None
        if not frames:
            raise ConfigError(f"{where}.frames: no frame of the path {name!r} is selected (frames, every)")
        for cam in frames:
            if entry.resolution:
                cam = dataclasses.replace(cam, resolution=entry.resolution)
            view = View(scene, cam, entry.resolution or None)
            _check_view_identity(view, f"{where}.cameras[{j}]" if entry.cameras else where, seen)
            views.append(view)
    return views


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


def _score_key(
    run_key: str,
    r: ReferenceJob,
    native: ReferenceJob | None,
    calibrate: bool,
    hf: dict[str, Any] | None,
    skipped: tuple[str, ...] = (),
    limit: dict[str, Any] | None = None,
) -> str:
    """The key of a run's scores: its output, every reference it is scored against, the metrics' code,
    and which on-request metrics the score leaves NaN (``_skipped_metrics``): a score without FLIP is
    never read as one with it, and the other way round. Every other metric is in every score, so the
    columns a ``metrics:`` list keeps do not key it; the run itself (render and timing) is keyed apart
    and is reused whichever metrics are asked for."""
    return content_key(
        "score",
        run_key,
        r.key,
        native.key if native else None,
        calibrate,
        hf["key"] if hf else None,
        code_hash("metrics.py"),
        {"not_computed": list(skipped)},
        limit["key"] if limit else None,  # the converged limit the error split is against
    )


def _forced_variant() -> list[dict[str, str]]:
    """A Mitsuba variant forced by the environment keys what Mitsuba computes (references, height-field
    references, Mitsuba methods); the variant picked by default goes with the machine and versions."""
    forced = os.environ.get(VARIANT_ENV)
    return [{"mitsuba_variant": forced}] if forced else []


@dataclass(eq=False)
class _Jobs:
    """The jobs of a plan, planned view by view: each keyed by its inputs, none planned twice."""

    spec: ExperimentFile
    definitions: list[AODefinition]
    by_definition: dict[AODefinition, MethodSettings]
    channels: tuple[str, ...]
    heightfield: bool  # a height-field reference is traced with each reference
    env: dict[str, Any]  # versions, machine, renderer: part of every timed key
    split: bool = True  # plan the converged limits of the error split
    gbuffers: list[GBufferJob] = field(default_factory=list)
    references: list[ReferenceJob] = field(default_factory=list)
    runs: list[MethodJob] = field(default_factory=list)
    heightfields: dict[str, dict[str, Any]] = field(default_factory=dict)  # reference key: its height field
    limits: dict[str, dict[str, Any]] = field(default_factory=dict)  # limit key: what it is the limit of
    variant_part: list[dict[str, str]] = field(default_factory=_forced_variant)
    planned: set[str] = field(default_factory=set)
    hashes: dict[type[Method], str] = field(default_factory=dict)
    chains: dict[str, MethodJob] = field(default_factory=dict)  # a temporal path: the run of its latest frame

    def source_hash(self, cls: type[Method]) -> str:
        """Once per plugin and plan: it reads every file of the plugin."""
        if cls not in self.hashes:
            self.hashes[cls] = cls.source_hash()
        return self.hashes[cls]

    def add_view(self, view: View) -> None:
        """The view's G-buffer, and for each definition its references, height field and runs."""
        cam = view.camera.summary()
        g = self._gbuffer(view, cam)
        self.gbuffers.append(g)
        for definition in self.definitions:
            r = self._reference(view, cam, definition)
            hf = self._heightfield(g, definition) if self.heightfield else None
            if hf is not None:
                self.heightfields[r.key] = hf  # traced by the reference's task, under its time limit
            for cls, settings in self.by_definition[definition]:
                for setting in settings:
                    self._run(view, cam, g, r, hf, definition, cls, setting)

    def _gbuffer(self, view: View, cam: dict[str, Any]) -> GBufferJob:
        key = content_key(
            "gbuffer",
            view.scene.content_hash,
            cam,
            self.channels,
            code_hash("gbuffer", "scene", "glsl"),
            versions()["moderngl"],
            self.env["renderer"],
        )
        return GBufferJob(view, self.channels, key)

    def _reference(self, view: View, cam: dict[str, Any], d: AODefinition) -> ReferenceJob:
        """The view's reference of ``d``, planned once however many runs are scored against it."""
        ref = self.spec.reference
        job = ReferenceJob(
            view,
            d,
            ref.target_stderr,
            ref.max_spp,
            ref.seed,
            content_key(
                "reference",
                view.scene.content_hash,
                cam,
                d.as_dict(),
                # not the height-field settings: a sweep of the thickness traces only the height-field
                # references again (docs/metrics.md, "The height-field bound")
                ref.model_dump(exclude={"time_limit_s", "heightfield"}),
                code_hash("reference", "mitsuba", "scene"),
                versions()["mitsuba"],
                versions()["drjit"],
                *self.variant_part,
            ),
        )
        if not any(other.key == job.key for other in self.references):
            self.references.append(job)
        return job

    def _heightfield(self, g: GBufferJob, d: AODefinition) -> dict[str, Any]:
        """The height-field reference of ``d`` traced against the G-buffer ``g``: its key and settings."""
        ref = self.spec.reference
        key = content_key(
            "heightfield",
            g.key,
            d.as_dict(),
            ref.model_dump(exclude={"time_limit_s"}),
            code_hash("reference"),
            versions()["drjit"],
            *self.variant_part,
        )
        return {
            "key": key,
            "thickness": ref.heightfield.thickness,
            "border": ref.heightfield.border,
            "target_stderr": ref.target_stderr,
            "max_spp": ref.max_spp,
            "seed": ref.seed,
            "gbuffer_key": g.key,
            "channels": list(g.channels),
        }

    def _run(
        self,
        view: View,
        cam: dict[str, Any],
        g: GBufferJob,
        r: ReferenceJob,
        hf: dict[str, Any] | None,
        definition: AODefinition,
        cls: type[Method],
        setting: Setting,
    ) -> None:
        """One setting's run of the view under ``definition``, unless the same run is planned already."""
        # a bare method's key has no post part, so adding post passes elsewhere changes nothing; the
        # run entry holds the counted cost columns too, so the counting code keys it
        method_part = (cls.name, self.source_hash(cls), code_hash("methods", "glsl", "cost.py"), setting.params)
        common: tuple[Any, ...] = (definition.as_dict(), g.key, self.spec.timing.measured(), self.env)
        if cls.backend == "mitsuba":
            common += tuple(self.variant_part)
        post_part = [(c.name, self.source_hash(c), p) for c, p in setting.post]
        chain = self._chain(view, setting, method_part, post_part, definition)
        previous = self.chains.get(chain) if chain is not None else None
        history_part = [{"history": previous.key}] if previous else []
        key = content_key("run", *method_part, *common, *([post_part] if post_part else []), *history_part)
        if key in self.planned:  # the same setting listed twice: render, time and score it once
            return
        self.planned.add(key)
        # also scored against the definition the method estimates, where it differs
        native_definition = cls.estimates.definition(definition)
        native = self._reference(view, cam, native_definition) if native_definition not in (None, definition) else None
        calibrate = cls.estimates.obscurance
        job_hf = hf if cls.backend == "gl" else None  # the decomposition is of screen-space error
        limit = self._limit(view, g, r, definition, cls, setting, post_part)
        job = MethodJob(
            view,
            setting.name,
            cls.backend,
            setting.params,
            key,
            g,
            r,
            _score_key(key, r, native, calibrate, job_hf, _skipped_metrics(self.spec), limit),
            definition,
            base_method=cls.name,
            post=tuple((c.name, p) for c, p in setting.post),
            row_params=setting.row_params(),
            stage_key=content_key("run", *method_part, *common) if post_part else None,
            native=native,
            calibrate=calibrate,
            heightfield=job_hf,
            history=history(previous),
            limit=limit,
        )
        self.runs.append(job)
        if chain is not None:
            self.chains[chain] = job

    def _limit(
        self,
        view: View,
        g: GBufferJob,
        r: ReferenceJob,
        definition: AODefinition,
        cls: type[Method],
        setting: Setting,
        post_part: list,
    ) -> dict[str, Any] | None:
        """The converged limit a run's error split is against (docs/metrics.md, "The error split"): keyed
        by everything but the setting's sample parameters, so the settings that differ only there share
        it; planned once. None for a Mitsuba method, a method without sample parameters, a pipeline
        with a temporal pass (its output depends on the previous frames, not on one setting), or a plan
        without the split (a study's trial, ``make_plan``)."""
        if not self.split or cls.backend != "gl" or not cls.sample_params:
            return None
        if any(getattr(c, "temporal", False) for c, _ in setting.post):
            return None
        fixed = {k: v for k, v in setting.params.items() if k not in cls.sample_params}

        def planned(post: list, name: str) -> str:
            key = content_key(
                "limit",
                cls.name,
                self.source_hash(cls),  # the method's code and its declared sample counts
                code_hash("methods", "glsl", "experiment/execute/limit.py"),
                fixed,
                post,
                definition.as_dict(),
                g.key,  # the view, its G-buffer and the GL renderer
                r.key,  # the noise floor the ladder stops at
            )
            record = {"view": view.folder, "method": name, "fixed": fixed, "definition": definition.as_dict()}
            self.limits.setdefault(key, record)
            return key

        # a pipeline's limit is its post passes applied to the method's own limit, which the bare
        # method's settings share (docs/metrics.md, "The error split")
        method_key = planned([], cls.name)
        if not post_part:
            return {"key": method_key}
        return {"key": planned(post_part, setting.name), "method_key": method_key}

    def _chain(
        self, view: View, setting: Setting, method_part: tuple, post_part: list, definition: AODefinition
    ) -> str | None:
        """A temporal pipeline on a camera path: the key of its chain of frames, else None. Frames are
        planned in order, and each frame's key holds the one before, so it covers every earlier frame."""
        if not (setting.post and getattr(setting.post[-1][0], "temporal", False) and view.camera.path is not None):
            return None
        camera_path = (view.scene.content_hash, view.camera.path, view.camera.resolution)
        return content_key("chain", camera_path, method_part, post_part, definition.as_dict())
