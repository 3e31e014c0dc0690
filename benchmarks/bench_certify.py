"""Benchmark of the Mitsuba reference's pixel certification, aobench.reference.certify (prints figures; not a test).

Per view, certify_open timed before and after, interleaved: every round times each once, in an order
that alternates, so both see the same load; printed are the medians, the median of the per-round
ratios with its 95% bootstrap interval (aobench.timing.median_ci) and the 1-minute load. "Before" is
the exhaustive test (``exhaustive=True``: every pixel against every triangle of the small meshes, the
algorithm the bounded test replaced) or, with ``--baseline DIR``, certify.py of another tree (e.g.
``git archive HEAD | tar -x -C /tmp/base``) loaded from its file. Every round also checks that both
return the same certified flags and values, bit for bit, and the count of compared hits is printed.

Views: the default experiment's (experiments/default.yaml, its resolution), or with ``--all`` every
camera of every shipped scene; ``--resolution W H`` overrides the size, ``--radius`` R (1 by default).

Run with `python benchmarks/bench_certify.py [--all] [--resolution 512 384] [--rounds 5] [--baseline DIR]`.
"""

from __future__ import annotations

import argparse
import dataclasses
import importlib.util
import os
import statistics
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent


def load_baseline(tree: Path):
    spec = importlib.util.spec_from_file_location("baseline_certify", tree / "aobench" / "reference" / "certify.py")
    module = importlib.util.module_from_spec(spec)
    sys.modules["baseline_certify"] = module
    spec.loader.exec_module(module)
    return module


def views(all_views: bool, resolution):
    """(label, scene, camera) per view."""
    import yaml

    from aobench.scene import load_scene

    if all_views:
        for path in sorted((ROOT / "scenes").glob("*.yaml")):
            scene = load_scene(path)
            for cam in scene.cameras:
                yield (
                    f"{path.stem}/{cam.name}",
                    scene,
                    dataclasses.replace(cam, resolution=resolution or cam.resolution),
                )
        return
    experiment = yaml.safe_load((ROOT / "experiments" / "default.yaml").read_text())
    for entry in experiment["scenes"]:
        scene = load_scene(ROOT / "scenes" / f"{entry['name']}.yaml")
        for name in entry.get("cameras") or [scene.camera().name]:
            size = tuple(resolution or entry.get("resolution") or scene.camera(name).resolution)
            yield f"{entry['name']}/{name}", scene, dataclasses.replace(scene.camera(name), resolution=size)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--all", action="store_true", help="every camera of every shipped scene")
    ap.add_argument("--resolution", type=int, nargs=2, metavar=("W", "H"))
    ap.add_argument("--radius", type=float, default=1.0)
    ap.add_argument("--weighting", default="uniform", choices=["uniform", "cosine"])
    ap.add_argument("--rounds", type=int, default=5)
    ap.add_argument("--baseline", type=Path, help="a tree whose aobench/reference/certify.py is 'before'")
    args = ap.parse_args(argv)

    from aobench.definition import AODefinition
    from aobench.mitsuba import mitsuba_scene
    from aobench.reference import certify
    from aobench.reference.integrator import trace_primary
    from aobench.timing import median_ci

    definition = AODefinition(args.radius, "linear", args.weighting)
    if args.baseline:
        base = load_baseline(args.baseline)

        def before(ms, hits):
            return base.certify_open(ms, hits, definition)
    else:

        def before(ms, hits):
            return certify.certify_open(ms, hits, definition, exhaustive=True)

    def after(ms, hits):
        return certify.certify_open(ms, hits, definition)

    label = f"baseline {args.baseline}" if args.baseline else "exhaustive"
    print(
        f"certify_open, R = {args.radius:g}, {args.weighting}: before = {label}, after = bounded; load {os.getloadavg()}"
    )
    total_before = total_after = 0.0
    compared = 0
    mismatches = 0
    for name, scene, cam in views(args.all, args.resolution):
        ms = mitsuba_scene(scene, cam, radius=args.radius)
        hits = trace_primary(ms, cam)
        times = {"before": [], "after": []}
        loads = []
        for r in range(args.rounds):
            out = {}
            for which in ("before", "after") if r % 2 == 0 else ("after", "before"):
                fn = before if which == "before" else after
                t0 = time.perf_counter()
                out[which] = fn(ms, hits)
                times[which].append(time.perf_counter() - t0)
            same = (
                np.array_equal(out["before"][0], out["after"][0])
                and out["before"][1].tobytes() == out["after"][1].tobytes()
            )
            mismatches += not same
            compared += hits.count
            loads.append(os.getloadavg()[0])
        ratios = [b / a for b, a in zip(times["before"], times["after"], strict=True)]
        lo, hi = median_ci(ratios)
        tb, ta = statistics.median(times["before"]), statistics.median(times["after"])
        total_before += tb
        total_after += ta
        print(
            f"{name:24s} {cam.width}x{cam.height} {hits.count:7d} hits {int(out['after'][0].sum()):7d} certified: "
            f"before {tb * 1e3:8.1f} ms, after {ta * 1e3:7.1f} ms, x{statistics.median(ratios):.1f} [{lo:.1f}, {hi:.1f}], "
            f"load {min(loads):.1f}-{max(loads):.1f}",
            flush=True,
        )
    print(
        f"sum of medians: before {total_before:.2f} s, after {total_after:.2f} s (x{total_before / max(total_after, 1e-9):.1f}); "
        f"{compared} hits compared over all rounds, {mismatches} rounds differing; load {os.getloadavg()}"
    )
    return 1 if mismatches else 0


if __name__ == "__main__":
    sys.exit(main())
