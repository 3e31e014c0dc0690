"""Shipped scenes and experiments by name, the vendored meshes, and a copy of the repository on its own.

Expected values come from the repository's own files: scenes/*.yaml and experiments/*.yaml (the names),
scenes/meshes/SOURCES.md (the hashes), and the resolution order in docs/scenes.md, "Scene files".
"""

from __future__ import annotations

import hashlib
import json
import os
import re
import shutil
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest

import aobench.experiment
from aobench import catalog
from aobench.cli import main
from aobench.experiment import make_plan
from aobench.scene import load_scene
from aobench.scene.loader import parse_yaml
from aobench.scene.schema import SceneFile

ROOT = Path(__file__).resolve().parent.parent
SCENES = sorted(p.stem for p in (ROOT / "scenes").glob("*.yaml"))
MESHES = ROOT / "scenes" / "meshes"
LOCAL_SCENE = """name: local
objects: [{shape: box}]
cameras: [{name: main, eye: [0, 1, 5], target: [0, 0, 0], resolution: [8, 6]}]
"""


def one_error(capsys, argv: list[str]) -> str:
    """Run the CLI, expect exit code 1 and one line on stderr (docs/cli.md, "Errors in input"); that line."""
    assert main(argv) == 1
    out, err = capsys.readouterr()
    assert out == "" and "Traceback" not in err
    lines = err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("aobench: error: "), err
    return lines[0]


# ---------------------------------------------------------------- the catalog in a checkout


def test_the_shipped_names_are_the_files_of_the_checkout():
    assert catalog.shipped_dir("scenes") == ROOT / "scenes"
    assert catalog.shipped_dir("experiments") == ROOT / "experiments"
    assert catalog.names("scenes") == SCENES
    assert catalog.names("experiments") == sorted(p.stem for p in (ROOT / "experiments").glob("*.yaml"))
    assert "default" in catalog.names("experiments")


def test_list_says_where_the_shipped_scenes_are(capsys):
    assert main(["list", "--json"]) == 0
    info = json.loads(capsys.readouterr().out)
    assert info["scene_dir"] == str(ROOT / "scenes")
    assert sorted(s["name"] for s in info["scenes"]) == SCENES


def test_a_name_finds_the_shipped_scene(tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    assert main(["scene", "bunny", "--json"]) == 0
    info = json.loads(capsys.readouterr().out)
    assert info["path"] == str(ROOT / "scenes" / "bunny.yaml")
    assert info["name"] == "bunny"


def test_a_file_that_exists_wins_over_a_shipped_name(tmp_path, monkeypatch, capsys):
    # docs/scenes.md, "Scene files", order 1: a file called bunny in the current folder is that file
    (tmp_path / "bunny").write_text(LOCAL_SCENE)
    monkeypatch.chdir(tmp_path)
    assert main(["scene", "bunny", "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["name"] == "local"


@pytest.mark.parametrize(
    "argv",
    [
        ["scene", "bunnie"],
        ["preview", "bunnie", "--out", "previews"],
        ["reference", "bunnie", "--out", "ref.npz"],
        ["render", "bunnie", "--method", "hbao", "--out", "ao.png"],
    ],
    ids=lambda a: a[0],
)
def test_an_unknown_scene_name_is_one_error_suggesting_the_closest(tmp_path, monkeypatch, capsys, argv):
    monkeypatch.chdir(tmp_path)
    line = one_error(capsys, argv)
    assert "no shipped scene named 'bunnie'; did you mean 'bunny'" in line and str(tmp_path / "bunnie") in line
    assert "atrium" not in line and "[" not in line.split("named")[1], line  # not the whole list


def test_a_scene_name_close_to_none_lists_the_shipped_names_plainly(tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    line = one_error(capsys, ["scene", "qqq"])
    assert "no shipped scene named 'qqq'; the shipped scenes are: " + ", ".join(SCENES) in line, line
    assert str(ROOT / "scenes") in line and "`aobench list`" in line


def test_an_unknown_experiment_name_is_one_error_listing_the_shipped_names(tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    line = one_error(capsys, ["run", "defualt", "--dry-run"])
    assert "no shipped experiment named 'defualt'; did you mean 'default'?" in line


@pytest.mark.parametrize("ref", ["missing.yaml", "sub/bunny"])
def test_a_missing_path_is_not_taken_for_a_name(tmp_path, monkeypatch, capsys, ref):
    # docs/scenes.md, "Scene files", order 2: a .yaml ending or a / makes it a path, which the scene reader reports
    monkeypatch.chdir(tmp_path)
    line = one_error(capsys, ["scene", ref])
    assert line.startswith(f"aobench: error: {ref}: cannot read") and "shipped" not in line


def test_run_by_name_writes_under_the_current_folder(tmp_path, monkeypatch):
    # docs/cli.md, "Command line": a shipped experiment run by name writes to ./results unless --out
    calls = []
    monkeypatch.setattr(aobench.experiment, "run", lambda source, out, **kw: calls.append((source, out)))
    monkeypatch.chdir(tmp_path)
    (tmp_path / "mine.yaml").write_text("name: mine\n")
    assert main(["run", "default", "--dry-run"]) == 0
    assert main(["run", "default", "--dry-run", "--out", "elsewhere"]) == 0
    assert main(["run", "mine.yaml", "--dry-run"]) == 0
    default = ROOT / "experiments" / "default.yaml"
    assert calls == [(default, Path("results")), (default, Path("elsewhere")), (Path("mine.yaml"), None)]


# ---------------------------------------------------------------- scene entries of an experiment


def experiment(tmp_path: Path, scenes: list) -> Path:
    path = tmp_path / "exp.yaml"
    spec = {"name": "names", "scenes": scenes, "methods": [{"name": "hbao"}], "output": "out"}
    path.write_text(json.dumps(spec))  # JSON is YAML
    return path


def test_experiment_entries_take_names_and_paths(tmp_path):
    (tmp_path / "local.yaml").write_text(LOCAL_SCENE)
    # a file that exists wins over the shipped groove
    (tmp_path / "groove").write_text(LOCAL_SCENE.replace("name: local", "name: not_groove"))
    plan = make_plan(
        experiment(
            tmp_path,
            [
                "bunny",
                {"name": "cornell", "resolution": [32, 32]},
                "local.yaml",
                {"path": str(ROOT / "scenes" / "dome.yaml"), "cameras": ["inside"]},
                "groove",
            ],
        )
    )
    got = [(str(v.scene.path), v.camera.name, v.camera.resolution) for v in plan.views]
    assert got == [
        (str(ROOT / "scenes" / "bunny.yaml"), "main", (512, 384)),  # bunny.yaml's own resolution
        (str(ROOT / "scenes" / "cornell.yaml"), "main", (32, 32)),
        (str(tmp_path / "local.yaml"), "main", (8, 6)),
        (str(ROOT / "scenes" / "dome.yaml"), "inside", (256, 256)),
        (str(tmp_path / "groove"), "main", (8, 6)),
    ]


@pytest.mark.parametrize(
    ("entry", "where", "what"),
    [
        ("bunnie", "scenes[0]: no file", "no shipped scene named 'bunnie'"),
        ({"name": "bunnie"}, "scenes[0].name:", "no shipped scene named 'bunnie'"),
        # path: is always a path, never a name
        ({"path": "bunny"}, "scenes[0].path:", "not found"),
        ({"name": "bunny", "path": "bunny.yaml"}, "scenes[0]", "either path"),
        ({"cameras": ["main"]}, "scenes[0]", "either path"),
    ],
)
def test_bad_scene_entries_are_one_error(tmp_path, capsys, entry, where, what):
    path = experiment(tmp_path, [entry])
    line = one_error(capsys, ["run", str(path), "--dry-run"])
    assert line.startswith(f"aobench: error: {path}") and where in line and what in line, line
    if "shipped" in what:
        assert "did you mean 'bunny'?" in line, line


# ---------------------------------------------------------------- the vendored meshes


def test_vendored_meshes_match_their_sources_md():
    text = (MESHES / "SOURCES.md").read_text()
    block = text.split("## SHA-256", 1)[1]
    hashes = dict((name, digest) for digest, name in re.findall(r"^([0-9a-f]{64})  (\S+)$", block, re.M))
    assert set(hashes) == {p.name for p in MESHES.iterdir()} - {"SOURCES.md"}
    for name, digest in hashes.items():
        assert hashlib.sha256((MESHES / name).read_bytes()).hexdigest() == digest, name
        assert f"`{name}`" in text.split("## SHA-256", 1)[0], f"{name}: no origin, licence and attribution rows"


def test_the_shipped_scenes_read_only_vendored_meshes():
    used = set()
    for name in SCENES:
        path = ROOT / "scenes" / f"{name}.yaml"
        spec, _ = parse_yaml(path, SceneFile)
        for obj in spec.objects:
            if getattr(obj, "shape", None) == "mesh":
                mesh = (path.parent / obj.path).resolve()
                assert mesh.parent == MESHES and mesh.is_file(), (name, obj.path)
                used.add(mesh.name)
    assert {"bunny.off", "spot.obj", "teapot.obj", "cornellbox-original.obj"} <= used


def tracked_files() -> list[Path]:
    out = subprocess.run(["git", "ls-files", "-z"], cwd=ROOT, capture_output=True, check=True).stdout
    return [ROOT / f for f in out.decode().split("\0") if f and (ROOT / f).is_file()]


def test_nothing_tracked_reads_a_folder_beside_the_repository():
    # a clone must run on its own (scenes/meshes/SOURCES.md); spelled in two parts so this file does not match
    sibling = ".." + "/shared"
    offenders = [
        str(f.relative_to(ROOT))
        for f in tracked_files()
        if f.suffix in (".py", ".yaml", ".md", ".toml", ".txt", ".cfg", ".sh", "")
        and sibling in f.read_text("utf-8", "replace")
    ]
    assert offenders == []


# ---------------------------------------------------------------- a copy of the repository on its own


def test_a_copy_of_the_repository_loads_and_plans_every_shipped_scene(tmp_path):
    """The tracked files, copied as a clone has them, with no folder beside them: every shipped scene loads
    with its meshes from the copy, and an experiment naming every shipped scene plans (dry run)."""
    copy = tmp_path / "aobench"
    for f in tracked_files():
        (copy / f.relative_to(ROOT)).parent.mkdir(parents=True, exist_ok=True)
        shutil.copy2(f, copy / f.relative_to(ROOT))
    assert sorted(p.name for p in tmp_path.iterdir()) == ["aobench"]
    # the built-in methods import as aobench_methods (pyproject.toml), here from the copy's methods/
    packages = tmp_path / "packages"
    packages.mkdir()
    (packages / "aobench_methods").symlink_to(copy / "methods")
    elsewhere = tmp_path / "elsewhere"
    elsewhere.mkdir()
    scenes = [{"name": n, "resolution": [16, 12]} for n in SCENES]
    (elsewhere / "every.yaml").write_text(
        json.dumps({"name": "every", "scenes": scenes, "methods": [{"name": "hbao"}]})
    )
    code = textwrap.dedent(
        """
        import json
        import aobench, aobench_methods
        from aobench import catalog
        from aobench.cli import main
        from aobench.scene import load_scene
        assert main(["run", "every.yaml", "--dry-run", "--no-progress"]) == 0
        scenes = {n: load_scene(catalog.shipped("scenes", n, "test")) for n in catalog.names("scenes")}
        print(json.dumps({"modules": [aobench.__file__, aobench_methods.__path__[0]],
                          "scene_dir": str(catalog.shipped_dir("scenes")),
                          "triangles": {n: s.triangle_count for n, s in scenes.items()}}))
        """
    )
    env = {**os.environ, "PYTHONPATH": f"{copy}{os.pathsep}{packages}"}
    r = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, env=env, cwd=elsewhere, timeout=300
    )
    assert r.returncode == 0, r.stderr
    *printed, last = r.stdout.strip().splitlines()
    info = json.loads(last)
    assert all(Path(m).resolve().is_relative_to(copy) for m in info["modules"]), info["modules"]
    assert info["scene_dir"] == str(copy / "scenes")
    # the same geometry as the checkout's own scene files
    assert info["triangles"] == {n: load_scene(ROOT / "scenes" / f"{n}.yaml").triangle_count for n in SCENES}
    # every camera of every shipped scene is one view of the plan (a camera path: one view per frame)
    shipped = [load_scene(ROOT / "scenes" / f"{n}.yaml", geometry=False) for n in SCENES]
    views = sum(len(s.frames(c.name)) for s in shipped for c in s.cameras)
    assert f"experiment every: {views} views" in "\n".join(printed)
