"""Reading triangle meshes from files: OBJ and ASCII OFF with our own readers, PLY, STL and glTF through trimesh.

OBJ gets its own reader because trimesh 5.2 resolves negative (relative) face indices
against the end of the whole file instead of the vertices read so far, and returns wrong
geometry for such files (scenes/meshes/SOURCES.md: the Cornell box).
"""

from __future__ import annotations

import hashlib
import json
import os
from pathlib import Path

import numpy as np

TRIMESH_FORMATS = {".ply", ".stl", ".glb", ".gltf"}
FORMATS = TRIMESH_FORMATS | {".obj", ".off"}


class MeshFileError(ValueError):
    """A mesh file that cannot be read; the message names the file and, where known, the line."""


def read_obj(path: Path) -> tuple[np.ndarray, np.ndarray]:
    """Positions and triangles of an OBJ file; polygons are fan-triangulated.

    Face corners ``v``, ``v/vt``, ``v//vn`` and ``v/vt/vn`` are accepted; only the position
    index is used. A negative index counts back from the last vertex read *so far* (the OBJ
    specification), which is what trimesh gets wrong. Texture coordinates, normals, groups
    and materials are ignored: aobench derives normals from the geometry (docs/scenes.md, "Mesh files and their checks").
    """
    vertices: list[list[float]] = []
    faces: list[tuple[int, int, int]] = []
    with open(path, encoding="utf-8", errors="replace") as fh:
        for lineno, line in enumerate(fh, start=1):
            parts = line.split()
            if not parts:
                continue
            tag = parts[0]
            try:
                if tag == "v":
                    vertices.append([float(x) for x in parts[1:4]])
                    if len(vertices[-1]) != 3:
                        raise ValueError("a vertex needs three coordinates")
                elif tag == "f":
                    count = len(vertices)
                    idx = []
                    for corner in parts[1:]:
                        i = int(corner.split("/", 1)[0])
                        i = i - 1 if i > 0 else count + i
                        if not 0 <= i < count:
                            raise ValueError(f"face index {corner} does not name one of the {count} vertices read")
                        idx.append(i)
                    if len(idx) < 3:
                        raise ValueError("a face needs at least three corners")
                    faces.extend((idx[0], idx[k], idx[k + 1]) for k in range(1, len(idx) - 1))
            except ValueError as exc:
                raise MeshFileError(f"{path}:{lineno}: {exc}") from None
    return np.asarray(vertices, dtype=np.float64).reshape(-1, 3), np.asarray(faces, dtype=np.int64).reshape(-1, 3)


def read_off(path: Path) -> tuple[np.ndarray, np.ndarray]:
    """Positions and triangles of an ASCII OFF file (Geomview's format): an ``OFF`` line, the counts
    ``vertices faces edges``, one ``x y z`` line per vertex and one ``n i_1 ... i_n`` line per face
    (0-based, fan-triangulated; a colour after the indices is ignored); ``#`` starts a comment. Read here
    rather than by trimesh, whose import costs more than reading the shipped bunny.
    """
    with open(path, encoding="utf-8", errors="replace") as fh:
        lines = [(n, line.split("#", 1)[0].split()) for n, line in enumerate(fh, start=1)]
    lines = [(n, parts) for n, parts in lines if parts]
    lineno = lines[0][0] if lines else 1
    try:
        if not lines or lines[0][1][0] != "OFF":
            raise ValueError("an OFF file starts with the keyword OFF (binary and coloured variants are not read)")
        header = 0 if lines[0][1][1:] else 1  # the counts may share the keyword's line
        lineno, counts = lines[header][0], lines[header][1][-3:]
        rest = lines[header + 1 :]
        n_vertices, n_faces = int(counts[0]), int(counts[1])
        if len(rest) < n_vertices + n_faces:
            raise ValueError(f"the header promises {n_vertices} vertices and {n_faces} faces; the file ends sooner")
        vertices = []
        for lineno, parts in rest[:n_vertices]:  # noqa: B007 (the message names the line)
            vertices.append([float(x) for x in parts[:3]])
            if len(parts) < 3:
                raise ValueError("a vertex needs three coordinates")
        faces: list[tuple[int, int, int]] = []
        for lineno, parts in rest[n_vertices : n_vertices + n_faces]:  # noqa: B007
            idx = [int(x) for x in parts[1 : 1 + int(parts[0])]]
            if len(idx) < 3 or len(idx) != int(parts[0]):
                raise ValueError("a face needs at least three corners, as many as its count says")
            bad = [i for i in idx if not 0 <= i < n_vertices]
            if bad:
                raise ValueError(f"face index {bad[0]} does not name one of the {n_vertices} vertices")
            faces.extend((idx[0], idx[k], idx[k + 1]) for k in range(1, len(idx) - 1))
    except (ValueError, IndexError) as exc:
        raise MeshFileError(f"{path}:{lineno}: {exc}") from None
    return np.asarray(vertices, dtype=np.float64).reshape(-1, 3), np.asarray(faces, dtype=np.int64).reshape(-1, 3)


def check_mesh_file(path: Path) -> None:
    """MeshFileError unless ``path`` is an existing file of a supported format."""
    suffix = Path(path).suffix.lower()
    if suffix not in FORMATS:
        raise MeshFileError(f"{path}: unsupported mesh format {suffix!r} (supported: {', '.join(sorted(FORMATS))})")
    if not Path(path).is_file():
        raise MeshFileError(f"{path}: mesh file not found")


def mesh_problem(vertices: np.ndarray, faces: np.ndarray) -> str | None:
    """What makes a mesh unusable (docs/scenes.md, "Scene files"), or None: no faces, NaN or infinite vertices,
    face indices outside the vertices, or only zero-area faces."""
    if len(faces) == 0:
        return "mesh has no faces"
    if not np.all(np.isfinite(vertices)):
        bad = int((~np.isfinite(vertices)).any(axis=1).sum())
        return f"mesh has {bad} vertices with NaN or infinite coordinates"
    if faces.min() < 0 or faces.max() >= len(vertices):
        return f"face indices outside the {len(vertices)} vertices"
    tri = vertices[faces]
    if not np.any(np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0]).any(axis=1)):
        return "every face of the mesh is degenerate (zero area)"
    return None


def read_mesh(path: Path) -> tuple[np.ndarray, np.ndarray]:
    """Positions (N, 3) float64 and triangles (M, 3) int64 of a mesh file, in the file's own frame.
    MeshFileError when the file cannot be read or the mesh is unusable (mesh_problem)."""
    path = Path(path)
    check_mesh_file(path)
    vertices, faces = _read(path)
    problem = mesh_problem(vertices, faces)
    if problem:
        raise MeshFileError(f"{path}: {problem}")
    return vertices, faces


# ---------------------------------------------------------------- checks at planning time
#
# Planning reads scene files without building their geometry, yet a bad mesh must fail there, before
# anything renders. Reading a mesh costs little, but trimesh's import alone (PLY, OFF, STL, glTF) takes
# longer than a cached rerun, so the verdict of a mesh that passes is kept by the hash of its bytes: in
# this process, and in a small file under the cache folder for the next process.

CHECK_VERSION = 1
"""Part of the key: a change to the checks (mesh_problem) must bump it, so old verdicts are not reused."""

CACHE_DIR_ENV = "AOBENCH_CACHE_DIR"

_CHECKED: dict[str, np.ndarray] = {}


def cache_dir() -> Path:
    """``AOBENCH_CACHE_DIR``, else ``$XDG_CACHE_HOME/aobench``, else ``~/.cache/aobench``."""
    if os.environ.get(CACHE_DIR_ENV):
        return Path(os.environ[CACHE_DIR_ENV])
    return Path(os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache") / "aobench"


def checked_bounds(path: Path, data: bytes) -> np.ndarray:
    """Bounds (2, 3) of the vertices of the mesh file ``path`` whose bytes are ``data``, once read_mesh
    accepts it (MeshFileError otherwise). A failed check is not kept, so it is reported every time."""
    key = hashlib.sha256(f"{CHECK_VERSION}:{Path(path).suffix.lower()}:".encode() + data).hexdigest()
    if key in _CHECKED:
        return _CHECKED[key]
    cached = cache_dir() / "mesh-checks" / f"{key}.json"
    try:
        bounds = np.asarray(json.loads(cached.read_text())["bounds"], dtype=np.float64).reshape(2, 3)
    except (OSError, ValueError, KeyError, TypeError):
        from aobench.errors import UserError
        from aobench.fileio import atomic_write

        vertices, _ = read_mesh(path)
        bounds = np.stack([vertices.min(axis=0), vertices.max(axis=0)])
        text = json.dumps({"file": str(path), "bounds": bounds.tolist()})
        try:
            atomic_write(cached, lambda fh: fh.write(text.encode()))
        except (OSError, UserError):
            pass  # a cache folder that cannot be written costs time on the next run, nothing else
    _CHECKED[key] = bounds
    return bounds


def _read(path: Path) -> tuple[np.ndarray, np.ndarray]:
    suffix = path.suffix.lower()
    if suffix == ".obj":
        return read_obj(path)
    if suffix == ".off":
        return read_off(path)
    import trimesh

    try:
        # process=False: keep the file's vertices as they are, so NaN vertices are seen and reported.
        mesh = trimesh.load(path, force="mesh", process=False)
    except Exception as exc:
        raise MeshFileError(f"{path}: cannot read mesh ({exc})") from None
    if not isinstance(mesh, trimesh.Trimesh):
        raise MeshFileError(f"{path}: holds no triangle mesh")
    return np.asarray(mesh.vertices, dtype=np.float64), np.asarray(mesh.faces, dtype=np.int64)
