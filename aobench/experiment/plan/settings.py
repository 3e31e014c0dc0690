"""The methods' settings of an experiment: each entry's sweep expanded and resolved, with its post passes.

Cheap, and most mistakes of an experiment file are here, so the planner resolves them first; per AO
definition, since parameters may take their defaults from it (docs/experiments.md, "Experiment files").
"""

from __future__ import annotations

import itertools
from typing import TYPE_CHECKING, Any, TypeAlias

from aobench.definition import AODefinition
from aobench.errors import ConfigError, UserError
from aobench.experiment.plan.jobs import Setting
from aobench.experiment.plan.schema import ExperimentFile

if TYPE_CHECKING:
    from aobench.methods.api import Method
    from aobench.methods.registry import Registry

MethodSettings: TypeAlias = "list[tuple[type[Method], list[Setting]]]"
"""Every method entry's class with its settings, in the entries' order."""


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


def method_settings(spec: ExperimentFile, registry: Registry, definition: AODefinition, label: str) -> MethodSettings:
    """Every method entry's (class, settings), each setting with its post passes, resolved for ``definition``."""
    out: MethodSettings = []
    for i, m in enumerate(spec.methods):
        where = f"{label}: methods[{i}]"
        cls = _plugin(registry, m.name, "method", f"{where}.name")
        settings = _settings(cls, m.params, m.zip, definition, where)
        chains: list[tuple[tuple[type[Method], dict], ...]] = [()]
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
        out.append((cls, [Setting(cls, p, chain) for p in settings for chain in chains]))
    return out


def methods_record(definitions: list[AODefinition], by_definition: dict[AODefinition, MethodSettings]) -> dict:
    """What the manifest says of each pipeline: backend, what it estimates, its paper, its post
    passes, its defaults under the primary definition and every setting planned, the primary's first."""
    definition = definitions[0]
    methods: dict[str, dict[str, Any]] = {}
    every = [pair for d in definitions for pair in by_definition[d]]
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
    return methods


def _plugin(registry: Registry, name: str, kind: str, where: str) -> type[Method]:
    """The registered plugin ``name`` of ``kind`` ("method" or "post"), or a ConfigError at ``where``."""
    try:
        cls = registry.get(name)
    except UserError as exc:
        raise ConfigError(f"{where}: {exc}") from None
    if cls.kind != kind:
        what = "a post pass (list it under a method's post:)" if cls.kind == "post" else "a method, not a post pass"
        raise ConfigError(f"{where}: {name!r} is {what}")
    return cls


def _settings(cls: type[Method], params: dict, zipped: list, definition: AODefinition, where: str) -> list[dict]:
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
