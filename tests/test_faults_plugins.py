"""Faults of plugins, grouped by the case the attacker's pass gave them: a plugin that prints (its
lines belong on stderr, whatever it does) and a plugin that writes into the G-buffer it is given
(its inputs are read-only: the write fails its row, naming it). docs/plugins.md, "What a plugin's
code may not do"."""

from __future__ import annotations

import dataclasses
import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
import yaml

from aobench.definition import AODefinition
from aobench.errors import MethodError
from aobench.experiment import run
from aobench.methods import render
from aobench.methods.api import make_frame
from aobench.methods.registry import load_plugin_folder
from aobench.scene import load_scene

ROOT = Path(__file__).resolve().parent.parent

SHADER = """#version 430
#include "screen_pass.glsl"
void main() { out_accessibility = 0.5; }
"""

# prints from every place its code runs: import, constructor, prepare, and its pass
CHATTY = """
import sys
from aobench.methods import GLScreenMethod, register_method
from aobench.methods.screen_pass import ScreenPass

print("chatty says: imported")
sys.stdout.write("chatty says: written at import\\n")


class ChattyPass(ScreenPass):
    def execute(self):
        print("chatty says: execute")
        super().execute()

    def read(self):
        print("chatty says: read")
        return super().read()

    def release(self):
        print("chatty says: release")
        super().release()


class Chatty(GLScreenMethod):
    name = "chatty"
    description = "prints wherever it runs"
    channels = ("view_depth",)
    shader = "chatty.frag.glsl"

    def __init__(self):
        print("chatty says: init")
        super().__init__()

    def prepare(self, frame, params):
        print("chatty says: prepare")
        return ChattyPass(self, frame, params)


register_method(Chatty)
"""

# writes into the G-buffer it is given, where ``mode`` says (``none``: its non-mutating twin)
SCRIBBLER = """
import numpy as np
from aobench.methods import GLScreenMethod, Param, register_method
from aobench.methods.screen_pass import ScreenPass

MODES = ("none", "depth", "mask", "normal", "depth_in_read", "inplace", "put")


class ScribblerPass(ScreenPass):
    def __init__(self, method, frame, params):
        super().__init__(method, frame, params)
        self.mode = params["mode"]

    def read(self):
        if self.mode == "depth_in_read":
            self.frame.gbuffer.view_depth[:] = 1.0
        return super().read()


class Scribbler(GLScreenMethod):
    name = "scribbler"
    description = "writes into its G-buffer input on demand"
    channels = ("view_depth", "view_normal")
    shader = "scribbler.frag.glsl"
    params = (Param("mode", str, "none", "where it writes", choices=MODES),)

    def prepare(self, frame, params):
        g = frame.gbuffer
        if params["mode"] == "depth":
            g.view_depth[:, : g.view_depth.shape[1] // 2] = np.nan
        elif params["mode"] == "mask":
            g.mask[:] = False
        elif params["mode"] == "normal":
            g.view_normal[0, 0] = (0.0, 0.0, 1.0)
        elif params["mode"] == "inplace":
            g.view_depth *= 2.0
        elif params["mode"] == "put":  # fails inside numpy's own Python code
            np.put(g.view_depth, [0], [1.0])
        return ScribblerPass(self, frame, params)


register_method(Scribbler)
"""


def _plugin(root: Path, name: str, source: str) -> Path:
    folder = root / name
    folder.mkdir(parents=True)
    (folder / "__init__.py").write_text(source)
    (folder / f"{name}.frag.glsl").write_text(SHADER)
    return folder


def _experiment(tmp_path: Path, methods: list, out: str = "out") -> Path:
    spec = {
        "name": "faults",
        "scenes": [{"path": str(ROOT / "scenes" / "groove.yaml"), "resolution": [24, 18]}],
        "ao": {"radius": 1.0, "falloff": "linear", "weighting": "uniform"},
        "reference": {"target_stderr": 0.05, "max_spp": 64},
        "methods": methods,
        "plugin_paths": [str(tmp_path / "plugins")],
        "timing": {"warmup": 0, "repeats": 1, "max_repeats": 1, "time_limit_s": 120},
        "output": str(tmp_path / out),
    }
    path = tmp_path / f"{out}.yaml"
    path.write_text(yaml.safe_dump(spec, sort_keys=False))
    return path


def _aobench(*args: str, cwd: Path) -> subprocess.CompletedProcess:
    return subprocess.run(
        [sys.executable, "-m", "aobench", *args], capture_output=True, text=True, timeout=600, cwd=cwd
    )


def _chatty_lines(text: str) -> list[str]:
    return [ln for ln in text.splitlines() if "chatty says" in ln]


# ---------------------------------------------------------------- a plugin that prints


@pytest.fixture
def chatty(tmp_path) -> Path:
    _plugin(tmp_path / "plugins", "chatty", CHATTY)
    return tmp_path / "plugins"


def test_printing_plugin_list_json_stays_json(tmp_path, chatty):
    """A plugin that prints at import: `aobench list --json` stdout is still JSON; the lines are on stderr."""
    out = _aobench("list", "--plugin-path", str(chatty), "--json", cwd=tmp_path)
    assert out.returncode == 0, out.stderr
    doc = json.loads(out.stdout)
    assert "chatty" in [m["name"] for m in doc["methods"]]
    assert "chatty says: imported" in out.stderr and "chatty says: written at import" in out.stderr


def test_printing_plugin_run_quiet_stdout_is_the_results_line(tmp_path, chatty):
    """A plugin that prints at import and in prepare (and its pass): `run -q` stdout is exactly the
    results line; the plugin's lines reach stderr."""
    path = _experiment(tmp_path, ["chatty"])
    out = _aobench("run", str(path), "-q", "--no-report", cwd=tmp_path)
    assert out.returncode == 0, out.stderr
    lines = out.stdout.splitlines()
    assert len(lines) == 1 and lines[0].startswith("results: "), out.stdout
    said = set(_chatty_lines(out.stderr))
    for where in ("imported", "init", "prepare", "execute", "read", "release"):
        assert f"chatty says: {where}" in said, out.stderr


def test_printing_plugin_render_stdout_holds_only_what_render_prints(tmp_path, chatty):
    """A plugin that prints at import, in prepare and in its run: `aobench render` stdout holds only
    render's own line; the plugin's lines reach stderr."""
    npz = tmp_path / "chatty.npz"
    scene = str(ROOT / "scenes" / "groove.yaml")
    args = ("render", scene, "--method", "chatty", "--plugin-path", str(chatty), "--out", str(npz))
    out = _aobench(*args, "--resolution", "24", "18", "--repeats", "1", cwd=tmp_path)
    assert out.returncode == 0, out.stderr
    lines = out.stdout.splitlines()
    assert len(lines) == 1 and lines[0].startswith("chatty (") and lines[0].endswith(f"-> {npz}"), out.stdout
    said = set(_chatty_lines(out.stderr))
    for where in ("imported", "init", "prepare", "execute", "read", "release"):
        assert f"chatty says: {where}" in said, out.stderr
    assert npz.is_file()


def test_printing_plugin_cannot_forge_the_vetting_verdict(tmp_path):
    """A plugin that prints in the vetting child (at import): its lines are not read as the child's
    verdict, so one that prints the "ok" line and then ends the process is still refused, and
    `aobench list` goes on to list the rest."""
    folder = tmp_path / "plugins" / "forger"
    folder.mkdir(parents=True)
    (folder / "__init__.py").write_text("import os\nprint('aobench-plugin-probe: ok', flush=True)\nos._exit(0)\n")
    out = _aobench("list", "--plugin-path", str(tmp_path / "plugins"), "--json", cwd=tmp_path)
    assert out.returncode == 0, out.stderr
    broken = {b["plugin"]: b["error"] for b in json.loads(out.stdout)["broken_plugins"]}
    assert "ended the process while being imported" in broken["forger"], broken


# ---------------------------------------------------------------- a plugin that writes into its inputs


@pytest.fixture
def scribbler(tmp_path):
    folder = _plugin(tmp_path / "plugins", "scribbler", SCRIBBLER)
    (cls,) = load_plugin_folder(folder)
    return cls


@pytest.fixture
def frame(ctx, scene_dir):
    scene = load_scene(scene_dir / "groove.yaml")
    cam = dataclasses.replace(scene.camera(), resolution=(24, 18))
    f = make_frame(scene, cam, AODefinition(1.0), ("view_depth", "view_normal"), ctx)
    yield f
    f.release()


@pytest.mark.parametrize("mode", ["depth", "mask", "normal", "depth_in_read", "inplace", "put"])
def test_mutating_plugin_write_fails_naming_the_method(scribbler, frame, mode):
    """A plugin that writes into frame.gbuffer.view_depth or the mask (or the normals; in prepare or
    in its pass; by assignment, in place or through a numpy function): the write fails with a message
    naming the method and its own line, and the G-buffer is unchanged."""
    before = {c: np.array(getattr(frame.gbuffer, c)) for c in ("mask", "view_depth", "view_normal")}
    with pytest.raises(MethodError) as info:
        render(scribbler(), frame, {"mode": mode})
    text = str(info.value)
    assert text.startswith("method 'scribbler' wrote into a read-only array at __init__.py:"), text
    assert "its G-buffer input (frame.gbuffer, frame.history) is read-only" in text
    for c, a in before.items():
        np.testing.assert_array_equal(getattr(frame.gbuffer, c), a)


def test_mutating_plugin_twin_renders(scribbler, frame):
    """The non-mutating twin of a mutating plugin renders as before (reading the G-buffer is allowed)."""
    a = render(scribbler(), frame, {"mode": "none"})
    assert np.all(a[frame.gbuffer.mask] == 0.5) and np.all(np.isnan(a[~frame.gbuffer.mask]))


def test_mutating_plugin_gbuffer_owner_keeps_its_arrays_writable(ctx, scene_dir):
    """The G-buffer hands out read-only views: arrays it was built from stay the owner's to write."""
    from aobench.gbuffer import GBuffer

    depth = np.ones((3, 4), np.float32)
    mask = np.ones((3, 4), bool)
    scene = load_scene(scene_dir / "groove.yaml")
    g = GBuffer(camera=scene.camera(), mask=mask, view_depth=depth)
    assert not g.view_depth.flags.writeable and not g.mask.flags.writeable
    depth[0, 0] = 2.0  # the owner's array
    assert g.view_depth[0, 0] == 2.0
    g2 = dataclasses.replace(g, view_depth=np.zeros((3, 4), np.float32))
    assert not g2.view_depth.flags.writeable


def test_mutating_plugin_row_fails_and_twin_scores_unaffected(tmp_path, scribbler):
    """A plugin that writes into frame.gbuffer.view_depth or the mask: its rows are failed with a
    message naming it, and its non-mutating twin's scores equal those of the twin run alone."""
    modes = ["depth", "mask", "none"]  # the mutating ones first, on the same view and worker
    mixed = _experiment(tmp_path, [{"name": "scribbler", "params": {"mode": modes}}], out="mixed")
    table, _ = run(mixed, progress=False)
    by_mode = {json.loads(p)["mode"]: row for p, (_, row) in zip(table["params"], table.iterrows(), strict=True)}
    for mode in ("depth", "mask"):
        assert by_mode[mode]["status"] == "failed"
        error = by_mode[mode]["error"]
        assert error.startswith("method 'scribbler' wrote into a read-only array at __init__.py:"), error
        assert "its G-buffer input (frame.gbuffer, frame.history) is read-only" in error
    assert by_mode["none"]["status"] == "ok"
    alone = _experiment(tmp_path, [{"name": "scribbler", "params": {"mode": "none"}}], out="alone")
    twin, _ = run(alone, progress=False)
    cols = ["pixels", "rmse", "mae", "bias", "mse"]
    cols = [c for c in cols if c in twin.columns]
    assert "rmse" in cols and "pixels" in cols
    pd.testing.assert_series_equal(
        twin.iloc[0][cols].astype(float), by_mode["none"][cols].astype(float), check_names=False
    )
