"""A normal (non-editable) install ships everything: built-in methods as `aobench_methods`, shaders, templates,
and the shipped scenes, their meshes and the experiments (docs/architecture.md, "Layout")."""

from __future__ import annotations

import json
import os
import subprocess
import sys
import textwrap
import zipfile
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent


@pytest.fixture(scope="module")
def installed(tmp_path_factory) -> tuple[Path, Path]:
    """The wheel built from the working tree, and the folder it is installed into (pip --target)."""
    tmp_path = tmp_path_factory.mktemp("packaging")
    wheel_dir, site = tmp_path / "wheel", tmp_path / "site"
    subprocess.run(
        [
            sys.executable,
            "-m",
            "pip",
            "wheel",
            "-q",
            "--no-deps",
            "--no-build-isolation",
            "-w",
            str(wheel_dir),
            str(ROOT),
        ],
        check=True,
        capture_output=True,
        timeout=300,
    )
    (wheel,) = wheel_dir.glob("aobench-*.whl")
    subprocess.run(
        [sys.executable, "-m", "pip", "install", "-q", "--no-deps", "--target", str(site), str(wheel)],
        check=True,
        capture_output=True,
        timeout=300,
    )
    return wheel, site


def test_wheel_installs_and_finds_the_built_in_methods(installed, tmp_path):
    wheel, site = installed
    names = set(zipfile.ZipFile(wheel).namelist())
    assert not any(n.startswith("methods/") for n in names), "methods/ must ship as aobench_methods, not methods"
    # every folder of methods/ ships (found by setup.py, listed nowhere), without the tests kept beside it
    for folder in sorted(p for p in (ROOT / "methods").iterdir() if (p / "__init__.py").is_file()):
        for f in folder.iterdir():
            if f.suffix in (".py", ".glsl"):
                is_test = f.suffix == ".py" and (f.stem == "conftest" or f.stem.startswith("test_"))
                assert (f"aobench_methods/{folder.name}/{f.name}" in names) != is_test, f
    assert not any(n.startswith("aobench_methods/") and n.rsplit("/", 1)[-1].startswith("test_") for n in names)
    assert "aobench_methods/conftest.py" not in names
    for f in (ROOT / "aobench").rglob("*"):
        if f.suffix in (".py", ".glsl", ".tmpl") and "__pycache__" not in f.parts:
            assert f"aobench/{f.relative_to(ROOT / 'aobench').as_posix()}" in names, f

    code = textwrap.dedent(
        """
        import json, sys, tempfile
        import aobench, aobench_methods
        from aobench.methods import discover
        from aobench.methods.skeleton import new_method
        from aobench.methods.registry import load_plugin_folder
        from aobench.testing import assert_method_contract
        reg = discover(entry_points=False)
        (m,) = load_plugin_folder(new_method("installed_skeleton", tempfile.mkdtemp()))
        assert_method_contract(m)
        print(json.dumps({"aobench": aobench.__file__, "methods": aobench_methods.__file__,
                          "found": sorted(reg.methods), "errors": [str(e) for e in reg.errors]}))
        """
    )
    env = {**os.environ, "PYTHONPATH": str(site)}
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=env, cwd=tmp_path, timeout=300)
    assert r.returncode == 0, r.stderr
    info = json.loads(r.stdout)
    assert info["aobench"].startswith(str(site)) and info["methods"].startswith(str(site))
    assert info["errors"] == []
    # the same built-in methods as the source tree (each folder of methods/ registers its own)
    from aobench.methods import discover

    assert info["found"] == sorted(
        n for n, origin in discover(entry_points=False).origins.items() if "built-in" in origin
    )


def _shipped_files() -> list[Path]:
    """What the wheel must carry: every scene file, every vendored mesh with its SOURCES.md, every experiment,
    and the JSON Schemas the YAML files name on their first line."""
    files = [
        *(ROOT / "scenes").glob("*.yaml"),
        *(ROOT / "scenes" / "meshes").iterdir(),
        *(ROOT / "experiments").glob("*.yaml"),
        *(ROOT / "schemas").glob("*.schema.json"),
    ]
    return sorted(f for f in files if f.is_file())


def test_wheel_ships_the_scenes_meshes_and_experiments_byte_for_byte(installed):
    wheel, _ = installed
    files = _shipped_files()
    # the repository's own folders: what catalog.py finds in a checkout
    assert {"SOURCES.md", "bunny.off", "armadillo.obj"} <= {f.name for f in files}
    assert {"default.yaml", "smoke.yaml", "scene.schema.json", "experiment.schema.json"} <= {f.name for f in files}
    with zipfile.ZipFile(wheel) as z:
        for f in files:
            # pyproject.toml: scenes/, experiments/ and schemas/ ship side by side under aobench/shipped/
            member = f"aobench/shipped/{f.relative_to(ROOT).as_posix()}"
            assert z.read(member) == f.read_bytes(), member


def test_installed_wheel_runs_shipped_experiments_and_scenes_by_name_from_elsewhere(installed, tmp_path):
    """From a folder unrelated to the checkout: the default experiment and an experiment naming every shipped
    scene plan (dry runs), every shipped scene loads with its meshes, and all of it is read from the wheel."""
    _, site = installed
    from aobench import catalog
    from aobench.scene import load_scene

    shipped = catalog.names("scenes")
    elsewhere = tmp_path / "elsewhere"
    elsewhere.mkdir()
    spec = {
        "name": "every_scene",
        "scenes": [shipped[0], *({"name": n, "resolution": [16, 12]} for n in shipped[1:])],
        "methods": [{"name": "hbao"}],
        "output": "out",
    }
    (elsewhere / "every.yaml").write_text(json.dumps(spec))  # JSON is YAML
    code = textwrap.dedent(
        """
        import json, sys
        from aobench import catalog
        from aobench.cli import main
        from aobench.experiment import make_plan
        from aobench.scene import load_scene
        assert main(["run", "default", "--dry-run", "--no-progress"]) == 0
        plan = make_plan("every.yaml")
        scenes = {n: load_scene(catalog.shipped("scenes", n, "test")) for n in catalog.names("scenes")}
        print(json.dumps({"scene_dir": str(catalog.shipped_dir("scenes")),
                          "planned": sorted({str(v.scene.path) for v in plan.views}),
                          "triangles": {n: s.triangle_count for n, s in scenes.items()},
                          "meshes": sorted({str((s.path.parent / o.source).resolve())
                                            for s in scenes.values() for o in s.objects if o.source})}))
        """
    )
    env = {**os.environ, "PYTHONPATH": str(site)}
    r = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, env=env, cwd=elsewhere, timeout=300
    )
    assert r.returncode == 0, r.stderr
    *printed, last = r.stdout.strip().splitlines()
    info = json.loads(last)
    assert "experiment default:" in "\n".join(printed)
    shipped_dir = site / "aobench" / "shipped" / "scenes"
    assert info["scene_dir"] == str(shipped_dir)
    assert info["planned"] == [str(shipped_dir / f"{n}.yaml") for n in shipped]
    assert info["meshes"] and all(m.startswith(str(shipped_dir / "meshes")) for m in info["meshes"])
    # the same geometry as the checkout's own scene files
    assert info["triangles"] == {n: load_scene(ROOT / "scenes" / f"{n}.yaml").triangle_count for n in shipped}


def test_wheel_in_a_fresh_venv_runs_the_smoke_experiment_from_elsewhere(installed, tmp_path):
    """A real `aobench run smoke` (renders, references, scores, report) by the console script of a fresh
    virtual environment that holds only the wheel, started from a folder unrelated to the checkout.

    `python -m venv --system-site-packages` sees the base interpreter's packages, not this venv's, so a .pth
    file names this venv's site-packages for the heavy dependencies (numpy, Mitsuba, moderngl ...). A .pth
    line only appends a folder to sys.path: the editable install's finder there is never activated, and the
    wheel's own aobench, earlier on sys.path, is the one imported."""
    wheel, _ = installed
    venv = tmp_path / "venv"
    subprocess.run(
        [sys.executable, "-m", "venv", "--system-site-packages", "--without-pip", str(venv)], check=True, timeout=120
    )
    python = venv / "bin" / "python"
    site = Path(_purelib(python))
    (site / "heavy_dependencies.pth").write_text(_purelib(Path(sys.executable)) + "\n")
    subprocess.run(
        [sys.executable, "-m", "pip", "--python", str(python), "install", "-q", "--no-deps", str(wheel)],
        check=True,
        capture_output=True,
        timeout=300,
    )
    elsewhere = tmp_path / "elsewhere"
    elsewhere.mkdir()
    env = {k: v for k, v in os.environ.items() if k not in ("PYTHONPATH", "AOBENCH_PLUGIN_PATH", "VIRTUAL_ENV")}
    r = subprocess.run(
        [str(venv / "bin" / "aobench"), "run", "smoke"],
        capture_output=True,
        text=True,
        env=env,
        cwd=elsewhere,
        timeout=600,
    )
    assert r.returncode == 0, r.stderr[-3000:]
    (run_dir,) = [p for p in (elsewhere / "results" / "smoke").iterdir() if p.name != "latest"]  # under ./results
    manifest = json.loads((run_dir / "manifest.json").read_text())
    assert manifest["status"] == "complete" and manifest["failures"] == 0
    assert (run_dir / "results.parquet").is_file() and (run_dir / "report.html").is_file()
    # experiments/smoke.yaml: two views, hbao and ssao at their defaults
    assert manifest["rows"] == 4 and sorted(manifest["methods"]) == ["hbao", "ssao"]
    shipped = site / "aobench" / "shipped" / "scenes"
    assert sorted(v["scene_file"] for v in manifest["views"]) == [
        str(shipped / "groove.yaml"),
        str(shipped / "sphere_on_plane.yaml"),
    ]
    # and the interpreter imported the wheel's aobench, not the checkout's
    r = subprocess.run(
        [str(python), "-c", "import aobench, aobench_methods; print(aobench.__file__, aobench_methods.__file__)"],
        capture_output=True,
        text=True,
        env=env,
        cwd=elsewhere,
        timeout=120,
    )
    assert all(p.startswith(str(site)) for p in r.stdout.split()), r.stdout + r.stderr


def _purelib(python: Path) -> str:
    """The site-packages folder of ``python``'s own environment."""
    code = "import sysconfig; print(sysconfig.get_paths()['purelib'])"
    return subprocess.run([str(python), "-c", code], capture_output=True, text=True, check=True).stdout.strip()
