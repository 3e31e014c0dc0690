"""JSON Schemas of the two YAML formats, from their pydantic models (docs/scenes.md, "Editor support").

``aobench schema experiment|scene`` prints them; the same text is committed as
``schemas/<kind>.schema.json`` and shipped beside the scenes, so the shipped YAML files' first line,
``# yaml-language-server: $schema=../schemas/<kind>.schema.json``, gives an editor completion and
checking offline, in a checkout and in an installed wheel alike (tests/test_schemas.py keeps the
committed files equal to what this module prints).
"""

from __future__ import annotations

import json
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    from pydantic import BaseModel

KINDS = ("experiment", "scene")
DIALECT = "https://json-schema.org/draft/2020-12/schema"  # what pydantic generates


def json_schema(kind: str) -> dict[str, Any]:
    """The JSON Schema of an experiment or a scene file."""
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
    return {
        "$schema": DIALECT,
        **schema,
        "title": f"aobench {kind} file",
        "description": f"An aobench {kind} file (docs/{kind}s.md, section '{kind.capitalize()} files'); "
        "YAML 1.2 numbers, unknown keys are errors.",
    }


def schema_text(kind: str) -> str:
    """What ``aobench schema KIND`` prints and ``schemas/KIND.schema.json`` holds."""
    return json.dumps(json_schema(kind), indent=2, sort_keys=False) + "\n"


def modeline(kind: str) -> str:
    """The first line of a shipped YAML file of ``kind``: the schema, by its path from scenes/ or experiments/."""
    return f"# yaml-language-server: $schema=../schemas/{kind}.schema.json"
