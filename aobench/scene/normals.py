"""Smooth vertex normals for ``normals: vertex`` objects (docs/scenes.md, "Scene files").

Vertices at the same position (to 1e-8 scene units, so the seams of a scanned mesh's texture atlas close)
are welded first, then each vertex normal is the mean of its faces' normals weighted by the face's corner
angle at the vertex (Thuerrner and Wuethrich, "Computing vertex normals from polygonal facets", Journal of
Graphics Tools 3(1), 1998): unlike area weighting, it does not change when a face is split. NumPy, not
trimesh: importing trimesh cost about 1.5 s in every process that builds such a scene, each worker included.
tests/test_scene.py checks the result against trimesh's process=True mesh and its vertex_normals.
"""

from __future__ import annotations

import numpy as np

WELD_DIGITS = 8


def weld(vertices: np.ndarray, faces: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """One vertex per position rounded to WELD_DIGITS decimals, in order of first appearance."""
    key = np.round(vertices * 10.0**WELD_DIGITS).astype(np.int64)
    _, first, inverse = np.unique(key, axis=0, return_index=True, return_inverse=True)
    order = np.argsort(first)
    rank = np.empty_like(order)
    rank[order] = np.arange(len(order))
    return vertices[first[order]], rank[inverse.ravel()][faces]


def vertex_normals(vertices: np.ndarray, faces: np.ndarray) -> np.ndarray:
    """Angle-weighted unit normals (N, 3); faces of zero area (after welding) take no part."""
    corners = vertices[faces]  # (M, 3 corners, 3)
    cross = np.cross(corners[:, 1] - corners[:, 0], corners[:, 2] - corners[:, 0])
    length = np.linalg.norm(cross, axis=1)
    ok = length > 0.0
    face_normal = cross[ok] / length[ok, None]
    corners = corners[ok]
    angles = np.empty((len(corners), 3))
    for k in range(3):
        a = corners[:, (k + 1) % 3] - corners[:, k]
        b = corners[:, (k + 2) % 3] - corners[:, k]
        cos = np.einsum("ij,ij->i", a, b) / (np.linalg.norm(a, axis=1) * np.linalg.norm(b, axis=1))
        angles[:, k] = np.arccos(np.clip(cos, -1.0, 1.0))
    index = faces[ok].ravel()  # corner by corner, as angles.ravel()
    weighted = (angles[:, :, None] * face_normal[:, None, :]).reshape(-1, 3)
    summed = np.stack([np.bincount(index, weighted[:, c], minlength=len(vertices)) for c in range(3)], axis=1)
    length = np.linalg.norm(summed, axis=1, keepdims=True)
    return np.divide(summed, length, out=np.zeros_like(summed), where=length > 0.0)
