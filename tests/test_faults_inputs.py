"""Input faults of the attacker's pass over every verb: scenes, experiments and the environment they
are read in. Each bad input is one message naming the file, key or variable (``aobench: error: ...``),
exit 1, before any work (docs/cli.md, "Errors in input"). Cases are grouped by the input they attack;
each test's docstring names its case.
"""

from __future__ import annotations

import errno
import io
import warnings
from pathlib import Path

import numpy as np
import pytest
import yaml

from aobench.cli import main
from aobench.errors import ConfigError, EnvironmentError_
from aobench.experiment.plan.planner import make_plan
from aobench.fileio import WriteError, write_error, writing
from aobench.runtime import mitsuba_variant as mv
from aobench.scene import load_scene
from aobench.scene.loader import FLOAT32_MAX

CAMERA = {"name": "main", "eye": [0, 2, 5], "target": [0, 0, 0], "resolution": [16, 12]}
FLOOR = {"name": "floor", "shape": "plane"}


@pytest.fixture(autouse=True)
def _own_cache(tmp_path, monkeypatch):
    monkeypatch.setenv("AOBENCH_CACHE_DIR", str(tmp_path / "cache"))
    monkeypatch.delenv(mv.VARIANT_ENV, raising=False)


def _scene(tmp_path: Path, objects: list[dict], cameras: list[dict] | None = None, name: str = "scene.yaml") -> Path:
    path = tmp_path / name
    path.write_text(yaml.safe_dump({"objects": objects, "cameras": cameras if cameras is not None else [CAMERA]}))
    return path


def _experiment(tmp_path: Path, scenes: list, **extra) -> Path:
    path = tmp_path / "exp.yaml"
    path.write_text(yaml.safe_dump({"name": "faults", "scenes": scenes, "methods": ["ssao"], "output": "out", **extra}))
    return path


def _dry_run(experiment: Path, capsys) -> str:
    """`aobench run --dry-run`: exit 1 and one `aobench: error:` line, no traceback, no output folder."""
    assert main(["run", str(experiment), "--dry-run"]) == 1
    err = capsys.readouterr().err
    assert err.startswith("aobench: error: ") and err.count("aobench: error:") == 1 and "Traceback" not in err
    assert not (experiment.parent / "out").exists()
    return err


# ---------------------------------------------------------------- cameras: []


def test_an_empty_camera_list_in_an_experiments_scene_entry_is_refused(tmp_path, capsys):
    """Case: `cameras: []` in a scene (entry): exit 0 before, every camera ran; now an error naming the
    experiment file and the key."""
    scene = _scene(tmp_path, [FLOOR])
    experiment = _experiment(tmp_path, [{"path": str(scene), "cameras": []}])
    err = _dry_run(experiment, capsys)
    assert f"{experiment}: scenes[0].cameras: the list is empty" in err


def test_an_empty_camera_list_in_a_scene_file_is_refused(tmp_path, capsys):
    """Case: `cameras: []` in a scene file: an error naming the file, its line and the key."""
    scene = _scene(tmp_path, [FLOOR], cameras=[])
    assert main(["scene", str(scene)]) == 1
    err = capsys.readouterr().err
    assert f"{scene}:" in err and "cameras: expected at least 1 item, got 0" in err


# ---------------------------------------------------------------- coordinates beyond float32


@pytest.mark.parametrize("geometry", [False, True])
def test_mesh_vertices_beyond_float32_are_refused_naming_file_and_mesh(tmp_path, geometry):
    """Case: vertices at 1e300 (finite in float64, infinite in float32): exit 0 before, rows ok with NaN
    warnings; now one error naming the scene file, the object, the mesh file and the mesh."""
    (tmp_path / "far.obj").write_text("v 0 0 0\nv 1e300 0 0\nv 0 1 0\nf 1 2 3\n")
    scene = _scene(tmp_path, [FLOOR, {"name": "far", "shape": "mesh", "path": "far.obj"}])
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # refused before any arithmetic overflows
        with pytest.raises(ConfigError) as info:
            load_scene(scene, geometry=geometry)
    message = str(info.value)
    assert message.startswith(f"{scene}: objects[1] ({tmp_path / 'far.obj'}): the mesh 'far'")
    assert "1e+300" in message and "float32" in message


@pytest.mark.parametrize("geometry", [False, True])
def test_a_transform_beyond_float32_is_refused_naming_the_key(tmp_path, geometry):
    """Case: `scale: 1e200` with `translate: 1e200`: the message names the shape and the transform key."""
    sphere = {"shape": "sphere", "transform": {"scale": 1e200, "translate": [1e200, 0, 0]}}
    scene = _scene(tmp_path, [FLOOR, sphere])
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        with pytest.raises(ConfigError) as info:
            load_scene(scene, geometry=geometry)
    message = str(info.value)
    assert message.startswith(f"{scene}: objects[1].transform: scale 1e+200") and "of the sphere" in message
    assert "float32" in message


def test_run_refuses_a_transform_beyond_float32_before_any_work(tmp_path, capsys):
    """Case: `scale: 1e200` with `translate: 1e200` in `aobench run`: exit 1, nothing written."""
    sphere = {"shape": "sphere", "transform": {"scale": 1e200, "translate": [1e200, 0, 0]}}
    experiment = _experiment(tmp_path, [str(_scene(tmp_path, [FLOOR, sphere]))])
    assert "objects[1].transform" in _dry_run(experiment, capsys)


@pytest.mark.parametrize(
    ("camera", "key"),
    [
        ({**CAMERA, "eye": [0, 2, 1e39]}, "eye 1e+39"),
        ({**CAMERA, "target": [-1e300, 0, 0]}, "target 1e+300"),
        ({**CAMERA, "far": 1e39}, "far 1e+39"),
        ({"name": "o", "orbit": {"centre": [0, 0, 0], "radius": 1e39, "frames": 2}, "resolution": [8, 8]}, "eye"),
    ],
)
def test_a_camera_beyond_float32_is_refused_naming_it(tmp_path, camera, key):
    """Case: a camera at a coordinate float32 cannot hold: the message names the camera and the key."""
    scene = _scene(tmp_path, [FLOOR], cameras=[camera])
    with pytest.raises(ConfigError) as info:
        load_scene(scene, geometry=False)
    message = str(info.value)
    assert message.startswith(f"{scene}: cameras[0]") and key in message and "float32" in message


def test_large_coordinates_within_float32_still_load(tmp_path):
    """Case (the boundary): 1e37 is held by float32; the check refuses only what it cannot hold."""
    sphere = {"shape": "sphere", "transform": {"scale": 1e36, "translate": [1e37, 0, 0]}}
    scene = load_scene(_scene(tmp_path, [FLOOR, sphere]))
    assert 1e37 < scene.bounds.max() <= FLOAT32_MAX


# ---------------------------------------------------------------- a full disk


class _FullDisk(io.StringIO):
    """A text file on a full disk: what is written is buffered, its flush (and close) fails, as a
    buffered file's does, with an OSError that names no file."""

    def flush(self):
        raise OSError(errno.ENOSPC, "No space left on device")

    def close(self):
        raise OSError(errno.ENOSPC, "No space left on device")


def test_a_full_disk_under_rows_jsonl_names_the_file(tmp_path):
    """Case: the smallest disk-full case said `cannot write a file`: rows.jsonl's append names it."""
    from aobench.results.folder import RowLog

    log = RowLog(tmp_path)
    log.file.close()
    log.file = _FullDisk()
    with pytest.raises(WriteError, match=rf"cannot write {tmp_path / 'rows.jsonl'}: No space left on device"):
        log.append({"status": "ok"})
    with pytest.raises(WriteError, match=r"rows\.jsonl"):
        log.close()


def test_a_full_disk_under_the_output_lock_names_the_file(tmp_path, monkeypatch):
    """Case: the smallest disk-full case (the output folder's lock written first) names `.lock`."""
    from aobench.experiment.record import output_folder

    monkeypatch.setattr(output_folder, "open", lambda *a, **k: _FullDisk(), raising=False)
    monkeypatch.setattr(output_folder.fcntl, "flock", lambda *a: None)
    with pytest.raises((OSError, WriteError)) as info:  # the close that follows fails too
        with output_folder.output_lock(tmp_path):
            pass
    # what the command line prints for it (aobench/cli: an OSError of a writer goes through write_error)
    error = info.value if isinstance(info.value, WriteError) else write_error(info.value)
    assert str(error) == f"cannot write {tmp_path / '.lock'}: No space left on device"


def test_a_write_error_chain_names_the_file_where_any_link_does(tmp_path):
    """Case: a buffered file that failed to flush fails again when closed, naming no file: the message
    is the first failure's, which names it."""
    path = tmp_path / "x.json"
    try:
        try:
            with writing(path):
                raise OSError(errno.ENOSPC, "No space left on device")
        finally:
            raise OSError(errno.ENOSPC, "No space left on device")  # the close, naming no file
    except OSError as exc:
        error = write_error(exc)
    assert error is not None and str(error) == f"cannot write {path}: No space left on device"


# ---------------------------------------------------------------- AOBENCH_MITSUBA_VARIANT


def test_an_unknown_mitsuba_variant_is_one_input_error_before_planning(tmp_path, capsys, monkeypatch):
    """Case: `AOBENCH_MITSUBA_VARIANT=bogus_rgb` made every row fail (exit 3); now exit 1 before planning."""
    monkeypatch.setenv(mv.VARIANT_ENV, "bogus_rgb")
    experiment = _experiment(tmp_path, [str(_scene(tmp_path, [FLOOR]))])
    err = _dry_run(experiment, capsys)
    assert "AOBENCH_MITSUBA_VARIANT=bogus_rgb: not a variant of this Mitsuba build" in err and "llvm_ad_rgb" in err


def test_a_scalar_mitsuba_variant_is_refused_with_the_reason(tmp_path, capsys, monkeypatch):
    """Case: `AOBENCH_MITSUBA_VARIANT=scalar_rgb` failed every row of `aobench run` (exit 3) and raised a
    TypeError in `aobench reference`: the reference traces drjit arrays of rays, which a scalar variant
    has not, so it is refused up front with the reason, for both verbs."""
    monkeypatch.setenv(mv.VARIANT_ENV, "scalar_rgb")
    scene = _scene(tmp_path, [FLOOR])
    err = _dry_run(_experiment(tmp_path, [str(scene)]), capsys)
    assert "AOBENCH_MITSUBA_VARIANT=scalar_rgb: aobench traces whole arrays of rays" in err
    out = tmp_path / "ref.npz"
    assert main(["reference", str(scene), "--out", str(out)]) == 1
    err = capsys.readouterr().err
    assert err.startswith("aobench: error: AOBENCH_MITSUBA_VARIANT=scalar_rgb: ") and "Traceback" not in err
    assert not out.exists()


def test_a_forced_variant_is_read_at_every_call(monkeypatch):
    """Case: the variant picked first was cached for the process, so a later forced one went unchecked."""
    assert mv.select_mitsuba_variant() in ("llvm_ad_rgb", "cuda_ad_rgb")
    monkeypatch.setenv(mv.VARIANT_ENV, "bogus_rgb")
    with pytest.raises(EnvironmentError_, match="bogus_rgb"):
        mv.select_mitsuba_variant()


def test_a_forced_variant_of_another_colour_mode_plans(tmp_path, monkeypatch):
    """Case (what is still accepted): a llvm variant of this build that is not the default plans."""
    monkeypatch.setenv(mv.VARIANT_ENV, "llvm_ad_mono")
    plan = make_plan(_experiment(tmp_path, [str(_scene(tmp_path, [FLOOR]))]), renderer="test")
    assert plan.views
    assert mv.check_forced_variant() == "llvm_ad_mono"


# ---------------------------------------------------------------- a radius far beyond the scene


@pytest.mark.parametrize("radius", [1e10, 1e30, 1e300])
def test_a_radius_far_beyond_the_scene_traces(tmp_path, radius):
    """Case: a radius far beyond the scene (1e10, 1e30 and 1e300 against a scene 10 units across)
    traces a finite reference: rays that reach nothing stop at the scene, whatever R is."""
    from aobench.definition import AODefinition
    from aobench.reference import trace_reference

    scene = load_scene(_scene(tmp_path, [FLOOR, {"shape": "sphere", "transform": {"translate": [0, 1, 0]}}]))
    result = trace_reference(scene, scene.camera(), AODefinition(radius=radius), target_stderr=0.2, max_spp=8)
    values = np.asarray(result.accessibility)[np.asarray(result.mask)]
    assert values.size and np.all(np.isfinite(values)) and np.all((values >= 0) & (values <= 1))
