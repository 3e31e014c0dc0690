"""Pinhole cameras shared by the rasterizer and Mitsuba.

Conventions (OpenGL's, docs/cli.md, "Conventions"): view space is right-handed, the camera at the
origin looking down -z with +y up; view depth is the positive distance along -z. Pixel
(i, j) of an image handed out by aobench is row i counted from the top, column j from the
left; its centre is at ((j + 0.5) / W, (i + 0.5) / H) in normalised image coordinates.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

MAX_RESOLUTION = 16384


@dataclass(frozen=True)
class Camera:
    """A look-at pinhole camera with a vertical field of view (degrees) and clip planes."""

    name: str
    eye: tuple[float, float, float]
    target: tuple[float, float, float]
    up: tuple[float, float, float] = (0.0, 1.0, 0.0)
    fov_y: float = 45.0
    resolution: tuple[int, int] = (512, 384)  # (width, height)
    near: float = 0.1
    far: float = 100.0
    path: str | None = None  # a frame of a camera path (docs/scenes.md, "Scene files: camera paths"): the path's name
    frame: int | None = None  # and its frame index
    view_matrix: np.ndarray = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        object.__setattr__(self, "view_matrix", look_at(self.eye, self.target, self.up))

    @property
    def width(self) -> int:
        return self.resolution[0]

    @property
    def height(self) -> int:
        return self.resolution[1]

    @property
    def aspect(self) -> float:
        return self.width / self.height

    @property
    def tan_half_fov_y(self) -> float:
        return math.tan(math.radians(self.fov_y) / 2.0)

    @property
    def focal_px(self) -> float:
        """Focal length in pixels: a view-space length L at depth z spans L * focal_px / z pixels."""
        return self.height / (2.0 * self.tan_half_fov_y)

    def projection_matrix(self) -> np.ndarray:
        """OpenGL's perspective projection (clip space, column vectors), float64."""
        f = 1.0 / self.tan_half_fov_y
        n, fa = self.near, self.far
        return np.array(
            [
                [f / self.aspect, 0.0, 0.0, 0.0],
                [0.0, f, 0.0, 0.0],
                [0.0, 0.0, (fa + n) / (n - fa), 2.0 * fa * n / (n - fa)],
                [0.0, 0.0, -1.0, 0.0],
            ]
        )

    def to_view(self, points: np.ndarray) -> np.ndarray:
        """World points (N, 3) to view space, in float64.

        Subtracting the eye before rotating keeps precision when the scene lies far from
        the origin: the float32 arrays handed to GL and Mitsuba hold small numbers.
        """
        p = np.asarray(points, dtype=np.float64) - np.asarray(self.eye, dtype=np.float64)
        return p @ self.view_matrix[:3, :3].T

    def directions_to_view(self, vectors: np.ndarray) -> np.ndarray:
        """World directions (N, 3) to view space (a rotation, so lengths are kept)."""
        return np.asarray(vectors, dtype=np.float64) @ self.view_matrix[:3, :3].T

    def pixel_rays(self) -> np.ndarray:
        """Unnormalised view-space directions (H, W, 3) through every pixel centre, rows top-first, z = -1."""
        w, h = self.resolution
        x = ((np.arange(w) + 0.5) / w * 2.0 - 1.0) * self.tan_half_fov_y * self.aspect
        y = (1.0 - (np.arange(h) + 0.5) / h * 2.0) * self.tan_half_fov_y
        d = np.empty((h, w, 3))
        d[..., 0] = x[None, :]
        d[..., 1] = y[:, None]
        d[..., 2] = -1.0
        return d

    def summary(self) -> dict:
        out = {
            "name": self.name,
            "eye": list(self.eye),
            "target": list(self.target),
            "up": list(self.up),
            "fov_y": self.fov_y,
            "resolution": list(self.resolution),
            "near": self.near,
            "far": self.far,
        }
        if self.frame is not None:  # only a path's frames say so: a fixed camera's keys stay as they were
            out.update(path=self.path, frame=self.frame)
        return out


def look_at(eye, target, up) -> np.ndarray:
    """World-to-view matrix (4x4, float64) of a camera at ``eye`` looking at ``target``.

    Raises ValueError when eye equals target or up is parallel to the view direction
    (the camera frame is then undefined).
    """
    eye = np.asarray(eye, dtype=np.float64)
    forward = np.asarray(target, dtype=np.float64) - eye
    norm = np.linalg.norm(forward)
    if not np.isfinite(norm) or norm == 0.0:
        raise ValueError("eye and target must differ (the view direction is undefined)")
    forward /= norm
    right = np.cross(forward, np.asarray(up, dtype=np.float64))
    rnorm = np.linalg.norm(right)
    if not np.isfinite(rnorm) or rnorm < 1e-12:
        raise ValueError("up must not be parallel to the view direction (target - eye)")
    right /= rnorm
    true_up = np.cross(right, forward)
    m = np.eye(4)
    m[0, :3], m[1, :3], m[2, :3] = right, true_up, -forward
    m[:3, 3] = -m[:3, :3] @ eye
    return m
