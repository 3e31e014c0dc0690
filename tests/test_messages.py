"""Bad scene and experiment files get plain messages: file, line, key and what the key should hold, in YAML's
terms, never pydantic's (aobench/scene/messages.py). The expected texts are the schemas' own constraints
(aobench/scene/schema.py, aobench/experiment/plan/schema.py) in words."""

from __future__ import annotations

import pytest

from aobench.cli import main
from aobench.errors import ConfigError
from aobench.experiment import make_plan
from aobench.scene import load_scene

JARGON = ("Input should", "valid dictionary", "instance of", "Field required", "constrained-", "tuple[", "Value error")

CAMERA = "cameras:\n  - {name: main, eye: [0, 1, 5], target: [0, 0, 0], resolution: [8, 8]}\n"
BOX = "objects:\n  - {shape: box}\n"

SCENES = [
    # (scene file text, the one line of the message after "<file>:"; the column counted in the text by hand:
    # where the value starts, or for a missing key the mapping that lacks it)
    (BOX + CAMERA.replace("[0, 1, 5]", "[0, 1]"), "4:23: cameras[0].eye: expected a list of 3 values, got a list of 2"),
    ("objects:\n  - {shape: sphere, radius: big}\n" + CAMERA, "2:29: objects[0].radius: expected a number, got 'big'"),
    ("objects:\n  - {shape: sphere, radius: -1}\n" + CAMERA, "2:29: objects[0].radius: expected a number > 0, got -1"),
    (
        "objects:\n  - {shape: sphere, subdivisions: 2.5}\n" + CAMERA,
        "2:35: objects[0].subdivisions: expected a whole number, got 2.5",
    ),
    (
        "objects:\n  - {shape: box, normals: smooth}\n" + CAMERA,
        "2:27: objects[0].normals: expected face or vertex, got 'smooth'",
    ),
    (
        "objects:\n  - {shape: box, transform: {scale: [1, 2]}}\n" + CAMERA,
        "2:37: objects[0].transform.scale: expected a number or a list of 3 values, got a list of 2",
    ),
    ("objects:\n  - 5\n" + CAMERA, "2:5: objects[0]: expected a mapping, got 5"),
    ("objects:\n  - {size: [1, 1, 1]}\n" + CAMERA, "2:5: objects[0]: missing key shape"),
    (BOX + "cameras: main\n", "3:10: cameras: expected a list, got 'main'"),
    (BOX + CAMERA.replace("eye: [0, 1, 5], ", ""), "4:5: cameras[0].eye: missing (required)"),
]


@pytest.mark.parametrize(("text", "expected"), SCENES)
def test_bad_scene_values_are_said_plainly(tmp_path, text, expected):
    path = tmp_path / "bad.yaml"
    path.write_text(text)
    with pytest.raises(ConfigError) as info:
        load_scene(path)
    assert str(info.value) == f"{path}:{expected}"
    assert not any(j in str(info.value) for j in JARGON)


def test_an_unknown_shape_lists_the_shapes(tmp_path):
    path = tmp_path / "bad.yaml"
    path.write_text("objects:\n  - {shape: torus}\n" + CAMERA)
    with pytest.raises(ConfigError) as info:
        load_scene(path)
    # nothing is close to 'torus': the shapes are named plainly, not in Python's list syntax
    assert str(info.value).startswith(f"{path}:2:5: objects[0]: unknown shape 'torus'; the shapes are: plane, box, ")


def test_a_misspelt_shape_gets_the_closest(tmp_path):
    path = tmp_path / "bad.yaml"
    path.write_text("objects:\n  - {shape: sphre}\n" + CAMERA)
    with pytest.raises(ConfigError) as info:
        load_scene(path)
    assert str(info.value) == f"{path}:2:5: objects[0]: unknown shape 'sphre'; did you mean 'sphere'?"


GOOD = {"name": "x", "scenes": ["groove"], "methods": ["hbao"]}

EXPERIMENTS = [
    ({"methods": [5]}, "methods[0]: expected a method's name (its defaults), or a mapping with keys name, params, zip"),
    ({"ao": 3}, "ao: expected a mapping with keys radius, falloff, weighting"),
    ({"ao": {"falloff": "cubic"}}, "ao.falloff: expected none, linear or quadratic"),
    ({"reference": {"max_spp": "many"}}, "reference.max_spp: expected a whole number, got 'many'"),
    ({"timing": {"repeats": 0}}, "timing.repeats: expected a number >= 1, got 0"),
    (
        {"scenes": [{"path": "a.yaml", "resolution": [64]}]},
        "scenes[0].resolution: expected a list of 2 values, got a list of 1",
    ),
    ({"scenes": [7]}, "scenes[0]: expected a scene file or a shipped scene's name, or a mapping with keys path, name"),
    ({"scenes": []}, "scenes: expected at least 1 item, got 0"),
]


@pytest.mark.parametrize(("overrides", "expected"), EXPERIMENTS)
def test_bad_experiment_values_are_said_plainly(overrides, expected):
    with pytest.raises(ConfigError) as info:
        make_plan({**GOOD, **overrides})
    assert str(info.value).startswith(f"<experiment>: {expected}"), str(info.value)
    assert not any(j in str(info.value) for j in JARGON)


def test_cli_prints_the_plain_message_with_the_line(tmp_path, capsys):
    path = tmp_path / "exp.yaml"
    path.write_text("name: x\nscenes: [groove]\nmethods: [hbao]\nao:\n  radius: wide\n")
    assert main(["run", str(path), "--dry-run"]) == 1
    err = capsys.readouterr().err
    # "  radius: wide": the value starts in column 11
    assert err == f"aobench: error: {path}:5:11: ao.radius: expected a number or a list, got 'wide'\n"


def test_bare_method_names_are_their_defaults():
    """`methods: [hbao]` is `methods: [{name: hbao}]`: the same plan, every parameter at its default."""
    bare = make_plan({**GOOD, "methods": ["hbao", {"name": "ssao"}]})
    full = make_plan({**GOOD, "methods": [{"name": "hbao"}, {"name": "ssao"}]})
    assert [(j.method, j.params, j.key) for j in bare.runs] == [(j.method, j.params, j.key) for j in full.runs]
    assert [j.method for j in bare.runs] == ["hbao", "ssao"]
