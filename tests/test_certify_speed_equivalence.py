"""The bounded certification test (certify._free_of_triangles) decides exactly what the exhaustive one
decides (certify._exact_free for every pixel and triangle, the module's definition): same certified
pixels and same values, bit for bit, on the shipped scenes and on pairs built to sit on the thresholds."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from aobench.definition import AODefinition
from aobench.mitsuba import mitsuba_scene
from aobench.reference import certify
from aobench.reference.integrator import trace_primary
from aobench.scene import load_scene


def _bounded(tris, q, m, half, reach):
    return certify._free_of_triangles(tris, certify._Points(q, m, half, reach), np.ones(len(q), bool))


def _exhaustive(tris, q, m, half, reach):
    free = np.ones(len(q), bool)
    for tri in tris:
        free &= certify._exact_free(tri, q, m, half, reach)
    return free


@pytest.mark.parametrize("radius", [1.0, 0.25])
def test_shipped_scenes_certify_the_same_pixels(scene_dir, radius):
    """Every shipped scene's first camera at 64 x 48: the bounded test against the exhaustive one (the
    reference decisions), certified flags and values compared bit for bit, both weightings."""
    compared = certified = 0
    for path in sorted(scene_dir.glob("*.yaml")):
        scene = load_scene(path)
        for cam in scene.cameras[:1]:
            cam = dataclasses.replace(cam, resolution=(64, 48))
            mi_scene = mitsuba_scene(scene, cam, radius=radius)
            hits = trace_primary(mi_scene, cam)
            for weighting in ("uniform", "cosine"):
                definition = AODefinition(radius, "linear", weighting)
                fast = certify.certify_open(mi_scene, hits, definition)
                slow = certify.certify_open(mi_scene, hits, definition, exhaustive=True)
                assert np.array_equal(fast[0], slow[0]), (path.name, cam.name, weighting)
                assert fast[1].tobytes() == slow[1].tobytes(), (path.name, cam.name, weighting)
                compared += len(fast[0])
                certified += int(fast[0].sum())
    print(f"R = {radius}: {compared} hits compared, {certified} certified")
    assert compared > 50_000 and 0 < certified < compared


def _cloud(rng, count, scale):
    q = rng.normal(size=(count, 3)) * scale
    m = rng.normal(size=(count, 3))
    m /= np.linalg.norm(m, axis=1, keepdims=True)
    return q, m


def test_random_triangles_and_points():
    """Random triangles (some slivers, one degenerate: repeated corner, and one with a NaN corner) and
    points around them at random half-offsets and reaches: identical decisions."""
    rng = np.random.default_rng(3)
    tris = rng.normal(size=(40, 3, 3))
    tris[5, 2] = tris[5, 0]  # zero area
    tris[6, 2] = tris[6, 0] + 1e-9 * (tris[6, 1] - tris[6, 0])  # sliver
    tris[7, 1, 2] = np.nan
    q, m = _cloud(rng, 20_000, 2.0)
    half = rng.uniform(0.0, 0.3, len(q))
    reach = rng.uniform(0.05, 1.0, len(q)) + 2 * half
    with np.errstate(invalid="ignore", divide="ignore"):
        expected = _exhaustive(tris, q, m, half, reach)
        got = _bounded(tris, q, m, half, reach)
    assert np.array_equal(got, expected)
    # the NaN triangle fails every point in both (its distance is NaN and so is its top)
    assert not expected.any()
    with np.errstate(invalid="ignore", divide="ignore"):
        ok = np.delete(tris, 7, axis=0)
        expected = _exhaustive(ok, q, m, half, reach)
        got = _bounded(ok, q, m, half, reach)
    assert np.array_equal(got, expected) and 0 < expected.sum() < len(q)


def test_pairs_on_the_thresholds(monkeypatch):
    """Reaches set to each point's exhaustively computed distance (so dist >= reach holds by equality)
    and half-offsets to its computed top height (top <= half by equality), then one float64 ulp either
    side: decisions the bounds cannot settle, left to the exhaustive test, so they still agree."""
    rng = np.random.default_rng(11)
    tri = np.array([[0.0, 0.0, 0.0], [1.0, 0.1, 0.0], [0.2, 1.0, 0.05]])
    q, m = _cloud(rng, 5000, 1.0)
    dist = certify._triangle_distance(q, tri)
    top = ((tri[None] - q[:, None]) * m[:, None]).sum(axis=2).max(axis=1)
    calls = []
    exact = certify._exact_free
    monkeypatch.setattr(certify, "_exact_free", lambda *args: calls.append(1) or exact(*args))

    def bounded(half, reach):
        before = len(calls)
        free = _bounded(tri[None], q, m, half, reach)
        assert len(calls) > before  # the bounds left pairs on the threshold to the exhaustive test
        return free

    for shift in (-1, 0, 1):
        reach = np.nextafter(dist, dist + shift) if shift else dist.copy()
        half = np.full(len(q), -1e3)  # the height test fails (every top is above -10): the distance decides
        expected = _exhaustive(tri[None], q, m, half, reach)
        assert expected.all() == (shift <= 0) and expected.any() == (shift <= 0)  # by construction
        assert np.array_equal(bounded(half, reach), expected)
        half = np.nextafter(top, top + shift) if shift else top.copy()
        reach = np.full(len(q), 1e3)  # the distance test fails (every distance is below 10): the height decides
        expected = _exhaustive(tri[None], q, m, half, reach)
        assert expected.all() == (shift >= 0) and expected.any() == (shift >= 0)
        assert np.array_equal(bounded(half, reach), expected)


def test_coplanar_floor_points_and_box_faces():
    """Points on a floor (z = 0, float32 coordinates, normal +z) against a unit box standing on it, whose
    bottom face lies in the floor's plane: tops of exactly 0 against small half-offsets, distances from 0
    to far beyond the reach."""
    rng = np.random.default_rng(5)
    corners = np.array([[x, y, z] for x in (0, 1) for y in (0, 1) for z in (0, 1)], float)
    faces = np.array(
        [
            [0, 2, 1],
            [1, 2, 3],
            [4, 5, 6],
            [5, 7, 6],
            [0, 1, 4],
            [1, 5, 4],
            [2, 6, 3],
            [3, 6, 7],
            [0, 4, 2],
            [2, 4, 6],
            [1, 3, 5],
            [3, 7, 5],
        ]
    )
    tris = corners[faces]
    q = np.zeros((20_000, 3))
    q[:, :2] = rng.uniform(-2.0, 3.0, (len(q), 2)).astype(np.float32)
    m = np.tile([0.0, 0.0, 1.0], (len(q), 1))
    half = rng.choice([0.0, 1e-5, 5e-5], len(q))
    reach = 0.5 + 2 * half
    expected = _exhaustive(tris, q, m, half, reach)
    assert np.array_equal(_bounded(tris, q, m, half, reach), expected)
    assert 0 < expected.sum() < len(q)


def test_a_subset_of_points_and_a_nan_point():
    """_free_of_triangles over a mask of the points (what certify_open passes: the hits still certified,
    off the mesh), with points far outside the triangles' box that the bisection along x skips, and
    with a NaN point (which no bound settles: the exhaustive test fails it)."""
    rng = np.random.default_rng(8)
    tris = rng.normal(size=(12, 3, 3)) * 0.3
    q, m = _cloud(rng, 30_000, 4.0)
    half = rng.uniform(0.0, 1e-3, len(q))
    reach = rng.uniform(0.1, 1.0, len(q)) + 2 * half
    among = rng.random(len(q)) < 0.6
    got = certify._free_of_triangles(tris, certify._Points(q, m, half, reach), among)
    expected = _exhaustive(tris, q[among], m[among], half[among], reach[among])
    assert np.array_equal(got, expected) and 0 < expected.sum() < among.sum()
    q[np.flatnonzero(among)[0]] = np.nan
    with np.errstate(invalid="ignore"):
        got = certify._free_of_triangles(tris, certify._Points(q, m, half, reach), among)
        expected = _exhaustive(tris, q[among], m[among], half[among], reach[among])
    assert np.array_equal(got, expected) and not expected[0]
