"""Time as an axis: camera paths in scene files, spatiotemporal jitter, the temporal post pass, per-path
metrics, and the runner's per-frame cache (docs/scenes.md, "Scene files: camera paths"; docs/methods.md, "Post passes"; docs/metrics.md, "Per-path
metrics").

Expected values: closed forms (a straight line between two keys, a circle of the orbit's radius), the
float32 NumPy oracles of methods/hbao and methods/gtao (the same jitter arithmetic as
aobench/glsl/jitter.glsl), the G-buffer actually rendered at the next frame (reprojection), and a clean
run of the same experiment (cache and resume).
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest
import yaml

from aobench.definition import AODefinition
from aobench.errors import ConfigError
from aobench.methods import discover, render
from aobench.methods.api import make_frame
from aobench.scene import load_scene
from tests.conftest import SCENES

DEFINITION = AODefinition(1.0, "linear", "uniform")

SCENE = """
name: orbiting
objects:
  - {shape: plane, size: [40, 40]}
  - {shape: sphere, radius: 1, subdivisions: 3, normals: vertex, transform: {translate: [0, 1, 0]}}
cameras:
  - name: still
    path: {keys: [{eye: [0, 3.5, 6], target: [0, 0.6, 0]}], frames: 3}
    resolution: [32, 24]
  - name: line
    path: {keys: [{eye: [0, 3.5, 6], target: [0, 0.6, 0]}, {eye: [2, 3.5, 6], target: [0, 0.6, 0]}], frames: 5}
    resolution: [32, 24]
  - name: orbit
    orbit: {centre: [0, 0.6, 0], radius: 6, height: 2.9, degrees: 90, frames: 4}
    resolution: [32, 24]
"""


def _scene_file(tmp_path, text=SCENE):
    path = tmp_path / "orbiting.yaml"
    path.write_text(text)
    return path


# ---------------------------------------------------------------- camera paths


def test_a_path_is_one_camera_per_frame(tmp_path):
    scene = load_scene(_scene_file(tmp_path))
    assert [c.name for c in scene.cameras] == ["still", "line", "orbit"]  # a path's first frame stands for it
    still = scene.frames("still")
    assert [c.name for c in still] == ["still-f000", "still-f001", "still-f002"]
    assert all(c.eye == (0.0, 3.5, 6.0) and c.path == "still" for c in still)
    assert [c.frame for c in still] == [0, 1, 2]
    # linear: frame k of 5 between two keys is k / 4 of the way (closed form)
    line = scene.frames("line")
    assert [c.eye[0] for c in line] == pytest.approx([0.0, 0.5, 1.0, 1.5, 2.0])
    # the orbit: radius 6 around the centre, 90 degrees over 4 frames in steps of 22.5, height 2.9 above it
    for k, cam in enumerate(scene.frames("orbit")):
        a = math.radians(22.5 * k)
        assert cam.eye == pytest.approx((6 * math.sin(a), 3.5, 6 * math.cos(a)))
        assert cam.target == pytest.approx((0.0, 0.6, 0.0))
    assert scene.camera("orbit-f002") == scene.frames("orbit")[2]
    # a frame says so in its summary (the G-buffer's and the references' keys); a fixed camera does not
    assert scene.camera("line-f001").summary()["frame"] == 1
    assert "frame" not in load_scene(SCENES / "bunny.yaml").camera().summary()


def test_catmull_rom_passes_through_every_key(tmp_path):
    keys = [[0, 3, 6], [1, 3.5, 6], [3, 3, 5], [4, 4, 4]]
    text = SCENE.replace(
        "path: {keys: [{eye: [0, 3.5, 6], target: [0, 0.6, 0]}, {eye: [2, 3.5, 6], target: [0, 0.6, 0]}], frames: 5}",
        "path: {keys: [" + ", ".join(f"{{eye: {k}, target: [0, 0.6, 0]}}" for k in keys) + "], frames: 7, "
        "interpolation: catmull_rom}",
    )
    frames = load_scene(_scene_file(tmp_path, text)).frames("line")
    # 7 frames over 3 segments: frames 0, 2, 4, 6 sit on the keys
    for k, key in zip((0, 2, 4, 6), keys, strict=True):
        assert frames[k].eye == pytest.approx(tuple(float(v) for v in key))
    assert frames[1].eye != pytest.approx(tuple((np.add(keys[0], keys[1]) / 2).tolist()))  # a curve, not a line


@pytest.mark.parametrize(
    ("camera", "message"),
    [
        ("path: {keys: [], frames: 3}", "cameras[0].path.keys: expected at least 1 item, got 0"),
        ("path: {keys: [{eye: [0, 3, 6], target: [0, 0, 0]}], frames: 0}", "cameras[0].path.frames: expected"),
        (
            "path: {keys: [{eye: [0, 3, 6], target: [0, 0, 0]}], frames: 2, interpolation: cubic}",
            "cameras[0].path.interpolation: expected linear or catmull_rom, got 'cubic'",
        ),
        ("orbit: {centre: [0, 0, 0], radius: 5, frames: 0}", "cameras[0].orbit.frames: expected"),
        ("orbit: {centre: [0, 0, 0], radius: 5, frames: 2}\n    eye: [0, 1, 2]", "give eye and target, or path"),
        (
            "path: {keys: [{eye: [0, 3, 0], target: [0, 0, 0]}], frames: 2}",
            "cameras[0].path (main), frame 0: up must not be parallel",
        ),
    ],
)
def test_a_bad_path_is_one_message_naming_file_and_key(tmp_path, camera, message):
    text = f"objects:\n  - {{shape: plane}}\ncameras:\n  - name: main\n    {camera}\n    resolution: [32, 24]\n"
    with pytest.raises(ConfigError) as err:
        load_scene(_scene_file(tmp_path, text))
    assert str(tmp_path / "orbiting.yaml") in str(err.value) and message in str(err.value)


def test_an_experiment_selects_frames_and_every_frame_is_a_view(tmp_path):
    from aobench.experiment.plan import make_plan

    scene = _scene_file(tmp_path)
    spec = {
        "name": "frames",
        "scenes": [{"path": str(scene), "cameras": ["line", "orbit"], "frames": [1, 5], "every": 2}],
        "methods": ["hbao"],
        "output": str(tmp_path / "out"),
    }
    plan = make_plan(spec, renderer="test")
    assert [v.folder for v in plan.views] == [
        "orbiting__line-f001__32x24",
        "orbiting__line-f003__32x24",
        "orbiting__orbit-f001__32x24",
        "orbiting__orbit-f003__32x24",
    ]
    assert len({g.key for g in plan.gbuffers}) == 4 and len({r.key for r in plan.references}) == 4
    assert plan.views[0].record()["path"] == "line" and plan.views[0].record()["frame"] == 1
    spec["scenes"][0]["frames"] = [7, 9]
    with pytest.raises(ConfigError, match=r"scenes\[0\].frames: no frame of the path 'line' is selected"):
        make_plan(spec, renderer="test")
    spec["scenes"][0]["frames"] = [3, 3]
    with pytest.raises(ConfigError, match=r"scenes\[0\]: frames is \[start, stop\) with start < stop"):
        make_plan(spec, renderer="test")


# ---------------------------------------------------------------- spatiotemporal jitter


@pytest.fixture(scope="module")
def registry():
    return discover([])


@pytest.mark.parametrize("name", ["hbao", "gtao", "vbao"])
def test_spatiotemporal_jitter_moves_with_the_frame_and_the_spatial_modes_do_not(ctx, registry, name):
    scene = load_scene(SCENES / "sphere_on_plane.yaml")
    cam = dataclasses.replace(scene.camera(), resolution=(48, 36))
    frame = make_frame(scene, cam, DEFINITION, ("view_depth", "view_normal"), ctx)
    method = registry.get(name)()
    try:
        out = {}
        for mode in ("hash", "interleaved4x4", "spatiotemporal"):
            for k in (0, 3):
                frame.frame_index = k
                out[mode, k] = render(method, frame, {"jitter": mode, "seed": 5})
    finally:
        frame.release()
    hit = frame.gbuffer.mask
    for mode in ("hash", "interleaved4x4"):
        assert np.array_equal(out[mode, 0], out[mode, 3], equal_nan=True)  # spatial only: no frame in it
    assert np.array_equal(out["spatiotemporal", 0], out["hash", 0], equal_nan=True)  # frame 0: the hash pattern
    assert np.abs(out["spatiotemporal", 3] - out["spatiotemporal", 0])[hit].mean() > 1e-3


@pytest.mark.parametrize("name", ["hbao", "gtao"])
def test_spatiotemporal_jitter_matches_the_numpy_oracle_at_a_later_frame(ctx, registry, name):
    """The oracles share the shader's jitter (methods/hbao/oracle.py: jitter, with the frame)."""
    from aobench_methods.gtao.oracle import gtao_oracle
    from aobench_methods.hbao.oracle import hbao_oracle

    scene = load_scene(SCENES / "sphere_on_plane.yaml")
    cam = dataclasses.replace(scene.camera(), resolution=(48, 36))
    cls = registry.get(name)
    frame = make_frame(scene, cam, DEFINITION, cls.channels, ctx)
    frame.frame_index = 7
    params = cls.resolve({"jitter": "spatiotemporal", "seed": 3}, DEFINITION)
    try:
        glsl = render(cls(), frame, params)
    finally:
        frame.release()
    oracle = (hbao_oracle if name == "hbao" else gtao_oracle)(frame.gbuffer, cam, {**params, "frame": 7})
    diff = np.abs(glsl - oracle)[frame.gbuffer.mask]
    assert (diff > 1e-4).mean() <= 0.001, diff.max()  # as methods/hbao/test_hbao.py's oracle test allows


# ---------------------------------------------------------------- reprojection

STEP_SCENE = """
name: steps
objects:
  - {shape: plane, size: [40, 40]}
  - {shape: box, size: [1.5, 1, 1.5], transform: {translate: [0.3, 0.5, 0], rotate: [0, 30, 0]}}
  - {shape: stairs, transform: {translate: [-1.6, 0, 0]}}
cameras:
  - name: move
    path: {keys: [{eye: [0, 3.5, 6], target: [0, 0.6, 0]}, {eye: [0.12, 3.45, 5.9], target: [0.02, 0.6, 0]}], frames: 2}
    resolution: [64, 48]
"""


def _gbuffers(ctx, tmp_path):
    from aobench.gbuffer import GBufferRenderer

    scene = load_scene(_scene_file(tmp_path, STEP_SCENE))
    renderer = GBufferRenderer(ctx)
    cams = scene.frames("move")
    return scene, cams, [renderer.render(scene, c, ("view_depth", "view_normal")) for c in cams]


def test_reprojection_reproduces_the_next_frames_gbuffer_depth(ctx, tmp_path):
    """Frame 0's pixels taken to frame 1 (aobench/temporal.py: reproject) land at the depth frame 1's own
    G-buffer holds there (read bilinearly in 1/z, exact on a plane), to 1e-3 relative on interior pixels:
    visible in both frames (within the depth tolerance: not hidden behind another surface with the same
    normal) and the four texels around the landing point and the pixel itself on one face (equal face
    normals)."""
    from aobench.temporal import bilinear_taps, interpolated_depth, reproject, reprojected

    _, (c0, c1), (g0, g1) = _gbuffers(ctx, tmp_path)
    d0 = np.where(g0.mask, g0.view_depth, np.nan)
    d1 = np.where(g1.mask, g1.view_depth, np.nan)
    x, y, z = reproject(d0, c0, c1)
    there = interpolated_depth(x, y, d1)
    rows, cols, _, inside = bilinear_taps(x, y, d1.shape)
    # normals in frame 1's view space: frame 0's normal turned by the camera move
    to_1 = c1.view_matrix[:3, :3] @ c0.view_matrix[:3, :3].T
    n0 = g0.view_normal @ to_1.T
    taps = g1.view_normal[rows, cols]  # 4 x H x W x 3
    same_face = inside.all(axis=0) & (np.abs(taps - n0[None]).max(axis=(0, 3)) < 1e-4)
    _, visible = reprojected(d1, d0, c0, d1, c1)
    interior = g0.mask & same_face & visible & np.isfinite(there)
    assert interior.sum() > 0.6 * g0.mask.sum()  # most of the image: the floor, the box's faces, the steps
    rel = np.abs(there - z)[interior] / z[interior]
    assert rel.max() < 1e-3, rel.max()
    # a point of frame 0 lands exactly where it was with no move (the identity)
    x0, y0, z0 = reproject(d0, c0, c0)
    cols0, rows0 = np.meshgrid(np.arange(64) + 0.5, np.arange(48) + 0.5)
    assert np.allclose(x0[g0.mask], cols0[g0.mask], atol=1e-6) and np.allclose(y0[g0.mask], rows0[g0.mask], atol=1e-6)
    assert np.allclose(z0[g0.mask], d0[g0.mask], rtol=1e-9)


def test_the_temporal_pass_reprojects_as_the_numpy_reprojection(ctx, tmp_path, registry):
    """The shader's history read (methods/temporal/temporal.frag.glsl) against aobench/temporal.py's
    ``reprojected``: with an input of 0 and alpha 0.5 the output is half the reprojected history where the
    point is visible in both frames, and 0 (the input alone) where it is not."""
    from aobench.methods.api import Frame
    from aobench.methods.post import History, apply_post
    from aobench.temporal import reprojected

    scene, (c0, c1), (g0, g1) = _gbuffers(ctx, tmp_path)
    history = np.where(g0.mask, 1.0 + 0.1 * g0.view_depth, np.nan).astype(np.float32)  # any smooth image
    frame = Frame(scene, c1, g1, DEFINITION, ctx, frame_index=1)
    frame.history = History(history, g0.view_depth, c0)
    try:
        out = apply_post(registry.get("temporal")(), frame, {"alpha": 0.5}, np.where(g1.mask, 0.0, np.nan))
    finally:
        frame.release()
    d0, d1 = (np.where(g.mask, g.view_depth, np.nan) for g in (g0, g1))
    expected, visible = reprojected(history.astype(np.float64), d1, c1, d0, c0)
    hit = g1.mask
    agree = (visible == (out > 0))[hit]
    assert agree.mean() > 0.995  # a tap within rounding of the depth tolerance may fall either way
    both = hit & visible & (out > 0)
    assert both.sum() > 0.6 * hit.sum()
    assert np.abs(2 * out[both] - expected[both]).max() < 1e-4


# ---------------------------------------------------------------- runs over a path


def _path_scene(tmp_path):
    """sphere_on_plane's objects (scenes/sphere_on_plane.yaml) seen by a static path of 6 frames and an
    orbit of 5 frames, 40 x 30."""
    spec = yaml.safe_load((SCENES / "sphere_on_plane.yaml").read_text())
    for obj in spec["objects"]:
        obj.pop("path", None)
    spec["cameras"] = [
        {"name": "still", "path": {"keys": [{"eye": [0, 3.5, 6], "target": [0, 0.6, 0]}], "frames": 6},
         "resolution": [40, 30]},
        {"name": "turn", "orbit": {"centre": [0, 0.6, 0], "radius": 6, "height": 2.9, "degrees": 20, "frames": 5},
         "resolution": [40, 30]},
    ]  # fmt: skip
    path = tmp_path / "sphere_path.yaml"
    path.write_text(yaml.safe_dump(spec))
    return path


def _experiment(scene, out, methods, cameras=("still", "turn")):
    return {
        "name": "temporal_test",
        "scenes": [{"path": str(scene), "cameras": list(cameras)}],
        "reference": {"target_stderr": 0.01, "max_spp": 1024, "heightfield": {"enabled": False}},
        "methods": methods,
        "metrics": ["rmse", "mae"],
        "timing": {"warmup": 0, "repeats": 1, "max_repeats": 1},
        "output": str(out),
    }


HBAO_4X4 = {"directions": 4, "steps": 4, "jitter": ["hash", "spatiotemporal"]}
TEMPORAL = [{"name": "temporal", "params": {"alpha": 0.2}}]


@pytest.fixture(scope="module")
def path_run(tmp_path_factory):
    """One run of HBAO 4 x 4 with spatial-only and spatiotemporal jitter, raw and through the temporal
    pass, over both paths, and its rerun."""
    from aobench.experiment.runner import plan_and_run as run

    tmp = tmp_path_factory.mktemp("paths")
    spec = _experiment(
        _path_scene(tmp),
        tmp / "out",
        [{"name": "hbao", "params": HBAO_4X4}, {"name": "hbao", "params": HBAO_4X4, "post": TEMPORAL}],
    )
    first = run(spec, progress=False)
    again = run(spec, progress=False)
    return first, again


def _summary(run_dir, path, method, jitter):
    from aobench.results import read_paths

    t = read_paths(run_dir)
    rows = t[(t["path"] == path) & (t["method"] == method) & (t["param_jitter"] == jitter)]
    assert len(rows) == 1
    return rows.iloc[0]


def test_a_static_path_with_spatial_jitter_does_not_move_and_spatiotemporal_does(path_run):
    (table, run_dir), _ = path_run
    assert (table["status"] == "ok").all()
    still = table[table["path"] == "still"]
    assert sorted(still["frame"].unique()) == list(range(6))
    assert _summary(run_dir, "still", "hbao", "hash")["temporal_std"] == 0.0  # exactly: the same pattern each frame
    assert _summary(run_dir, "still", "hbao", "spatiotemporal")["temporal_std"] > 1e-3
    assert np.isnan(_summary(run_dir, "turn", "hbao", "hash")["temporal_std"])  # defined on a static path only


@pytest.mark.parametrize("path", ["still", "turn"])
def test_accumulating_spatiotemporal_jitter_lowers_error_and_flicker(path_run, path):
    """On sphere_on_plane: HBAO 4 x 4 with spatiotemporal jitter through the temporal pass (alpha 0.2)
    against the same without it, on the static path and on the orbit."""
    (_, run_dir), _ = path_run
    raw = _summary(run_dir, path, "hbao", "spatiotemporal")
    accumulated = _summary(run_dir, path, "hbao+temporal", "spatiotemporal")
    print(
        path,
        raw[["rmse_mean", "rmse_last", "flicker"]].to_dict(),
        accumulated[["rmse_mean", "rmse_last", "flicker"]].to_dict(),
    )
    assert accumulated["rmse_last"] < raw["rmse_last"] and accumulated["rmse_mean"] < raw["rmse_mean"]
    assert accumulated["flicker"] < 0.5 * raw["flicker"]
    assert accumulated["rmse_frames"][0] == pytest.approx(raw["rmse_frames"][0])  # frame 0: no history yet


def test_a_rerun_is_all_cache_hits_per_frame(path_run):
    from aobench.results import read_paths

    (first, first_dir), (again, again_dir) = path_run
    assert not first["cache_hit"].any() and again["cache_hit"].all()
    assert list(again["task_key"]) == list(first["task_key"])  # each frame keyed as before
    a, b = read_paths(first_dir), read_paths(again_dir)
    assert a.drop(columns=["views"]).equals(b.drop(columns=["views"]))


SLOW_PLUGIN = '''
import time

from aobench_methods.hbao import HBAOMethod

from aobench.methods import register_method


class SlowHBAO(HBAOMethod):
    """HBAO with a pause in its set-up, so a run can be killed between two frames."""

    name = "slow_hbao"

    def prepare(self, frame, params):
        time.sleep(0.3)
        return super().prepare(frame, params)


register_method(SlowHBAO)
'''


def test_a_temporal_experiment_files_plan_names_the_file(tmp_path):
    """The plan of an experiment file names that file (the manifest's experiment_file, the replay
    record's key) also when a temporal pass chains a path's frames: the chain's loop once reused the
    name and left a frame chain's tuple there."""
    from aobench.experiment import make_plan

    path = tmp_path / "exp.yaml"
    methods = [{"name": "hbao", "params": {"directions": 2, "steps": 2}, "post": TEMPORAL}]
    path.write_text(yaml.safe_dump(_experiment(_path_scene(tmp_path), tmp_path / "out", methods, cameras=("turn",))))
    plan = make_plan(path)
    assert plan.path == path and any(job.history for job in plan.runs)


def test_a_run_killed_mid_path_resumes_from_the_last_stored_frame(tmp_path):
    """kill -9 of the runner and its worker once two frames of a temporal pipeline are in rows.jsonl
    (as tests/test_store_faults.py kills a run), then a plain rerun: the frames the killed run finished
    are cache hits, the rest run with the stored last frame as history, and every row and output equals
    an uninterrupted run's (its references copied in, so only the method runs are recomputed)."""
    import json
    import os
    import shutil
    import signal
    import subprocess
    import sys
    import time

    from aobench.experiment.runner import plan_and_run as run

    plugin = tmp_path / "plugins" / "slow_hbao"
    plugin.mkdir(parents=True)
    (plugin / "__init__.py").write_text(SLOW_PLUGIN)
    shutil.copy(SCENES.parent / "methods" / "hbao" / "hbao.frag.glsl", plugin)
    scene = _path_scene(tmp_path)
    methods = [
        {"name": "slow_hbao", "params": {"directions": 4, "steps": 4, "jitter": "spatiotemporal"}, "post": TEMPORAL}
    ]

    def spec(out):
        return {**_experiment(scene, out, methods, cameras=("turn",)), "plugin_paths": [str(tmp_path / "plugins")]}

    clean, _ = run(spec(tmp_path / "clean"), progress=False)
    shutil.copytree(tmp_path / "clean" / ".store", tmp_path / "killed" / ".store")
    for kind in ("run", "score"):
        shutil.rmtree(tmp_path / "killed" / ".store" / kind)
    path = tmp_path / "exp.yaml"
    path.write_text(yaml.safe_dump(spec(tmp_path / "killed")))
    proc = subprocess.Popen(
        [sys.executable, "-m", "aobench", "run", str(path), "--no-progress", "--no-report"],
        start_new_session=True,
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
    )
    deadline = time.monotonic() + 120
    done: list = []
    while time.monotonic() < deadline and len(done) < 2:
        time.sleep(0.05)
        logs = list((tmp_path / "killed" / "temporal_test").glob("*/rows.jsonl"))
        if logs:
            done = [json.loads(line) for line in logs[0].read_text().splitlines() if line.endswith("}")]
    os.killpg(proc.pid, signal.SIGKILL)
    proc.wait()
    assert 2 <= len(done) < 5, len(done)  # killed mid-path
    finished = {row["frame"] for row in done}
    table, _ = run(spec(tmp_path / "killed"), progress=False)
    assert (table["status"] == "ok").all()
    assert {f for f, hit in zip(table["frame"], table["cache_hit"], strict=True) if hit} >= finished
    assert not table["cache_hit"].all()
    columns = ["camera", "frame", "task_key", "rmse", "mae"]
    assert table[columns].equals(clean[columns])


def test_the_report_has_a_temporal_section_with_the_jitter_table_and_an_animation(path_run, tmp_path):
    """The report reads paths.parquet (aobench/report/temporal.py): the jitter table's numbers are the
    stored per-path values, each path has a frame strip and an animated GIF of all its frames, embedded in
    report.html, and a path's later frames get no per-view section of their own."""
    import csv

    from PIL import Image

    from aobench.report.run_report import write_report
    from aobench.results import read_paths

    (_, run_dir), _ = path_run
    out = tmp_path / "report"
    files = write_report(run_dir, out)
    text = files.markdown.read_text()
    assert "## Temporal stability" in text and "without accumulation spatiotemporal jitter flickers" in text
    paths = read_paths(run_dir)
    with open(out / "report" / "tables" / "temporal_jitter.csv") as fh:
        table = list(csv.DictReader(fh))
    assert sorted(row["path"] for row in table) == ["still", "turn"]
    for row in table:
        p = paths[(paths["path"] == row["path"]) & (paths["param_jitter"] == "spatiotemporal")]
        accumulated = p[p["method"] == "hbao+temporal"].iloc[0]
        assert float(row["flicker_spatiotemporal_True"]) == pytest.approx(accumulated["flicker"], rel=1e-12)
    figures = out / "report" / "figures"
    for path, frames in (("still", 6), ("turn", 5)):
        with Image.open(figures / f"temporal_animation__sphere_on_plane__{path}.gif") as im:
            assert im.n_frames == frames
        assert (figures / f"temporal_strip__sphere_on_plane__{path}.png").is_file()
    assert files.html.read_text().count("data:image/gif;base64,") == 2
    headings = [line for line in text.splitlines() if line.startswith("## ")]
    assert (
        "## sphere_on_plane / still-f000 (40x30)" in headings and "## sphere_on_plane / turn-f000 (40x30)" in headings
    )
    assert not any("-f001" in h for h in headings)


def test_a_temporal_pipeline_keys_each_selected_frame_by_the_one_before(tmp_path):
    """With every: 2 the history of frame 3 is frame 1 (the previous frame run); raw runs and fixed
    cameras have none, and a temporal pass that is not the last pass is refused."""
    from aobench.experiment.plan import make_plan

    spec = {
        "name": "chain",
        "scenes": [{"path": str(_scene_file(tmp_path)), "cameras": ["line"], "frames": [1, 5], "every": 2}],
        "methods": [{"name": "hbao"}, {"name": "hbao", "post": [{"name": "temporal"}]}],
        "output": str(tmp_path / "out"),
    }
    plan = make_plan(spec, renderer="test")
    temporal = [j for j in plan.runs if j.method == "hbao+temporal"]
    assert [j.view.camera.frame for j in temporal] == [1, 3]
    assert temporal[0].history is None
    assert temporal[1].history["key"] == temporal[0].key and temporal[1].history["camera"] == "line-f001"
    assert temporal[1].history["gbuffer_key"] == temporal[0].gbuffer.key
    assert all(j.history is None for j in plan.runs if j.method == "hbao")
    spec["methods"][1]["post"] = [{"name": "temporal"}, {"name": "bilateral"}]
    with pytest.raises(ConfigError, match=r"methods\[1\]\.post\[0\]: 'temporal' reads its own previous output"):
        make_plan(spec, renderer="test")


def test_flicker_and_temporal_std_on_constant_images(ctx, tmp_path):
    """Closed forms: error images constant at c_k on a static path flicker |c_k - c_(k-1)| per pair (every
    pixel is visible in both frames); outputs constant at a_k have temporal std the population std of the
    a_k (aobench/temporal.py)."""
    from aobench.gbuffer import GBufferRenderer
    from aobench.temporal import flicker, temporal_std

    scene = load_scene(_scene_file(tmp_path))
    cams = list(scene.frames("still"))
    g = GBufferRenderer(ctx).render(scene, cams[0], ("view_depth",))
    depth = np.where(g.mask, g.view_depth, np.nan)
    values = [0.1, 0.25, 0.2]
    images = [np.where(g.mask, v, np.nan) for v in values]
    assert flicker(images, [depth] * 3, cams) == pytest.approx([0.15, 0.05])
    assert temporal_std(images) == pytest.approx(np.std(values))
