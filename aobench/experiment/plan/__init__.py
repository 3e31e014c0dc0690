"""Planning: the experiment file's schema, the methods' settings, and the plan of keyed jobs.

``schema`` validates an experiment file and is the only home of the experiment-level defaults
(docs/experiments.md, "Experiment files"); ``settings`` expands and resolves the methods' sweeps;
``planner`` makes the views and keys every job (``jobs``) by its inputs. Nothing renders here.
"""

from __future__ import annotations

from aobench.experiment.plan.jobs import GBufferJob, MethodJob, Plan, ReferenceJob, Setting, View
from aobench.experiment.plan.planner import code_hash, load_experiment, make_plan
from aobench.experiment.plan.schema import (
    AOSpec,
    ExperimentFile,
    HeightfieldSpec,
    MethodSpec,
    Objective,
    PostSpec,
    ReferenceSpec,
    ReportSpec,
    SceneEntry,
    SearchRange,
    SplitSpec,
    TimingSpec,
    TuneSpec,
)
from aobench.experiment.plan.settings import expand_sweep

__all__ = [
    "AOSpec",
    "ExperimentFile",
    "GBufferJob",
    "HeightfieldSpec",
    "MethodJob",
    "MethodSpec",
    "Objective",
    "Plan",
    "PostSpec",
    "ReferenceJob",
    "ReferenceSpec",
    "ReportSpec",
    "SceneEntry",
    "SearchRange",
    "Setting",
    "SplitSpec",
    "TimingSpec",
    "TuneSpec",
    "View",
    "code_hash",
    "expand_sweep",
    "load_experiment",
    "make_plan",
]
