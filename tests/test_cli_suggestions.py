"""Every unknown name gets the closest known ones ("did you mean ...?", aobench/suggest.py), never the
whole list in Python's list syntax; method, parameter and choice errors name the file's line and column;
YAML syntax errors are said in words about indentation and colons (docs/cli.md, "Errors in input").

Each case runs the real command line (``aobench.cli.main``, one through a child process) on a small
experiment file; every expected line and column is counted in the file's text by hand (1-based).
"""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

from aobench.cli import main
from aobench.suggest import close_names, did_you_mean

HEAD = "name: typo\nscenes:\n  - {name: groove, resolution: [32, 24]}\n"


def _error(capsys, tmp_path: Path, text: str) -> tuple[Path, str]:
    """Run ``aobench run FILE --dry-run`` on ``text``; the file and the one error line (exit code 1)."""
    path = tmp_path / "exp.yaml"
    path.write_text(text + f"output: {tmp_path / 'out'}\n")
    assert main(["run", str(path), "--dry-run"]) == 1
    captured = capsys.readouterr()
    lines = captured.err.splitlines()
    assert len(lines) == 1, captured.err
    assert not (tmp_path / "out").exists()  # refused before anything was written
    return path, lines[0]


def test_a_misspelt_method_gets_the_closest_and_the_plugin_hint(tmp_path, capsys):
    # line 4, "methods: [hbaoo, ssao]": hbaoo starts in column 11
    path, line = _error(capsys, tmp_path, HEAD + "methods: [hbaoo, ssao]\n")
    assert line.startswith(f"aobench: error: {path}:4:11: methods[0]: unknown method 'hbaoo'; did you mean 'hbao'"), (
        line
    )
    assert "--plugin-path" in line and "plugin_paths:" in line
    assert "['" not in line and "alchemy" not in line  # not the whole list, not Python's syntax


def test_a_method_entry_as_a_mapping_is_placed_at_its_name(tmp_path, capsys):
    # line 5, "  - name: hbaoo": the name's value starts in column 11
    path, line = _error(capsys, tmp_path, HEAD + "methods:\n  - name: hbaoo\n")
    assert line.startswith(f"aobench: error: {path}:5:11: methods[0].name: unknown method 'hbaoo'; did you mean"), line


def test_a_misspelt_parameter_is_placed_at_its_key(tmp_path, capsys):
    # line 6, "    params: {direction: 8}": the key starts in column 14
    path, line = _error(capsys, tmp_path, HEAD + "methods:\n  - name: hbao\n    params: {direction: 8}\n")
    assert line == (
        f"aobench: error: {path}:6:14: methods[0].params.direction: method 'hbao' has no parameter 'direction'; "
        "did you mean 'directions'?"
    )


def test_a_misspelt_choice_is_placed_at_its_value_in_a_sweep(tmp_path, capsys):
    # line 6, "    params: {jitter: [none, hashh]}": hashh starts in column 29
    path, line = _error(capsys, tmp_path, HEAD + "methods:\n  - name: hbao\n    params: {jitter: [none, hashh]}\n")
    assert line == (
        f"aobench: error: {path}:6:29: methods[0].params.jitter: method 'hbao': parameter 'jitter' = 'hashh' "
        "is not one of its choices; did you mean 'hash'?"
    )


def test_a_value_out_of_range_is_placed_and_the_range_is_written_as_people_write_it(tmp_path, capsys):
    # line 7, "      seed: -1": the value starts in column 13; the range is the declared [0, 2**31 - 1]
    path, line = _error(capsys, tmp_path, HEAD + "methods:\n  - name: hbao\n    params:\n      seed: -1\n")
    assert line == (
        f"aobench: error: {path}:7:13: methods[0].params.seed: method 'hbao': parameter 'seed' = -1 "
        "is outside its range [0, 2147483647]"
    )


def test_a_misspelt_scene_gets_the_closest_and_its_place(tmp_path, capsys):
    # line 3, "  - {name: bunnny, ...}": the name's value starts in column 12
    text = HEAD.replace("groove", "bunnny") + "methods: [hbao]\n"
    path, line = _error(capsys, tmp_path, text)
    assert (
        line == f"aobench: error: {path}:3:12: scenes[0].name: no shipped scene named 'bunnny'; did you mean 'bunny'?"
    )


def test_a_misspelt_key_gets_the_closest_key(tmp_path, capsys):
    # line 5, "timming: ...": the key starts in column 1
    path, line = _error(capsys, tmp_path, HEAD + "methods: [hbao]\ntimming: {repeats: 2}\n")
    assert line == f"aobench: error: {path}:5:1: timming: unknown key; did you mean 'timing'?"


def test_a_misspelt_experiment_name_gets_the_closest(tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    assert main(["run", "defualt", "--dry-run"]) == 1
    err = capsys.readouterr().err
    assert err.startswith("aobench: error: experiment 'defualt': no file ")
    assert err.endswith("no shipped experiment named 'defualt'; did you mean 'default'?\n"), err


def test_an_indentation_error_is_said_in_words_with_its_place(tmp_path, capsys):
    # line 4, " methods: [hbao]": one space too many before a top-level key, so column 2
    path, line = _error(capsys, tmp_path, HEAD + " methods: [hbao]\n")
    assert line.startswith(f"aobench: error: {path}:4:2: YAML syntax error: this line is indented differently "), line
    assert "mapping at line 1, column 1" in line and "<block" not in line and "expected" not in line


def test_a_colon_in_text_is_said_in_words(tmp_path, capsys):
    # line 4, "description: a: b": the second colon is in column 15
    path, line = _error(capsys, tmp_path, HEAD + "description: a: b\nmethods: [hbao]\n")
    assert line.startswith(f"aobench: error: {path}:4:15: YAML syntax error: a colon here "), line
    assert "must be quoted" in line and "mapping values are not allowed" not in line


def test_a_misspelt_verb_gets_the_closest_from_the_real_command_line(tmp_path):
    done = subprocess.run(
        [sys.executable, "-m", "aobench", "rnu", "default"], capture_output=True, text=True, cwd=tmp_path, timeout=120
    )
    assert done.returncode == 2  # argparse's usage error, as every argparse program
    assert done.stderr.splitlines()[-1] == "aobench: error: unknown verb 'rnu'; did you mean 'run'?", done.stderr
    assert "choose from" not in done.stderr


@pytest.mark.parametrize(
    ("argv", "expected"),
    [
        (["run", "default", "--dryrun"], "aobench run: error: unknown option --dryrun; did you mean '--dry-run'?"),
        (["list", "--jsonn"], "aobench list: error: unknown option --jsonn; did you mean '--json'?"),
        (
            ["run", "default", "--executor", "rey"],
            "aobench run: error: argument --executor: 'rey' is not a choice; did you mean 'ray'?",
        ),
    ],
)
def test_a_misspelt_option_or_choice_gets_the_closest(capsys, argv, expected):
    with pytest.raises(SystemExit) as info:
        main(argv)
    assert info.value.code == 2
    assert capsys.readouterr().err.splitlines()[-1] == expected


def test_suggestions_are_the_close_names_and_a_plain_list_otherwise():
    known = ["alchemy", "gtao", "hbao", "hbao_plus", "ssao", "vbao"]
    assert close_names("hbaoo", known)[0] == "hbao"
    assert close_names("HBAO", known) == ["hbao"]  # case alone
    assert close_names("depth", ["near_far", "depth_storage", "depth_texels"]) == ["depth_storage", "depth_texels"]
    assert did_you_mean("qqq", known, what="known methods") == "; known methods: " + ", ".join(known)
    many = [f"name{i:02d}" for i in range(40)]
    assert did_you_mean("qqq", many, listing="`aobench list` lists them") == "; `aobench list` lists them"


def test_a_misspelt_key_of_one_shape_gets_that_shapes_keys(tmp_path, capsys):
    # line 2, "  - {shape: sphere, radious: 2}": the key starts in column 21; a sphere has a radius, a box none
    path = tmp_path / "scene.yaml"
    path.write_text(
        "objects:\n  - {shape: sphere, radious: 2}\n"
        "cameras:\n  - {name: main, eye: [0, 1, 5], target: [0, 0, 0], resolution: [8, 8]}\n"
    )
    assert main(["scene", str(path)]) == 1
    err = capsys.readouterr().err
    assert err == f"aobench: error: {path}:2:21: objects[0].radious: unknown key; did you mean 'radius'?\n"


def test_a_misspelt_option_before_the_verb_gets_the_closest(capsys):
    with pytest.raises(SystemExit) as info:
        main(["--verion"])
    assert info.value.code == 2
    assert (
        capsys.readouterr().err.splitlines()[-1] == "aobench: error: unknown option --verion; did you mean '--version'?"
    )
