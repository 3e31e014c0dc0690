"""The experiment file format (YAML), validated with pydantic: unknown keys are errors.

Documented in docs/experiments.md, "Experiment files". Paths (scenes, output, plugin_paths)
are relative to the experiment file; a scene may be named instead (docs/scenes.md, "Scene files").

The only home of the experiment-level defaults: a default that is also the AO definition's, the
reference's, the timing protocol's or a time limit's is read from where that is declared
(aobench/definition.py, aobench/timing.py, aobench/timelimit.py), so the command line, the task and
the report agree with the schema.
"""

from __future__ import annotations

from pathlib import Path
from typing import Annotated, Any, ClassVar, Literal

from pydantic import BaseModel, ConfigDict, Field, PrivateAttr, field_validator, model_validator

from aobench import catalog
from aobench.definition import (
    DEFAULT_FALLOFF,
    DEFAULT_MAX_SPP,
    DEFAULT_RADIUS,
    DEFAULT_TARGET_STDERR,
    DEFAULT_WEIGHTING,
    Falloff,
    Weighting,
)
from aobench.errors import ConfigError
from aobench.experiment.record.output_folder import DEFAULT_OUTPUT
from aobench.scene.camera import MAX_RESOLUTION
from aobench.timelimit import DEFAULT_TIME_LIMIT_S
from aobench.timing import DEFAULT_MAX_REPEATS, DEFAULT_REL_CI, DEFAULT_REPEATS, DEFAULT_WARMUP

Positive = Annotated[float, Field(gt=0, allow_inf_nan=False)]
Resolution = tuple[Annotated[int, Field(ge=1, le=MAX_RESOLUTION)], Annotated[int, Field(ge=1, le=MAX_RESOLUTION)]]


class _Strict(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True)


def _or_a_string(handler: Any, core_schema: Any, meaning: str) -> dict:
    """The JSON Schema of a model that also takes a bare string (its shorthand): editors and
    ``aobench schema`` accept what the validator accepts."""
    return {"anyOf": [{"type": "string", "description": meaning}, handler(core_schema)]}


class SceneEntry(_Strict):
    path: str | None = None  # a scene file, relative to the experiment file
    name: str | None = None  # a shipped scene (aobench/catalog.py)
    cameras: list[str] | None = None  # default: every camera of the scene
    resolution: Resolution | None = None  # overrides the cameras' resolution
    # a camera path's frames to run (docs/experiments.md, "Experiment files"): [start, stop), every k-th from start
    frames: tuple[Annotated[int, Field(ge=0)], Annotated[int, Field(ge=1)]] | None = None
    every: Annotated[int, Field(ge=1)] = 1
    # a bare string in `scenes:` is a path when that file exists, else a shipped name (docs/scenes.md, "Scene files")
    _bare: bool = PrivateAttr(default=False)
    shorthand: ClassVar[str] = "a scene file or a shipped scene's name"

    @classmethod
    def __get_pydantic_json_schema__(cls, core_schema: Any, handler: Any) -> dict:
        return _or_a_string(handler, core_schema, cls.shorthand)

    @model_validator(mode="wrap")
    @classmethod
    def _shorthand(cls, v: Any, handler: Any) -> SceneEntry:
        if not isinstance(v, str):
            return handler(v)
        entry = handler({"path": v})
        entry._bare = True
        return entry

    @model_validator(mode="after")
    def _one_source(self) -> SceneEntry:
        if (self.path is None) == (self.name is None):
            raise ValueError("give either path (a scene file) or name (a shipped scene), not both or neither")
        if self.frames is not None and self.frames[0] >= self.frames[1]:
            raise ValueError(f"frames is [start, stop) with start < stop, got {list(self.frames)}")
        return self

    def selected(self, frames: tuple) -> list:
        """The frames of one camera this entry runs: a path's frames within ``frames`` and ``every``;
        a fixed camera (no frame index) always."""
        start, stop = self.frames if self.frames is not None else (0, None)
        return [
            f
            for f in frames
            if f.frame is None
            or (f.frame >= start and (stop is None or f.frame < stop) and (f.frame - start) % self.every == 0)
        ]

    def scene_file(self, base: Path, where: str) -> Path:
        """The scene file this entry names; ``where`` (the key path) leads every error."""
        if self.name is not None:
            return catalog.shipped("scenes", self.name, f"{where}.name")
        assert self.path is not None  # _one_source: a path where there is no name
        path, _ = catalog.find("scenes", self.path, base, where, by_name=self._bare)
        if not path.is_file():
            raise ConfigError(f"{where if self._bare else where + '.path'}: scene file {path} not found")
        return path


class AOSpec(_Strict):
    """The AO definition to score against; a list in any field sweeps it (docs/experiments.md, "Experiment files")."""

    radius: Positive | Annotated[list[Positive], Field(min_length=1)] = DEFAULT_RADIUS
    falloff: Falloff | Annotated[list[Falloff], Field(min_length=1)] = DEFAULT_FALLOFF
    weighting: Weighting | Annotated[list[Weighting], Field(min_length=1)] = DEFAULT_WEIGHTING

    def definitions(self) -> list[tuple[float, str, str]]:
        """(radius, falloff, weighting) of every combination of the listed values, in order."""
        import itertools

        def values(v):
            return v if isinstance(v, list) else [v]

        return list(itertools.product(values(self.radius), values(self.falloff), values(self.weighting)))


class HeightfieldSpec(_Strict):
    """The height-field reference (docs/metrics.md, "Error decomposition"): the AO definition traced against
    the G-buffer's depth, what a screen-space method could know at best."""

    enabled: bool = True
    thickness: Positive | None = None  # None: infinite (what HBAO and GTAO assume)
    border: Literal["open", "clamp"] = "open"


class ReferenceSpec(_Strict):
    target_stderr: Positive = DEFAULT_TARGET_STDERR
    max_spp: Annotated[int, Field(ge=1)] = DEFAULT_MAX_SPP
    seed: Annotated[int, Field(ge=0)] = 0
    # the watchdog of one reference task (seconds); not part of the reference's cache key
    time_limit_s: Positive = 3600.0
    heightfield: HeightfieldSpec = HeightfieldSpec()


class PostSpec(_Strict):
    """A post pass run on the method's output (docs/methods.md, "Post passes")."""

    name: str
    params: dict[str, Any] = {}
    zip: list[list[str]] = []


class MethodSpec(_Strict):
    name: str
    params: dict[str, Any] = {}
    # groups of swept parameters whose lists advance together instead of forming a product
    zip: list[list[str]] = []
    # post passes in order, each with its own sweep: the entry's rows are the whole pipeline
    post: list[PostSpec] = []

    shorthand: ClassVar[str] = "a method's name (its defaults)"

    @model_validator(mode="before")
    @classmethod
    def _name_shorthand(cls, v: Any) -> Any:
        return {"name": v} if isinstance(v, str) else v  # `methods: [hbao]`: the method at its defaults

    @classmethod
    def __get_pydantic_json_schema__(cls, core_schema: Any, handler: Any) -> dict:
        return _or_a_string(handler, core_schema, cls.shorthand)


class TimingSpec(_Strict):
    warmup: Annotated[int, Field(ge=0, le=100)] = DEFAULT_WARMUP
    repeats: Annotated[int, Field(ge=1, le=1000)] = DEFAULT_REPEATS  # at least; then until within rel_ci
    max_repeats: Annotated[int, Field(ge=1, le=1000)] = DEFAULT_MAX_REPEATS
    rel_ci: Annotated[float, Field(gt=0, le=1)] = DEFAULT_REL_CI  # the median's 95% interval, relative
    time_limit_s: Positive = DEFAULT_TIME_LIMIT_S  # the watchdog of one method run; not part of any cache key
    clock: Literal["auto", "wall_finish", "gl_query", "wall"] = "auto"
    # the ray executor: time on a host that runs several Ray nodes (docs/ray.md, "Ray"); not in any key
    shared_host: Literal["refuse", "allow"] = "refuse"

    def measured(self) -> dict[str, Any]:
        """The settings that change measured numbers (what a timed cache key hashes)."""
        return self.model_dump(exclude={"time_limit_s", "shared_host"})


class ReportSpec(_Strict):
    """What the report tabulates (docs/reports.md, "Reports"): the equal-time budgets and equal-error targets."""

    budgets_ms: Annotated[list[Positive], Field(min_length=1)] | None = None  # default 1, 2, 4, 8, 16
    errors: Annotated[list[Positive], Field(min_length=1)] | None = None  # default: the path tracer's errors


# the error metrics a study may minimise: lower is better for each (docs/tuning.md, "Tuning")
Objective = Literal[
    "rmse", "mae", "mse", "mse_debiased", "relmse", "flip", "rmse_native", "mae_native", "rmse_calibrated",
    "rmse_hf", "mae_hf", "edges_rmse", "far_rmse", "border_rmse",
]  # fmt: skip


class SearchRange(_Strict):
    """Where a numeric parameter is searched: within its declared range unless low or high narrow it;
    ``log`` default: on when the range spans two decades or more (docs/tuning.md, "Tuning")."""

    low: float | None = None
    high: float | None = None
    log: bool | None = None


class SplitSpec(_Strict):
    """A seeded split of the views into training and held-out test views, by scene (docs/tuning.md, "Tuning")."""

    test_fraction: Annotated[float, Field(gt=0, lt=1)] = 0.3
    seed: Annotated[int, Field(ge=0)] = 0


class TuneSpec(_Strict):
    """``aobench tune``: which parameters to search, on which views, for which time budgets (docs/tuning.md, "Tuning")."""

    # names (each in its declared range), or name: a range, or name: a list of values to choose from;
    # default: every numeric and choice parameter that is not the AO definition's or a seed
    params: list[str] | dict[str, SearchRange | Annotated[list[Any], Field(min_length=1)] | None] | None = None
    objective: Objective = "rmse"  # its mean over the training views is minimised
    budgets_ms: Annotated[list[Positive], Field(min_length=1)] | None = None  # a trial over budget is infeasible
    train: Annotated[list[str], Field(min_length=1)] | None = None  # views: "scene" or "scene/camera"
    test: Annotated[list[str], Field(min_length=1)] | None = None
    split: SplitSpec | None = None  # default when no train/test lists: SplitSpec()
    mix_cameras: bool = False  # allow cameras of one scene on both sides of the split
    sampler: Literal["auto", "tpe", "nsga2", "random"] = "auto"  # auto: tpe for one budget, nsga2 for several
    trials: Annotated[int, Field(ge=1, le=100000)] = 30
    seed: Annotated[int, Field(ge=0)] = 0  # the sampler's: the same seed asks for the same trials

    @model_validator(mode="after")
    def _one_split(self) -> TuneSpec:
        if (self.train is None) != (self.test is None):
            raise ValueError("give both train and test (lists of views), or neither")
        if self.train is not None and self.split is not None:
            raise ValueError("give either train and test lists or split, not both")
        return self


class ExperimentFile(_Strict):
    name: Annotated[str, Field(min_length=1, pattern=r"^[A-Za-z0-9_.-]+$")]
    description: str = ""
    scenes: Annotated[list[SceneEntry], Field(min_length=1)]
    ao: AOSpec | Annotated[list[AOSpec], Field(min_length=1)] = AOSpec()  # a list: several definitions
    reference: ReferenceSpec = ReferenceSpec()
    methods: Annotated[list[MethodSpec], Field(min_length=1)]
    timing: TimingSpec = TimingSpec()
    # the metric columns: default every one, flip left NaN (computed on request only); "all": every one,
    # flip computed; a list: those, flip computed where listed (docs/metrics.md, "Metrics")
    metrics: list[str] | Literal["all"] | None = None
    output: str = DEFAULT_OUTPUT
    executor: Literal["local", "ray"] = "local"
    plugin_paths: list[str] = []
    report: ReportSpec = ReportSpec()
    tune: TuneSpec = TuneSpec()  # read by `aobench tune` only

    def definitions(self):
        """Every AO definition the experiment scores against, without repeats, the first primary."""
        from aobench.definition import AODefinition

        specs = self.ao if isinstance(self.ao, list) else [self.ao]
        out = [AODefinition(*d) for spec in specs for d in spec.definitions()]
        return list(dict.fromkeys(out))

    @field_validator("name")
    @classmethod
    def _folder_name(cls, v: str) -> str:
        if v in (".", ".."):
            raise ValueError("the name becomes a folder name: not '.' or '..'")
        return v
