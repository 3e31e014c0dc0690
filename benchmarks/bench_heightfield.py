"""Benchmark of the height-field reference against the Mitsuba reference (prints figures; not a test).

1. AO rays per second of one 8-spp pass of each tracer, per shipped scene (its first camera, at
   ``--resolution``, R = 1, linear, uniform), over every hit pixel (no certification: the same
   rays for all): the Mitsuba reference (integrator.ao_pass), the height-field reference
   (aobench/reference/heightfield.py: the G-buffer's surface as a mesh, the same ao_pass), and with
   ``--baseline-src DIR`` the height-field tracer of another tree (e.g. ``git archive HEAD | tar -x
   -C /tmp/base``), loaded from its files into this process. The passes are interleaved: every
   round times each tracer once, in an order that alternates, so all see the same load; the ratio
   reported is the median of the per-round ratios with its 95% bootstrap interval
   (aobench.timing.median_ci), as bench_methods.py does, and the 1-minute load of each round.
2. Time to a mean standard error of 0.002 (``--target``) on sphere_on_plane at ``--resolution``:
   trace_reference against trace_heightfield (and the baseline's), interleaved in ``--rounds``
   rounds; the median of the per-round ratios with its interval.

Run with `python benchmarks/bench_heightfield.py [--baseline-src DIR] [--scenes a,b] [--rounds N]`.
"""

from __future__ import annotations

import argparse
import dataclasses
import importlib.util
import json
import math
import os
import statistics
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
DEFAULT_SCENES = tuple(sorted(p.stem for p in (ROOT / "scenes").glob("*.yaml")))  # every shipped scene


def load_baseline(tree: Path):
    """The height-field module of another tree (a numba kernel or a depth mesh beside it), imported
    from its files under names of its own, so both tracers run in this process."""
    kernel_file = tree / "aobench" / "reference" / "heightfield_kernel.py"
    if kernel_file.exists():
        spec = importlib.util.spec_from_file_location("aobench.reference.heightfield_kernel", kernel_file)
        kernel = importlib.util.module_from_spec(spec)
        sys.modules["aobench.reference.heightfield_kernel"] = kernel  # what its tracer imports
        spec.loader.exec_module(kernel)
    mesh_file = tree / "aobench" / "reference" / "heightfield_mesh.py"
    ours = sys.modules.get("aobench.reference.heightfield_mesh")
    if mesh_file.exists():  # its own surface, bound while its tracer is imported
        spec = importlib.util.spec_from_file_location("baseline_heightfield_mesh", mesh_file)
        mesh = importlib.util.module_from_spec(spec)
        sys.modules["baseline_heightfield_mesh"] = mesh
        spec.loader.exec_module(mesh)
        sys.modules["aobench.reference.heightfield_mesh"] = mesh
    try:
        spec = importlib.util.spec_from_file_location(
            "baseline_heightfield", tree / "aobench" / "reference" / "heightfield.py"
        )
        module = importlib.util.module_from_spec(spec)
        sys.modules["baseline_heightfield"] = module
        spec.loader.exec_module(module)
    finally:
        if ours is not None:
            sys.modules["aobench.reference.heightfield_mesh"] = ours
        elif mesh_file.exists():
            del sys.modules["aobench.reference.heightfield_mesh"]
    return module


def _ratio(a: list[float], b: list[float]) -> dict:
    from aobench.timing import median_ci

    ratios = [x / y for x, y in zip(a, b, strict=True)]
    lo, hi = median_ci(ratios)
    return {"median": statistics.median(ratios), "ci": [lo, hi]}


def _setup(name: str, resolution, definition, baseline, ctx):
    from aobench.gbuffer import render_gbuffer
    from aobench.mitsuba import mitsuba_scene
    from aobench.reference.certify import certify_open
    from aobench.reference.heightfield import HeightfieldTracer, certify_planes
    from aobench.reference.integrator import ao_pass, trace_primary
    from aobench.scene import load_scene

    scene = load_scene(ROOT / "scenes" / f"{name}.yaml")
    cam = dataclasses.replace(scene.camera(), resolution=resolution)
    ms = mitsuba_scene(scene, cam, radius=definition.radius)
    hits = trace_primary(ms, cam)
    certified, _ = certify_open(ms, hits, definition)
    gbuffer = render_gbuffer(ctx, scene, cam)
    t0 = time.perf_counter()
    hf = HeightfieldTracer(gbuffer, cam, definition, math.inf, "open", certify=False)
    build_s = time.perf_counter() - t0
    spp = 8
    # every hit pixel, certified or not, for all three: the same rays' cost (what each certifies is
    # the time to target's business)
    runs = {"mesh": lambda i: ao_pass(ms, hits, definition, spp, i, 0)[1]}
    runs["heightfield"] = lambda i: hf.ao_pass(spp, i, 0)[1]
    info = {"hit_pixels": hits.count, "certified": int(certified.sum()), "hf_triangles": hf.mesh.triangles}
    info |= {"hf_walls": hf.mesh.walls, "hf_joined": float(hf.mesh.joined.mean()), "hf_build_s": build_s}
    t0 = time.perf_counter()
    info["hf_certified"] = int(
        certify_planes(hf.mesh, definition, np.asarray(hf.hits.offsets), hf.mesh.normals_geo.astype(np.float64))[
            0
        ].sum()
    )
    info["hf_certify_s"] = time.perf_counter() - t0
    if baseline is not None and hasattr(baseline, "depth_surface"):  # the numba tracer
        surface = baseline.depth_surface(gbuffer, cam, math.inf)
        old = baseline.HeightfieldTracer(surface, definition, "open")
        runs["baseline"] = lambda i: old.ao_pass(spp, i, 0, 1 << 22)[1]
    elif baseline is not None:  # a depth-mesh tracer: its build (certification included) timed too
        t0 = time.perf_counter()
        old = baseline.HeightfieldTracer(gbuffer, cam, definition, math.inf, "open")
        info["base_init_s"] = time.perf_counter() - t0
        t0 = time.perf_counter()
        hf_full = HeightfieldTracer(gbuffer, cam, definition, math.inf, "open")
        info["hf_init_s"] = time.perf_counter() - t0
        info["base_certified"], info["hf_full_certified"] = int(old.certified.sum()), int(hf_full.certified.sum())
        everything = old.hits  # every hit pixel, as for the others
        runs["baseline"] = lambda i: baseline.ao_pass(old.mi_scene, everything, definition, spp, i, 0)[1]
    return runs, info


def rays_per_second(names, resolution, rounds: int, baseline) -> list[dict]:
    from aobench.definition import AODefinition
    from aobench.runtime import create_gl_context

    ctx = create_gl_context()
    definition = AODefinition(1.0, "linear", "uniform")
    out = []
    for name in names:
        runs, info = _setup(name, resolution, definition, baseline, ctx)
        for fn in runs.values():
            fn(0)  # warm-up: JIT compilation
        rates = {k: [] for k in runs}
        loads = []
        for i in range(rounds):
            order = list(runs.items())
            for key, fn in order if i % 2 == 0 else order[::-1]:
                t0 = time.perf_counter()
                rays = fn(i + 1)
                rates[key].append(rays / (time.perf_counter() - t0) / 1e6)
            loads.append(os.getloadavg()[0])
        row = {"scene": name, **info, "load_1min": loads}
        row |= {f"{k}_mrays_s": statistics.median(v) for k, v in rates.items()}
        row["hf_over_mesh"] = _ratio(rates["heightfield"], rates["mesh"])
        if "baseline" in rates:
            row["hf_over_baseline"] = _ratio(rates["heightfield"], rates["baseline"])
        out.append(row)
        text = f"{name:<16}{info['hit_pixels']:>8}{info['certified']:>8}{info['hf_certified']:>8}{row['mesh_mrays_s']:>8.1f}"
        text += f"{row['heightfield_mrays_s']:>8.1f}" + (
            f"{row['baseline_mrays_s']:>8.1f}" if baseline else f"{'-':>8}"
        )
        r = row["hf_over_mesh"]
        text += f"{r['median']:>8.2f} [{r['ci'][0]:.2f}, {r['ci'][1]:.2f}]"
        if baseline:
            r = row["hf_over_baseline"]
            text += f"{r['median']:>8.2f} [{r['ci'][0]:.2f}, {r['ci'][1]:.2f}]"
        text += f"  {info['hf_triangles']} tris ({info['hf_walls']} walls), build {info['hf_build_s']:.2f} s"
        text += f" + certify {info['hf_certify_s']:.2f} s"
        if "base_init_s" in info:
            text += f"; whole set-up {info['hf_init_s']:.2f} s, baseline {info['base_init_s']:.2f} s"
        text += f", load {min(loads):.2f}-{max(loads):.2f}"
        print(text, flush=True)
    return out


def time_to_target(resolution, target: float, rounds: int, baseline) -> dict:
    from aobench.definition import AODefinition
    from aobench.gbuffer import render_gbuffer
    from aobench.reference import trace_reference
    from aobench.reference.heightfield import trace_heightfield
    from aobench.runtime import create_gl_context
    from aobench.scene import load_scene

    scene = load_scene(ROOT / "scenes" / "sphere_on_plane.yaml")
    cam = dataclasses.replace(scene.camera(), resolution=resolution)
    definition = AODefinition(1.0, "linear", "uniform")
    gbuffer = render_gbuffer(create_gl_context(), scene, cam)
    runs = {
        "mesh": lambda: trace_reference(scene, cam, definition, target_stderr=target),
        "heightfield": lambda: trace_heightfield(gbuffer, cam, definition, target_stderr=target),
    }
    if baseline is not None:
        runs["baseline"] = lambda: baseline.trace_heightfield(gbuffer, cam, definition, target_stderr=target)
    for key in runs:  # warm-up: JIT compilation, scene loading
        if key == "mesh":
            trace_reference(scene, cam, definition, max_spp=16)
        elif key == "heightfield":
            trace_heightfield(gbuffer, cam, definition, max_spp=16)
        else:
            baseline.trace_heightfield(gbuffer, cam, definition, max_spp=16)
    times = {k: [] for k in runs}
    for i in range(rounds):
        order = list(runs.items())
        for key, fn in order if i % 2 == 0 else order[::-1]:
            r = fn()
            times[key].append(r.time_s)
            print(
                f"  round {i + 1} {key:>11}: {r.time_s:.2f} s, {r.passes} passes, mean stderr {r.mean_stderr:.5f}, "
                f"{r.certified_pixels} certified, load {os.getloadavg()[0]:.2f}",
                flush=True,
            )
    out = {k: statistics.median(v) for k, v in times.items()}
    out["hf_over_mesh"] = _ratio(times["heightfield"], times["mesh"])
    if baseline is not None:
        out["baseline_over_hf"] = _ratio(times["baseline"], times["heightfield"])
    out["times"] = times
    return out


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--baseline-src", type=Path, help="a tree with the height-field tracer to compare against")
    parser.add_argument("--resolution", default="512x384", help="W x H (default 512x384)")
    parser.add_argument("--scenes", default=",".join(DEFAULT_SCENES), help="comma-separated scene names")
    parser.add_argument("--rounds", type=int, default=7, help="interleaved rounds of one pass each (default 7)")
    parser.add_argument("--target", type=float, default=0.002, help="mean standard error to reach (default 0.002)")
    parser.add_argument("--target-rounds", type=int, default=3, help="rounds of the time to target (0: skip)")
    parser.add_argument("--json", type=Path, help="also write the figures to this file")
    args = parser.parse_args()
    from aobench.runtime import select_mitsuba_variant

    resolution = tuple(int(x) for x in args.resolution.lower().split("x"))
    baseline = load_baseline(args.baseline_src.resolve()) if args.baseline_src else None
    print(f"Mitsuba variant {select_mitsuba_variant()}, {resolution[0]}x{resolution[1]}, load {os.getloadavg()}")
    print(
        f"\nAO rays per second, one 8-spp pass, R = 1 linear uniform, {args.rounds} interleaved rounds "
        "(Mrays/s medians; ratios: median of per-round ratios [95% bootstrap interval])"
    )
    head = f"{'scene':<16}{'hits':>8}{'cert.':>8}{'hf c.':>8}{'mesh':>8}{'hf':>8}{'base':>8}{'hf/mesh':>8}{' [interval]':<14}"
    print(head + (f"{'hf/base':>8}{' [interval]':<14}" if baseline else ""))
    figures: dict = {"resolution": list(resolution)}
    figures["rays_per_second"] = rays_per_second(args.scenes.split(","), resolution, args.rounds, baseline)
    if args.target_rounds:
        print(f"\ntime to mean stderr {args.target}, sphere_on_plane {resolution[0]}x{resolution[1]}")
        t = figures["time_to_target"] = time_to_target(resolution, args.target, args.target_rounds, baseline)
        r = t["hf_over_mesh"]
        text = f"median: mesh {t['mesh']:.2f} s, height field {t['heightfield']:.2f} s"
        text += f" (hf/mesh {r['median']:.2f} [{r['ci'][0]:.2f}, {r['ci'][1]:.2f}])"
        if baseline is not None:
            r = t["baseline_over_hf"]
            text += (
                f", baseline {t['baseline']:.2f} s (baseline/hf {r['median']:.2f} [{r['ci'][0]:.2f}, {r['ci'][1]:.2f}])"
            )
        print(text)
    print(f"load after: {os.getloadavg()}")
    if args.json:
        args.json.write_text(json.dumps(figures, indent=2))
    return 0


if __name__ == "__main__":
    sys.exit(main())
