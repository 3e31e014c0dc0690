"""The scene loader: shipped scenes, procedural shapes, transforms, mesh files, normals, bad input.

Every expected value names where it comes from: a closed form of the shape's parameters, the
bytes of the file the test reads or writes, or scenes/meshes/SOURCES.md.
"""

from __future__ import annotations

import json
import math
import os
import re
from pathlib import Path

import numpy as np
import pytest
import trimesh
import yaml

from aobench.cli import main
from aobench.errors import ConfigError
from aobench.scene import load_scene, scene_from_dict
from aobench.scene.camera import MAX_RESOLUTION

ROOT = Path(__file__).resolve().parents[1]
SCENE_DIR = ROOT / "scenes"
# the vendored third-party meshes and their scenes/meshes/SOURCES.md
MESHES = SCENE_DIR / "meshes"
SHIPPED = sorted(SCENE_DIR.glob("*.yaml"))

# floating-point rounding of cos/sin at multiples of 90 degrees (cos(pi/2) = 6.1e-17), not a tolerance on geometry
EPS = 1e-12

CAMERA = {"name": "main", "eye": [0.0, 1.0, 5.0], "target": [0.0, 0.0, 0.0], "resolution": [64, 48]}


def one(obj: dict):
    """The single mesh of an inline scene holding ``obj`` and a valid camera."""
    scene = scene_from_dict({"objects": [obj], "cameras": [CAMERA]})
    assert len(scene.objects) == 1
    return scene.objects[0]


def write_scene(tmp_path: Path, objects: list[dict], name: str = "scene.yaml") -> Path:
    path = tmp_path / name
    path.write_text(yaml.safe_dump({"objects": objects, "cameras": [CAMERA]}, sort_keys=False))
    return path


def rel(target: Path, start: Path) -> str:
    """``target`` relative to the folder ``start`` (scene files name meshes relative to themselves)."""
    return os.path.relpath(target, start)


def obj_vertices(path: Path) -> np.ndarray:
    """The ``v x y z`` lines of an OBJ file, parsed independently of the loader."""
    pat = re.compile(r"^v\s+(\S+)\s+(\S+)\s+(\S+)", re.MULTILINE)
    return np.array([[float(c) for c in m] for m in pat.findall(path.read_text())], dtype=np.float64)


def assert_bounds(actual, lo, hi, atol=0.0):
    np.testing.assert_allclose(np.asarray(actual), np.array([lo, hi], dtype=np.float64), rtol=0.0, atol=atol)


def tri_set(vertices: np.ndarray, faces: np.ndarray) -> set:
    """Triangles as sets of corner coordinates: independent of vertex numbering and corner rotation."""
    return {frozenset(map(tuple, vertices[f].tolist())) for f in faces}


# ---------------------------------------------------------------- 1. shipped scenes


def test_shipped_scenes_exist():
    # the project ships scenes/*.yaml; an empty glob would silently skip the parametrized tests below
    assert len(SHIPPED) >= 1


@pytest.mark.parametrize("path", SHIPPED, ids=lambda p: p.stem)
def test_shipped_scene_loads(path):
    scene = load_scene(path)
    assert len(scene.cameras) >= 1
    assert scene.triangle_count > 0
    for obj in scene.objects:
        assert len(obj.faces) > 0
        assert np.all(np.isfinite(obj.vertices))


# Triangle counts that follow from each shipped file's own parameters (closed forms of section 2 below:
# plane 2, box 12, stairs 12*steps, icosphere 20*4**s, trimesh cylinder 4*sections, dome 2*S*(R-1) + S)
# and, for meshes, from SOURCES.md (bunny 6966, spot 5856, teapot 6320, Cornell box 36).
SHIPPED_TRIANGLES = {
    "bunny": 2 + 6966,
    "cluttered": 2 + 12 * 5 + 12 + 12 + 4 * 48 + 20 * 4**4 + 5856 + 6320,
    "cornell": 36,
    "dome": 2 + (2 * 96 * (48 - 1) + 96),
    "groove": 4,
    "sphere_on_plane": 2 + 20 * 4**5,
}


@pytest.mark.parametrize("stem", sorted(SHIPPED_TRIANGLES))
def test_shipped_scene_triangle_count(stem):
    scene = load_scene(SCENE_DIR / f"{stem}.yaml")
    assert scene.triangle_count == SHIPPED_TRIANGLES[stem]


@pytest.mark.parametrize("path", SHIPPED, ids=lambda p: p.stem)
def test_cli_scene_json(path, capsys):
    rc = main(["scene", str(path), "--json"])
    captured = capsys.readouterr()
    assert rc == 0
    assert captured.err == ""
    info = json.loads(captured.out)
    assert {"name", "triangles", "bounds", "objects", "cameras"} <= info.keys()
    assert isinstance(info["name"], str) and info["name"]
    assert info["triangles"] > 0
    assert len(info["cameras"]) >= 1
    assert len(info["objects"]) >= 1
    for o in info["objects"]:
        assert {"name", "shape", "triangles", "bounds"} <= o.keys()
        assert o["triangles"] > 0
        assert np.asarray(o["bounds"]).shape == (2, 3)
    # the scene's totals are the sums/unions of its objects' (definition of triangles and bounds)
    assert info["triangles"] == sum(o["triangles"] for o in info["objects"])
    ob = np.asarray([o["bounds"] for o in info["objects"]])
    assert info["bounds"] == [ob[:, 0].min(axis=0).tolist(), ob[:, 1].max(axis=0).tolist()]
    # and agree with the loader called directly
    scene = load_scene(path)
    assert info["triangles"] == scene.triangle_count
    assert [c["name"] for c in info["cameras"]] == [c.name for c in scene.cameras]
    # the file's own YAML names its objects and cameras (names are optional for objects)
    data = yaml.safe_load(path.read_text())
    assert len(info["objects"]) == len(data["objects"])
    assert [o["shape"] for o in info["objects"]] == [o["shape"] for o in data["objects"]]
    assert [c["name"] for c in info["cameras"]] == [c["name"] for c in data["cameras"]]


# ---------------------------------------------------------------- 2. procedural shapes


@pytest.mark.parametrize("size", [(10.0, 10.0), (3.0, 7.0)])
def test_plane(size):
    m = one({"shape": "plane", "size": list(size)})
    # closed form: y = 0, centred, x in +-size[0]/2, z in +-size[1]/2; two triangles
    assert len(m.faces) == 2
    assert np.all(m.vertices[:, 1] == 0.0)
    assert_bounds(m.bounds, [-size[0] / 2, 0, -size[1] / 2], [size[0] / 2, 0, size[1] / 2])


def test_plane_default_size():
    # schema.py: PlaneShape.size defaults to (10, 10)
    assert_bounds(one({"shape": "plane"}).bounds, [-5, 0, -5], [5, 0, 5])


def test_box():
    m = one({"shape": "box", "size": [1.0, 2.0, 3.0]})
    # closed form: centred, half extents size/2; 6 faces x 2 triangles
    assert len(m.faces) == 12
    assert_bounds(m.bounds, [-0.5, -1.0, -1.5], [0.5, 1.0, 1.5])


@pytest.mark.parametrize("radius,subdivisions", [(2.0, 2), (0.5, 1), (1.0, 3)])
def test_sphere(radius, subdivisions):
    m = one({"shape": "sphere", "radius": radius, "subdivisions": subdivisions})
    # icosphere: 20 * 4**s triangles; every vertex on the sphere; from one subdivision on, the midpoint
    # of the icosahedron edge (phi, 0, +-1) is (1, 0, 0) after projection, so the bounds are +-r
    assert len(m.faces) == 20 * 4**subdivisions
    np.testing.assert_allclose(np.linalg.norm(m.vertices, axis=1), radius, rtol=EPS, atol=0)
    assert_bounds(m.bounds, [-radius] * 3, [radius] * 3, atol=EPS)


@pytest.mark.parametrize("radius,height,sections", [(0.5, 2.0, 64), (1.5, 0.5, 16)])
def test_cylinder(radius, height, sections):
    m = one({"shape": "cylinder", "radius": radius, "height": height, "sections": sections})
    # closed form: axis y, centred: y in +-height/2; sections divisible by 4 put rim vertices on the x and z axes
    assert_bounds(m.bounds, [-radius, -height / 2, -radius], [radius, height / 2, radius], atol=EPS)
    # every rim vertex at distance radius from the axis or on the axis (cap centres)
    rho = np.hypot(m.vertices[:, 0], m.vertices[:, 2])
    assert np.all((np.abs(rho - radius) < EPS) | (rho < EPS))
    # sides 2 per section, two caps of one triangle per section
    assert len(m.faces) == 4 * sections


@pytest.mark.parametrize("radius,sections,rings", [(1.0, 96, 48), (2.0, 8, 3), (0.7, 5, 1)])
def test_dome(radius, sections, rings):
    m = one({"shape": "dome", "radius": radius, "sections": sections, "rings": rings})
    # closed form: two triangles per section between consecutive rings, one fan triangle per section at the pole
    assert len(m.faces) == 2 * sections * (rings - 1) + sections
    np.testing.assert_allclose(np.linalg.norm(m.vertices, axis=1), radius, rtol=EPS, atol=0)
    # upper hemisphere: rim on y = 0 (cos(pi/2) rounding), pole at y = r
    assert abs(m.bounds[0, 1]) < EPS
    assert m.bounds[1, 1] == radius
    assert np.all(m.vertices[:, 1] > -EPS)


@pytest.mark.parametrize(
    "opening,width,length,y,z",
    [
        (90.0, 1.5, 6.0, 1.5 * math.sqrt(0.5), 1.5 * math.sqrt(0.5)),  # cos 45 = sin 45 = sqrt(1/2)
        (60.0, 2.0, 4.0, math.sqrt(3.0), 1.0),  # 2 cos 30 = sqrt 3, 2 sin 30 = 1
        (120.0, 1.0, 1.0, 0.5, math.sqrt(3.0) / 2),  # cos 60 = 1/2, sin 60 = sqrt(3)/2
    ],
)
def test_groove(opening, width, length, y, z):
    m = one({"shape": "groove", "opening_deg": opening, "width": width, "length": length})
    # closed form: crease on the x axis (y = 0), rims at y = w cos(a/2), z = +-w sin(a/2); two quads
    assert len(m.faces) == 4
    assert_bounds(m.bounds, [-length / 2, 0, -z], [length / 2, y, z], atol=EPS)


@pytest.mark.parametrize("steps,h,d,w", [(4, 0.25, 0.5, 2.0), (1, 1.0, 1.0, 1.0), (5, 0.2, 0.4, 1.6)])
def test_stairs(steps, h, d, w):
    m = one({"shape": "stairs", "steps": steps, "step_height": h, "step_depth": d, "width": w})
    # closed form: one box per step, from y = 0 to steps*h at the top, rising towards -z over steps*d
    assert len(m.faces) == 12 * steps
    assert_bounds(m.bounds, [-w / 2, 0, -steps * d], [w / 2, steps * h, 0], atol=EPS)


def test_yaml_file_and_dict_give_the_same_mesh(tmp_path):
    obj = {"shape": "groove", "opening_deg": 70.0, "width": 1.2, "length": 3.0}
    from_file = load_scene(write_scene(tmp_path, [obj])).objects[0]
    from_dict = one(obj)
    assert np.array_equal(from_file.vertices, from_dict.vertices)
    assert np.array_equal(from_file.faces, from_dict.faces)


def test_object_names(tmp_path):
    scene = load_scene(write_scene(tmp_path, [{"shape": "box"}, {"shape": "plane", "name": "floor"}]))
    # loader.py: an unnamed object is called shape + index
    assert [o.name for o in scene.objects] == ["box0", "floor"]
    # the scene's name defaults to the file's stem (scene.yaml, written above)
    assert scene.name == "scene"


# ---------------------------------------------------------------- 3. transforms


def test_box_rotated_about_y_then_translated():
    m = one({"shape": "box", "size": [2, 1, 1], "transform": {"rotate": [0, 90, 0], "translate": [1, 2, 3]}})
    # a quarter turn about y swaps the x and z extents: half sizes (0.5, 0.5, 1), then moved by (1, 2, 3)
    assert_bounds(m.bounds, [0.5, 1.5, 2.0], [1.5, 2.5, 4.0], atol=EPS)


def test_non_uniform_scale():
    m = one({"shape": "box", "size": [1, 1, 1], "transform": {"scale": [2, 3, 4]}})
    # unit box scaled per axis: half sizes 1, 1.5, 2
    assert_bounds(m.bounds, [-1, -1.5, -2], [1, 1.5, 2])


def test_scale_before_rotate():
    m = one({"shape": "box", "transform": {"scale": [2, 1, 1], "rotate": [0, 90, 0]}})
    # scale first stretches x to 2, the quarter turn about y then moves that extent onto z;
    # rotate-then-scale would leave x at 2 and z at 1
    assert_bounds(m.bounds, [-0.5, -0.5, -1.0], [0.5, 0.5, 1.0], atol=EPS)


def test_translate_is_not_scaled():
    m = one({"shape": "box", "transform": {"scale": 2, "translate": [1, 0, 0]}})
    # unit box doubled (half size 1), then moved by 1 along x: translation applied last, unscaled
    assert_bounds(m.bounds, [0, -1, -1], [2, 1, 1])


# stairs before the transform (section 2): x in +-w/2, y in [0, H], z in [-L, 0]; H = 2 * 0.5, L = 2 * 0.75, w = 2
STAIRS = {"shape": "stairs", "steps": 2, "step_height": 0.5, "step_depth": 0.75, "width": 2.0}


@pytest.mark.parametrize(
    "rotate,lo,hi",
    [
        # right-handed Ry(90): (x, y, z) -> (z, y, -x)
        ([0, 90, 0], [-1.5, 0, -1], [0, 1, 1]),
        # Rx(90): (x, y, z) -> (x, -z, y)
        ([90, 0, 0], [-1, 0, 0], [1, 1.5, 1]),
        # Rz(90): (x, y, z) -> (-y, x, z)
        ([0, 0, 90], [-1, -1, -1.5], [0, 1, 0]),
        # x first, then y: Ry(Rx(p)) = (y, -z, -x); the other order would give (z, x, y)
        ([90, 90, 0], [0, 0, -1], [1, 1.5, 1]),
    ],
)
def test_rotation_direction_and_order(rotate, lo, hi):
    m = one(dict(STAIRS, transform={"rotate": rotate}))
    assert_bounds(m.bounds, lo, hi, atol=EPS)


def test_general_transform_matches_textbook_matrices():
    ax, ay, az = (math.radians(a) for a in (30.0, 45.0, 60.0))
    # standard right-handed rotation matrices about x, y and z
    rx = np.array([[1, 0, 0], [0, math.cos(ax), -math.sin(ax)], [0, math.sin(ax), math.cos(ax)]])
    ry = np.array([[math.cos(ay), 0, math.sin(ay)], [0, 1, 0], [-math.sin(ay), 0, math.cos(ay)]])
    rz = np.array([[math.cos(az), -math.sin(az), 0], [math.sin(az), math.cos(az), 0], [0, 0, 1]])
    s = np.diag([2.0, 0.5, 3.0])
    t = np.array([0.25, -1.0, 4.0])
    # shapes.py: the plane's corners, in this order, for size (2, 4)
    corners = np.array([[-1, 0, -2], [-1, 0, 2], [1, 0, 2], [1, 0, -2]], dtype=np.float64)
    expected = corners @ (rz @ ry @ rx @ s).T + t
    m = one(
        {
            "shape": "plane",
            "size": [2, 4],
            "transform": {"scale": [2.0, 0.5, 3.0], "rotate": [30, 45, 60], "translate": t.tolist()},
        }
    )
    np.testing.assert_allclose(m.vertices, expected, rtol=0, atol=EPS)


# ---------------------------------------------------------------- 4. OBJ with negative indices

# two groups, each indexing the vertices read so far with negative (relative) indices; the second with v/vt
NEG_OBJ = """\
# hand-written: relative face indices
g quad
v 0 0 0
v 1 0 0
v 1 1 0
v 0 1 0
f -4 -3 -2 -1
g tri
v 0 0 2
v 2 0 2
v 0 3 2
vt 0 0
vt 1 0
vt 0 1
f -3/-3 -2/-2 -1/-1
"""
# from the text above: -4..-1 after four vertices are vertices 0..3, fan-triangulated (0,1,2), (0,2,3);
# -3..-1 after seven vertices are 4, 5, 6
NEG_VERTICES = np.array([[0, 0, 0], [1, 0, 0], [1, 1, 0], [0, 1, 0], [0, 0, 2], [2, 0, 2], [0, 3, 2]], dtype=float)
NEG_FACES = np.array([[0, 1, 2], [0, 2, 3], [4, 5, 6]])


def test_obj_negative_indices(tmp_path):
    (tmp_path / "neg.obj").write_text(NEG_OBJ)
    m = load_scene(write_scene(tmp_path, [{"shape": "mesh", "path": "neg.obj"}])).objects[0]
    assert len(m.faces) == 3
    assert np.array_equal(m.vertices, NEG_VERTICES)
    assert np.array_equal(m.faces, NEG_FACES)
    # min/max of the v lines above
    assert_bounds(m.bounds, [0, 0, 0], [2, 3, 2])
    assert m.shape == "mesh"
    assert m.source == "neg.obj"


def test_trimesh_alone_gets_negative_indices_wrong(tmp_path):
    # why meshio.read_obj exists (meshio.py docstring, SOURCES.md); checked with the installed trimesh
    path = tmp_path / "neg.obj"
    path.write_text(NEG_OBJ)
    tm = trimesh.load(path, force="mesh", process=False)
    assert tri_set(np.asarray(tm.vertices), np.asarray(tm.faces)) != tri_set(NEG_VERTICES, NEG_FACES)
    # SOURCES.md's own check: a two-triangle file comes back as one triangle twice
    two = tmp_path / "two.obj"
    two.write_text("v 0 0 0\nv 1 0 0\nv 0 1 0\nf -3 -2 -1\nv 0 0 2\nv 1 0 2\nv 0 1 2\nf -3 -2 -1\n")
    tm = trimesh.load(two, force="mesh", process=False)
    tris = np.asarray(tm.vertices)[np.asarray(tm.faces)]
    assert len(tris) == 2 and np.array_equal(tris[0], tris[1])
    # while the loader returns the two different triangles written in the file
    m = load_scene(write_scene(tmp_path, [{"shape": "mesh", "path": "two.obj"}])).objects[0]
    assert tri_set(m.vertices, m.faces) == {
        frozenset({(0.0, 0.0, 0.0), (1.0, 0.0, 0.0), (0.0, 1.0, 0.0)}),
        frozenset({(0.0, 0.0, 2.0), (1.0, 0.0, 2.0), (0.0, 1.0, 2.0)}),
    }


def test_cornell_box_obj(tmp_path):
    cornell = MESHES / "cornellbox-original.obj"
    path = write_scene(tmp_path, [{"shape": "mesh", "path": rel(cornell, tmp_path)}])
    m = load_scene(path).objects[0]
    # SOURCES.md: 36 triangles
    assert len(m.faces) == 36
    v = obj_vertices(cornell)
    assert_bounds(m.bounds, v.min(axis=0), v.max(axis=0))
    # trimesh resolves the relative indices against the end of the file: different geometry (SOURCES.md)
    tm = trimesh.load(cornell, force="mesh", process=False)
    assert not np.array_equal(np.asarray(tm.bounds), m.bounds)


# ---------------------------------------------------------------- 5. other formats


@pytest.mark.parametrize("ext", ["ply", "glb", "stl", "off"])
def test_trimesh_formats(tmp_path, ext):
    extents = (1.0, 2.0, 3.0)
    trimesh.creation.box(extents=extents).export(tmp_path / f"box.{ext}")
    m = load_scene(write_scene(tmp_path, [{"shape": "mesh", "path": f"box.{ext}"}])).objects[0]
    # the box written above: 12 triangles, centred, half extents (0.5, 1, 1.5)
    assert len(m.faces) == 12
    assert_bounds(m.bounds, [-0.5, -1.0, -1.5], [0.5, 1.0, 1.5], atol=EPS)


def test_bunny_off(tmp_path):
    bunny = MESHES / "bunny.off"
    m = load_scene(write_scene(tmp_path, [{"shape": "mesh", "path": rel(bunny, tmp_path)}])).objects[0]
    # SOURCES.md: 6,966 triangles
    assert len(m.faces) == 6966
    # the file's own header (OFF / V F E) and vertex lines
    lines = bunny.read_text().split("\n")
    assert lines[0].strip() == "OFF"
    nv, nf, _ = (int(x) for x in lines[1].split())
    assert nf == 6966
    v = np.array([[float(c) for c in ln.split()[:3]] for ln in lines[2 : 2 + nv]])
    assert len(m.vertices) == nv
    assert_bounds(m.bounds, v.min(axis=0), v.max(axis=0))


def test_off_reader_matches_trimesh_on_the_bunny():
    """meshio.read_off against trimesh's OFF loader (an independent reader) on the shipped bunny."""
    from aobench.scene.meshio import read_off

    v, f = read_off(MESHES / "bunny.off")
    ref = trimesh.load(MESHES / "bunny.off", force="mesh", process=False)
    assert np.array_equal(v, ref.vertices) and np.array_equal(f, ref.faces)


@pytest.mark.parametrize(
    "text, line, words",
    [
        ("PLY\n", 1, "starts with the keyword OFF"),
        ("OFF\n3 1 0\n0 0 0\n1 0 0\n0 1 0\n3 0 1 5\n", 6, "does not name one of the 3 vertices"),
        ("OFF\n3 1 0\n0 0 0\n1 0 0\n", 2, "the file ends sooner"),
        ("OFF\n3 1 0\n0 0 0\n1 0\n0 1 0\n3 0 1 2\n", 4, "three coordinates"),
        ("# a comment\nOFF\n3 1 0\n0 0 0\n1 0 0\n0 1 0\n4 0 1 2\n", 7, "as many as its count says"),
    ],
)
def test_off_reader_names_file_and_line(tmp_path, text, line, words):
    from aobench.scene.meshio import MeshFileError, read_off

    path = tmp_path / "bad.off"
    path.write_text(text)
    with pytest.raises(MeshFileError, match=rf"bad\.off:{line}: .*{words}"):
        read_off(path)


def test_off_polygons_fan_triangulated(tmp_path):
    # a unit square as one 4-gon with a colour after its indices: fan (0 1 2), (0 2 3), colour ignored
    path = tmp_path / "quad.off"
    path.write_text("OFF\n4 1 0\n0 0 0\n1 0 0\n1 1 0\n0 1 0\n4 0 1 2 3 255 0 0\n")
    from aobench.scene.meshio import read_off

    v, f = read_off(path)
    assert v.shape == (4, 3) and f.tolist() == [[0, 1, 2], [0, 2, 3]]


# ---------------------------------------------------------------- 6. normals


@pytest.mark.parametrize(
    "obj",
    [
        {"shape": "sphere", "radius": 1.5, "subdivisions": 2},
        {"shape": "box", "size": [1, 2, 3]},
        {"shape": "cylinder", "sections": 16},
        {"shape": "dome", "sections": 12, "rings": 4},
        {"shape": "stairs", "steps": 3},
    ],
    ids=lambda o: o["shape"],
)
def test_vertex_normals_are_unit(obj):
    m = one(dict(obj, normals="vertex"))
    assert m.normals_mode == "vertex"
    assert m.vertex_normals.shape == m.vertices.shape
    np.testing.assert_allclose(np.linalg.norm(m.vertex_normals, axis=1), 1.0, rtol=0, atol=EPS)


@pytest.mark.parametrize("mesh", ["bunny.off", "spot.obj", "teapot.obj", "cornellbox-original.obj"])
def test_vertex_normals_equal_trimeshs(mesh):
    """normals.weld and normals.vertex_normals against trimesh (an independent implementation of the same
    rule: process=True welds positions to 1e-8, vertex_normals weights faces by corner angle): the same
    welded vertices and faces, normals within float64 rounding. The teapot and the Cornell box have seams."""
    from aobench.scene.meshio import read_mesh
    from aobench.scene.normals import vertex_normals, weld

    v, f = read_mesh(MESHES / mesh)
    welded, faces = weld(v, f)
    ref = trimesh.Trimesh(v, f, process=True)
    assert np.array_equal(welded, ref.vertices) and np.array_equal(faces, ref.faces)
    np.testing.assert_allclose(vertex_normals(welded, faces), ref.vertex_normals, rtol=0, atol=1e-12)


def test_shipped_scenes_build_without_trimesh():
    """Procedural shapes, OBJ and OFF files and vertex normals are NumPy (shapes.py, meshio.py, normals.py),
    so a worker building a shipped scene never imports trimesh and scipy (about 1.5 s per process)."""
    import subprocess
    import sys

    code = (
        "import sys; from aobench.scene import load_scene\n"
        f"for p in {[str(p) for p in SHIPPED]!r}: load_scene(p)\n"
        "print(sorted(m for m in ('trimesh', 'scipy') if m in sys.modules))"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout
    assert out.strip() == "[]"


def test_sphere_vertex_normals_point_outwards():
    m = one({"shape": "sphere", "radius": 2.0, "subdivisions": 2, "normals": "vertex"})
    # a convex mesh wound counter-clockwise from outside (shapes.py): every normal has a positive radial part
    assert np.all(np.einsum("ij,ij->i", m.vertex_normals, m.vertices) > 0)


def test_plane_vertex_normals_after_rotation():
    # flat plane, normal +y (shapes.py); a quarter turn about x takes +y to +z: Rx(90) (0, 1, 0) = (0, 0, 1)
    m = one({"shape": "plane", "size": [2, 2], "normals": "vertex", "transform": {"rotate": [90, 0, 0]}})
    np.testing.assert_allclose(m.vertex_normals, np.tile([0.0, 0.0, 1.0], (len(m.vertices), 1)), rtol=0, atol=EPS)


@pytest.mark.parametrize("obj", [{"shape": "sphere", "subdivisions": 1}, {"shape": "plane"}])
def test_face_normals_give_none(obj):
    m = one(dict(obj, normals="face"))
    assert m.vertex_normals is None
    assert m.normals_mode == "face"
    # schema.py: face is the default
    assert one(obj).vertex_normals is None


# ---------------------------------------------------------------- 7. bad input through the CLI

GOOD_CAMERA = """\
cameras:
  - name: main
    eye: [0, 1, 5]
    target: [0, 0, 0]
    resolution: [64, 48]
"""
BOX = "objects:\n  - shape: box\n"


def cam(**repl) -> str:
    """GOOD_CAMERA with ``key=(old, new)`` substitutions, or extra keys appended."""
    text = GOOD_CAMERA
    for key, value in repl.items():
        if isinstance(value, tuple):
            old, new = value
            assert f"{key}: {old}" in text
            text = text.replace(f"{key}: {old}", f"{key}: {new}")
        else:
            text += f"    {key}: {value}\n"
    return text


def mesh_scene(name: str) -> str:
    return f"objects:\n  - shape: mesh\n    path: {name}\n" + GOOD_CAMERA


def line_of(text: str, needle: str) -> int:
    """1-based number of the first line of ``text`` holding ``needle`` (the file's own bytes)."""
    return next(i for i, ln in enumerate(text.splitlines(), start=1) if needle in ln)


def run_scene_cli(capsys, path) -> tuple[int, str, str]:
    rc = main(["scene", str(path)])
    captured = capsys.readouterr()
    return rc, captured.out, captured.err


def assert_one_error(rc, out, err, path) -> str:
    assert rc == 1
    assert out == ""
    assert "Traceback" not in err
    lines = err.splitlines()
    assert len(lines) == 1, err
    assert lines[0].startswith("aobench: error:")
    assert str(path) in lines[0]
    return lines[0]


# (id, scene text, extra files {name: text}, substrings the message must hold; "{line:X}" means the line of X)
BAD = [
    (
        "yaml_syntax",
        "name: demo\ndescription: ok\nobjects: a: b\n" + GOOD_CAMERA,
        {},
        ["{path}:3:", "YAML syntax error"],
    ),
    (
        "unknown_object_key",
        "objects:\n  - shape: box\n    colour: red\n" + GOOD_CAMERA,
        {},
        ["{path}:{line:colour}:", "objects[0].colour", "unknown key"],
    ),
    ("unknown_camera_key", BOX + cam(focal=35), {}, ["{path}:{line:focal}:", "cameras[0].focal", "unknown key"]),
    ("unknown_top_key", "colour: red\n" + BOX + GOOD_CAMERA, {}, ["{path}:1:", "colour", "unknown key"]),
    ("missing_mesh", mesh_scene("nothere.obj"), {}, ["{dir}/nothere.obj", "not found", "objects[0].path"]),
    (
        "nan_off",
        mesh_scene("nan.off"),
        {"nan.off": "OFF\n3 1 0\n0 0 0\nnan 0 0\n0 1 0\n3 0 1 2\n"},
        ["objects[0]", "NaN", "1 vertices"],
    ),
    (
        "nan_obj",
        mesh_scene("nan.obj"),
        {"nan.obj": "v 0 0 0\nv 1 nan 0\nv 0 1 0\nv nan 1 1\nf 1 2 3\n"},
        ["objects[0]", "NaN", "2 vertices"],
    ),
    ("no_faces", mesh_scene("nofaces.obj"), {"nofaces.obj": "v 0 0 0\nv 1 0 0\nv 0 1 0\n"}, ["objects[0]", "no faces"]),
    (
        "resolution_0",
        BOX + cam(resolution=("[64, 48]", "[0, 48]")),
        {},
        ["{path}:{line:resolution}:", "cameras[0].resolution[0]", "expected a number >= 1, got 0"],
    ),
    (
        "resolution_16385",
        BOX + cam(resolution=("[64, 48]", f"[64, {MAX_RESOLUTION + 1}]")),
        {},
        ["cameras[0].resolution[1]", f"expected a number <= {MAX_RESOLUTION}, got {MAX_RESOLUTION + 1}"],
    ),
    (
        "resolution_16385_width",
        BOX + cam(resolution=("[64, 48]", f"[{MAX_RESOLUTION + 1}, 48]")),
        {},
        ["cameras[0].resolution[0]", f"expected a number <= {MAX_RESOLUTION}, got {MAX_RESOLUTION + 1}"],
    ),
    (
        "resolution_negative",
        BOX + cam(resolution=("[64, 48]", "[-64, 48]")),
        {},
        ["cameras[0].resolution[0]", "expected a number >= 1, got -64"],
    ),
    ("fov_y_0", BOX + cam(fov_y=0), {}, ["{path}:{line:fov_y}:", "cameras[0].fov_y", "expected a number > 0, got 0"]),
    ("fov_y_180", BOX + cam(fov_y=180), {}, ["cameras[0].fov_y", "expected a number < 180, got 180"]),
    ("near_equals_far", BOX + cam(near=5, far=5), {}, ["cameras[0]", "near (5.0)", "far (5.0)"]),
    ("near_beyond_far", BOX + cam(near=6, far=5), {}, ["cameras[0]", "near (6.0)", "far (5.0)"]),
    ("eye_is_target", BOX + cam(eye=("[0, 1, 5]", "[0, 0, 0]")), {}, ["cameras[0]", "eye and target"]),
    (
        "up_parallel",
        BOX + cam(eye=("[0, 1, 5]", "[0, 5, 0]")),
        {},
        ["{path}:4:", "cameras[0]", "up [0.0, 1.0, 0.0] must not be zero or parallel"],
    ),
    # -4 names a vertex of the whole file (4 v lines) but not of the 3 read before the face (OBJ specification)
    (
        "obj_index_beyond_vertices_read",
        mesh_scene("early.obj"),
        {"early.obj": "v 0 0 0\nv 1 0 0\nv 0 1 0\nf -4 -2 -1\nv 1 1 1\n"},
        ["objects[0].path", "{dir}/early.obj:4:", "face index -4", "3 vertices"],
    ),
    ("unknown_shape", "objects:\n  - shape: torus\n" + GOOD_CAMERA, {}, ["{path}:2:", "objects[0]", "'torus'"]),
    ("top_level_list", "- shape: box\n- name: main\n", {}, ["mapping", "list"]),
    # names become output file and folder names (docs/scenes.md, "Scene files"): letters, digits, _ . -, not . or ..
    (
        "scene_name_climbs_out",
        "name: ../../../../x\n" + BOX + GOOD_CAMERA,
        {},
        ["{path}:1:", "name: scene name: '../../../../x' is not a valid name (letters, digits, '_', '.', '-';"],
    ),
    ("scene_name_dot_dot", "name: ..\n" + BOX + GOOD_CAMERA, {}, ["{path}:1:", "name: scene name: '..' is not"]),
    (
        "camera_name_slash",
        BOX + cam(name=("main", "a/b")),
        {},
        ["{path}:{line:name}:", "cameras[0].name: camera name: 'a/b' is not a valid name"],
    ),
    ("camera_name_dot", BOX + cam(name=("main", ".")), {}, ["{path}:{line:name}:", "camera name: '.' is not"]),
    ("camera_name_space", BOX + cam(name=("main", "my cam")), {}, ["cameras[0].name: camera name: 'my cam' is not"]),
]


@pytest.mark.parametrize("case", BAD, ids=[c[0] for c in BAD])
def test_bad_scene_cli(tmp_path, capsys, case):
    name, text, files, expected = case
    for fname, body in files.items():
        (tmp_path / fname).write_text(body)
    path = tmp_path / f"{name}.yaml"
    path.write_text(text)
    rc, out, err = run_scene_cli(capsys, path)
    line = assert_one_error(rc, out, err, path)
    for want in expected:
        want = want.replace("{path}", str(path)).replace("{dir}", str(tmp_path.resolve()))
        want = re.sub(r"\{line:(\w+)\}", lambda mt: str(line_of(text, mt.group(1) + ":")), want)
        assert want in line, (want, line)
    # and the same error reaches Python callers as a ConfigError
    with pytest.raises(ConfigError):
        load_scene(path)


def test_missing_scene_file_cli(tmp_path, capsys):
    path = tmp_path / "nope.yaml"
    rc, out, err = run_scene_cli(capsys, path)
    line = assert_one_error(rc, out, err, path)
    assert "cannot read" in line


def test_two_errors_give_two_lines(tmp_path, capsys):
    text = "objects:\n  - shape: box\n    colour: red\n" + cam(fov_y=0)
    path = tmp_path / "two.yaml"
    path.write_text(text)
    rc, out, err = run_scene_cli(capsys, path)
    assert rc == 1 and out == "" and "Traceback" not in err
    lines = err.splitlines()
    assert len(lines) == 2
    assert lines[0].startswith("aobench: error:")
    assert all(str(path) in ln for ln in lines)
    assert "objects[0].colour" in err and "cameras[0].fov_y" in err


@pytest.mark.parametrize("res", [[MAX_RESOLUTION, 1], [1, MAX_RESOLUTION]])
def test_resolution_limits_accepted(tmp_path, capsys, res):
    # camera.py: MAX_RESOLUTION is the largest allowed side, 1 the smallest
    path = tmp_path / "edge.yaml"
    path.write_text(BOX + cam(resolution=("[64, 48]", json.dumps(res))))
    assert main(["scene", str(path), "--json"]) == 0
    info = json.loads(capsys.readouterr().out)
    assert info["cameras"][0]["resolution"] == res


def test_missing_mesh_names_its_path(tmp_path, capsys):
    # docs/cli.md, "Errors in input": a scene naming an absent mesh fails with one message and its resolved path
    path = tmp_path / "gone.yaml"
    path.write_text(mesh_scene("../meshes/absent.off"))
    rc, out, err = run_scene_cli(capsys, path)
    line = assert_one_error(rc, out, err, path)
    assert str((tmp_path / "../meshes/absent.off").resolve()) in line
    assert "not found" in line


def test_a_scene_named_by_its_file_name_is_checked_too(tmp_path, capsys):
    path = tmp_path / "my scene.yaml"
    path.write_text(BOX + GOOD_CAMERA)
    line = assert_one_error(*run_scene_cli(capsys, path), path)
    assert "scene name (the file name): 'my scene' is not a valid name" in line and "; set name: in the file" in line
    path = tmp_path / "my_scene.yaml"  # the same file under a good name loads
    path.write_text(BOX + GOOD_CAMERA)
    assert load_scene(path).name == "my_scene"


def test_preview_refuses_paths_outside_its_folder(tmp_path, capsys, ctx):
    """A Scene made in code skips the loader's name check; preview still writes nothing outside --out."""
    import dataclasses

    from aobench.errors import UserError
    from aobench.preview import write_previews

    bad = tmp_path / "bad.yaml"
    bad.write_text("name: ../escaped\n" + BOX + GOOD_CAMERA)
    out = tmp_path / "deep" / "previews"
    assert main(["preview", str(bad), "--out", str(out)]) == 1
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and f"{bad}:1:7: name: scene name: '../escaped' is not a valid name" in err
    scene = scene_from_dict({"objects": [{"shape": "box"}], "cameras": [CAMERA]})
    for name, cam_name in (("../escaped", "main"), ("ok", "../../../escaped")):
        made = dataclasses.replace(scene, name=name, cameras=(dataclasses.replace(scene.cameras[0], name=cam_name),))
        with pytest.raises(UserError, match="lies outside"):
            write_previews([made], out, ctx)
    assert sorted(p.relative_to(tmp_path).as_posix() for p in tmp_path.rglob("*")) == ["bad.yaml"]
    assert write_previews([scene], out, ctx) == [out / "scene_main_depth.png", out / "scene_main_normal.png"]


def test_yaml_numbers_with_an_exponent_are_floats(tmp_path):
    """YAML 1.2's core schema (section 10.3.2) reads 1e-3 as a float; PyYAML implements YAML 1.1, whose
    float needs a dot and a signed exponent, so 1e-3 was the string '1e-3' and a float parameter refused
    it. Values that were already numbers, booleans, dates or strings keep their type."""
    from aobench.experiment.plan import make_plan
    from aobench.scene.loader import load_yaml

    exp = tmp_path / "exp.yaml"
    exp.write_text(
        f"name: tiny\nscenes: [{SCENE_DIR / 'groove.yaml'}]\n"
        "methods:\n  - {name: hbao, params: {tangent_bias: 1e-3, max_radius_px: [1E2, 2.5e+1]}}\noutput: out\n"
    )
    plan = make_plan(exp)
    assert sorted((r.params["tangent_bias"], r.params["max_radius_px"]) for r in plan.runs) == [
        (0.001, 25.0),
        (0.001, 100.0),
    ]
    scene = tmp_path / "s.yaml"
    scene.write_text(BOX + GOOD_CAMERA + "    near: 1e-3\n    far: 1E3\n")
    assert load_scene(scene).cameras[0].near == 0.001
    same = ["1.5", "-2.5e+3", ".inf", "1_000", "0x1f", "on", "hash", "2001-12-14", "1e", "e5", "190:20:30.15"]
    assert [load_yaml(t) for t in same] == [yaml.safe_load(t) for t in same]
    exponents = ["1e-3", "1E5", "-2e2", "+.5", ".5e3", "3e0"]
    assert [load_yaml(t) for t in exponents] == [0.001, 1e5, -200.0, 0.5, 500.0, 3.0]


def test_libyaml_and_pyyaml_read_every_shipped_file_alike():
    """load_yaml parses with libyaml where PyYAML's C extension is built, and with PyYAML's Python parser
    otherwise or when libyaml refuses the text: both must give the same values for every shipped scene
    and experiment (the YAML 1.2 floats included), and a syntax error must read as the Python parser's."""
    from aobench import yamlio

    if yamlio._CYamlLoader is None:
        pytest.skip("PyYAML is built without libyaml here")
    files = sorted([*SCENE_DIR.glob("*.yaml"), *(ROOT / "experiments").glob("*.yaml")])
    assert len(files) > 10
    for path in files:
        text = path.read_text()
        assert yaml.load(text, Loader=yamlio._CYamlLoader) == yaml.load(text, Loader=yamlio.YamlLoader), path
    numbers = "[1e-3, 1E5, -2e2, +.5, .5e3, 3e0, 1.5, .inf, 1_000, 0x1f, on, 2001-12-14, 1e, e5, 190:20:30.15]"
    assert yaml.load(numbers, Loader=yamlio._CYamlLoader) == yaml.load(numbers, Loader=yamlio.YamlLoader)
    bad = "a: 1\nb: [2, 3\n"
    with pytest.raises(yaml.MarkedYAMLError) as python:
        yaml.load(bad, Loader=yamlio.YamlLoader)
    with pytest.raises(yaml.MarkedYAMLError) as loaded:
        yamlio.load_yaml(bad)
    assert str(loaded.value) == str(python.value)
