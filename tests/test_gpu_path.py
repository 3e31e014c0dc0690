"""The GPU timing path, as far as llvmpipe covers it (docs/timing.md, "Choosing the GL device"):
choosing the EGL device and its errors, the GPU's provenance, the report's refusal to rank GPU and
CPU-rasterizer timings together, and the fetch cost axis of the report (docs/reports.md, "Cost axes")."""

from __future__ import annotations

import dataclasses
import json
import math
import os
import subprocess
import sys
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pandas as pd
import pytest

from aobench import provenance
from aobench.cli import main
from aobench.errors import EnvironmentError_
from aobench.report import verdicts
from aobench.runtime import gl
from aobench.timing import choose_clock

ROOT = Path(__file__).resolve().parent.parent
LLVMPIPE = "llvmpipe (LLVM 15.0.6, 256 bits)"
H100 = "NVIDIA H100 80GB HBM3/PCIe/SSE2"


def test_an_unknown_gl_device_is_one_message_and_exit_1(capsys, monkeypatch):
    monkeypatch.setenv(gl.GL_DEVICE_ENV, "")  # restored as it was after the test, whatever the CLI sets
    assert main(["--gl-device", "99", "list"]) == 1
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and err.startswith("aobench: error: --gl-device")
    assert "no EGL device 99" in err and "0: software (Mesa)" in err
    assert main(["--gl-device", "first", "list"]) == 1
    assert "'first' is not an EGL device index" in capsys.readouterr().err
    assert gl.requested_gl_device() is None  # a refused device is not left in the environment


def test_the_environment_variable_picks_and_checks_the_device(monkeypatch):
    devices = gl.egl_devices()
    assert devices and any("software" in d for d in devices)  # Mesa's llvmpipe device
    monkeypatch.setenv(gl.GL_DEVICE_ENV, str(len(devices)))
    with pytest.raises(EnvironmentError_, match=f"no EGL device {len(devices)}"):
        gl.create_gl_context()
    software = next(i for i, d in enumerate(devices) if "software" in d)
    # in a child process: a second context made here would leave the tests' shared one not current
    code = "from aobench.runtime.gl import create_gl_context, gl_renderer; print(gl_renderer(create_gl_context()))"
    env = {**os.environ, gl.GL_DEVICE_ENV: str(software)}
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=env, timeout=120)
    assert done.returncode == 0, done.stderr
    assert gl.is_software_renderer(done.stdout.strip())


def test_timer_queries_are_the_default_clock_off_llvmpipe():
    assert choose_clock("auto", "gl", LLVMPIPE) == "wall_finish"
    assert choose_clock("auto", "gl", H100) == "gl_query"
    assert not gl.is_software_renderer(H100) and gl.is_software_renderer(LLVMPIPE)


def test_the_gpu_is_in_the_provenance_only_on_a_gpu(ctx, monkeypatch):
    assert provenance.gpu(ctx) == {} and provenance.machine_with_gpu(ctx) == provenance.machine()
    fake = SimpleNamespace(
        info={"GL_RENDERER": H100, "GL_VENDOR": "NVIDIA Corporation", "GL_VERSION": "4.6.0 NVIDIA 550.54"}
    )
    monkeypatch.setattr(provenance, "nvidia_smi", lambda: [{"name": "NVIDIA H100 80GB HBM3", "clocks.sm": "1980"}])
    found = provenance.machine_with_gpu(fake)["gpu"]
    assert found["gl_renderer"] == H100 and found["gl_vendor"] == "NVIDIA Corporation"
    assert found["nvidia"][0]["clocks.sm"] == "1980"


def test_nvidia_smi_absent_is_no_entry(monkeypatch):
    monkeypatch.setattr("shutil.which", lambda name: None)
    assert provenance.nvidia_smi() == []


def test_gpu_and_cpu_rasterizer_rows_are_not_one_leaderboard():
    table = pd.DataFrame(
        {
            "status": ["ok"] * 3,
            "method": ["hbao", "gtao", "hbao"],
            "renderer": [H100, LLVMPIPE, H100],
        }
    )
    text = verdicts.gpu_cpu_refusal(SimpleNamespace(table=table), ["hbao", "gtao"])
    assert text is not None and "No GL leaderboard" in text and "--mix-gpu-cpu" in text
    assert f"hbao on {H100}" in text and f"gtao on {LLVMPIPE}" in text
    assert verdicts.gpu_cpu_refusal(SimpleNamespace(table=table[table["renderer"] == H100]), ["hbao"]) is None


# ---------------------------------------------------------------- the report on a run


@pytest.fixture(scope="module")
def run_dir(tmp_path_factory):
    from aobench.experiment import run

    tmp = tmp_path_factory.mktemp("cost")
    spec = {
        "name": "cost",
        "scenes": [
            {"path": str(ROOT / "scenes" / "sphere_on_plane.yaml"), "cameras": ["main"], "resolution": [32, 24]}
        ],
        "ao": {"radius": 1.0, "falloff": "linear", "weighting": "uniform"},
        "reference": {"target_stderr": 0.05, "max_spp": 16},
        "methods": [
            {
                "name": "hbao",
                "params": {"directions": [2, 8], "steps": [2, 8], "jitter": "none"},
                "zip": [["directions", "steps"]],
            },
            {"name": "ssao", "params": {"samples": [4, 32]}},
            {"name": "pathtraced", "params": {"spp": 1}},
        ],
        "timing": {"warmup": 1, "repeats": 3, "time_limit_s": 120},
        "output": str(tmp / "out"),
    }
    _, folder = run(spec, progress=False)
    return Path(folder)


def test_the_report_ranks_by_fetches_when_asked(run_dir, tmp_path, capsys):
    assert main(["report", str(run_dir), "--cost", "fetches", "--out", str(tmp_path / "f")]) == 0
    md = (tmp_path / "f" / "report.md").read_text()
    assert "Cost axis: texture fetches per hit pixel" in md and "fetches/px" in md
    # the budgets are powers of two from the first at or above the cheapest setting's count (the rule of
    # docs/reports.md, "Cost axes"), worked out here from the stored rows' counts
    table = pd.read_parquet(run_dir / "results.parquet")
    cheapest = float(table.loc[table["status"].eq("ok"), "fetches_px_mean"].min())
    lowest = 2.0 ** math.ceil(math.log2(cheapest))
    assert "budget (fetches/px)" in md and f"| <= {lowest:g} |" in md
    assert main(["report", str(run_dir), "--out", str(tmp_path / "t")]) == 0
    md = (tmp_path / "t" / "report.md").read_text()
    assert "Time and fetches per pixel" in md and "Cost axis" not in md


def test_cost_options_are_for_one_run(run_dir, capsys):
    assert main(["report", str(run_dir), str(run_dir), "--cost", "fetches"]) == 1
    assert "one run folder's report" in capsys.readouterr().err


def test_a_run_timed_on_a_gpu_and_on_llvmpipe_gets_no_gl_leaderboard(run_dir, tmp_path):
    """The same rows with hbao's renderer rewritten to a GPU's: refused, then ranked with --mix-gpu-cpu."""
    import shutil

    import pyarrow as pa
    import pyarrow.parquet as pq

    copy = tmp_path / "mixed"
    shutil.copytree(run_dir, copy)
    table = pq.read_table(copy / "results.parquet")
    renderer = [
        H100 if m == "hbao" else r
        for m, r in zip(table["method"].to_pylist(), table["renderer"].to_pylist(), strict=True)
    ]
    table = table.set_column(table.schema.get_field_index("renderer"), "renderer", pa.array(renderer))
    pq.write_table(table, copy / "results.parquet")
    rows = [json.loads(line) for line in (copy / "rows.jsonl").read_text().splitlines()]
    for r in rows:
        if r.get("method") == "hbao":
            r["renderer"] = H100
    (copy / "rows.jsonl").write_text("".join(json.dumps(r) + "\n" for r in rows))
    assert main(["report", str(copy), "--out", str(tmp_path / "r")]) == 0
    md = (tmp_path / "r" / "report.md").read_text()
    assert "No GL leaderboard" in md
    assert main(["report", str(copy), "--mix-gpu-cpu", "--out", str(tmp_path / "m")]) == 0
    assert "No GL leaderboard" not in (tmp_path / "m" / "report.md").read_text()


# ---------------------------------------------------------------- the shaders' two variants


def on_a_gpu(cls):
    """``cls`` compiled as on a GPU (AOB_CPU_RASTERIZER 0) whatever the renderer: the variant that
    llvmpipe does not pick, so that its tests run here too."""

    class OnAGPU(cls):
        @classmethod
        def source_dir(klass):  # the method's shader folder, not this module's
            return cls.source_dir()

        def defines(self, frame, params):
            return {**super().defines(frame, params), "AOB_CPU_RASTERIZER": 0}

    return OnAGPU


def test_the_variant_is_chosen_from_the_renderer(ctx):
    from aobench.definition import AODefinition
    from aobench.methods import discover
    from aobench.methods.api import make_frame
    from aobench.scene import load_scene

    hbao = discover(entry_points=False).get("hbao")
    scene = load_scene(ROOT / "scenes" / "groove.yaml")
    cam = dataclasses.replace(scene.camera(), resolution=(8, 6))
    frame = make_frame(scene, cam, AODefinition(1.0), hbao.channels, ctx)
    try:
        params = hbao.resolve({}, frame.definition)
        assert hbao().defines(frame, params)["AOB_CPU_RASTERIZER"] == int(gl.cpu_rasterizer(ctx)) == 1
        assert on_a_gpu(hbao)().defines(frame, params)["AOB_CPU_RASTERIZER"] == 0
    finally:
        frame.release()


@pytest.mark.parametrize("name", ["sphere_on_plane", "groove", "bunny"])
def test_hbao_gpu_variant_matches_the_numpy_oracle(ctx, scene_dir, name):
    """methods/hbao/test_hbao.py's oracle test, run on the GPU variant (one sample per batch)."""
    from methods.hbao import test_hbao

    test_hbao.test_shader_matches_the_numpy_oracle(ctx, on_a_gpu(test_hbao.HBAO)(), scene_dir, name)


@pytest.mark.parametrize("scene", ["sphere_on_plane", "groove", "bunny"])
def test_hbao_plus_gpu_variant_matches_the_numpy_oracle(ctx, scene):
    """methods/hbao_plus/test_hbao_plus.py's oracle test, run on the GPU variant."""
    from aobench_methods.hbao_plus.oracle import hbao_plus_oracle

    from methods.hbao_plus import test_hbao_plus
    from tests import obscurance_checks as checks

    assert scene in checks.ORACLE_SCENES
    checks.check_oracle(ctx, on_a_gpu(test_hbao_plus.HBAO_PLUS), hbao_plus_oracle, test_hbao_plus.ORACLE_PARAMS, scene)


def test_the_gpu_variant_fetches_no_texel_past_the_steps(ctx):
    """From hbao.frag.glsl: llvmpipe's variant fetches whole batches of 32 (40 steps: 64 a direction),
    the GPU's one sample at a time (40)."""
    from aobench.cost import count_fetches
    from aobench.definition import AODefinition
    from aobench.methods import discover
    from aobench.methods.api import make_frame
    from aobench.scene import load_scene

    registry = discover(entry_points=False)
    scene = load_scene(ROOT / "scenes" / "groove.yaml")
    cam = dataclasses.replace(scene.camera(), resolution=(24, 18))
    for name, per_direction in (("hbao", 64), ("hbao_plus", 64)):
        cls = registry.get(name)
        frame = make_frame(scene, cam, AODefinition(1.0), cls.channels, ctx)
        try:
            params = cls.resolve({"directions": 3, "steps": 40}, frame.definition)
            cpu = count_fetches(cls(), frame, params).per_sampler["u_view_depth"][frame.gbuffer.mask]
            gpu = count_fetches(on_a_gpu(cls)(), frame, params).per_sampler["u_view_depth"][frame.gbuffer.mask]
        finally:
            frame.release()
        assert np.all(cpu == 1 + 3 * per_direction), name
        assert np.all(gpu == 1 + 3 * 40), name
