"""The scenes and cameras the stress suite renders, made in code so the suite depends on no scene file.

Two kinds (docs/definition.md, "The AO definition and the ground truth" for the closed forms):

- an **open plane** (y = 0, nothing above it): accessibility is exactly 1 on every hit pixel for any
  radius, falloff and weighting, and its view depth has a closed form per pixel (the ray-plane
  intersection), so both the methods and the G-buffer can be checked without a reference;
- a **sphere resting on a floor**, scored against a small path-traced reference.

Every view can be scaled about the origin and translated, scene and camera together (the scale and
translation invariances and the far-from-origin stressor).
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass

import numpy as np

from aobench.scene import Camera, Mesh, Scene, scene_from_dict

# Base camera of both scenes: 64 x 48 keeps every method and reference run in the tens of
# milliseconds on two cores; the floor, the sphere's silhouette and the contact crease all cover
# hundreds of pixels at that size.
BASE_RESOLUTION = (64, 48)


@dataclass(frozen=True, eq=False)
class PlaneTruth:
    """An axis-aligned rectangle in a plane y = height (world space), the only object of its scene."""

    centre: tuple[float, float, float]
    half_size: tuple[float, float]


@dataclass(frozen=True, eq=False)
class View:
    """One scene seen by one camera, with what is known about it in closed form.

    ``closed_form``: the accessibility of every hit pixel when it is known exactly (1 for an open
    plane), else None. ``plane``: the plane, for the closed-form view depth and hit mask.
    """

    label: str
    scene: Scene
    camera: Camera
    closed_form: float | None = None
    plane: PlaneTruth | None = None

    def with_camera(self, **changes) -> View:
        return dataclasses.replace(self, camera=dataclasses.replace(self.camera, **changes))


# ---------------------------------------------------------------- builders


def _camera_dict(eye, target, *, up=(0.0, 1.0, 0.0), fov_y=45.0, resolution=BASE_RESOLUTION, near=0.1, far=100.0):
    return {
        "name": "stress",
        "eye": [float(c) for c in eye],
        "target": [float(c) for c in target],
        "up": [float(c) for c in up],
        "fov_y": float(fov_y),
        "resolution": [int(resolution[0]), int(resolution[1])],
        "near": float(near),
        "far": float(far),
    }


def sphere_on_plane(resolution=BASE_RESOLUTION) -> View:
    """A unit sphere (vertex normals) resting on a 40 x 40 floor, seen from above and in front: the
    shipped scenes/sphere_on_plane.yaml at a coarser tessellation (subdivisions 4)."""
    data = {
        "name": "sphere_on_plane",
        "objects": [
            {"shape": "plane", "size": [40.0, 40.0]},
            {"shape": "sphere", "radius": 1.0, "subdivisions": 4, "normals": "vertex",
             "transform": {"translate": [0.0, 1.0, 0.0]}},
        ],
        "cameras": [_camera_dict((0.0, 3.5, 6.0), (0.0, 0.6, 0.0), resolution=resolution, near=0.1, far=100.0)],
    }  # fmt: skip
    scene = scene_from_dict(data)
    return View("sphere_on_plane", scene, scene.cameras[0])


def inside_sphere(resolution=(3, 3)) -> View:
    """The inside of a closed sphere (subdivisions 3) seen from its centre, looking at one of the
    icosahedron's twelve vertices, (phi, 1, 0) normalised: every ray must hit, and the 3 x 3 pixel
    rays around the vertex run along the edges that meet there (the setting where Mitsuba's primary
    rays went through the mesh, found by the property test of tests/test_stress.py)."""
    phi = (1.0 + math.sqrt(5.0)) / 2.0
    target = np.array([phi, 1.0, 0.0]) / math.hypot(phi, 1.0)
    data = {
        "name": "inside_sphere",
        "objects": [{"shape": "sphere", "radius": 1.0, "subdivisions": 3}],
        "cameras": [_camera_dict((0.0, 0.0, 0.0), target, resolution=resolution, near=0.01, far=10.0)],
    }
    scene = scene_from_dict(data)
    return View("inside_sphere", scene, scene.cameras[0])


def _angled_camera(angle_deg: float, distance: float, fov_y: float, resolution, near: float, far: float) -> dict:
    """A camera whose central ray meets the plane y = 0 at the origin, ``angle_deg`` from its normal."""
    t = math.radians(angle_deg)
    eye = (0.0, distance * math.cos(t), distance * math.sin(t))
    # head-on, the default up vector is parallel to the view direction: use -z instead
    up = (0.0, 0.0, -1.0) if angle_deg < 1.0 else (0.0, 1.0, 0.0)
    return _camera_dict(eye, (0.0, 0.0, 0.0), up=up, fov_y=fov_y, resolution=resolution, near=near, far=far)


def open_plane(
    size: float = 40.0,
    angle_deg: float = 45.0,
    *,
    distance: float = 5.0,
    fov_y: float = 45.0,
    resolution=BASE_RESOLUTION,
    near: float = 0.1,
    far: float = 100.0,
    cells: tuple[int, int] | None = None,
    label: str = "open_plane",
) -> View:
    """A square plane of side ``size`` in y = 0, two triangles or ``cells`` (nx, nz) quads of two."""
    cam = _angled_camera(angle_deg, distance, fov_y, resolution, near, far)
    truth = PlaneTruth((0.0, 0.0, 0.0), (size / 2.0, size / 2.0))
    if cells is None:
        scene = scene_from_dict(
            {"name": label, "objects": [{"shape": "plane", "size": [size, size]}], "cameras": [cam]}
        )
        return View(label, scene, scene.cameras[0], closed_form=1.0, plane=truth)
    # a tessellated plane: built here, since the scene format's plane is two triangles
    base = scene_from_dict({"name": label, "objects": [{"shape": "plane", "size": [1.0, 1.0]}], "cameras": [cam]})
    mesh = grid_mesh(size, *cells)
    scene = dataclasses.replace(base, objects=(mesh,), content_hash=f"{label}-{size}-{cells}")
    return View(label, scene, scene.cameras[0], closed_form=1.0, plane=truth)


def grid_mesh(size: float, nx: int, nz: int) -> Mesh:
    """A square of side ``size`` in y = 0 cut into nx x nz cells of two triangles, wound so the
    normal is +y (as the plane shape)."""
    xs = np.linspace(-size / 2.0, size / 2.0, nx + 1)
    zs = np.linspace(-size / 2.0, size / 2.0, nz + 1)
    gx, gz = np.meshgrid(xs, zs, indexing="ij")
    vertices = np.stack([gx.ravel(), np.zeros(gx.size), gz.ravel()], axis=1)
    i, k = np.meshgrid(np.arange(nx), np.arange(nz), indexing="ij")
    v00 = (i * (nz + 1) + k).ravel()
    v01, v10, v11 = v00 + 1, v00 + (nz + 1), v00 + (nz + 2)
    faces = np.concatenate([np.stack([v00, v01, v11], 1), np.stack([v00, v11, v10], 1)])
    return Mesh("grid", "plane", vertices, faces.astype(np.int64))


def transformed(view: View, scale: float = 1.0, offset=(0.0, 0.0, 0.0)) -> View:
    """The view with its scene and camera scaled about the origin by ``scale`` and moved by ``offset``
    (lengths in float64; near and far scale too). Works on any scene, tessellated ones included."""
    o = np.asarray(offset, dtype=np.float64)
    s = float(scale)
    objects = tuple(
        dataclasses.replace(obj, vertices=obj.vertices * s + o) for obj in view.scene.objects
    )  # normals are unchanged by a uniform scale and a translation
    cam = view.camera
    camera = Camera(
        cam.name,
        tuple((np.asarray(cam.eye) * s + o).tolist()),
        tuple((np.asarray(cam.target) * s + o).tolist()),
        cam.up,
        cam.fov_y,
        cam.resolution,
        cam.near * s,
        cam.far * s,
    )
    scene = dataclasses.replace(
        view.scene, objects=objects, cameras=(camera,), content_hash=f"{view.scene.content_hash}*{s}+{o.tolist()}"
    )
    plane = None
    if view.plane is not None:
        c = np.asarray(view.plane.centre) * s + o
        plane = PlaneTruth(tuple(c.tolist()), (view.plane.half_size[0] * s, view.plane.half_size[1] * s))
    return dataclasses.replace(view, scene=scene, camera=camera, plane=plane)


# ---------------------------------------------------------------- closed-form G-buffer of a plane


def plane_gbuffer_truth(view: View) -> tuple[np.ndarray, np.ndarray]:
    """(mask, view_depth) of the view's plane in closed form, float64, rows top-first.

    A pixel-centre ray with view direction d (z = -1) from the eye meets y = h at t = (h - eye_y) /
    (R^T d)_y; its view depth is t (the ray's view z is -1 per unit t). It is a hit when t lies in
    [near, far] and the point lies within the rectangle.
    """
    cam, plane = view.camera, view.plane
    if plane is None:
        raise ValueError(f"view {view.label!r} has no closed-form plane")
    d_view = cam.pixel_rays()
    d_world = d_view @ cam.view_matrix[:3, :3]  # the inverse rotation: rows of the view matrix are the axes
    eye = np.asarray(cam.eye, dtype=np.float64)
    centre = np.asarray(plane.centre, dtype=np.float64)
    dy = d_world[..., 1]
    with np.errstate(divide="ignore", invalid="ignore"):
        t = (centre[1] - eye[1]) / dy
    p = eye + t[..., None] * d_world
    inside = (np.abs(p[..., 0] - centre[0]) <= plane.half_size[0]) & (
        np.abs(p[..., 2] - centre[2]) <= plane.half_size[1]
    )
    mask = np.isfinite(t) & (t >= cam.near) & (t <= cam.far) & inside
    return mask, np.where(mask, t, np.nan)
