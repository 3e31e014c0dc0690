"""Geometry shared by the rasterized G-buffer (aobench.gbuffer) and the Mitsuba scene (aobench.mitsuba).

Both cut huge triangles in float64 view space before handing them to float32 code (GL's clipper
and triangle set-up, Embree's intersector), each to its own region: the G-buffer to the view
frustum widened by a guard band, the Mitsuba scene to a cube around the camera as wide as an AO
ray can reach. Regions are convex intersections of half-spaces, rows (a, b) with a . p + b >= 0
inside; attributes (corner normals) are interpolated linearly at the cuts, which is what
perspective-correct interpolation does, so a cut triangle covers exactly the points and values of
the original inside the region.
"""

from __future__ import annotations

import numpy as np

from aobench.scene import Camera


def frustum_half_spaces(camera: Camera, band: float, near_factor: float, far_factor: float) -> np.ndarray:
    """Six half-spaces (a, b): the four side planes of ``camera``'s view frustum widened by ``band``
    (a multiple of the view's half-width and half-height), then depth >= ``near_factor`` * near and
    depth <= ``far_factor`` * far (view space, depth = -z)."""
    tx, ty = band * camera.tan_half_fov_y * camera.aspect, band * camera.tan_half_fov_y
    return np.array(
        [
            [-1.0, 0.0, -tx, 0.0],  # x <= tx * depth
            [1.0, 0.0, -tx, 0.0],  # x >= -tx * depth
            [0.0, -1.0, -ty, 0.0],
            [0.0, 1.0, -ty, 0.0],
            [0.0, 0.0, -1.0, -near_factor * camera.near],  # depth >= near_factor * near
            [0.0, 0.0, 1.0, far_factor * camera.far],  # depth <= far_factor * far
        ]
    )


def cube_half_spaces(half_width: float) -> np.ndarray:
    """Six half-spaces (a, b): the cube |x|, |y|, |z| <= ``half_width`` around the origin."""
    h = half_width
    return np.array(
        [[-1, 0, 0, h], [1, 0, 0, h], [0, -1, 0, h], [0, 1, 0, h], [0, 0, -1, h], [0, 0, 1, h]],
        dtype=np.float64,
    )


def clip_polygon(points: list[np.ndarray], attrs: list[np.ndarray], planes: np.ndarray):
    """Sutherland-Hodgman: the part of a convex polygon inside every half-space, attributes carried
    (Sutherland and Hodgman 1974, "Reentrant polygon clipping")."""
    for plane in planes:
        if not points:
            break
        dist = [float(plane[:3] @ p + plane[3]) for p in points]
        out_p, out_a = [], []
        for i in range(len(points)):
            j = (i + 1) % len(points)
            if dist[i] >= 0.0:
                out_p.append(points[i])
                out_a.append(attrs[i])
            if (dist[i] >= 0.0) != (dist[j] >= 0.0):
                t = dist[i] / (dist[i] - dist[j])
                out_p.append(points[i] + t * (points[j] - points[i]))
                out_a.append(attrs[i] + t * (attrs[j] - attrs[i]))
        points, attrs = out_p, out_a
    return points, attrs


def clip_triangles(
    corners: np.ndarray, attrs: np.ndarray, cut: np.ndarray, planes: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Triangles (M, 3, 3) float64 with per-corner attributes (M, 3, K), those where ``cut`` (bool per
    triangle) holds cut to the region ``planes`` and fan-triangulated, those wholly outside it
    dropped. Returns the new corners and attributes, the uncut triangles first in their order, and
    per output triangle the index of the input triangle it came from."""
    if not cut.any():
        return corners, attrs, np.arange(len(corners))
    keep = np.flatnonzero(~cut)
    new_c, new_a, origin = [corners[keep]], [attrs[keep]], [keep]
    for i in np.flatnonzero(cut):
        pts, att = clip_polygon(list(corners[i]), list(attrs[i]), planes)
        if len(pts) < 3:
            continue
        fan = [(0, k, k + 1) for k in range(1, len(pts) - 1)]
        new_c.append(np.array([[pts[a], pts[b], pts[c]] for a, b, c in fan]))
        new_a.append(np.array([[att[a], att[b], att[c]] for a, b, c in fan]))
        origin.append(np.full(len(fan), i))
    return np.concatenate(new_c), np.concatenate(new_a), np.concatenate(origin)
