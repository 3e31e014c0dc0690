"""Procedural shapes, y up, each returned as (vertices float64 (N, 3), faces int64 (M, 3)).

Placement before the object's transform (docs/scenes.md, "Transforms and shapes"):
plane in y = 0 centred on the origin, normal +y; box, sphere and cylinder centred on the
origin (cylinder axis y); dome: the upper hemisphere, its open rim on y = 0; groove: its
crease along the x axis, opening towards +y; stairs: rising towards -z from y = 0; quads: squares
scattered in a box centred on the origin; colonnade: a row of pillars along z from y = 0.
Triangles wind counter-clockwise seen from outside (trimesh's convention).
"""

from __future__ import annotations

import math
from collections.abc import Callable

import numpy as np


def plane(size: tuple[float, float] = (10.0, 10.0)) -> tuple[np.ndarray, np.ndarray]:
    sx, sz = size[0] / 2.0, size[1] / 2.0
    v = np.array([[-sx, 0, -sz], [-sx, 0, sz], [sx, 0, sz], [sx, 0, -sz]], dtype=np.float64)
    return v, np.array([[0, 1, 2], [0, 2, 3]], dtype=np.int64)


# The box, sphere and cylinder are built here in NumPy rather than by trimesh.creation: importing trimesh
# (and the scipy it pulls in) cost about 1.5 s in every process that builds a scene, each worker included,
# for a few dozen lines of geometry. tests/test_procedural_scenes.py checks each against trimesh's.

# corner k of the unit cube has coordinates (bit 2, bit 1, bit 0) of k; each face is a quad of corners
# listed counter-clockwise seen from outside (-x, +x, -y, +y, -z, +z)
_BOX_QUADS = np.array([[0, 1, 3, 2], [4, 6, 7, 5], [0, 4, 5, 1], [2, 3, 7, 6], [0, 2, 6, 4], [1, 5, 7, 3]])


def _quads_to_triangles(quads: np.ndarray) -> np.ndarray:
    return np.concatenate([quads[:, [0, 1, 2]], quads[:, [0, 2, 3]]]).astype(np.int64)


def box(size: tuple[float, float, float] = (1.0, 1.0, 1.0)) -> tuple[np.ndarray, np.ndarray]:
    bits = (np.arange(8)[:, None] >> np.array([2, 1, 0])) & 1
    return (bits - 0.5) * np.asarray(size, dtype=np.float64), _quads_to_triangles(_BOX_QUADS)


def _icosahedron() -> tuple[np.ndarray, np.ndarray]:
    """The regular icosahedron on the unit sphere: the 12 cyclic permutations of (0, +-1, +-phi), and its 20
    faces, found as the vertex triples whose pairwise distances all equal the edge length."""
    phi = (1.0 + math.sqrt(5.0)) / 2.0
    signs = np.array([[a, b] for a in (-1.0, 1.0) for b in (-1.0, 1.0)])
    base = np.column_stack([signs[:, 0], signs[:, 1] * phi, np.zeros(4)])  # (+-1, +-phi, 0)
    v = np.concatenate([base, np.roll(base, 1, axis=1), np.roll(base, 2, axis=1)])
    v /= np.linalg.norm(v, axis=1, keepdims=True)
    d = np.linalg.norm(v[:, None] - v[None], axis=-1)
    edge = np.isclose(d, d[d > 1e-9].min())
    faces = []
    for i in range(12):
        for j in range(i + 1, 12):
            for k in range(j + 1, 12):
                if edge[i, j] and edge[j, k] and edge[i, k]:
                    # wind outward: the normal points along the face centre
                    n = np.cross(v[j] - v[i], v[k] - v[i])
                    faces.append([i, j, k] if n @ (v[i] + v[j] + v[k]) > 0 else [i, k, j])
    return v, np.array(faces, dtype=np.int64)


def sphere(radius: float = 1.0, subdivisions: int = 4) -> tuple[np.ndarray, np.ndarray]:
    """Icosphere: each subdivision splits every triangle into four at its edge midpoints (one shared vertex per
    edge) and pushes the vertices out to the sphere; 10 * 4^s + 2 vertices, 20 * 4^s faces."""
    v, f = _icosahedron()
    for _ in range(subdivisions):
        edges = np.sort(np.concatenate([f[:, [0, 1]], f[:, [1, 2]], f[:, [2, 0]]]), axis=1)
        unique, inverse = np.unique(edges, axis=0, return_inverse=True)
        mid = len(v) + inverse.reshape(3, -1)  # midpoint vertex of edges (0 1), (1 2), (2 0) of each face
        v = np.concatenate([v, (v[unique[:, 0]] + v[unique[:, 1]]) / 2.0])
        v /= np.linalg.norm(v, axis=1, keepdims=True)
        a, b, c = f.T
        ab, bc, ca = mid
        f = np.concatenate([np.stack(t, 1) for t in ((a, ab, ca), (ab, b, bc), (ca, bc, c), (ab, bc, ca))])
    return v * radius, f.astype(np.int64)


def cylinder(radius: float = 0.5, height: float = 1.0, sections: int = 64) -> tuple[np.ndarray, np.ndarray]:
    """Axis y, centred: ``sections`` side quads between two rings, each end capped by a fan from its centre."""
    t = 2.0 * math.pi * np.arange(sections) / sections
    ring = np.column_stack([radius * np.cos(t), np.zeros(sections), -radius * np.sin(t)])
    lift = np.array([0.0, height / 2.0, 0.0])
    v = np.concatenate([ring - lift, ring + lift, [-lift, lift]])
    k, k1 = np.arange(sections), (np.arange(sections) + 1) % sections
    bottom, top = 2 * sections, 2 * sections + 1
    side = _quads_to_triangles(np.stack([k, k1, k1 + sections, k + sections], 1))
    caps = np.concatenate(
        [
            np.stack([np.full(sections, bottom), k1, k], 1),
            np.stack([np.full(sections, top), k + sections, k1 + sections], 1),
        ]
    )
    return v, np.concatenate([side, caps]).astype(np.int64)


def dome(radius: float = 1.0, sections: int = 64, rings: int = 32) -> tuple[np.ndarray, np.ndarray]:
    """Upper hemisphere (open side down): rings of latitude from the rim (y = 0) to the pole."""
    polar = np.linspace(math.pi / 2, 0.0, rings + 1)[:-1]  # rim first, pole excluded
    azimuth = np.linspace(0.0, 2 * math.pi, sections, endpoint=False)
    p, a = np.meshgrid(polar, azimuth, indexing="ij")
    ring_v = np.stack([np.sin(p) * np.cos(a), np.cos(p), -np.sin(p) * np.sin(a)], axis=-1).reshape(-1, 3)
    vertices = np.vstack([ring_v, [[0.0, 1.0, 0.0]]]) * radius
    r, s = np.meshgrid(np.arange(rings - 1), np.arange(sections), indexing="ij")
    a0 = (r * sections + s).ravel()
    a1 = (r * sections + (s + 1) % sections).ravel()
    b0, b1 = a0 + sections, a1 + sections
    pole = len(vertices) - 1
    last = (rings - 1) * sections + np.arange(sections)
    cap = np.stack([last, (rings - 1) * sections + (np.arange(sections) + 1) % sections, np.full(sections, pole)], 1)
    faces = np.concatenate([np.stack([a0, a1, b1], 1), np.stack([a0, b1, b0], 1), cap]).reshape(-1, 3)
    return vertices, np.asarray(faces, dtype=np.int64)


def groove(opening_deg: float = 90.0, width: float = 1.0, length: float = 4.0) -> tuple[np.ndarray, np.ndarray]:
    """Two rectangles of slant width ``width`` meeting at the crease (the x axis) at ``opening_deg``."""
    half = math.radians(opening_deg) / 2.0
    y, z = width * math.cos(half), width * math.sin(half)
    lx = length / 2.0
    v = np.array([[-lx, 0, 0], [lx, 0, 0], [lx, y, z], [-lx, y, z], [lx, y, -z], [-lx, y, -z]], dtype=np.float64)
    # wound so the normals point into the groove (the side the closed forms look at)
    return v, np.array([[0, 2, 1], [0, 3, 2], [0, 4, 5], [0, 1, 4]], dtype=np.int64)


def stairs(
    steps: int = 4, step_height: float = 0.25, step_depth: float = 0.5, width: float = 2.0
) -> tuple[np.ndarray, np.ndarray]:
    """Solid steps: step k is a box from y = 0 to (k + 1) * step_height, rising towards -z."""
    heights = (np.arange(steps) + 1) * step_height
    return _placed(
        [(box((width, h, step_depth)), (0.0, h / 2.0, -(k + 0.5) * step_depth)) for k, h in enumerate(heights)]
    )


def heightfield(
    size: tuple[float, float] = (10.0, 10.0),
    cells: int = 128,
    amplitude: float = 1.0,
    frequency: float = 2.0,
    octaves: int = 5,
    gain: float = 0.5,
    seed: int = 0,
) -> tuple[np.ndarray, np.ndarray]:
    """A height field y = h(x, z) on a (cells + 1)^2 grid over the size, centred: fractal value noise.

    Octave k is value noise on a lattice of frequency * 2^k cells across the size (uniform values in
    [-1, 1] from numpy's PCG64 seeded by ``seed``, interpolated with the smoothstep 3t^2 - 2t^3, which
    keeps the surface C1), weighted by gain^k; the sum is divided by the sum of the weights, so
    |h| <= amplitude (Musgrave's fBm, in Ebert et al., Texturing and Modeling, 2003).
    """
    rng = np.random.default_rng(seed)
    u = np.linspace(0.0, 1.0, cells + 1)
    height = np.zeros((cells + 1, cells + 1))
    for k in range(octaves):
        n = max(1, math.ceil(frequency * 2**k))
        lattice = rng.uniform(-1.0, 1.0, (n + 1, n + 1))
        i = np.minimum((u * n).astype(np.int64), n - 1)
        t = u * n - i
        t = t * t * (3.0 - 2.0 * t)
        along_x = lattice[i] * (1.0 - t)[:, None] + lattice[i + 1] * t[:, None]  # rows: x, columns: lattice z
        height += gain**k * (along_x[:, i] * (1.0 - t) + along_x[:, i + 1] * t)
    height *= amplitude / sum(gain**k for k in range(octaves))
    x, z = np.meshgrid((u - 0.5) * size[0], (u - 0.5) * size[1], indexing="ij")
    vertices = np.stack([x, height, z], axis=-1).reshape(-1, 3)
    i, j = np.meshgrid(np.arange(cells), np.arange(cells), indexing="ij")
    a = (i * (cells + 1) + j).ravel()
    b, c, d = a + 1, a + cells + 2, a + cells + 1  # (i, j+1), (i+1, j+1), (i+1, j)
    # wound as plane(): counter-clockwise seen from +y
    return vertices, np.concatenate([np.stack([a, b, c], 1), np.stack([a, c, d], 1)]).astype(np.int64)


def quads(
    count: int = 500,
    region: tuple[float, float, float] = (4.0, 4.0, 4.0),
    size: tuple[float, float] = (0.1, 0.3),
    seed: int = 0,
) -> tuple[np.ndarray, np.ndarray]:
    """``count`` squares (two triangles each), centres uniform in a box of ``region`` centred on the origin,
    side lengths uniform in ``size`` (min, max), each turned by a uniformly random rotation.

    The rotations are unit quaternions with independent normal components (uniform on SO(3): Shoemake,
    "Uniform random rotations", Graphics Gems III, 1992), so the squares' normals are uniform on the sphere.
    Everything comes from numpy's PCG64 seeded by ``seed``: the same parameters give the same squares.
    """
    rng = np.random.default_rng(seed)
    centres = (rng.random((count, 3)) - 0.5) * np.asarray(region, dtype=np.float64)
    sides = rng.uniform(size[0], size[1], count)
    q = rng.normal(size=(count, 4))
    w, x, y, z = (q / np.linalg.norm(q, axis=1, keepdims=True)).T
    rotation = np.stack(
        [
            np.stack([1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)], -1),
            np.stack([2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)], -1),
            np.stack([2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)], -1),
        ],
        axis=1,
    )  # (count, 3, 3)
    corners = np.array([[-0.5, 0, -0.5], [-0.5, 0, 0.5], [0.5, 0, 0.5], [0.5, 0, -0.5]])  # plane()'s square
    vertices = centres[:, None, :] + np.einsum("nij,kj->nki", rotation, corners) * sides[:, None, None]
    base = 4 * np.arange(count)[:, None]
    faces = np.concatenate([base + np.array([0, 1, 2]), base + np.array([0, 2, 3])], axis=1).reshape(-1, 3)
    return vertices.reshape(-1, 3), faces.astype(np.int64)


def _placed(parts: list[tuple[tuple[np.ndarray, np.ndarray], tuple[float, float, float]]]):
    """One (vertices, faces) of several shapes, each moved by its offset."""
    vertices, faces, start = [], [], 0
    for (v, f), offset in parts:
        vertices.append(v + np.asarray(offset, dtype=np.float64))
        faces.append(f + start)
        start += len(v)
    return np.concatenate(vertices), np.concatenate(faces).astype(np.int64)


def colonnade(
    count: int = 5,
    spacing: float = 3.0,
    height: float = 5.0,
    radius: float = 0.25,
    block: tuple[float, float] = (0.8, 0.3),
    beam: tuple[float, float] = (0.5, 0.5),
    sections: int = 32,
) -> tuple[np.ndarray, np.ndarray]:
    """A row of ``count`` pillars along z, ``spacing`` apart and centred on the origin, standing on y = 0, under
    an architrave beam that runs the length of the row.

    Each pillar is a square plinth and a square capital (``block``: side, height) with a cylindrical shaft of
    ``radius`` between them, ``height`` from the foot of the plinth to the top of the capital; the beam
    (``beam``: width, height) lies on the capitals and spans the row from the first capital's outer face to
    the last's. Shaft, plinth and capital meet in right-angled creases, as in a classical order.
    """
    side, tall = block
    shaft = height - 2.0 * tall
    if shaft <= 0:
        raise ValueError(f"height {height} leaves no room for a shaft between two blocks {tall} high")
    zs = (np.arange(count) - (count - 1) / 2.0) * spacing
    cube, post = box((side, tall, side)), cylinder(radius, shaft, sections)
    parts = []
    for z in zs:
        parts += [
            (cube, (0.0, tall / 2.0, z)),
            (post, (0.0, tall + shaft / 2.0, z)),
            (cube, (0.0, height - tall / 2.0, z)),
        ]
    length = (count - 1) * spacing + side
    parts.append((box((beam[0], beam[1], length)), (0.0, height + beam[1] / 2.0, 0.0)))
    return _placed(parts)


# each builder takes its shape's keys of the scene file (aobench/scene/schema.py) as keywords
BUILDERS: dict[str, Callable[..., tuple[np.ndarray, np.ndarray]]] = {
    "plane": plane,
    "box": box,
    "sphere": sphere,
    "cylinder": cylinder,
    "dome": dome,
    "groove": groove,
    "stairs": stairs,
    "heightfield": heightfield,
    "quads": quads,
    "colonnade": colonnade,
}


def extent(shape: str, params: dict) -> float:
    """A half-size r with every vertex of the shape inside [-r, r]^3 before its transform, from the
    parameters alone: planning checks the transform keeps the object finite without building it (and
    without importing trimesh)."""
    p = params
    return {
        "plane": lambda: max(p["size"]) / 2.0,
        "box": lambda: max(p["size"]) / 2.0,
        "sphere": lambda: p["radius"],
        "cylinder": lambda: max(p["radius"], p["height"] / 2.0),
        "dome": lambda: p["radius"],
        "groove": lambda: max(p["width"], p["length"] / 2.0),
        "stairs": lambda: max(p["width"] / 2.0, p["steps"] * p["step_height"], p["steps"] * p["step_depth"]),
        "heightfield": lambda: max(max(p["size"]) / 2.0, p["amplitude"]),
        # a square's corner lies at most side / sqrt(2) from its centre
        "quads": lambda: max(p["region"]) / 2.0 + max(p["size"]) / math.sqrt(2.0),
        "colonnade": lambda: max(
            ((p["count"] - 1) * p["spacing"] + p["block"][0]) / 2.0,
            p["height"] + p["beam"][1],
            p["block"][0] / 2.0 * math.sqrt(2.0),
            p["beam"][0] / 2.0,
        ),
    }[shape]()
