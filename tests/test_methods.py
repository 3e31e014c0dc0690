"""Method plugins: parameter declarations, the registry, the plugin contract and the skeleton."""

from __future__ import annotations

import json
import os
import subprocess
import sys
import textwrap
from pathlib import Path

import numpy as np
import pytest

from aobench.cli import main
from aobench.definition import AODefinition
from aobench.errors import ParamError, UserError
from aobench.methods import DeclarationError, Method, Param, Pass, discover, register_method
from aobench.methods.contract import check_method
from aobench.methods.registry import load_plugin_folder
from aobench.methods.skeleton import new_method
from aobench.testing import assert_method_contract

# ---------------------------------------------------------------- parameters

PARAMS = (
    Param("directions", int, 8, "directions per pixel", range=(1, 64)),
    Param("radius", float, None, "AO radius", range=(0.0, float("inf")), exclusive_min=True, from_definition="radius"),
    Param("jitter", str, "hash", "per-pixel rotation", choices=("none", "hash")),
    Param("snap", bool, True, "snap to texel centres"),
)


def _resolve(given, definition=None):
    from aobench.methods import resolve_params

    return resolve_params("m", PARAMS, given, definition)


def test_defaults_fill_in_and_the_radius_comes_from_the_definition():
    assert _resolve({}, AODefinition(radius=2.5)) == {"directions": 8, "radius": 2.5, "jitter": "hash", "snap": True}
    assert _resolve({"directions": 64, "radius": 1e-6, "jitter": "none", "snap": False})["directions"] == 64


@pytest.mark.parametrize(
    ("given", "needle"),
    [
        ({"directions": 0}, "directions"),
        ({"directions": 65}, "outside its range [1, 64]"),
        ({"directions": 2.5}, "must be int"),
        ({"directions": True}, "must be int"),  # a bool is not an int here
        ({"radius": 0.0}, "outside its range (0, inf]"),
        ({"radius": float("nan")}, "NaN"),
        ({"jitter": "blue"}, "not one of ['none', 'hash']"),
        ({"snap": "yes"}, "must be bool"),
        ({"steps": 4}, "has no parameter 'steps'"),
    ],
)
def test_bad_values_are_refused_naming_method_parameter_and_value(given, needle):
    with pytest.raises(ParamError, match="method 'm'") as info:
        _resolve(given)
    assert needle in str(info.value)


def test_bad_declarations_are_refused_at_registration():
    with pytest.raises(DeclarationError, match="default is invalid"):
        Param("n", int, 100, "n", range=(1, 10)).check_declaration("m")
    with pytest.raises(DeclarationError, match="meaning"):
        Param("n", int, 1, " ").check_declaration("m")
    with pytest.raises(DeclarationError, match="must be None"):
        Param("radius", float, 1.0, "r", from_definition="radius").check_declaration("m")

    class NoDescription(Method):
        name = "nodesc"
        backend = "gl"

        def prepare(self, frame, params):
            raise AssertionError

    with pytest.raises(DeclarationError, match="description"):
        register_method(NoDescription)

    class BadChannel(NoDescription):
        description = "x"
        channels = ("albedo",)

    with pytest.raises(DeclarationError, match="channels"):
        register_method(BadChannel)


# ---------------------------------------------------------------- registry


def _write_plugin(folder: Path, body: str, shader: str | None = None) -> Path:
    folder.mkdir(parents=True)
    (folder / "__init__.py").write_text(textwrap.dedent(body))
    if shader:
        (folder / f"{folder.name}.frag.glsl").write_text(shader)
    return folder


def test_broken_plugins_are_reported_by_name_and_the_others_still_load(tmp_path):
    plugins = tmp_path / "plugins"
    new_method("good", plugins)
    _write_plugin(plugins / "import_error", "import no_such_module_anywhere\n")
    _write_plugin(plugins / "no_registration", "x = 1\n")
    _write_plugin(
        plugins / "bad_schema",
        """
        from aobench.methods import GLScreenMethod, Param, register_method
        class Bad(GLScreenMethod):
            name = "bad_schema"
            description = "default outside the range"
            shader = "x.glsl"
            params = (Param("samples", int, 0, "samples", range=(1, 8)),)
        register_method(Bad)
        """,
    )
    reg = discover([plugins])
    assert "good" in reg.methods
    broken = {e.plugin: e.message for e in reg.errors}
    assert "ModuleNotFoundError" in broken["import_error"] and "no_such_module_anywhere" in broken["import_error"]
    assert "registered no method" in broken["no_registration"]
    assert "samples" in broken["bad_schema"] and "default is invalid" in broken["bad_schema"]
    with pytest.raises(UserError, match="failed to load"):
        reg.get("bad_schema")
    with pytest.raises(UserError, match="unknown method 'nothing'"):
        reg.get("nothing")


def test_a_duplicate_method_name_is_an_error_for_the_second(tmp_path):
    a, b = tmp_path / "a", tmp_path / "b"
    new_method("twin", a)
    new_method("twin", b)
    reg = discover([a, b])
    assert reg.origins["twin"].startswith(str(a))
    assert any(e.plugin == "twin" and "already taken" in e.message for e in reg.errors)


def test_plugin_path_from_the_environment(tmp_path, monkeypatch):
    new_method("from_env", tmp_path)
    monkeypatch.setenv("AOBENCH_PLUGIN_PATH", str(tmp_path))
    assert "from_env" in discover().methods


def test_entry_point_plugins_are_found(tmp_path, monkeypatch):
    """A third-party package advertising a method in the `aobench.methods` entry-point group."""
    site = tmp_path / "site"
    new_method("ep_method", site)
    dist = site / "ep_method_pkg-1.0.dist-info"
    dist.mkdir()
    (dist / "METADATA").write_text("Metadata-Version: 2.1\nName: ep-method-pkg\nVersion: 1.0\n")
    (dist / "entry_points.txt").write_text("[aobench.methods]\nep_method = ep_method:EpMethodMethod\n")
    monkeypatch.syspath_prepend(str(site))
    reg = discover()
    assert "ep_method" in reg.methods
    assert reg.origins["ep_method"].startswith("entry point ep_method")


# ---------------------------------------------------------------- the contract


def test_generated_skeleton_passes_the_contract_and_its_own_test(tmp_path):
    folder = new_method("my_ao", tmp_path)
    assert sorted(p.name for p in folder.iterdir()) == ["__init__.py", "my_ao.frag.glsl", "test_my_ao.py"]
    (method,) = load_plugin_folder(folder)
    assert_method_contract(method)
    r = subprocess.run(
        [sys.executable, "-m", "pytest", "-q", "-p", "no:cacheprovider", str(folder)],
        capture_output=True,
        text=True,
        cwd=tmp_path,
        timeout=300,
    )
    assert r.returncode == 0, r.stdout + r.stderr
    assert "1 passed" in r.stdout


def test_skeleton_output_is_not_trivial(tmp_path, ctx, scene_dir):
    """The skeleton is a working estimator: darker in the sphere-floor contact than on the open floor."""
    from aobench.methods import render
    from aobench.methods.api import make_frame
    from aobench.scene import load_scene

    (cls,) = load_plugin_folder(new_method("ring", tmp_path))
    scene = load_scene(scene_dir / "sphere_on_plane.yaml")
    frame = make_frame(scene, scene.camera("top"), AODefinition(radius=2.0), cls.channels, ctx)
    a = render(cls(), frame, {"radius_px": 12.0, "samples": 16})
    frame.release()
    depth = frame.gbuffer.view_depth
    h, w = a.shape
    # In the top view the sphere covers the centre; the floor (view depth 8, the eye's height)
    # just outside its rim sees the sphere above it and is occluded; the floor in the corners is open.
    row = h // 2
    rim = w // 2 + int(np.argmax(depth[row, w // 2 :] > 7.9))
    assert a[row, rim : rim + 4].mean() < 0.9, a[row, rim : rim + 4]
    assert a[4, 4] == 1.0


def test_new_method_refuses_bad_names_and_existing_folders(tmp_path):
    with pytest.raises(UserError, match="lower case"):
        new_method("My-AO", tmp_path)
    new_method("ok", tmp_path)
    with pytest.raises(UserError, match="already exists"):
        new_method("ok", tmp_path)


class _Broken(Method):
    """Methods that each break one rule of the contract, to show the contract catches it."""

    backend = "gl"
    channels = ("view_depth",)
    params = (Param("seed", int, 0, "seed", range=(0, 100)),)
    description = "broken on purpose"
    output = "ok"

    def prepare(self, frame, params):
        outer = self

        class P(Pass):
            def execute(self):
                pass

            def read(self):
                h, w = frame.camera.height, frame.camera.width
                a = np.full((h, w), 0.5, np.float32)
                a[~frame.gbuffer.mask] = np.nan
                if outer.output == "too_bright":
                    a[frame.gbuffer.mask] = 1.5
                elif outer.output == "background_not_nan":
                    a[:] = 0.5
                elif outer.output == "float64":
                    a = a.astype(np.float64)
                elif outer.output == "random":
                    a[frame.gbuffer.mask] = np.random.default_rng().random(int(frame.gbuffer.mask.sum()))
                elif outer.output == "transposed":
                    a = a.T.copy()
                return a

        return P()


@pytest.mark.parametrize(
    ("output", "failing"),
    [
        ("too_bright", "finite in [0, 1]"),
        ("background_not_nan", "NaN on"),
        ("float64", "H x W float32"),
        ("random", "deterministic"),
        ("transposed", "H x W float32"),
    ],
)
def test_the_contract_catches_each_kind_of_broken_output(ctx, output, failing):
    cls = type(f"Broken_{output}", (_Broken,), {"name": f"broken_{output}", "output": output})
    failed = [c for c in check_method(cls, ctx) if not c.passed]
    assert failed and all(failing in c.name for c in failed), failed


def test_the_contract_catches_a_parameter_range_that_is_not_enforced(ctx):
    class Lax(_Broken):
        name = "lax"

        @classmethod
        def resolve(cls, given=None, definition=None):
            return {"seed": (given or {}).get("seed", 0)}  # skips validation

    failed = [c.name for c in check_method(Lax, ctx) if not c.passed]
    assert "parameter seed: bounds accepted, values outside refused" in failed
    assert "an unknown parameter is refused" in failed


def test_a_well_behaved_method_passes(ctx):
    cls = type("Fine", (_Broken,), {"name": "fine"})
    assert all(c.passed for c in check_method(cls, ctx))


# ---------------------------------------------------------------- CLI


def test_cli_list_and_check_method(tmp_path, capsys):
    new_method("listed", tmp_path)
    assert main(["list", "--json", "--plugin-path", str(tmp_path)]) == 0
    out = json.loads(capsys.readouterr().out)
    listed = next(m for m in out["methods"] if m["name"] == "listed")
    assert [p["name"] for p in listed["params"]] == ["samples", "radius_px", "bias", "seed"]
    assert listed["params"][0] == {
        "name": "samples",
        "type": "int",
        "default": "8",
        "range": "[1, 64]",
        "meaning": "depth samples on the ring",
    }
    scene_names = {s["name"] for s in out["scenes"]}
    assert {"sphere_on_plane", "dome", "groove", "cornell", "bunny", "cluttered"} <= scene_names
    assert main(["check-method", "listed", "--plugin-path", str(tmp_path)]) == 0
    assert "checks passed" in capsys.readouterr().out
    assert main(["check-method", "no_such_method"]) == 1
    assert "unknown method 'no_such_method'" in capsys.readouterr().err


def test_cli_new_method_then_check_method_in_a_fresh_process(tmp_path):
    env = {**os.environ}
    r = subprocess.run(
        [sys.executable, "-m", "aobench", "new-method", "fresh", "--dir", str(tmp_path)],
        capture_output=True,
        text=True,
        env=env,
        timeout=60,
    )
    assert r.returncode == 0, r.stderr
    r = subprocess.run(
        [sys.executable, "-m", "aobench", "check-method", "fresh", "--plugin-path", str(tmp_path)],
        capture_output=True,
        text=True,
        env=env,
        timeout=120,
    )
    assert r.returncode == 0, r.stdout + r.stderr
    assert "FAIL" not in r.stdout
