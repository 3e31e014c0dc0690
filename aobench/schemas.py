"""JSON Schemas of the two YAML formats, from their pydantic models (docs/scenes.md, "Editor support").

``aobench schema experiment|scene`` prints them; the same text is committed as
``schemas/<kind>.schema.json`` and shipped beside the scenes, so the shipped YAML files' first line,
``# yaml-language-server: $schema=../schemas/<kind>.schema.json``, gives an editor completion and
checking offline, in a checkout and in an installed wheel alike (tests/test_schemas.py keeps the
committed files equal to what this module prints).
"""

from __future__ import annotations

import json
import math
from collections.abc import Iterable
from pathlib import Path
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    from pydantic import BaseModel

    from aobench.methods.api import Method
    from aobench.methods.params import Param
    from aobench.methods.registry import Registry

KINDS = ("experiment", "scene")
DIALECT = "https://json-schema.org/draft/2020-12/schema"  # what pydantic generates


def json_schema(kind: str, plugin_paths: Iterable[str | Path] = ()) -> dict[str, Any]:
    """The JSON Schema of an experiment or a scene file. An experiment's knows the method registry
    (:func:`with_registry`): the built-in methods and post passes, those installed through entry
    points or named by ``AOBENCH_PLUGIN_PATH``, and the plugin folders ``plugin_paths`` names."""
    model: type[BaseModel]
    if kind == "experiment":
        from aobench.experiment.plan import ExperimentFile

        model = ExperimentFile
    elif kind == "scene":
        from aobench.scene.schema import SceneFile

        model = SceneFile
    else:
        raise ValueError(f"unknown schema {kind!r} (one of {', '.join(KINDS)})")
    schema = model.model_json_schema()
    if kind == "experiment":
        from aobench.methods.registry import discover

        schema = with_registry(schema, discover(list(plugin_paths)))
    return {
        "$schema": DIALECT,
        **schema,
        "title": f"aobench {kind} file",
        "description": f"An aobench {kind} file (docs/{kind}s.md, section '{kind.capitalize()} files'); "
        "YAML 1.2 numbers, unknown keys are errors.",
    }


def with_registry(schema: dict[str, Any], registry: Registry) -> dict[str, Any]:
    """The experiment schema whose method and post-pass entries name only registered plugins (an enum
    of names, so an editor flags ``hbaoo``), and whose ``params`` and ``zip`` of each take only that
    plugin's parameters (``direction`` is flagged), each a value of its declared type in its declared
    range or choices (``jitter: hashh`` is flagged), or a list of such values (a sweep;
    docs/experiments.md, "Experiment files"). A ``then`` per plugin, keyed by its name: JSON Schema's
    conditionals (draft 2020-12, section 10.2.2), which editors report per key."""
    defs = schema["$defs"]
    methods, posts = registry.of_kind("method"), registry.of_kind("post")
    defs["MethodName"] = _names(methods, "a method (`aobench list`; a plugin's with --plugin-path)")
    defs["PostName"] = _names(posts, "a post pass (`aobench list`; a plugin's with --plugin-path)")
    for cls in [*methods.values(), *posts.values()]:
        defs[_params_def(cls.name)] = _params_schema(cls)
    method = _object_branch(defs["MethodSpec"])
    method["properties"]["name"] = {"$ref": "#/$defs/MethodName"}
    method["allOf"] = [_by_name(cls) for _, cls in sorted(methods.items())]
    # a bare name or a mapping: if/then/else rather than anyOf, so that a validator (and an editor) says
    # which name, key or value is wrong, not only that no branch matched
    defs["MethodSpec"] = {
        "description": "a method's name (its defaults), or a mapping of its name, params, zip and post passes",
        "if": {"type": "string"},
        "then": {"$ref": "#/$defs/MethodName"},
        "else": method,
    }
    post = defs["PostSpec"]
    post["properties"]["name"] = {"$ref": "#/$defs/PostName"}
    post["allOf"] = [_by_name(cls) for _, cls in sorted(posts.items())]
    return schema


def _object_branch(spec: dict[str, Any]) -> dict[str, Any]:
    """The mapping form of a spec that also takes a bare string (experiment/plan/schema.py _or_a_string)."""
    return next(branch for branch in spec.get("anyOf", [spec]) if branch.get("type") == "object")


def _names(plugins: dict[str, type[Method]], meaning: str) -> dict[str, Any]:
    return {"enum": sorted(plugins), "description": meaning} if plugins else {"not": {}, "description": meaning}


def _params_def(name: str) -> str:
    return f"Params_{name}"


def _by_name(cls: type[Method]) -> dict[str, Any]:
    """``then``: the entry's params and zip are those of plugin ``cls``, when its name is ``cls.name``."""
    names = [p.name for p in cls.params]
    return {
        "if": {"properties": {"name": {"const": cls.name}}, "required": ["name"]},
        "then": {
            "properties": {
                "params": {"$ref": f"#/$defs/{_params_def(cls.name)}"},
                "zip": {"items": {"items": {"enum": names}}} if names else {"maxItems": 0},
            }
        },
    }


def _params_schema(cls: type[Method]) -> dict[str, Any]:
    """A plugin's ``params:`` mapping: each declared parameter, a value or a sweep of values; its ``preset``."""
    properties: dict[str, Any] = {}
    for p in cls.params:
        properties[p.name] = _sweepable(_value_schema(p), _describe(p), p.default)
    if cls.presets:
        properties["preset"] = _sweepable(
            {"enum": sorted(cls.presets)}, "a named parameter set (docs/methods.md, \"Presets\")", None
        )
    return {
        "type": "object",
        "additionalProperties": False,
        "properties": properties,
        "description": f"{cls.name}'s parameters (`aobench list`, docs/methods.md): a value, or a list to sweep",
    }


def _sweepable(value: dict[str, Any], description: str, default: Any) -> dict[str, Any]:
    out: dict[str, Any] = {  # a list sweeps (one run per value); if/then/else for the messages, as above
        "description": description,
        "if": {"type": "array"},
        "then": {"items": value, "minItems": 1},
        "else": value,
    }
    if isinstance(default, bool | int | str) or (isinstance(default, float) and math.isfinite(default)):
        out["default"] = default
    return out


def _value_schema(p: Param) -> dict[str, Any]:
    """One value of a declared parameter: its type and its range or choices (methods/params.py Param)."""
    if p.kind is bool:
        return {"type": "boolean"}
    if p.kind is str:
        return {"enum": list(p.choices)} if p.choices else {"type": "string"}
    out: dict[str, Any] = {"type": "integer" if p.kind is int else "number"}
    if p.range is not None:
        lo, hi = p.range
        as_kind = int if p.kind is int else float
        if math.isfinite(lo):
            out["exclusiveMinimum" if p.exclusive_min else "minimum"] = as_kind(lo)
        if math.isfinite(hi):
            out["maximum"] = as_kind(hi)
    return out


def _describe(p: Param) -> str:
    text = f"{p.meaning} (default {p.describe_default()}"
    shown = p.describe_range()
    return text + (f"; {shown})" if shown else ")")


def schema_text(kind: str, plugin_paths: Iterable[str | Path] = ()) -> str:
    """What ``aobench schema KIND`` prints and ``schemas/KIND.schema.json`` holds."""
    return json.dumps(json_schema(kind, plugin_paths), indent=2, sort_keys=False) + "\n"


def modeline(kind: str) -> str:
    """The first line of a shipped YAML file of ``kind``: the schema, by its path from scenes/ or experiments/."""
    return f"# yaml-language-server: $schema=../schemas/{kind}.schema.json"
