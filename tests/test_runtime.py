"""The runtime environment: libLLVM discovery, the Mitsuba variant, the GL context."""

from __future__ import annotations

import os
import subprocess
import sys
import textwrap

import pytest

from aobench.errors import EnvironmentError_
from aobench.runtime import create_gl_context, find_libllvm, gl_renderer
from aobench.runtime import mitsuba_variant as mv
from aobench.runtime.llvm import MIN_LLVM_MAJOR, llvm_major


def _python(code: str, env: dict | None = None) -> subprocess.CompletedProcess:
    full_env = {**os.environ, **(env or {})}
    return subprocess.run(
        [sys.executable, "-c", textwrap.dedent(code)], capture_output=True, text=True, env=full_env, timeout=120
    )


@pytest.mark.parametrize(
    ("name", "major"),
    [
        ("libLLVM-19.so", 19),
        ("libLLVM.so.19.1", 19),
        ("libLLVM-14.0.6.so.1", 14),
        ("libLLVM-15.so.1", 15),
        ("libLLVM.16.dylib", 16),
        ("libfoo.so", None),
    ],
)
def test_llvm_major_is_read_from_the_file_name(name, major):
    assert llvm_major(f"/usr/lib/{name}") == major


def test_a_usable_libllvm_is_found_on_this_machine():
    path = find_libllvm()
    assert path is not None and os.path.isfile(path)
    assert llvm_major(path) >= MIN_LLVM_MAJOR


def test_llvm_variant_is_selected_without_a_gpu():
    # this machine and CI have no GPU: llvm_ad_rgb is the expected choice (docs/definition.md, "The AO definition and the ground truth")
    assert mv.select_mitsuba_variant() in ("llvm_ad_rgb", "cuda_ad_rgb")
    assert llvm_major(os.environ["DRJIT_LIBLLVM_PATH"]) >= MIN_LLVM_MAJOR


def test_a_too_old_drjit_libllvm_path_is_replaced_instead_of_aborting(tmp_path):
    """DRJIT_LIBLLVM_PATH naming LLVM 15 would make drjit abort; it is replaced by a usable one."""
    old = tmp_path / "libLLVM-15.so"
    old.write_bytes(b"not a library")
    r = _python(
        """
        import os
        from aobench.runtime import select_mitsuba_variant
        print(select_mitsuba_variant(), os.environ["DRJIT_LIBLLVM_PATH"])
        """,
        {"DRJIT_LIBLLVM_PATH": str(old)},
    )
    assert r.returncode == 0, r.stderr
    variant, path = r.stdout.split()
    assert variant == "llvm_ad_rgb" and path != str(old)


def test_no_libllvm_is_a_clear_error_not_an_abort(monkeypatch):
    monkeypatch.setattr(mv, "find_libllvm", lambda: None)
    monkeypatch.setenv("DRJIT_LIBLLVM_PATH", "/nonexistent/libLLVM-15.so")
    with pytest.raises(EnvironmentError_, match="libllvm19"):
        mv._ensure_llvm_path(allow_scalar=False)
    assert "DRJIT_LIBLLVM_PATH" not in os.environ  # hidden so drjit never loads the bad library


def test_scalar_fallback_warns_that_it_is_slow():
    r = _python(
        """
        import os, warnings
        import aobench.runtime.mitsuba_variant as mv
        mv.find_libllvm = lambda: None
        os.environ.pop("DRJIT_LIBLLVM_PATH", None)
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            print(mv.select_mitsuba_variant(allow_scalar=True))
        print(caught[0].category.__name__, "100x" in str(caught[0].message))
        """,
        {"DRJIT_LIBLLVM_PATH": ""},
    )
    assert r.returncode == 0, r.stderr
    assert r.stdout.split() == ["scalar_rgb", "SlowVariantWarning", "True"]


def test_gl_context_is_gl_4_3_or_newer(ctx):
    assert ctx.version_code >= 430
    assert gl_renderer(ctx) != "unknown"


def test_lp_num_threads_is_set_before_the_context_exists():
    r = _python(
        """
        import os
        from aobench.runtime import create_gl_context
        ctx = create_gl_context(threads=1)
        print(os.environ["LP_NUM_THREADS"], ctx.version_code >= 430)
        """
    )
    assert r.returncode == 0, r.stderr
    assert r.stdout.split() == ["1", "True"]
    with pytest.raises(EnvironmentError_, match="LP_NUM_THREADS"):
        create_gl_context(threads=0)


def test_no_gl_is_one_clear_message_and_exit_code_1(tmp_path):
    """With EGL pointed at no vendor library there is no GL: the CLI says what to install."""
    scene = tmp_path / "s.yaml"
    scene.write_text(
        "objects: [{shape: plane}]\ncameras: [{name: c, eye: [0, 1, 2], target: [0, 0, 0], resolution: [8, 8]}]\n"
    )
    env = {**os.environ, "__EGL_VENDOR_LIBRARY_FILENAMES": str(tmp_path / "none.json"), "EGL_PLATFORM": "surfaceless"}
    r = subprocess.run(
        [sys.executable, "-m", "aobench", "preview", str(scene), "--out", str(tmp_path / "out")],
        capture_output=True,
        text=True,
        env=env,
        timeout=120,
    )
    assert r.returncode == 1
    assert "Traceback" not in r.stderr
    assert r.stderr.startswith("aobench: error: no headless OpenGL")
    assert "libegl" in r.stderr


def test_planning_without_gl_is_one_clear_message_after_the_files_are_checked(tmp_path):
    """make_plan reads the renderer's name from a GL context made in a thread while it reads the files
    (aobench/runtime/gl.py, RendererProbe): with no GL, `aobench run` says what to install, from the main
    thread, with exit code 1; an experiment with a mistake is refused for the mistake first, as before."""
    scene = tmp_path / "s.yaml"
    scene.write_text(
        "objects: [{shape: plane}]\ncameras: [{name: c, eye: [0, 1, 2], target: [0, 0, 0], resolution: [8, 8]}]\n"
    )
    good = tmp_path / "good.yaml"
    good.write_text(f"name: x\nscenes: [{scene}]\nmethods: [hbao]\noutput: {tmp_path / 'out'}\n")
    bad = tmp_path / "bad.yaml"
    bad.write_text(f"name: x\nscenes: [{scene}]\nmethods: [no_such_method]\noutput: {tmp_path / 'out'}\n")
    env = {**os.environ, "__EGL_VENDOR_LIBRARY_FILENAMES": str(tmp_path / "none.json"), "EGL_PLATFORM": "surfaceless"}
    for experiment, message in ((good, "aobench: error: no headless OpenGL"), (bad, f"aobench: error: {bad}")):
        r = subprocess.run(
            [sys.executable, "-m", "aobench", "run", str(experiment), "--no-report"],
            capture_output=True,
            text=True,
            env=env,
            timeout=120,
        )
        assert r.returncode == 1, r.stderr
        assert "Traceback" not in r.stderr and r.stderr.startswith(message), r.stderr
    assert "unknown method 'no_such_method'" in r.stderr
