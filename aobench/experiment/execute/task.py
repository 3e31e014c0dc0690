"""The typed tasks the runner hands to a worker, and what a worker hands back.

Tasks are plain frozen dataclasses of built-in values and the frozen :class:`AODefinition`, so they
pickle the same way to a local worker process and to a Ray actor. A worker scores a method run
itself, and the runner never recomputes a score: the row is exactly what the worker measured and
checked. What comes back is typed too: :class:`RunMeta` (the stored run's times and provenance) and
:data:`Metrics` (the score, one value per metric column of aobench/metrics.py).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, TypedDict

from aobench.definition import AODefinition
from aobench.timing import DEFAULT_MAX_REPEATS, DEFAULT_REL_CI


@dataclass(frozen=True)
class ViewSpec:
    """Where a worker finds one view: the scene file, the camera, the resolution override."""

    scene_path: str
    camera: str
    resolution: tuple[int, int] | None


@dataclass(frozen=True)
class ReferenceTask:
    view: ViewSpec
    key: str
    definition: AODefinition
    target_stderr: float
    max_spp: int
    seed: int
    time_limit_s: float
    fresh_after: float | None = None  # entries stored before this time are recomputed (--force)
    label: str = ""
    # the view's height-field reference, traced after this one (key, settings, G-buffer key, channels)
    heightfield: dict[str, Any] | None = None

    kind = "reference"


@dataclass(frozen=True)
class RunTask:
    view: ViewSpec
    key: str
    definition: AODefinition
    method: str
    params: dict[str, Any]
    gbuffer_key: str
    channels: tuple[str, ...]
    reference_key: str
    score_key: str
    warmup: int
    repeats: int  # at least this many timed repeats, then adaptive (aobench/timing.py)
    clock: str
    time_limit_s: float
    fresh_after: float | None = None
    label: str = ""
    post: tuple[tuple[str, dict[str, Any]], ...] = ()  # post passes run on the method's output, in order
    stage_key: str | None = None  # with post passes: where the method's own output is stored too
    native_reference_key: str | None = None  # the reference of the definition the method estimates
    calibrate: bool = False  # an obscurance method: also the error after the best power remap
    max_repeats: int = DEFAULT_MAX_REPEATS
    rel_ci: float = DEFAULT_REL_CI
    heightfield: dict[str, Any] | None = None  # the height-field reference: key, thickness, border, stopping rule
    # a temporal pipeline's previous frame: its run key, G-buffer key and channels, camera name
    history: dict[str, Any] | None = None
    skip_metrics: tuple[str, ...] = ()  # on-request metrics (aobench.metrics.ON_REQUEST) left NaN, not computed
    # the setting's converged limit (its store key): computed by the first run that needs it, then read
    # from the store (aobench/experiment/execute/limit.py; docs/metrics.md, "The error split")
    limit: dict[str, Any] | None = None

    kind = "run"


class RunMeta(TypedDict, total=False):
    """A method run's stored metadata, as the worker writes it beside the run's output in the store
    (aobench/experiment/execute/worker.py ``render``) and the row's timing and provenance columns read
    it (aobench/results/contract.py RUN_COLUMNS). Not total: a run stored by an older aobench lacks the
    later keys, and its row gets NaN or None there."""

    time_ms_median: float  # timing_stats (aobench/timing.py) of the timed repeats
    time_ms_iqr: float
    time_ms_min: float
    time_ms_ci_low: float
    time_ms_ci_high: float
    repeats: int
    times_ms: list[float]
    method_time_ms: float
    post_time_ms: float
    clock: str
    renderer: str
    gbuffer_time_ms: float
    prepare_ms: float
    load_avg: float
    calibration_ms: float
    calibration_age_s: float
    calibration_cost_ms: float
    calibration_quiet_ms: float
    time_ms_corrected: float  # load_corrected (aobench/timing.py)
    time_ms_corrected_ci_low: float
    time_ms_corrected_ci_high: float
    node: str  # the worker's provenance (aobench/provenance.py)
    host: str
    machine: str
    fetches_px_mean: float  # counted cost (aobench/cost.py COST_COLUMNS)
    fetches_px_max: float
    fetches_px_depth: float
    fetches_px_normal: float
    fetches_px_textures: str | None
    shader_instructions: float
    shader_instructions_how: str | None
    cost_note: str | None


# A score: metric column name -> value (float, or int for a count such as pixels); the names are
# aobench/metrics.py's columns, a registry that plugins and later versions extend, so a mapping and
# not a fixed record.
Metrics = dict[str, float | int]


@dataclass
class RunOutcome:
    """A scored method run: the run's stored metadata (times, clock, renderer) and its metrics."""

    meta: RunMeta
    metrics: Metrics
    cache_hit: bool  # the accessibility (and so its times) came from the store; only the score is new
    task_time_s: float = 0.0


@dataclass
class ReferenceOutcome:
    meta: dict[str, Any] = field(default_factory=dict)
    task_time_s: float = 0.0
