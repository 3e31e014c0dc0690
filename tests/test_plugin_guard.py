"""Plugins that exit or hang while being imported are reported as broken by name, and the rest keep
working: discovery vets each external plugin in a child interpreter under a time limit first
(aobench/methods/registry.py; docs/plugins.md, "Methods as plugins")."""

from __future__ import annotations

import json
import subprocess
import sys
import time
from pathlib import Path

import pytest
import yaml

from aobench.cli import main
from aobench.methods import discover, registry
from aobench.methods.skeleton import new_method

ROOT = Path(__file__).resolve().parent.parent

# plugin folder -> (its __init__.py, the reason discovery must give)
ROGUES = {
    "exits": ("import sys\nsys.exit(3)\n", "called sys.exit(3) while being imported"),
    "exits_zero": ("import sys\nsys.exit(0)\n", "called sys.exit(0) while being imported"),
    "os_exits": ("import os\nos._exit(0)\n", "ended the process while being imported (exit code 0"),
    # prints half a line first: the vetting must not wait for its end
    "hangs": ("import time\nprint('no newline', end='', flush=True)\ntime.sleep(600)\n", "did not finish importing within 3 s"),
}


def _plugins(tmp_path: Path, names=tuple(ROGUES)) -> Path:
    plugins = tmp_path / "plugins"
    new_method("good", plugins)
    for name in names:
        (plugins / name).mkdir()
        (plugins / name / "__init__.py").write_text(ROGUES[name][0])
    return plugins


@pytest.fixture
def short_limit(monkeypatch):
    monkeypatch.setattr(registry, "PLUGIN_IMPORT_TIMEOUT_S", 3.0)


def test_plugins_that_exit_or_hang_are_broken_by_name_and_the_rest_load(tmp_path, short_limit, capsys):
    plugins = _plugins(tmp_path)
    t0 = time.monotonic()
    reg = discover([plugins])
    elapsed = time.monotonic() - t0
    assert elapsed < 30  # the hanging one is stopped after 3 s (the children run side by side)
    assert "good" in reg.methods and "hbao" in reg.methods
    broken = {e.plugin: e.message for e in reg.errors}
    assert sorted(broken) == sorted(ROGUES)
    for name, (_, reason) in ROGUES.items():
        assert reason in broken[name]
    err = capsys.readouterr().err
    assert f"aobench: loaded plugin folders (their code runs here): {plugins / 'good'}" in err
    for name in ROGUES:
        assert f"aobench: warning: broken plugin {name} ({plugins / name}): " in err
        assert str(plugins / name) not in err.split("loaded plugin folders")[1].split("\n")[0]


def test_cli_list_shows_broken_plugins_in_a_fresh_process(tmp_path):
    """The real command: before, sys.exit or os._exit at import ended `aobench list` itself."""
    plugins = _plugins(tmp_path, ("exits", "os_exits"))
    out = subprocess.run(
        [sys.executable, "-m", "aobench", "list", "--plugin-path", str(plugins), "--json"],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert out.returncode == 0, out.stderr
    doc = json.loads(out.stdout)
    assert "good" in [m["name"] for m in doc["methods"]]
    broken = {b["plugin"]: b["error"] for b in doc["broken_plugins"]}
    assert ROGUES["exits"][1] in broken["exits"] and ROGUES["os_exits"][1] in broken["os_exits"]
    assert "aobench: warning: broken plugin exits" in out.stderr


def test_cli_list_table_shows_a_hanging_plugin_as_broken(tmp_path, short_limit, capsys):
    plugins = _plugins(tmp_path, ("hangs",))
    assert main(["list", "--plugin-path", str(plugins)]) == 0
    out = capsys.readouterr().out
    assert "broken plugin hangs" in out and "did not finish importing within 3 s" in out


def test_run_dry_run_survives_rogue_plugins(tmp_path, short_limit, capsys):
    plugins = _plugins(tmp_path)
    experiment = tmp_path / "exp.yaml"
    spec = {
        "name": "guard",
        "scenes": [{"path": str(ROOT / "scenes" / "groove.yaml"), "resolution": [16, 12]}],
        "methods": [{"name": "good"}],
        "plugin_paths": [str(plugins)],
        "output": str(tmp_path / "out"),
    }
    experiment.write_text(yaml.safe_dump(spec))
    assert main(["run", str(experiment), "--dry-run"]) == 0
    err = capsys.readouterr().err
    for name in ROGUES:
        assert f"broken plugin {name}" in err
