"""The JSON Schemas of the YAML formats (aobench/schemas.py; docs/scenes.md, "Editor support"): the committed files are
what `aobench schema` prints, every shipped YAML file names its schema on its first line and validates against
it with an independent validator (the jsonschema package), and the schemas refuse what the loaders refuse."""

from __future__ import annotations

import functools
import json
import subprocess
import sys
from pathlib import Path

import jsonschema
import pytest

from aobench.scene.loader import load_yaml
from aobench.schemas import KINDS, modeline

ROOT = Path(__file__).resolve().parent.parent
FOLDERS = {"scene": "scenes", "experiment": "experiments"}


@functools.cache
def _printed(kind: str) -> str:
    r = subprocess.run(
        [sys.executable, "-m", "aobench", "schema", kind], capture_output=True, text=True, timeout=120, check=True
    )
    return r.stdout


@pytest.fixture(scope="module")
def schemas() -> dict[str, dict]:
    return {kind: json.loads(_printed(kind)) for kind in KINDS}


@pytest.mark.parametrize("kind", KINDS)
def test_committed_schema_files_are_what_aobench_schema_prints(kind):
    committed = ROOT / "schemas" / f"{kind}.schema.json"
    assert committed.read_text() == _printed(kind), f"regenerate it: aobench schema {kind} > {committed}"


def _shipped() -> list[tuple[str, Path]]:
    return [(kind, f) for kind, folder in FOLDERS.items() for f in sorted((ROOT / folder).glob("*.yaml"))]


@pytest.mark.parametrize(("kind", "path"), _shipped(), ids=[f.name for _, f in _shipped()])
def test_every_shipped_yaml_names_its_schema_and_validates_against_it(schemas, kind, path):
    first = path.read_text().splitlines()[0]
    assert first == modeline(kind)
    # the modeline's relative path reaches the committed schema (the wheel keeps the same layout)
    target = (path.parent / first.split("$schema=", 1)[1]).resolve()
    assert target == (ROOT / "schemas" / f"{kind}.schema.json").resolve() and target.is_file()
    jsonschema.Draft202012Validator.check_schema(schemas[kind])
    # read as aobench reads it (YAML 1.2 numbers), checked by an implementation other than pydantic
    jsonschema.Draft202012Validator(schemas[kind]).validate(load_yaml(path.read_text()))


CAMERA = {"name": "main", "eye": [0, 1, 5], "target": [0, 0, 0], "resolution": [8, 8]}
BAD = [
    ("scene", {"objects": [{"shape": "box", "colour": "red"}], "cameras": [CAMERA]}),  # unknown key
    ("scene", {"objects": [{"shape": "torus"}], "cameras": [CAMERA]}),  # unknown shape
    ("scene", {"objects": [{"shape": "sphere", "radius": 0}], "cameras": [CAMERA]}),  # radius > 0
    ("scene", {"objects": [{"shape": "box"}], "cameras": [{**CAMERA, "eye": [0, 1]}]}),  # three coordinates
    ("scene", {"objects": [], "cameras": [CAMERA]}),  # at least one object
    ("experiment", {"name": "x", "scenes": ["bunny"], "methods": [5]}),  # a name or a mapping
    ("experiment", {"name": "x", "scenes": ["bunny"], "methods": ["hbao"], "ao": {"falloff": "cubic"}}),
    ("experiment", {"name": "a b", "scenes": ["bunny"], "methods": ["hbao"]}),  # the name's pattern
]


@pytest.mark.parametrize(("kind", "doc"), BAD)
def test_the_schemas_refuse_what_the_loaders_refuse(schemas, kind, doc):
    assert not jsonschema.Draft202012Validator(schemas[kind]).is_valid(doc)


def test_the_shorthands_validate(schemas):
    """Bare scene and method names (docs/experiments.md, "Experiment files") are in the schema as in the loader."""
    doc = {"name": "x", "scenes": ["bunny", {"name": "cornell", "resolution": [64, 48]}], "methods": ["hbao"]}
    jsonschema.Draft202012Validator(schemas["experiment"]).validate(doc)
