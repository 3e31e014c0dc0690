"""Shared checks of the slice-based horizon methods (gtao, vbao): the floor beside a sphere against
its closed form, the dome seen from inside, and the error against a path-traced reference as the
samples grow."""

from __future__ import annotations

import dataclasses

import numpy as np

from aobench.definition import AODefinition
from aobench.methods import render
from aobench.methods.api import make_frame
from aobench.reference import trace_reference
from aobench.scene import load_scene, scene_from_dict
from tests.conftest import SCENES

SPHERE_R = 8.0  # every point of the sphere lies within 6.3 of the tested floor points: R is "beyond the scene"


def sphere_top_scene():
    """A unit sphere on a floor seen from 10 above (tests/test_reference.py's layout, 128 x 128)."""
    height = 10.0
    return scene_from_dict(
        {
            "objects": [
                {"shape": "plane", "size": [200, 200]},
                {
                    "shape": "sphere",
                    "radius": 1.0,
                    "subdivisions": 6,
                    "normals": "vertex",
                    "transform": {"translate": [0, 1, 0]},
                },
            ],
            "cameras": [
                {
                    "name": "top",
                    "eye": [0, height, 0],
                    "target": [0, 0, 0],
                    "up": [0, 0, -1],
                    "fov_y": float(2 * np.degrees(np.arctan(7 / height))),
                    "resolution": [128, 128],
                    "near": 0.1,
                    "far": 100,
                }
            ],
        }
    )


def floor_closed_form(camera, weighting):
    """Closed form on the floor at distance s from the contact point (docs/definition.md, "The AO definition and
    the ground truth"; docs/definition.md, "The AO definition and the ground truth"), no falloff, R beyond the scene: with d = sqrt(s^2 + 1),
    uniform A = s / d, cosine A = 1 - 1 / d^3. Also the tested pixels: floor pixels whose ray passes
    the sphere by more than 0.1 (no silhouettes) with s < 3 (the sphere within 32 px, well inside
    the projected-radius clamp)."""
    eye = np.asarray(camera.eye)
    d = camera.pixel_rays() @ camera.view_matrix[:3, :3]
    d /= np.linalg.norm(d, axis=-1, keepdims=True)
    p = eye + (eye[1] / -d[..., 1])[..., None] * d
    s = np.hypot(p[..., 0], p[..., 2])
    o = eye - np.array([0.0, 1.0, 0.0])
    b = d @ o
    miss = np.sqrt(np.maximum(o @ o - b * b, 0.0))
    dist = np.sqrt(s**2 + 1.0)
    expected = s / dist if weighting == "uniform" else 1.0 - dist**-3
    return expected, (miss > 1.1) & (s < 3.0)


def floor_errors(ctx, method_cls, weighting, counts, params=None, seeds=4):
    """Mean error and MAE on the floor beside the sphere, per slices = steps count, hash jitter
    averaged over ``seeds`` seeds."""
    scene = sphere_top_scene()
    cam = scene.camera()
    frame = make_frame(scene, cam, AODefinition(SPHERE_R, "none", weighting), method_cls.channels, ctx)
    expected, tested = floor_closed_form(cam, weighting)
    tested &= frame.gbuffer.mask
    out = []
    for n in counts:
        errs = [
            render(method_cls(), frame, {"slices": n, "steps": n, "jitter": "hash", "seed": s, **(params or {})})[
                tested
            ]
            - expected[tested]
            for s in range(seeds)
        ]
        out.append((float(np.mean(errs)), float(np.mean(np.abs(errs)))))
    frame.release()
    return out


def dome_centre(ctx, method_cls, weighting, counts):
    """The floor centre under the dome (radius 1) seen from inside, R = 2, no falloff: the closed form
    is A = 0 (every direction hits the dome within R). Mean over the 4 x 4 centre pixels at 64 x 64,
    no jitter, per slices = steps count."""
    scene = load_scene(SCENES / "dome.yaml")
    cam = dataclasses.replace(scene.camera("inside"), resolution=(64, 64))
    frame = make_frame(scene, cam, AODefinition(2.0, "none", weighting), method_cls.channels, ctx)
    out = [
        float(render(method_cls(), frame, {"slices": n, "steps": n, "jitter": "none"})[30:34, 30:34].mean())
        for n in counts
    ]
    frame.release()
    return out


def reference_errors(ctx, method_cls, name, counts, seeds=4):
    """MAE against a path-traced reference (96 x 72, R = 1, no falloff, cosine weighting, mean
    standard error 0.004: a noise floor far below the errors measured) per slices = steps count,
    hash jitter averaged over ``seeds`` seeds."""
    scene = load_scene(SCENES / f"{name}.yaml")
    cam = dataclasses.replace(scene.camera(), resolution=(96, 72))
    definition = AODefinition(1.0, "none", "cosine")
    ref = trace_reference(scene, cam, definition, target_stderr=0.004)
    frame = make_frame(scene, cam, definition, method_cls.channels, ctx)
    m = frame.gbuffer.mask & ref.mask
    out = []
    for n in counts:
        runs = [
            render(method_cls(), frame, {"slices": n, "steps": n, "jitter": "hash", "seed": s}) for s in range(seeds)
        ]
        out.append(float(np.mean([np.abs(a[m] - ref.accessibility[m]).mean() for a in runs])))
    frame.release()
    return out


def open_plane_minimum(ctx, method_cls, weighting, params):
    """The lowest reading on an open 200 x 200 plane, seen at about 45 degrees and head-on."""
    scene = scene_from_dict(
        {
            "objects": [{"shape": "plane", "size": [200, 200]}],
            "cameras": [
                {"name": "tilted", "eye": [0.4, 3, 3], "target": [0, 0, 0], "resolution": [128, 96], "far": 200},
                {"name": "head_on", "eye": [0, 4, 0], "target": [0, 0, 0], "up": [0, 0, -1], "resolution": [64, 48]},
            ],
        }
    )
    lowest = 1.0
    for cam in scene.cameras:
        frame = make_frame(scene, cam, AODefinition(1.0, "none", weighting), method_cls.channels, ctx)
        lowest = min(lowest, float(np.nanmin(render(method_cls(), frame, params))))
        frame.release()
    return lowest
