"""One declaration for each default and vocabulary: the AO definition's names and defaults live in
aobench/definition.py, the timing protocol's in aobench/timing.py, the time limits in
aobench/timelimit.py; the experiment schema, the command line, the task, the methods and the report
read them from there instead of restating them."""

from __future__ import annotations

import dataclasses
import json
from typing import get_args

from aobench import definition as ao
from aobench import timelimit, timing
from aobench.experiment.plan import AOSpec, ExperimentFile, ReferenceSpec, TimingSpec


def test_the_vocabulary_is_the_literal_types():
    assert ao.FALLOFFS == get_args(ao.Falloff) == ("none", "linear", "quadratic")
    assert ao.WEIGHTINGS == get_args(ao.Weighting) == ("uniform", "cosine")
    # the height-field kernel and the shaders read a name's index as its code: 0 none, 1 linear
    assert ao.FALLOFFS.index("none") == 0 and ao.FALLOFFS.index("linear") == 1
    assert tuple(ao.FALLOFF_MEANINGS) == ao.FALLOFFS and tuple(ao.WEIGHTING_MEANINGS) == ao.WEIGHTINGS


def test_the_definition_defaults_are_read_by_the_schema_and_the_definition():
    default = ao.AODefinition()
    assert (default.radius, default.falloff, default.weighting) == (
        ao.DEFAULT_RADIUS,
        ao.DEFAULT_FALLOFF,
        ao.DEFAULT_WEIGHTING,
    )
    spec = AOSpec()
    assert (spec.radius, spec.falloff, spec.weighting) == (ao.DEFAULT_RADIUS, ao.DEFAULT_FALLOFF, ao.DEFAULT_WEIGHTING)
    experiment = ExperimentFile.model_validate({"name": "x", "scenes": ["groove"], "methods": ["hbao"]})
    assert experiment.definitions() == [default]
    reference = ReferenceSpec()
    assert (reference.target_stderr, reference.max_spp) == (ao.DEFAULT_TARGET_STDERR, ao.DEFAULT_MAX_SPP)


def test_the_json_schema_lists_the_vocabulary():
    from aobench.schemas import schema_text

    defs = json.loads(schema_text("experiment"))["$defs"]["AOSpec"]["properties"]
    enums = {k: [v for option in defs[k]["anyOf"] for v in option.get("enum") or option.get("items", {}).get("enum", [])]
             for k in ("falloff", "weighting")}  # fmt: skip
    assert enums == {"falloff": list(ao.FALLOFFS) * 2, "weighting": list(ao.WEIGHTINGS) * 2}


def test_the_command_line_defaults_are_the_definitions():
    from aobench.cli import build_parser

    parser = build_parser()
    for verb in (["render", "groove", "--method", "hbao", "--out", "x.png"], ["reference", "groove", "--out", "x.npz"]):
        args = parser.parse_args(verb)
        assert (args.radius, args.falloff, args.weighting) == (
            ao.DEFAULT_RADIUS,
            ao.DEFAULT_FALLOFF,
            ao.DEFAULT_WEIGHTING,
        ), verb


def test_the_timing_defaults_are_read_by_the_schema_the_task_and_the_report():
    from aobench.experiment.execute.task import RunTask
    from aobench.report import flags

    spec = TimingSpec()
    assert (spec.warmup, spec.repeats, spec.max_repeats, spec.rel_ci) == (
        timing.DEFAULT_WARMUP,
        timing.DEFAULT_REPEATS,
        timing.DEFAULT_MAX_REPEATS,
        timing.DEFAULT_REL_CI,
    )
    fields = {f.name: f.default for f in dataclasses.fields(RunTask)}
    assert (fields["max_repeats"], fields["rel_ci"]) == (timing.DEFAULT_MAX_REPEATS, timing.DEFAULT_REL_CI)
    assert flags.rel_ci({}) == timing.DEFAULT_REL_CI  # a run folder whose experiment omits it


def test_the_time_limits_have_one_home_each():
    from aobench.experiment.execute import executor, ray_executor

    assert TimingSpec().time_limit_s == timelimit.DEFAULT_TIME_LIMIT_S
    # the experiment's workers, local and Ray, wait as long for a worker to start; the time-limited
    # child of `aobench render` is another wait, named apart
    assert executor.START_TIMEOUT_S == ray_executor.START_TIMEOUT_S == timelimit.WORKER_START_TIMEOUT_S
    assert timelimit.CHILD_START_TIMEOUT_S != timelimit.WORKER_START_TIMEOUT_S


def test_the_methods_that_take_a_definition_field_offer_its_vocabulary():
    from aobench.methods import discover

    registry = discover()
    checked = set()
    for name, cls in registry.methods.items():
        for p in cls.params:
            if p.from_definition in ("falloff", "weighting") and p.choices is not None:
                assert tuple(p.choices) == (ao.FALLOFFS if p.from_definition == "falloff" else ao.WEIGHTINGS), name
                checked.add(name)
    assert {"hbao", "vbao"} <= checked
