"""Benchmark of the ground-truth integrator (prints figures; not a test).

1. AO rays per second at 512 x 512 for each falloff, side by side with a bare drjit loop that
   traces the same number of rays (same origins, cheap hashed directions, ray_test or
   ray_intersect_preliminary, a sum) in the same process: the ratio is the integrator's overhead.
   The two are interleaved pass by pass (the order alternating) and the ratio is the median of the
   per-pair ratios with its 95% bootstrap interval, as bench_methods.py does: timed in sequential
   blocks, load drift decided the ratio (the bare loop alone ranged 27.6-52.2 Mrays/s).
2. Time to reach a mean standard error of 0.002 on sphere_on_plane at 512 x 384; with
   ``--baseline DIR`` (a checkout of another revision, e.g. ``git worktree add /tmp/before HEAD~3``)
   the same run of that revision's aobench and of this one alternate in fresh processes, ``--rounds``
   times each, and the ratio of the median times is printed.
3. Peak resident memory of a whole reference run at 1024 x 768 and 2048 x 2048 (each in a fresh
   process).
4. The height-field reference (aobench/reference/heightfield.py) against the Mitsuba reference:
   AO rays per second of one pass at 512 x 384 on sphere_on_plane, R = 1, linear, uniform,
   interleaved (benchmarks/bench_heightfield.py, which also covers every shipped scene and the
   tracer of another tree), with ``uptime`` before and after (``--only-heightfield``).

Run with `make bench` or `python benchmarks/bench_reference.py [--quick]`.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import os
import statistics
import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
SCENE = ROOT / "scenes" / "sphere_on_plane.yaml"


def _median_time(fn, repeats: int) -> float:
    fn()  # warm-up: JIT compilation
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return statistics.median(times)


def bare_loop(mi_scene, hits, radius: float, spp: int, any_hit: bool, ray_budget: int):
    """The floor: trace count * spp rays from the hit points and sum the hits, nothing else."""
    import drjit as dr
    import mitsuba as mi

    total = 0.0
    batch = max(1, ray_budget // spp)
    for start in range(0, hits.count, batch):
        count = min(batch, hits.count - start)
        j = dr.arange(mi.UInt32, count * spp)
        hit = j // spp + dr.opaque(mi.UInt32, start)
        n = dr.gather(mi.Normal3f, hits.n_geo, hit)
        u0 = mi.sample_tea_float32(j, dr.opaque(mi.UInt32, 7))
        u1 = mi.sample_tea_float32(j, dr.opaque(mi.UInt32, 8))
        d = mi.warp.square_to_uniform_sphere(mi.Point2f(u0, u1))
        d = dr.mulsign(d, dr.dot(d, n))
        ray = mi.Ray3f(dr.gather(mi.Point3f, hits.p, hit) + n * 1e-3, d)
        ray.maxt = mi.Float(radius)  # Ray3f(o, d, x) reads x as the time
        if any_hit:
            total += dr.sum(mi.Float(mi_scene.ray_test(ray)))[0]
        else:
            total += dr.sum(mi.Float(mi_scene.ray_intersect_preliminary(ray).is_valid()))[0]
    return total


def rays_per_second(repeats: int) -> list[dict]:
    """Per falloff, aobench's ao_pass and the bare loop over the same rays, timed pass by pass in
    turn (the order alternating), so both see the same load: the ratio is the median of the
    per-pair ratios (bare time / aobench time: aobench's fraction of the floor's speed) with its 95%
    bootstrap interval (aobench.timing.median_ci), as bench_methods.py does; the rates are medians."""
    from aobench.definition import AODefinition
    from aobench.mitsuba import mitsuba_scene
    from aobench.reference.integrator import DEFAULT_RAY_BUDGET, ao_pass, trace_primary
    from aobench.scene import load_scene
    from aobench.timing import median_ci

    scene = load_scene(SCENE)
    cam = dataclasses.replace(scene.camera(), resolution=(512, 512))
    ms = mitsuba_scene(scene, cam)
    hits = trace_primary(ms, cam)
    spp = 8
    rays = hits.count * spp
    rows = []
    for falloff in ("none", "linear", "quadratic"):
        definition = AODefinition(1.0, falloff, "cosine")
        runs = {
            "ours": lambda d=definition: ao_pass(ms, hits, d, spp, 0, 0),
            "bare": lambda f=falloff: bare_loop(ms, hits, 1.0, spp, f == "none", DEFAULT_RAY_BUDGET),
        }
        for fn in runs.values():
            fn()  # warm-up: JIT compilation
        times: dict[str, list[float]] = {k: [] for k in runs}
        load_before = os.getloadavg()[0]
        for i in range(repeats):
            order = list(runs.items())
            for name, fn in order if i % 2 == 0 else order[::-1]:
                t0 = time.perf_counter()
                fn()
                times[name].append(time.perf_counter() - t0)
        ratios = [b / o for b, o in zip(times["bare"], times["ours"], strict=True)]
        lo, hi = median_ci(ratios)
        rows.append(
            {
                "falloff": falloff,
                "rays": rays,
                "ours_mrays_s": rays / statistics.median(times["ours"]) / 1e6,
                "bare_mrays_s": rays / statistics.median(times["bare"]) / 1e6,
                "ratio": statistics.median(ratios),
                "ratio_ci": [lo, hi],
                "pairs": repeats,
                "load_1min": [load_before, os.getloadavg()[0]],
            }
        )
    return rows


def time_to_target() -> dict:
    from aobench.definition import AODefinition
    from aobench.reference import trace_reference
    from aobench.scene import load_scene

    scene = load_scene(SCENE)
    cam = scene.camera("main")
    definition = AODefinition(1.0, "linear", "uniform")
    trace_reference(scene, cam, definition, max_spp=16)  # warm-up: scene load and JIT
    r = trace_reference(scene, cam, definition, target_stderr=0.002)
    return {
        "resolution": f"{cam.width}x{cam.height}",
        "definition": definition.as_dict(),
        "time_s": r.time_s,
        "passes": r.passes,
        "spp": r.passes * r.spp_per_pass,
        "mean_stderr": r.mean_stderr,
        "mrays_s": r.rays / r.time_s / 1e6,
    }


_TIME_TO_TARGET_CHILD = """
import json, sys
sys.path.insert(1, sys.argv[1])  # this script's folder, after PYTHONPATH's tree
from bench_reference import time_to_target
print(json.dumps(time_to_target()))
"""


def time_to_target_in(tree: Path) -> dict:
    """time_to_target() (this file's, on this checkout's scene) in a fresh process importing aobench from ``tree``."""

    env = {**os.environ, "PYTHONPATH": str(tree)}
    r = subprocess.run(
        [sys.executable, "-c", _TIME_TO_TARGET_CHILD, str(Path(__file__).resolve().parent)],
        capture_output=True,
        text=True,
        check=True,
        env=env,
        cwd=tree,  # python -c puts the current folder first on sys.path
    )
    return json.loads(r.stdout.strip().splitlines()[-1])


def interleaved_time_to_target(baseline: Path, rounds: int) -> dict:
    """Baseline and this tree alternately, ``rounds`` each; the medians and their ratio."""
    runs = {"baseline": [], "this": []}
    for i in range(rounds):
        order = (("baseline", baseline), ("this", ROOT))
        for name, tree in order if i % 2 == 0 else order[::-1]:
            t = time_to_target_in(tree)
            runs[name].append(t)
            print(
                f"  round {i + 1} {name:>8}: {t['time_s']:.2f} s, {t['passes']} passes, {t['spp']} spp, "
                f"mean stderr {t['mean_stderr']:.5f}, {t['mrays_s']:.1f} Mrays/s",
                flush=True,
            )
    med = {k: statistics.median(r["time_s"] for r in v) for k, v in runs.items()}
    return {"runs": runs, "median_s": med, "speedup": med["baseline"] / med["this"]}


_MEMORY_CHILD = """
import dataclasses, json, resource, sys
from aobench.definition import AODefinition
from aobench.reference import trace_reference
from aobench.scene import load_scene
w, h = int(sys.argv[1]), int(sys.argv[2])
scene = load_scene(sys.argv[3])
cam = dataclasses.replace(scene.camera(), resolution=(w, h))
r = trace_reference(scene, cam, AODefinition(1.0, "linear", "uniform"), max_spp=128)
print(json.dumps({"resolution": f"{w}x{h}", "peak_rss_mib": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024,
                  "time_s": r.time_s, "spp": r.passes * r.spp_per_pass}))
"""


def peak_memory(resolutions) -> list[dict]:
    out = []
    for w, h in resolutions:
        r = subprocess.run(
            [sys.executable, "-c", _MEMORY_CHILD, str(w), str(h), str(SCENE)],
            capture_output=True,
            text=True,
            check=True,
        )
        out.append(json.loads(r.stdout.strip().splitlines()[-1]))
    return out


def heightfield_against_mitsuba(repeats: int) -> dict:
    """bench_heightfield.py's interleaved rays per second on sphere_on_plane at 512 x 384."""
    sys.path.insert(0, str(Path(__file__).resolve().parent))
    from bench_heightfield import rays_per_second as heightfield_rays

    return heightfield_rays(["sphere_on_plane"], (512, 384), repeats, None)[0]


def _uptime() -> str:
    """The load on this machine (other work running beside the benchmark skews every figure)."""
    try:
        return subprocess.run(["uptime"], capture_output=True, text=True, check=True).stdout.strip()
    except (OSError, subprocess.CalledProcessError):
        return "uptime unavailable"


def print_heightfield(repeats: int) -> dict:
    print(f"uptime before: {_uptime()}", flush=True)
    hf = heightfield_against_mitsuba(repeats)
    print(f"uptime after:  {_uptime()}")
    r = hf["hf_over_mesh"]
    print(
        f"\nheight-field reference against Mitsuba, sphere_on_plane 512x384, R = 1, one 8-spp pass "
        f"({repeats} interleaved rounds): height field {hf['heightfield_mrays_s']:.2f} Mrays/s, "
        f"Mitsuba {hf['mesh_mrays_s']:.2f} Mrays/s: ratio {r['median']:.2f} [{r['ci'][0]:.2f}, {r['ci'][1]:.2f}] "
        f"(1-minute load {min(hf['load_1min']):.2f} to {max(hf['load_1min']):.2f}); every scene and the "
        "tracer of another tree: benchmarks/bench_heightfield.py"
    )
    return hf


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="fewer repeats, no 2048 x 2048 run")
    parser.add_argument("--json", type=Path, help="also write the figures to this file")
    parser.add_argument("--baseline", type=Path, help="a checkout of another revision: time to target side by side")
    parser.add_argument("--rounds", type=int, default=3, help="runs of each tree with --baseline (default 3)")
    parser.add_argument("--only-time-to-target", action="store_true", help="skip the rays per second and the memory")
    parser.add_argument(
        "--only-heightfield", action="store_true", help="only the height-field reference against Mitsuba"
    )
    args = parser.parse_args()
    if args.baseline is not None:
        print(f"time to mean stderr 0.002, sphere_on_plane 512x384: {args.baseline} against {ROOT}, interleaved")
        c = interleaved_time_to_target(args.baseline.resolve(), args.rounds)
        print(
            f"median {c['median_s']['baseline']:.2f} s (baseline) against {c['median_s']['this']:.2f} s (this tree): "
            f"{c['speedup']:.2f}x faster"
        )
        if args.json:
            args.json.write_text(json.dumps(c, indent=2))
        return 0
    from aobench.runtime import select_mitsuba_variant

    variant = select_mitsuba_variant()
    figures = {"variant": variant}
    print(f"Mitsuba variant {variant}")
    if args.only_heightfield:
        figures["heightfield"] = print_heightfield(3 if args.quick else 7)
        if args.json:
            args.json.write_text(json.dumps(figures, indent=2))
        return 0
    if args.only_time_to_target:
        figures["time_to_target"] = t = time_to_target()
        print(json.dumps(t))
        return 0
    figures["rays_per_second"] = rows = rays_per_second(5 if args.quick else 15)
    print(
        "\nAO rays per second at 512x512, 8 spp per pass, cosine weighting (medians; aobench and the bare loop"
        " interleaved pass by pass; ratio: median of per-pair bare/aobench time ratios [95% bootstrap interval])"
    )
    print(
        f"{'falloff':<10}{'rays':>12}{'aobench Mrays/s':>18}{'bare loop Mrays/s':>20}{'ratio':>8}  interval      load"
    )
    for r in rows:
        print(
            f"{r['falloff']:<10}{r['rays']:>12}{r['ours_mrays_s']:>18.1f}{r['bare_mrays_s']:>20.1f}{r['ratio']:>8.2f}"
            f"  [{r['ratio_ci'][0]:.2f}, {r['ratio_ci'][1]:.2f}]  {r['load_1min'][0]:.2f}-{r['load_1min'][1]:.2f}"
        )
    figures["time_to_target"] = t = time_to_target()
    print(
        f"\nsphere_on_plane {t['resolution']}, R=1 linear uniform: mean standard error {t['mean_stderr']:.5f} "
        f"after {t['passes']} passes ({t['spp']} spp) in {t['time_s']:.2f} s ({t['mrays_s']:.1f} Mrays/s)"
    )
    resolutions = [(1024, 768)] if args.quick else [(1024, 768), (2048, 2048)]
    figures["peak_memory"] = mem = peak_memory(resolutions)
    print("\npeak resident memory of a whole reference run (128 spp, fresh process)")
    for m in mem:
        print(f"{m['resolution']:>10}: {m['peak_rss_mib']:.0f} MiB, {m['time_s']:.2f} s")
    figures["heightfield"] = print_heightfield(3 if args.quick else 5)
    if args.json:
        args.json.write_text(json.dumps(figures, indent=2))
    return 0


if __name__ == "__main__":
    sys.exit(main())
