"""Faults in YAML files: every scene and experiment file (and a tune search space, which is part of an
experiment) is read strictly by aobench/yamlio.py (docs/scenes.md, "How files are read"), and each
refusal is one line naming the file, line and column. The cases are grouped by what is wrong:

- a key given twice;
- bytes that are not UTF-8;
- nesting beyond the limit;
- aliases that expand beyond the bound (a "billion laughs");
- values a tag cannot hold, unprintable characters, syntax errors (the place of every YAML error).
"""

from __future__ import annotations

import re
from pathlib import Path

import pytest
import yaml

from aobench import yamlio
from aobench.cli import main
from aobench.errors import ConfigError
from aobench.experiment import make_plan
from aobench.experiment.record import replay
from aobench.scene import load_scene

ROOT = Path(__file__).resolve().parents[1]
GROOVE = ROOT / "scenes" / "groove.yaml"
CAMERA = "cameras:\n  - {name: main, eye: [0, 1, 5], target: [0, 0, 0], resolution: [8, 8]}\n"

LOADERS = [yamlio.YamlLoader] + ([yamlio._CYamlLoader] if yamlio._CYamlLoader is not None else [])


def experiment(body: str) -> str:
    return f"name: e\nscenes: [{GROOVE}]\n{body}output: out\n"


def one_error(capsys, argv: list[str], path: Path) -> str:
    """The command's single message (exit 1, nothing on stdout, no traceback), without its prefix."""
    rc = main(argv)
    captured = capsys.readouterr()
    assert rc == 1, captured
    assert captured.out == ""
    assert "Traceback" not in captured.err
    lines = captured.err.splitlines()
    assert len(lines) == 1, captured.err
    assert lines[0].startswith(f"aobench: error: {path}:"), lines[0]
    return lines[0].removeprefix("aobench: error: ")


def bomb(levels: int = 9, width: int = 9) -> str:
    """A flow list of ``width ** levels`` strings written in about ``levels * width`` values: each level
    anchors its first list and aliases it ``width - 1`` times ("billion laughs")."""
    text = "[" + ", ".join(["lol"] * width) + "]"
    for i in range(1, levels):
        text = f"[&l{i} {text}, " + ", ".join([f"*l{i}"] * (width - 1)) + "]"
    return text


# ---------------------------------------------------------------- a key given twice


def test_a_scene_key_given_twice_names_both_lines(tmp_path, capsys):
    """Duplicate key, scene: `radius: 1.0` then `radius: 3.0` (the last one won, exit 0)."""
    path = tmp_path / "twice.yaml"
    path.write_text("objects:\n  - shape: sphere\n    radius: 1.0\n    radius: 3.0\n" + CAMERA)
    message = one_error(capsys, ["scene", str(path)], path)
    assert message == f"{path}:4:5: key 'radius' is given twice in one mapping (first at {path}:3:5)"
    with pytest.raises(ConfigError):
        load_scene(path)


def test_an_experiment_key_given_twice_names_both_lines(tmp_path, capsys):
    """Duplicate key, experiment: `methods:` twice (the last one won, exit 0)."""
    path = tmp_path / "exp.yaml"
    path.write_text(experiment("methods: [hbao]\nao: {radius: 1.0}\nmethods: [ssao]\n"))
    with pytest.raises(ConfigError) as info:
        make_plan(path)
    assert str(info.value) == f"{path}:5:1: key 'methods' is given twice in one mapping (first at {path}:3:1)"
    assert one_error(capsys, ["run", str(path), "--dry-run"], path) == str(info.value)


def test_a_key_given_twice_in_a_flow_mapping_and_by_both_parsers(tmp_path):
    """Duplicate key, flow mapping (`{shape: box, shape: sphere}`), in libyaml's parser and PyYAML's alike;
    keys that are equal as values (1 and 1.0) are one key."""
    for loader in LOADERS:
        with pytest.raises(yamlio.YamlRefused, match="key 'shape' is given twice"):
            yaml.load("objects: [{shape: box, shape: sphere}]\n", Loader=loader)
        with pytest.raises(yamlio.YamlRefused, match=r"key 1\.0 is given twice"):
            yaml.load("{1: a, 1.0: b}", Loader=loader)
    path = tmp_path / "flow.yaml"
    path.write_text("objects: [{shape: box, shape: sphere}]\n" + CAMERA)
    with pytest.raises(ConfigError, match=re.escape(f"{path}:1:24: key 'shape'") + r".*" + re.escape(f"{path}:1:12")):
        load_scene(path)


def test_a_merged_key_may_be_overridden():
    """Duplicate key, not one: a key written beside a merge (`<<: *base`) overrides the merged one, as
    YAML's merge key says; only keys written twice are refused."""
    text = "base: &b {near: 0.1, far: 10}\ncam: {<<: *b, far: 20}\n"
    assert yamlio.load_yaml(text)["cam"] == {"near": 0.1, "far": 20}


# ---------------------------------------------------------------- bytes that are not UTF-8


def test_a_scene_with_a_byte_that_is_not_utf8_names_its_offset(tmp_path, capsys):
    """Non-UTF-8 bytes in a scene (the byte was replaced by U+FFFD and the scene ran, exit 0)."""
    path = tmp_path / "latin1.yaml"
    raw = ("name: caf\u00e9\ndescription: na\u00efve\n" + "objects:\n  - {shape: box}\n" + CAMERA).encode("latin-1")
    path.write_bytes(raw)
    message = one_error(capsys, ["scene", str(path)], path)
    assert message == f"{path}:1:10: not UTF-8: byte 0xe9 at byte offset 9 (YAML files are read as UTF-8)"


def test_an_experiment_with_a_byte_that_is_not_utf8_is_refused(tmp_path, capsys):
    """Non-UTF-8 bytes in an experiment, past valid multi-byte text: the offset counts bytes, the column
    characters."""
    path = tmp_path / "exp.yaml"
    text = experiment("description: \u00e9t\u00e9 \xff\nmethods: [hbao]\n")
    raw = text.encode("utf-8").replace("\xff".encode(), b"\xff")
    path.write_bytes(raw)
    offset = raw.index(b"\xff")
    with pytest.raises(ConfigError) as info:
        make_plan(path)
    assert (
        str(info.value) == f"{path}:3:18: not UTF-8: byte 0xff at byte offset {offset} (YAML files are read as UTF-8)"
    )
    assert one_error(capsys, ["run", str(path), "--dry-run"], path) == str(info.value)


def test_a_replay_reads_the_experiment_as_strictly_as_the_planner():
    """Non-UTF-8 bytes, replay: the replay found the output folder of an experiment decoded with
    errors="replace", so it could act on a file that planning refuses."""
    source = Path("/nowhere/exp.yaml")
    assert replay._output(source, b"name: e\noutput: o\n", None) == Path("/nowhere/o")
    assert replay._output(source, b"name: e\xff\noutput: o\n", None) is None
    assert replay._output(source, b"methods: [a]\nmethods: [b]\noutput: o\n", None) is None


# ---------------------------------------------------------------- nesting


def test_deeply_nested_lists_in_a_scene_are_one_message(tmp_path, capsys):
    """Nesting: 20,000 nested lists in a scene (RecursionError from the YAML parser)."""
    path = tmp_path / "deep.yaml"
    path.write_text("tags: " + "[" * 20000 + "]" * 20000 + "\n" + CAMERA)
    message = one_error(capsys, ["scene", str(path)], path)
    column = len("tags: ") + yamlio.MAX_DEPTH  # the mapping is level 1: the 100th list is one too many
    assert message == f"{path}:1:{column}: lists and mappings nested more than 100 levels deep (the most aobench reads)"


def test_deeply_nested_flow_maps_in_an_experiment_are_one_message(tmp_path, capsys):
    """Nesting: 5,000 nested flow maps in an experiment (RecursionError from the YAML parser)."""
    path = tmp_path / "exp.yaml"
    path.write_text(experiment("methods: [{name: hbao, params: " + "{a: " * 5000 + "1" + "}" * 5000 + "}]\n"))
    with pytest.raises(ConfigError, match=re.escape(f"{path}:3:") + r"\d+: lists and mappings nested more than 100"):
        make_plan(path)
    assert "nested more than 100 levels" in one_error(capsys, ["run", str(path), "--dry-run"], path)


@pytest.mark.parametrize("loader", LOADERS, ids=lambda c: c.__name__)
def test_the_nesting_limit_is_the_same_in_both_parsers_and_in_block_style(loader):
    """Nesting: exactly MAX_DEPTH levels are read and one more is refused by libyaml's parser and PyYAML's
    alike; block-style nesting past libyaml's own limit of 1000 (where the Python parser took over and
    recursed) is refused at the same level."""
    depth = yamlio.MAX_DEPTH
    ok = "[" * depth + "]" * depth
    assert yaml.load(ok, Loader=loader) is not None
    with pytest.raises(yamlio.YamlRefused, match="nested more than 100") as info:
        yaml.load("[" + ok + "]", Loader=loader)
    assert (info.value.problem_mark.line, info.value.problem_mark.column) == (0, depth)
    block = "".join("  " * i + "-\n" for i in range(3000))
    with pytest.raises(yamlio.YamlRefused, match="nested more than 100") as info:
        yamlio.load_yaml(block)
    assert info.value.problem_mark.line == depth


# ---------------------------------------------------------------- aliases


def test_an_alias_bomb_as_a_tune_search_list_is_refused_at_once(tmp_path, capsys):
    """Aliases: a billion laughs used as a tune search list (killed after 96 s)."""
    path = tmp_path / "exp.yaml"
    path.write_text(experiment(f"methods: [hbao]\ntune:\n  params: {{jitter: {bomb()}}}\n"))
    message = one_error(capsys, ["tune", str(path), "--method", "hbao", "--out", str(tmp_path / "t")], path)
    assert re.fullmatch(re.escape(f"{path}:5:") + r"\d+: aliases expand the file beyond \d+ values .*", message)
    assert not (tmp_path / "t").exists()


def test_an_alias_bomb_is_refused_the_same_way_everywhere(tmp_path):
    """Aliases: the same bomb in a method's sweep, in a scene's tags and in a --param value is refused by
    the same bound, before any consumer walks it."""
    sweep = tmp_path / "sweep.yaml"
    sweep.write_text(experiment(f"methods: [{{name: hbao, params: {{directions: {bomb()}}}}}]\n"))
    with pytest.raises(ConfigError, match=re.escape(f"{sweep}:3:") + r"\d+: aliases expand the file beyond"):
        make_plan(sweep)
    scene = tmp_path / "scene.yaml"
    scene.write_text(f"tags: {bomb()}\nobjects:\n  - {{shape: box}}\n" + CAMERA)
    with pytest.raises(ConfigError, match=re.escape(f"{scene}:1:") + r"\d+: aliases expand the file beyond"):
        load_scene(scene)
    with pytest.raises(yamlio.YamlRefused, match="aliases expand"):
        yamlio.load_yaml(bomb())


def test_an_alias_that_holds_itself_is_refused_and_plain_reuse_is_read():
    """Aliases: a list that holds itself (`&a [*a]`) is refused; reusing a camera or a sweep a few times
    is far inside the bound."""
    for loader in LOADERS:
        with pytest.raises(yamlio.YamlRefused, match="hold itself"):
            yaml.load("a: &a [1, *a]\n", Loader=loader)
    text = "a: &v [1, 2, 3]\nb: [*v, *v, *v]\nc: {x: *v}\n"
    assert yamlio.load_yaml(text) == {"a": [1, 2, 3], "b": [[1, 2, 3]] * 3, "c": {"x": [1, 2, 3]}}
    written = 3 * (1 + 2 * 10)  # a file of this many values may alias a list of 20 to 3 x 10 places
    wide = "v: &v [" + ", ".join(["0"] * 20) + "]\nw: [" + ", ".join(["*v"] * 30) + "]\n"
    assert len(yamlio.load_yaml(wide)["w"]) == 30 and written < yamlio.ALIAS_ALLOWANCE


# ---------------------------------------------------------------- the place of every YAML error


@pytest.mark.parametrize(
    ("value", "expected"),
    [
        ("2001-02-30", "1:10: '2001-02-30' cannot be read as timestamp (day is out of range for month)"),
        ('!!int "x"', "1:10: 'x' cannot be read as int"),
        ('!!float "x"', "1:10: 'x' cannot be read as float"),
        ("1\x07", "1:11: YAML syntax error: unacceptable character #x0007: special characters are not allowed"),
        ("[1, 2", "2:1: YAML syntax error: the list opened at line 1, column 10 with '[' is not closed with ']'"),
    ],
    ids=["bad_date", "bad_int_tag", "bad_float_tag", "control_character", "syntax"],
)
def test_every_yaml_error_is_one_line_with_line_and_column(tmp_path, capsys, value, expected):
    """The place of a YAML error: a value its tag cannot hold (a ValueError traceback), an unprintable
    character (two lines, a character position and no line), a syntax error (in words, not PyYAML's)."""
    path = tmp_path / "bad.yaml"
    path.write_text(f"created: {value}\n")
    message = one_error(capsys, ["scene", str(path)], path)
    assert message.startswith(f"{path}:{expected}"), message
