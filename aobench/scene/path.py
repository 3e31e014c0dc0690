"""Camera paths: the frames of a moving camera of a scene file (docs/scenes.md, "Scene files: camera paths").

A path camera (``path: {keys, frames, interpolation}`` or ``orbit: {...}``) becomes one
:class:`~aobench.scene.camera.Camera` per frame, named ``<camera>-f<k>`` (k zero-padded to at least
three digits), each carrying its path's name and frame index. Every frame is its own view: its own
G-buffer, references and runs, keyed by its own camera.
"""

from __future__ import annotations

import math

import numpy as np

from aobench.scene import schema


def frame_name(camera: str, frame: int, frames: int) -> str:
    """The name of frame ``frame`` of the path ``camera`` (it names the view's folder too)."""
    return f"{camera}-f{frame:0{max(3, len(str(frames - 1)))}d}"


def _point(a: np.ndarray) -> schema.Vec3:
    x, y, z = a.tolist()
    return x, y, z


def path_poses(spec: schema.CameraSpec) -> list[tuple[schema.Vec3, schema.Vec3]]:
    """(eye, target) of every frame of a path or orbit camera, in order."""
    if spec.orbit is not None:
        o = spec.orbit
        centre = np.asarray(o.centre, dtype=np.float64)
        poses = []
        for k in range(o.frames):
            a = math.radians(o.start_deg + o.degrees * k / o.frames)
            # angle 0 lies on +z of the centre, 90 degrees on +x: a turn about +y
            eye = centre + np.array([o.radius * math.sin(a), o.height, o.radius * math.cos(a)])
            poses.append((_point(eye), _point(centre)))
        return poses
    p = spec.path
    if p is None:
        raise ValueError(f"camera {spec.name!r} is fixed: it has neither a path nor an orbit")
    eyes = np.array([k.eye for k in p.keys], dtype=np.float64)
    targets = np.array([k.target for k in p.keys], dtype=np.float64)
    out = []
    for k in range(p.frames):
        u = k * (len(p.keys) - 1) / (p.frames - 1) if p.frames > 1 else 0.0
        out.append(
            (
                _point(_interpolate(eyes, u, p.interpolation)),
                _point(_interpolate(targets, u, p.interpolation)),
            )
        )
    return out


def _interpolate(points: np.ndarray, u: float, how: str) -> np.ndarray:
    """The point at parameter ``u`` in [0, len(points) - 1] of the curve through ``points``: piecewise
    linear, or the uniform Catmull-Rom spline (Catmull and Rom 1974), which passes through every key with
    the tangent (P[i+1] - P[i-1]) / 2; the end keys are repeated for the missing neighbours."""
    n = len(points)
    if n == 1:
        return points[0]
    i = min(math.floor(u), n - 2)
    t = u - i
    if how == "linear":
        return points[i] + t * (points[i + 1] - points[i])
    p0, p1, p2, p3 = (points[min(max(j, 0), n - 1)] for j in (i - 1, i, i + 1, i + 2))
    return 0.5 * (
        2 * p1 + (-p0 + p2) * t + (2 * p0 - 5 * p1 + 4 * p2 - p3) * t * t + (-p0 + 3 * p1 - 3 * p2 + p3) * t**3
    )
