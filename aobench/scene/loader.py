"""Load a scene file: validate the YAML, build world-space triangle meshes, make the cameras."""

from __future__ import annotations

import dataclasses
import hashlib
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, TypeVar

import numpy as np
import yaml
from pydantic import BaseModel, ValidationError

from aobench.errors import ConfigError, UserError
from aobench.fileio import check_name
from aobench.scene import schema, shapes
from aobench.scene.camera import Camera
from aobench.scene.meshio import MeshFileError, check_mesh_file, checked_bounds, mesh_problem, read_mesh
from aobench.scene.messages import validation_message as _validation_message
from aobench.scene.normals import vertex_normals, weld
from aobench.scene.path import frame_name, path_poses
from aobench.yamlio import YamlLoader, decode, describe_error, load_yaml


@dataclass(frozen=True, eq=False)
class Mesh:
    """One object of a scene as world-space triangles (float64), with the normals both renderers use.

    ``vertex_normals`` is None for ``normals: face`` (flat shading: the geometric normal of
    each triangle); for ``normals: vertex`` it holds unit angle-weighted vertex normals that
    the G-buffer and Mitsuba both interpolate barycentrically.
    """

    name: str
    shape: str
    vertices: np.ndarray
    faces: np.ndarray
    vertex_normals: np.ndarray | None = None
    dropped_degenerate: int = 0
    source: str | None = None

    @property
    def normals_mode(self) -> str:
        return "face" if self.vertex_normals is None else "vertex"

    @property
    def bounds(self) -> np.ndarray:
        return np.stack([self.vertices.min(axis=0), self.vertices.max(axis=0)])


@dataclass(frozen=True, eq=False)
class Scene:
    name: str
    path: Path | None
    description: str
    objects: tuple[Mesh, ...]
    cameras: tuple[Camera, ...]
    content_hash: str = field(default="")
    tags: tuple[str, ...] = ()
    # a path camera's frames by its name (aobench/scene/path.py); ``cameras`` holds its first frame
    paths: dict[str, tuple[Camera, ...]] = field(default_factory=dict)
    # the mesh files the content hash covers besides the scene file itself (a cached rerun's replay
    # checks them, aobench/experiment/record/replay.py)
    mesh_files: tuple[Path, ...] = ()

    def camera(self, name: str | None = None) -> Camera:
        """The named camera (a path's name: its first frame; a frame's name: that frame), or the first
        one when ``name`` is None."""
        if name is None:
            return self.cameras[0]
        for cam in self.cameras:
            if cam.name == name:
                return cam
        for frames in self.paths.values():
            for cam in frames:
                if cam.name == name:
                    return cam
        from aobench.suggest import did_you_mean

        hint = did_you_mean(name, [c.name for c in self.cameras], what="its cameras")
        raise ConfigError(f"{self.path or self.name}: no camera named {name!r}{hint}")

    def frames(self, name: str) -> tuple[Camera, ...]:
        """Every frame of the named camera in order: a path's frames, or the fixed camera alone."""
        return self.paths[name] if name in self.paths else (self.camera(name),)

    @property
    def triangle_count(self) -> int:
        return sum(len(o.faces) for o in self.objects)

    @property
    def bounds(self) -> np.ndarray:
        b = np.stack([o.bounds for o in self.objects])
        return np.stack([b[:, 0].min(axis=0), b[:, 1].max(axis=0)])

    def summary(self) -> dict[str, Any]:
        """What `aobench scene` prints: objects, triangle counts, bounds and cameras."""
        return {
            "name": self.name,
            "path": str(self.path) if self.path else None,
            "description": self.description,
            "tags": list(self.tags),
            "content_hash": self.content_hash,
            "triangles": self.triangle_count,
            "bounds": self.bounds.tolist(),
            "objects": [
                {
                    "name": o.name,
                    "shape": o.shape,
                    "source": o.source,
                    "triangles": len(o.faces),
                    "vertices": len(o.vertices),
                    "normals": o.normals_mode,
                    "dropped_degenerate": o.dropped_degenerate,
                    "bounds": o.bounds.tolist(),
                }
                for o in self.objects
            ],
            "cameras": [c.summary() for c in self.cameras],
        }


ModelT = TypeVar("ModelT", bound=BaseModel)


def parse_yaml(path: Path, model: type[ModelT]) -> tuple[ModelT, bytes]:
    """Read and validate a YAML file against ``model``; ConfigError names file, line and key.

    Shared by scene and experiment files, so both report errors the same way.
    """
    try:
        raw = Path(path).read_bytes()
    except OSError as exc:
        raise ConfigError(f"{path}: cannot read ({exc.strerror})") from None
    text = ""
    try:  # strictly: UTF-8, each key once, bounded nesting and aliases (docs/scenes.md, "How files are read")
        text = decode(raw)
        data = load_yaml(text)
    except yaml.YAMLError as exc:
        raise ConfigError(describe_error(path, exc, text)) from None
    if data is None:
        raise ConfigError(f"{path}: the file is empty")
    if not isinstance(data, dict):
        raise ConfigError(f"{path}: expected a mapping of keys at the top level, got {type(data).__name__}")
    try:
        return model.model_validate(data), raw
    except ValidationError as exc:
        # The node tree (for the bad key's line) only for a message: parsing the text a second time
        # was half of a cached rerun's time in YAML.
        root = yaml.compose(text, Loader=YamlLoader)
        raise ConfigError(_validation_message(str(path), exc, data, root, model)) from None


# ---------------------------------------------------------------- geometry


def transform_matrix(t: schema.Transform) -> np.ndarray:
    """4x4 matrix of scale, then rotations about x, y, z (degrees), then translation."""
    s = np.diag(np.broadcast_to(np.asarray(t.scale, dtype=np.float64), (3,)))
    rx, ry, rz = (math.radians(a) for a in t.rotate)

    def rot(axis: int, a: float) -> np.ndarray:
        c, si = math.cos(a), math.sin(a)
        i, j = [(1, 2), (2, 0), (0, 1)][axis]
        r = np.eye(3)
        r[i, i], r[i, j], r[j, i], r[j, j] = c, -si, si, c
        return r

    m = np.eye(4)
    m[:3, :3] = rot(2, rz) @ rot(1, ry) @ rot(0, rx) @ s
    m[:3, 3] = t.translate
    return m


def _build_mesh(obj: schema.SceneObject, index: int, vertices: np.ndarray, faces: np.ndarray, where: str) -> Mesh:
    name = obj.name or f"{obj.shape}{index}"
    problem = mesh_problem(vertices, faces)
    if problem:
        raise ConfigError(f"{where}: {problem}")

    m = transform_matrix(obj.transform)
    linear = m[:3, :3]
    local = float(np.abs(vertices).max(initial=0.0))
    with np.errstate(over="ignore", invalid="ignore"):  # an overflow is refused just below
        vertices = vertices @ linear.T + m[:3, 3]  # scales are positive (schema), so winding is kept
    _check_placed(vertices, obj, where, local)

    tri = vertices[faces]
    area2 = np.linalg.norm(np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0]), axis=1)
    keep = area2 > 0.0
    dropped = int((~keep).sum())
    faces = faces[keep]
    if len(faces) == 0:
        raise ConfigError(f"{where}: every face of the mesh is degenerate (zero area)")
    # keep only vertices that faces use, so bounds and counts describe the geometry
    used, faces = np.unique(faces, return_inverse=True)
    vertices, faces = vertices[used], np.ascontiguousarray(faces.reshape(-1, 3))

    normals = None
    if obj.normals == "vertex":
        # welded first so normals are smooth across texture seams
        vertices, faces = weld(vertices, faces)
        normals = vertex_normals(vertices, faces)
    source = getattr(obj, "path", None)
    return Mesh(name, obj.shape, vertices, faces, normals, dropped, source)


FLOAT32_MAX = float(np.finfo(np.float32).max)
"""The largest coordinate a scene may place: the G-buffer and Mitsuba take view-space positions, the
cameras and the clip planes in float32 (docs/scenes.md, "Scene files"), where anything larger is infinite."""


def _check_placed(points: np.ndarray, obj: schema._Object, where: str, local: float | None = None) -> None:
    """ConfigError when the object's transform takes ``points`` (world space) beyond float64's range
    (finite transform values, which the schema checks, can still overflow on a large object), or when
    they lie beyond float32's: ``local`` (the largest coordinate before the transform) says whether the
    object itself or its transform put them there."""
    t = obj.transform
    moved = f"(scale {t.scale}, rotate {list(t.rotate)}, translate {list(t.translate)})"
    if not np.all(np.isfinite(points)):
        raise ConfigError(f"{where}: the transform {moved} takes the object's vertices to infinity")
    reach = float(np.abs(points).max(initial=0.0))
    if reach <= FLOAT32_MAX:
        return
    what = f"the {getattr(obj, 'shape', 'object')}" + (f" {obj.name!r}" if obj.name else "")
    limit = f"beyond float32's range (+-{FLOAT32_MAX:.4g}), in which the G-buffer and Mitsuba compute"
    if local is not None and local > FLOAT32_MAX:
        raise ConfigError(f"{where}: {what} has a vertex coordinate of {local:.4g}, {limit}")
    raise ConfigError(f"{where}.transform: {moved[1:-1]} takes a vertex coordinate of {what} to {reach:.4g}, {limit}")


def _check_bounds_placed(bounds: np.ndarray, obj: schema._Object, where: str) -> None:
    """_check_placed on the corners of an object's bounding box (planning, without its geometry)."""
    corners = np.array([[bounds[i, 0], bounds[j, 1], bounds[k, 2]] for i in (0, 1) for j in (0, 1) for k in (0, 1)])
    m = transform_matrix(obj.transform)
    with np.errstate(over="ignore", invalid="ignore"):
        placed = corners @ m[:3, :3].T + m[:3, 3]
    _check_placed(placed, obj, where, float(np.abs(bounds).max()))


def _check_camera(eye, target, far: float, where: str) -> None:
    """ConfigError when a camera's eye, target or far plane lies beyond float32's range (FLOAT32_MAX);
    checked before the camera is made, whose view matrix would overflow in float64 first."""
    for key, values in (("eye", eye), ("target", target), ("far", (far,))):
        reach = max(abs(float(v)) for v in values)
        if reach > FLOAT32_MAX:
            raise ConfigError(
                f"{where}: {key} {reach:.4g} is beyond float32's range (+-{FLOAT32_MAX:.4g}), "
                "in which the G-buffer and Mitsuba compute"
            )


def load_scene(path: str | Path, geometry: bool = True) -> Scene:
    """Load and validate a scene file. Raises :class:`ConfigError` naming file, line and key.

    ``geometry=False`` reads only what names the scene (its cameras and the content hash of the
    file and its meshes) and leaves ``objects`` empty: enough to plan an experiment, and fast. Bad
    meshes still fail here: each mesh file's check is kept by its content hash (meshio.checked_bounds),
    and every object's transform is checked on its bounding box.
    """
    path = Path(path)
    spec, raw = parse_yaml(path, schema.SceneFile)
    return build_scene(spec, path, raw, geometry)


def build_scene(spec: schema.SceneFile, path: Path | None, raw: bytes = b"", geometry: bool = True) -> Scene:
    """Turn a validated scene file into meshes and cameras (also used for scenes made in code)."""
    digest = hashlib.sha256(raw)
    base = path.parent if path else Path.cwd()
    label = str(path) if path else "<scene>"
    objects, mesh_files = [], []
    for i, obj in enumerate(spec.objects):
        where = f"{label}: objects[{i}]"
        if isinstance(obj, schema.MeshFile):
            mesh_path = (base / obj.path).resolve()
            where = f"{where} ({mesh_path})"
            mesh_files.append(mesh_path)
            try:
                if not geometry:
                    check_mesh_file(mesh_path)
                    data = mesh_path.read_bytes()
                    _check_bounds_placed(checked_bounds(mesh_path, data), obj, where)
                    digest.update(obj.path.encode() + b"\0" + data)
                    continue
                vertices, faces = read_mesh(mesh_path)
            except MeshFileError as exc:
                raise ConfigError(f"{label}: objects[{i}].path: {exc}") from None
            digest.update(obj.path.encode() + b"\0" + mesh_path.read_bytes())
        elif not geometry:
            r = shapes.extent(obj.shape, obj.model_dump(exclude={"shape", "name", "normals", "transform"}))
            _check_bounds_placed(np.array([[-r] * 3, [r] * 3]), obj, where)
            continue
        else:
            params = obj.model_dump(exclude={"shape", "name", "normals", "transform"})
            vertices, faces = shapes.BUILDERS[obj.shape](**params)
        objects.append(_build_mesh(obj, i, vertices, faces, where))
    cameras, paths = [], {}
    for i, c in enumerate(spec.cameras):
        if c.path is None and c.orbit is None:
            eye, target = c.eye, c.target
            assert eye is not None and target is not None  # the schema requires both of a fixed camera
            _check_camera(eye, target, c.far, f"{label}: cameras[{i}] ({c.name})")
            try:
                cameras.append(Camera(c.name, eye, target, c.up, c.fov_y, c.resolution, c.near, c.far))
            except ValueError as exc:
                raise ConfigError(f"{label}: cameras[{i}] ({c.name}): {exc}") from None
            continue
        key = "path" if c.path is not None else "orbit"
        poses = path_poses(c)
        frames = []
        for k, (eye, target) in enumerate(poses):
            _check_camera(eye, target, c.far, f"{label}: cameras[{i}].{key} ({c.name}), frame {k}")
            try:
                frames.append(
                    Camera(
                        frame_name(c.name, k, len(poses)), eye, target, c.up, c.fov_y, c.resolution,
                        c.near, c.far, path=c.name, frame=k,
                    )
                )  # fmt: skip
            except ValueError as exc:
                raise ConfigError(f"{label}: cameras[{i}].{key} ({c.name}), frame {k}: {exc}") from None
        paths[c.name] = tuple(frames)
        cameras.append(dataclasses.replace(frames[0], name=c.name, path=None, frame=None))
    taken = {c.name for c in cameras}
    for name, path_frames in paths.items():
        clash = sorted(taken & {f.name for f in path_frames})
        if clash:
            raise ConfigError(f"{label}: cameras: {clash[0]!r} names a camera and a frame of the path {name!r}")
    name = spec.name or (path.stem if path else "scene")
    if not spec.name:  # a name: key was checked by the schema
        try:
            check_name(name, "scene name (the file name)")
        except UserError as exc:
            raise ConfigError(f"{label}: {exc}; set name: in the file") from None
    return Scene(
        name,
        path,
        spec.description,
        tuple(objects),
        tuple(cameras),
        digest.hexdigest(),
        tuple(spec.tags),
        paths,
        tuple(mesh_files),
    )


def scene_from_dict(data: dict, base_dir: Path | None = None) -> Scene:
    """A scene from a Python dict in the YAML format (tests, the plugin contract's tiny scenes)."""
    try:
        spec = schema.SceneFile.model_validate(data)
    except ValidationError as exc:
        raise ConfigError(_validation_message("<scene>", exc, data, None, schema.SceneFile)) from None
    fake = (base_dir / "inline.yaml") if base_dir else None
    # the validated spec (plain Python numbers) keys the content hash
    return build_scene(spec, fake, spec.model_dump_json().encode())
