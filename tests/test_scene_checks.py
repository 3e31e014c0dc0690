"""Bad meshes and transforms fail when a scene is planned (load_scene(geometry=False), which
`aobench run` uses), with one message naming the scene file, the object and the mesh file, before
anything renders (docs/scenes.md, "Scene files"); the check of a good mesh is kept by its content hash.

Every bad input is written here by hand; each case says what is wrong with it.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest
import trimesh
import yaml

from aobench.cli import main
from aobench.errors import ConfigError
from aobench.scene import load_scene

ROOT = Path(__file__).resolve().parent.parent
CAMERA = {"name": "main", "eye": [0, 2, 5], "target": [0, 0, 0], "resolution": [16, 12]}
TRIANGLE = "v 0 0 0\nv 1 0 0\nv 0 1 0\n"

PLY_HEADER = (
    "ply\nformat ascii 1.0\nelement vertex 3\nproperty float x\nproperty float y\nproperty float z\n"
    "element face 1\nproperty list uchar int vertex_indices\nend_header\n"
)

# file name -> (contents, what the message must say)
BAD_MESHES = {
    "empty.obj": ("", "mesh has no faces"),
    "vertices_only.obj": (TRIANGLE, "mesh has no faces"),
    "nan.obj": (TRIANGLE + "v nan 0 0\nf 1 2 3\nf 1 2 4\n", "mesh has 1 vertices with NaN or infinite coordinates"),
    "inf.obj": (TRIANGLE + "v 0 inf 0\nf 1 2 4\n", "mesh has 1 vertices with NaN or infinite coordinates"),
    "index.obj": (TRIANGLE + "f 1 2 7\n", "face index 7 does not name one of the 3 vertices read"),
    # aobench's OFF reader (0-based indices): vertex 5 of 3 does not exist, said with the file's line
    "index.off": (
        "OFF\n3 1 0\n0 0 0\n1 0 0\n0 1 0\n3 0 1 5\n",
        "index.off:6: face index 5 does not name one of the 3 vertices",
    ),
    # read by trimesh, then refused by meshio.mesh_problem
    "index.ply": (PLY_HEADER + "0 0 0\n1 0 0\n0 1 0\n3 0 1 5\n", "face indices outside the 3 vertices"),
    "degenerate.obj": (TRIANGLE + "v 2 0 0\nf 1 2 4\n", "every face of the mesh is degenerate (zero area)"),
}


def _scene(tmp_path: Path, objects: list[dict], name: str = "scene.yaml") -> Path:
    path = tmp_path / name
    path.write_text(yaml.safe_dump({"objects": objects, "cameras": [CAMERA]}))
    return path


def _floor_and(obj: dict) -> list[dict]:
    return [{"name": "floor", "shape": "plane"}, obj]


@pytest.fixture(autouse=True)
def _own_cache(tmp_path, monkeypatch):
    monkeypatch.setenv("AOBENCH_CACHE_DIR", str(tmp_path / "cache"))


@pytest.mark.parametrize("mesh", sorted(BAD_MESHES))
@pytest.mark.parametrize("geometry", [False, True])
def test_a_bad_mesh_fails_when_planned_naming_scene_object_and_file(tmp_path, mesh, geometry):
    text, needle = BAD_MESHES[mesh]
    (tmp_path / mesh).write_text(text)
    scene = _scene(tmp_path, _floor_and({"shape": "mesh", "path": mesh}))
    with pytest.raises(ConfigError) as info:
        load_scene(scene, geometry=geometry)
    message = str(info.value)
    assert message.startswith(f"{scene}: objects[1]") and str(tmp_path / mesh) in message and needle in message


# the value in the file, and what the schema says of it (in plain words, not pydantic's)
BAD_TRANSFORMS = [
    ({"translate": [float("inf"), 0, 0]}, "objects[1].transform.translate[0]: expected a finite number, got inf"),
    ({"translate": [0, float("-inf"), 0]}, "objects[1].transform.translate[1]: expected a finite number, got -inf"),
    ({"rotate": [0, 0, float("nan")]}, "objects[1].transform.rotate[2]: expected a finite number, got nan"),
    ({"scale": float("inf")}, "objects[1].transform.scale"),
]


@pytest.mark.parametrize(("transform", "needle"), BAD_TRANSFORMS)
@pytest.mark.parametrize("shape", ["sphere", "mesh"])
def test_a_non_finite_transform_value_is_refused_naming_its_key(tmp_path, transform, needle, shape):
    (tmp_path / "tri.obj").write_text(TRIANGLE + "f 1 2 3\n")
    obj = {"shape": "mesh", "path": "tri.obj"} if shape == "mesh" else {"shape": "sphere"}
    scene = _scene(tmp_path, _floor_and({**obj, "transform": transform}))
    with pytest.raises(ConfigError, match=r"scene\.yaml:\d+:\d+: ") as info:
        load_scene(scene, geometry=False)
    assert needle in str(info.value)


@pytest.mark.parametrize(
    "obj",
    [
        # finite values whose product overflows float64: 1e10 x 1e300
        {"shape": "mesh", "path": "far.obj", "transform": {"scale": 1e300}},
        {"shape": "sphere", "radius": 1e10, "transform": {"scale": 1e300}},
        {"shape": "stairs", "steps": 10, "step_height": 1e306, "transform": {"scale": 1e3}},
    ],
)
@pytest.mark.parametrize("geometry", [False, True])
def test_a_transform_that_overflows_is_refused(tmp_path, obj, geometry):
    (tmp_path / "far.obj").write_text("v 0 0 0\nv 1e10 0 0\nv 0 1 0\nf 1 2 3\n")
    scene = _scene(tmp_path, _floor_and(obj))
    with pytest.raises(ConfigError, match="takes the object's vertices to infinity") as info:
        load_scene(scene, geometry=geometry)
    assert str(info.value).startswith(f"{scene}: objects[1]")


def test_a_large_but_finite_transform_still_plans_and_loads(tmp_path):
    """The overflow check does not refuse what float32 holds (the G-buffer and Mitsuba compute in it):
    1e10 x 1e28 = 1e38; beyond it, tests/test_faults_inputs.py."""
    (tmp_path / "far.obj").write_text("v 0 0 0\nv 1e10 0 0\nv 0 1 0\nf 1 2 3\n")
    scene = _scene(tmp_path, _floor_and({"shape": "mesh", "path": "far.obj", "transform": {"scale": 1e28}}))
    load_scene(scene, geometry=False)
    assert load_scene(scene).objects[1].bounds[1, 0] == pytest.approx(1e38, rel=1e-12)


def test_run_dry_run_refuses_a_bad_mesh_with_one_message(tmp_path, capsys):
    text, needle = BAD_MESHES["index.off"]
    (tmp_path / "index.off").write_text(text)
    scene = _scene(tmp_path, _floor_and({"shape": "mesh", "path": "index.off"}))
    experiment = tmp_path / "exp.yaml"
    experiment.write_text(
        yaml.safe_dump({"name": "bad", "scenes": [str(scene)], "methods": [{"name": "ssao"}], "output": "out"})
    )
    assert main(["run", str(experiment), "--dry-run"]) == 1
    err = capsys.readouterr().err
    assert err.startswith("aobench: error: ") and needle in err and str(scene) in err and "Traceback" not in err
    assert not (tmp_path / "out").exists()


def test_the_check_of_a_good_mesh_is_kept_by_content_hash(tmp_path):
    """A second planning process reads the verdict from the cache and never imports trimesh (whose
    import alone costs more than a cached rerun); a changed file is checked afresh."""
    mesh = tmp_path / "box.ply"  # PLY: a format read through trimesh
    trimesh.creation.box(extents=(1, 2, 3)).export(mesh)
    scene = _scene(tmp_path, [{"shape": "mesh", "path": "box.ply"}])
    probe = (
        "import sys, json; from aobench.scene import load_scene; "
        f"load_scene({str(scene)!r}, geometry=False); print(json.dumps('trimesh' in sys.modules))"
    )
    env = {**os.environ, "AOBENCH_CACHE_DIR": str(tmp_path / "cache")}

    def plan() -> bool:
        out = subprocess.run([sys.executable, "-c", probe], env=env, capture_output=True, text=True, check=True)
        return json.loads(out.stdout)

    assert plan() is True  # first time: read through trimesh
    assert plan() is False  # then from the cache
    mesh.write_text(BAD_MESHES["index.ply"][0])
    with pytest.raises(subprocess.CalledProcessError) as info:
        plan()
    assert BAD_MESHES["index.ply"][1] in info.value.stderr
