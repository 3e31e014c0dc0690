"""The methods' settings of an experiment: each entry's sweep expanded and resolved, with its post passes.

Cheap, and most mistakes of an experiment file are here, so the planner resolves them first; per AO
definition, since parameters may take their defaults from it (docs/experiments.md, "Experiment files").
"""

from __future__ import annotations

import itertools
from collections.abc import Callable
from functools import partial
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


class Places:
    """Where a key of the experiment file is written, for a message: ``file:line:column: methods[0].name``
    (aobench/scene/messages.py, position), the file read again only when a message needs it."""

    def __init__(self, label: str) -> None:
        self.label = label
        self._root: Any = None
        self._read = False

    def __call__(self, loc: tuple, key: bool = False, value: Any = None) -> str:
        from aobench.scene.messages import compose_file, position

        if not self._read:
            self._read = True
            self._root = compose_file(self.label) if self.label != "<experiment>" else None
        where = position(self.label, self._root, loc, key, value)
        if where == self.label and loc and loc[-1] == "name" and isinstance(value, str):
            # a method named alone (``methods: [hbao]``): the entry is the name
            shorthand = position(self.label, self._root, loc[:-1], key, value)
            if shorthand != self.label:
                where, loc = shorthand, loc[:-1]
        dotted = "".join(f"[{p}]" if isinstance(p, int) else f".{p}" for p in loc).lstrip(".")
        return f"{where}: {dotted}"


def _text(value: Any) -> str:
    return ", ".join(map(str, value)) if isinstance(value, list | tuple | set) else str(value)


def expand_sweep(
    params: dict[str, Any], zipped: list[list[str]], where: str, at: Callable[..., str] | None = None
) -> list[dict[str, Any]]:
    """Every parameter setting of a sweep: a list value sweeps; ``zipped`` groups advance together;
    the groups and the other swept parameters form a cartesian product. ``at(key path)`` names a
    key of the entry in a message (default ``where`` and the key path)."""

    def place(*loc: Any) -> str:
        if at is not None:
            return at(loc)
        return where + "".join(f"[{p}]" if isinstance(p, int) else f".{p}" for p in loc)

    swept = {k: v for k, v in params.items() if isinstance(v, list)}
    fixed = {k: v for k, v in params.items() if not isinstance(v, list)}
    for k, v in swept.items():
        if not v:
            raise ConfigError(f"{place('params', k)}: empty sweep (give at least one value)")
    axes: list[list[dict[str, Any]]] = []
    grouped: set[str] = set()
    for i, group in enumerate(zipped):
        missing = [k for k in group if k not in swept]
        if missing:
            raise ConfigError(f"{place('zip', i)}: {_text(missing)} are not swept parameters (lists) of this method")
        if grouped & set(group):
            raise ConfigError(f"{place('zip', i)}: a parameter is in two zip groups")
        lengths = {k: len(swept[k]) for k in group}
        if len(set(lengths.values())) > 1:
            said = ", ".join(f"{k} has {n}" for k, n in lengths.items())
            raise ConfigError(f"{place('zip', i)}: zipped lists must have equal lengths ({said})")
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
    places = Places(label)
    for i, m in enumerate(spec.methods):
        entry: tuple = ("methods", i)
        cls = _plugin(registry, m.name, "method", partial(places, (*entry, "name"), value=m.name))
        settings = _settings(cls, m.params, m.zip, definition, entry, places)
        chains: list[tuple[tuple[type[Method], dict], ...]] = [()]
        for j, post in enumerate(m.post):
            post_entry = (*entry, "post", j)
            post_cls = _plugin(registry, post.name, "post", partial(places, (*post_entry, "name"), value=post.name))
            if cls.backend != "gl":
                raise ConfigError(
                    f"{places(post_entry)}: post passes run on a GL method's output; {cls.name!r} is {cls.backend}"
                )
            if getattr(post_cls, "temporal", False) and j != len(m.post) - 1:
                raise ConfigError(
                    f"{places(post_entry)}: {post.name!r} reads its own previous output: it must be the last pass"
                )
            post_settings = _settings(post_cls, post.params, post.zip, definition, post_entry, places)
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


def _plugin(registry: Registry, name: str, kind: str, where: Callable[[], str]) -> type[Method]:
    """The registered plugin ``name`` of ``kind`` ("method" or "post"), or a ConfigError at ``where()``
    (asked only for a message: it reads the file again)."""
    try:
        cls = registry.get(name)
    except UserError as exc:
        raise ConfigError(f"{where()}: {exc}") from None
    if cls.kind != kind:
        what = "a post pass (list it under a method's post:)" if cls.kind == "post" else "a method, not a post pass"
        raise ConfigError(f"{where()}: {name!r} is {what}")
    return cls


def _settings(
    cls: type[Method], params: dict, zipped: list, definition: AODefinition, entry: tuple, places: Places
) -> list[dict]:
    """Every resolved parameter setting of one entry's sweep; a bad parameter is named at its line
    and column in the file (the key of an unknown one, the value of a bad one)."""
    out = []
    at = lambda loc: places((*entry, *loc))  # noqa: E731
    for setting in expand_sweep(dict(params), [list(g) for g in zipped], "", at):
        try:
            resolved = cls.canonical(cls.resolve(setting, definition))
        except UserError as exc:
            param = getattr(exc, "param", None)
            if param is None or (param not in params and param != "preset"):
                raise ConfigError(f"{places((*entry, 'params'))}: {exc}") from None
            where = places((*entry, "params", param), key=getattr(exc, "key", False), value=getattr(exc, "value", None))
            raise ConfigError(f"{where}: {exc}") from None
        if resolved not in out:  # settings that differ only in a parameter without effect: once
            out.append(resolved)
    return out
