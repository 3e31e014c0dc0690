"""What a plan holds: the views and the jobs planned for them, each keyed by its inputs.

One G-buffer per view with the union of the channels the experiment's methods read; one reference
per view and AO definition; one method run per view, pipeline setting and definition
(docs/experiments.md, "Experiment files"); one converged limit per view, definition and setting less
its sample parameters (docs/metrics.md, "The error split").
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

from aobench.definition import AODefinition
from aobench.experiment.plan.schema import ExperimentFile
from aobench.experiment.store import ArtifactStore
from aobench.results import view_folder
from aobench.scene import Camera, Scene

if TYPE_CHECKING:  # the planner imports the methods package only when it discovers the plugins
    from aobench.methods.api import Method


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

    cls: type[Method]
    params: dict[str, Any]
    post: tuple[tuple[type[Method], dict[str, Any]], ...] = ()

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
    definition: AODefinition  # the AO definition it is scored against
    base_method: str = ""
    post: tuple[tuple[str, dict[str, Any]], ...] = ()  # (post pass, its parameters), in order
    row_params: dict[str, Any] = field(default_factory=dict)
    stage_key: str | None = None  # with post passes: the run key of the method's own output
    native: ReferenceJob | None = None  # the reference of the definition the method estimates, if not the experiment's
    calibrate: bool = False  # an obscurance method: also score after the best power remap
    heightfield: dict[str, Any] | None = None  # the height-field reference's key and settings
    # a temporal pipeline on a camera path: the previous frame's run (its key, G-buffer key and channels,
    # camera name), whose stored output is this frame's history; None on a path's first frame
    history: dict[str, Any] | None = None
    # the setting's converged limit (its store key and the parameters it fixes), shared by every setting
    # that differs only in sample parameters; None where there is none (docs/metrics.md, "The error split")
    limit: dict[str, Any] | None = None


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
    limits: dict[str, dict[str, Any]] = field(default_factory=dict)  # limit key: what it is the limit of
    skipped_metrics: tuple[str, ...] = ()  # on-request metrics (aobench.metrics.ON_REQUEST) the workers leave NaN

    def counts(self) -> dict[str, tuple[int, int]]:
        """(total, already cached) per kind of artifact."""

        def cached(kind, jobs):
            return sum(self.store.has(kind, j.key) for j in jobs)

        return {
            "gbuffers": (len(self.gbuffers), cached("gbuffer", self.gbuffers)),
            "references": (len(self.references), cached("reference", self.references)),
            "method runs": (len(self.runs), cached("run", self.runs)),
            # each computed by the first of its runs that is not cached, then read from the store
            "converged limits": (len(self.limits), sum(self.store.has("limit", k) for k in self.limits)),
        }


def history(previous: MethodJob | None) -> dict[str, Any] | None:
    """What a worker needs of the previous frame's run to read it as history."""
    if previous is None:
        return None
    g = previous.gbuffer
    return {"key": previous.key, "gbuffer_key": g.key, "channels": list(g.channels), "camera": g.view.camera.name}
