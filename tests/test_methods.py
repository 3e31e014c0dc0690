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
        ({"radius": 0.0}, "outside its range (0, inf)"),
        ({"radius": float("nan")}, "NaN"),
        ({"jitter": "blue"}, "not one of its choices; they are: none, hash"),  # plainly, not a Python list
        ({"jitter": "hsah"}, "not one of its choices; did you mean 'hash'?"),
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
    """HBAO with its output broken in one way, to show the contract catches each kind of breakage;
    unbroken ("ok") it passes the contract as HBAO does (methods/hbao/test_hbao.py)."""

    backend = "gl"
    channels = ("view_depth", "view_normal")
    params = (Param("seed", int, 0, "seed", range=(0, 100)),)
    description = "broken on purpose"
    output = "ok"

    def prepare(self, frame, params):
        from aobench_methods.hbao import HBAOMethod

        inner = HBAOMethod().prepare(frame, HBAOMethod.resolve({}, frame.definition))
        outer = self

        class P(Pass):
            def execute(self):
                inner.execute()

            def finish(self):
                inner.finish()

            def release(self):
                inner.release()

            def read(self):
                a = inner.read()
                mask = frame.gbuffer.mask
                if outer.output == "too_bright":
                    a[mask] += 0.01  # above 1 on the open plane, still dark at the crease
                elif outer.output == "background_not_nan":
                    a[~mask] = 0.5
                elif outer.output == "float64":
                    a = a.astype(np.float64)
                elif outer.output == "random":  # at most 1% darker: only the determinism breaks
                    a[mask] *= 1.0 - 0.01 * np.random.default_rng().random(int(mask.sum()), dtype=np.float32)
                elif outer.output == "transposed":
                    a = a.T.copy()
                elif outer.output == "all_ones":
                    a[mask] = 1.0
                elif outer.output == "all_dark":
                    a[mask] = 0.5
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
        ("all_ones", "darker near the crease"),  # no occlusion anywhere
        ("all_dark", "reads >= 0.95 everywhere"),  # occlusion on the open plane too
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


# ---------------------------------------------------------------- uniforms, compile errors, non-finite values


def _gl_plugin(folder: Path, name: str, shader: str, uniforms: str = "{}", params: str = "()") -> type:
    """A one-pass GL plugin in ``folder/name`` with ``shader`` and ``uniforms()`` returning ``uniforms``."""
    body = f"""
    from aobench.methods import GLScreenMethod, Param, register_method
    class M(GLScreenMethod):
        name = "{name}"
        description = "written by a test"
        channels = ("view_depth",)
        shader = "{name}.frag.glsl"
        params = {params}
        def uniforms(self, frame, params):
            return {uniforms}
    register_method(M)
    """
    (cls,) = load_plugin_folder(_write_plugin(folder / name, body, shader))
    return cls


def _tiny_frame(ctx, channels=("view_depth",)):
    from aobench.methods.api import make_frame
    from aobench.methods.contract import tiny_scenes

    scene = tiny_scenes()[0]
    return make_frame(scene, scene.camera(), AODefinition(), channels, ctx)


GAIN_SHADER = """#version 430
#include "screen_pass.glsl"
uniform float u_gain;
uniform float u_unused;  // declared, never read: the compiler drops it
void main() {
    out_accessibility = u_gain;
}
"""


def test_a_declared_uniform_reaches_the_shader_and_an_unused_one_is_no_error(tmp_path, ctx):
    from aobench.methods import render

    cls = _gl_plugin(tmp_path, "gain", GAIN_SHADER, '{"u_gain": 0.25, "u_unused": 3.0}')
    frame = _tiny_frame(ctx)
    try:
        assert "u_unused" not in cls().program(frame, {})  # optimised away, the case the rule admits
        a = render(cls(), frame)
    finally:
        frame.release()
    assert np.all(a[frame.gbuffer.mask] == np.float32(0.25))  # the value uniforms() gave


def test_a_misspelt_uniform_is_an_error_naming_plugin_and_uniform(tmp_path, ctx):
    """GL ignores a write to a name the program lacks: u_gian would stay 0 and the image black."""
    from aobench.errors import MethodError
    from aobench.methods import render

    cls = _gl_plugin(tmp_path, "typo", GAIN_SHADER, '{"u_gian": 0.25}')
    frame = _tiny_frame(ctx)
    try:
        with pytest.raises(MethodError) as info:
            render(cls(), frame)
    finally:
        frame.release()
    message = str(info.value)
    assert "method 'typo'" in message and "'u_gian'" in message
    assert str(tmp_path / "typo" / "typo.frag.glsl") in message and "u_gain" in message  # the declared ones


# a shader whose error sits after two includes (screen_pass.glsl itself includes view_position.glsl),
# so an offset from the injected defines or the included lines would show in the reported line
ERROR_SHADER = """#version 430
// the test adds a line with an error below, or in helper.glsl
#include "screen_pass.glsl"
#include "helper.glsl"

void main() {
    float z = helper_depth();
    out_accessibility = z;
}
"""
HELPER = """// helper.glsl, beside the plugin's shader
float helper_depth() {
    return 1.0;
}
"""
ERRORS = {
    "semantic": ("    out_accessibility = no_such_variable;  // ERROR", "undeclared"),
    "syntax": ("    float x = ;  // ERROR", "syntax error"),
}


@pytest.mark.parametrize("kind", sorted(ERRORS))
@pytest.mark.parametrize("where", ["shader", "include"])
def test_a_compile_error_names_the_plugins_file_and_line(tmp_path, ctx, capsys, scene_dir, where, kind):
    """Mesa reports errors as `string:line(column)`; the message maps them to the file and its own line
    (the line numbers below are counted in the texts above)."""
    from aobench.errors import MethodError
    from aobench.methods import render

    bad_line, needle = ERRORS[kind]
    shader, helper = ERROR_SHADER, HELPER
    if where == "shader":
        shader = shader.replace("    out_accessibility = z;\n", f"    out_accessibility = z;\n{bad_line}\n")
    else:
        helper = helper.replace("    return 1.0;\n", f"{bad_line}\n    return 1.0;\n")
    cls = _gl_plugin(tmp_path, f"err_{where}_{kind}", shader)
    folder = tmp_path / cls.name
    (folder / "helper.glsl").write_text(helper)
    path = folder / (f"{cls.name}.frag.glsl" if where == "shader" else "helper.glsl")
    line = next(i for i, ln in enumerate(path.read_text().splitlines(), start=1) if "ERROR" in ln and "//" in ln)
    assert line == (9 if where == "shader" else 3)
    frame = _tiny_frame(ctx)
    try:
        with pytest.raises(MethodError) as info:
            render(cls(), frame)
    finally:
        frame.release()
    message = str(info.value)
    assert f"method '{cls.name}'" in message and f"{path}:{line}(" in message and needle in message, message
    # and through the CLI: one message, exit code 1, no traceback
    scene = str(scene_dir / "groove.yaml")
    rc = main(["render", scene, "--method", cls.name, "--plugin-path", str(folder), "--out", str(tmp_path / "a.npz")])
    err = capsys.readouterr().err
    assert rc == 1 and f"{path}:{line}(" in err and "Traceback" not in err


INF_SHADER = """#version 430
#include "screen_pass.glsl"
void main() {
    out_accessibility = isinf(float(LIMIT)) && float(LIMIT) > 0.0 ? 1.0 : 0.5;
}
"""


def test_infinity_is_refused_unless_the_parameter_allows_it(tmp_path, ctx):
    from aobench.methods import render

    with pytest.raises(ParamError, match=r"method 'm': parameter 'radius' must be a finite number, got inf"):
        _resolve({"radius": float("inf")})
    with pytest.raises(ParamError, match="parameter 'radius' must be a finite number, got -inf"):
        _resolve({"radius": float("-inf")})
    allowed = "(Param('limit', float, 2.0, 'limit', range=(0.0, float('inf')), allow_inf=True),)"
    cls = _gl_plugin(tmp_path, "unbounded", INF_SHADER, params=allowed)
    frame = _tiny_frame(ctx)
    try:
        hit = frame.gbuffer.mask
        assert np.all(render(cls(), frame, {"limit": float("inf")})[hit] == 1.0)  # inf reaches the shader as inf
        assert np.all(render(cls(), frame, {"limit": 2.0})[hit] == 0.5)
    finally:
        frame.release()
    assert cls.params[0].describe_range() == "[0, inf]"
    assert PARAMS[1].describe_range() == "(0, inf)"
    with pytest.raises(DeclarationError, match="only float parameters take allow_inf"):
        Param("n", int, 1, "n", allow_inf=True).check_declaration("m")


RADIUS_SHADER = """#version 430
#include "screen_pass.glsl"
void main() {
    out_accessibility = float(RADIUS) > 0.0 ? 1.0 : 0.0;
}
"""


def test_cli_render_refuses_an_infinite_radius_in_one_message(tmp_path, capsys, scene_dir):
    """The example declaration of docs/plugins.md, "A method folder", radius in (0, inf) as a #define: `inf` used to pass validation
    and reach the shader as `#define RADIUS inf`, which no GLSL compiler reads (a traceback)."""
    declared = "range=(0, float('inf')), exclusive_min=True, from_definition='radius'"
    radius = f"(Param('radius', float, None, 'AO radius', {declared}),)"
    cls = _gl_plugin(tmp_path, "uses_radius", RADIUS_SHADER, params=radius)
    args = ["render", str(scene_dir / "groove.yaml"), "--method", cls.name, "--plugin-path", str(tmp_path / cls.name)]
    assert main([*args, "--param", "radius=2", "--out", str(tmp_path / "a.npz")]) == 0
    capsys.readouterr()
    assert main([*args, "--param", "radius=.inf", "--out", str(tmp_path / "b.npz")]) == 1
    err = capsys.readouterr().err
    assert "Traceback" not in err and not (tmp_path / "b.npz").exists()
    assert err.strip() == (
        "aobench: error: --param radius: method 'uses_radius': parameter 'radius' must be a finite number, got inf"
    )


SAMPLER_SHADER = """#version 430
#include "screen_pass.glsl"
void main() {
    ivec2 px = ivec2(gl_FragCoord.xy);
    vec2 size = vec2(textureSize(u_view_depth, 0));
    // off the left edge: CLAMP_TO_EDGE reads the edge texel of the row
    bool clamped = texture(u_view_depth, vec2(-3.0, (float(px.y) + 0.5) / size.y)).r
        == texelFetch(u_view_depth, ivec2(0, px.y), 0).r;
    // 0.4 texel off the centre: NEAREST reads the texel itself, no blend with its neighbours
    bool nearest = texture(u_view_depth, (vec2(px) + 0.9) / size).r == texelFetch(u_view_depth, px, 0).r;
    out_accessibility = clamped && nearest ? 1.0 : 0.0;
}
"""


def test_gbuffer_samplers_filter_nearest_and_clamp_to_edge(tmp_path, ctx):
    """The sampler state docs/plugins.md, "Methods as plugins" documents, seen from a shader."""
    from aobench.methods import render

    cls = _gl_plugin(tmp_path, "sampler_state", SAMPLER_SHADER)
    frame = _tiny_frame(ctx)
    try:
        a = render(cls(), frame)
    finally:
        frame.release()
    assert np.all(a[frame.gbuffer.mask] == 1.0)


def test_scales_with_scene_is_refused_on_a_parameter_that_is_no_float():
    """Registration (register_method runs check_declaration) refuses the scene-unit flag on an int, bool
    or str parameter, naming the method and the parameter; a float takes it, and the stress suite's
    scale invariance scales such a parameter with the scene (aobench.stress.runner.scaled_params)."""
    from aobench.methods import GLScreenMethod, check_declaration
    from aobench.stress.runner import scaled_params

    for bad in (
        Param("n", int, 1, "n", scales_with_scene=True),
        Param("on", bool, True, "on", scales_with_scene=True),
        Param("mode", str, "a", "mode", choices=("a",), scales_with_scene=True),
    ):

        class Bad(GLScreenMethod):
            name = "scaled"
            description = "d"
            shader = "x.frag.glsl"
            params = (bad,)

        with pytest.raises(DeclarationError, match=rf"method 'scaled', parameter '{bad.name}': only float parameters"):
            check_declaration(Bad)

    class Good(GLScreenMethod):
        name = "scaled"
        description = "d"
        shader = "x.frag.glsl"
        params = (
            Param("gap", float, 0.5, "gap", range=(0.0, 10.0), scales_with_scene=True),
            Param("bias", float, None, "bias", from_definition="radius", definition_factor=0.1, scales_with_scene=True),
            Param("px", float, 3.0, "pixels", range=(0.0, 10.0)),
        )

    check_declaration(Good)
    # the definition (R = 2) is already scaled; the definition-derived bias follows it, gap is scaled
    assert scaled_params(Good, AODefinition(2.0), 2.0) == {"gap": 1.0, "bias": pytest.approx(0.2), "px": 3.0}
    assert Good.params[1].describe_default() == "0.1 x AO definition's radius"


@pytest.mark.parametrize(
    ("param", "needle"),
    [
        (Param("b", float, None, "b", definition_factor=0.1), "definition_factor needs a float parameter"),
        (Param("b", float, None, "b", from_definition="radius", definition_factor=0.0), "must be a finite number > 0"),
        (Param("b", str, None, "b", from_definition="falloff", definition_factor=2.0), "needs a float parameter"),
    ],
)
def test_a_malformed_definition_factor_is_refused(param, needle):
    with pytest.raises(DeclarationError, match=needle):
        param.check_declaration("m")


def test_a_methods_tests_beside_it_are_not_part_of_its_source(tmp_path):
    """Tests live in the method's folder (docs/plugins.md) but do not define it: editing one must not
    change the method's source hash (and so recompute its cached results)."""
    folder = new_method("probe_beside", tmp_path)
    (cls,) = load_plugin_folder(folder)
    names = {p.name for p in cls.source_files()}
    assert "probe_beside.frag.glsl" in names and "__init__.py" in names and "test_probe_beside.py" not in names
    before = cls.source_hash()
    test = folder / "test_probe_beside.py"
    test.write_text(test.read_text() + "\n# an edited test\n")
    (folder / "conftest.py").write_text("# fixtures\n")
    assert cls.source_hash() == before
    shader = folder / "probe_beside.frag.glsl"
    shader.write_text(shader.read_text() + "\n// an edited shader\n")
    assert cls.source_hash() != before
