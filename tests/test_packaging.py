"""A normal (non-editable) install ships everything: built-in methods as `aobench_methods`, shaders, templates."""

from __future__ import annotations

import json
import os
import subprocess
import sys
import textwrap
import zipfile
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent


def test_wheel_installs_and_finds_the_built_in_methods(tmp_path):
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
    names = set(zipfile.ZipFile(wheel).namelist())
    assert not any(n.startswith("methods/") for n in names), "methods/ must ship as aobench_methods, not methods"
    for folder in sorted(p for p in (ROOT / "methods").iterdir() if (p / "__init__.py").is_file()):
        for f in folder.iterdir():
            if f.suffix in (".py", ".glsl"):
                assert f"aobench_methods/{folder.name}/{f.name}" in names
    for f in (ROOT / "aobench").rglob("*"):
        if f.suffix in (".py", ".glsl", ".tmpl") and "__pycache__" not in f.parts:
            assert f"aobench/{f.relative_to(ROOT / 'aobench').as_posix()}" in names, f

    subprocess.run(
        [sys.executable, "-m", "pip", "install", "-q", "--no-deps", "--target", str(site), str(wheel)],
        check=True,
        capture_output=True,
        timeout=300,
    )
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
