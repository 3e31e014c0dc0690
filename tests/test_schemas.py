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


# ---------------------------------------------------------------- the registry in the experiment schema


def _errors(schema: dict, doc: dict) -> list[tuple[list, str]]:
    return [(list(e.absolute_path), e.message) for e in jsonschema.Draft202012Validator(schema).iter_errors(doc)]


TYPOS = [  # the commonest mistakes: a method's name, a parameter's, a choice's
    ({"methods": ["hbaoo"]}, ["methods", 0], "'hbaoo' is not one of"),
    ({"methods": [{"name": "hbaoo"}]}, ["methods", 0, "name"], "'hbaoo' is not one of"),
    (
        {"methods": [{"name": "hbao", "params": {"direction": 8}}]},
        ["methods", 0, "params"],
        "'direction' was unexpected",
    ),
    (
        {"methods": [{"name": "hbao", "params": {"jitter": "hashh"}}]},
        ["methods", 0, "params", "jitter"],
        "'hashh' is not one of",
    ),
    (
        {"methods": [{"name": "hbao", "params": {"jitter": ["none", "hashh"]}}]},
        ["methods", 0, "params", "jitter", 1],
        "'hashh'",
    ),
    (
        {"methods": [{"name": "hbao", "params": {"directions": 0}}]},
        ["methods", 0, "params", "directions"],
        "less than the minimum of 1",
    ),
    (
        {"methods": [{"name": "hbao", "params": {"directions": 2.5}}]},
        ["methods", 0, "params", "directions"],
        "not of type 'integer'",
    ),
    ({"methods": [{"name": "hbao", "zip": [["direction"]]}]}, ["methods", 0, "zip", 0, 0], "'direction' is not one of"),
    (
        {"methods": [{"name": "hbao", "post": [{"name": "bilaterall"}]}]},
        ["methods", 0, "post", 0, "name"],
        "'bilaterall'",
    ),
    (
        {"methods": [{"name": "hbao", "post": [{"name": "bilateral", "params": {"radiuss": 2}}]}]},
        ["methods", 0, "post", 0, "params"],
        "'radiuss' was unexpected",
    ),
]


@pytest.mark.parametrize(("methods", "where", "message"), TYPOS, ids=[m for _, _, m in TYPOS])
def test_the_experiment_schema_flags_typos_of_the_registry_at_their_key(schemas, methods, where, message):
    """Each typo is one error at the key it is in, in words an editor shows beside that key."""
    (error,) = _errors(schemas["experiment"], {"name": "x", "scenes": ["bunny"], **methods})
    assert error[0] == where and message in error[1], error


def test_the_loader_refuses_the_typos_the_schema_flags(tmp_path):
    """The schema flags what the planner refuses (aobench.experiment.make_plan), so an editor's mark is real."""
    from aobench.errors import UserError
    from aobench.experiment import make_plan

    for methods, _, _ in TYPOS:
        doc = {"name": "x", "scenes": ["groove"], "methods": methods["methods"], "output": str(tmp_path)}
        with pytest.raises(UserError):
            make_plan(doc)


def test_each_methods_parameters_are_its_declaration(schemas):
    """Names, types, ranges and choices as the registry declares them (aobench/methods/params.py Param)."""
    from aobench.methods import discover

    defs = schemas["experiment"]["$defs"]
    registry = discover()
    assert defs["MethodName"]["enum"] == sorted(registry.of_kind("method"))
    assert defs["PostName"]["enum"] == sorted(registry.of_kind("post"))
    for name, cls in registry.methods.items():
        properties = defs[f"Params_{name}"]["properties"]
        assert list(properties) == [p.name for p in cls.params] + (["preset"] if cls.presets else [])
        for p in cls.params:
            value = properties[p.name]["else"]
            assert properties[p.name]["then"]["items"] == value  # a list sweeps values of the same kind
            kind = {bool: "boolean", int: "integer", float: "number", str: None}[p.kind]
            assert value.get("type") == kind or (
                p.kind is str and (value.get("enum") == list(p.choices or ()) or value == {"type": "string"})
            )
            if p.range is not None and abs(p.range[1]) != float("inf"):
                assert value["maximum"] == p.range[1]


def test_a_plugins_methods_are_in_the_schema_with_plugin_path(tmp_path):
    from aobench.methods.skeleton import new_method

    new_method("my_ao", tmp_path)
    done = subprocess.run(
        [sys.executable, "-m", "aobench", "schema", "experiment", "--plugin-path", str(tmp_path)],
        capture_output=True, text=True, timeout=300, check=True,
    )  # fmt: skip
    schema = json.loads(done.stdout)
    assert "my_ao" in schema["$defs"]["MethodName"]["enum"]
    ok = {"name": "x", "scenes": ["bunny"], "methods": [{"name": "my_ao", "params": {"samples": [4, 8]}}]}
    assert _errors(schema, ok) == []
    bad = {"name": "x", "scenes": ["bunny"], "methods": [{"name": "my_ao", "params": {"sample": 4}}]}
    assert _errors(schema, bad) == [
        (["methods", 0, "params"], "Additional properties are not allowed ('sample' was unexpected)")
    ]
    assert "my_ao" not in json.loads(_printed("experiment"))["$defs"]["MethodName"]["enum"]  # the shipped: built-ins
