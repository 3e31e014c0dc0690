"""Benchmark of the screen-space methods at 1024 x 768 on this machine's GL (prints figures; not a test).

Side by side in one process: HBAO 8 x 8, SSAO 16 samples, HBAO 8 x 8's fetch-only floor (the
memory-bound floor) and HBAO's NumPy oracle. Then each method at two sample settings against its own
fetch-only floor, timed interleaved (method, floor, method, floor, ...) so both see the same machine
load. A method's fetch-only floor is its own shader compiled with every texture read added into the
output and the method's result discarded (FETCH_ONLY_PRELUDE): the compiler then removes the
estimator's arithmetic, and what is left makes exactly the method's fetches at the method's
addresses (with the address arithmetic and the control flow that choose them), whatever its shader
does today. Every figure comes from aobench.timing's loop, the one `aobench run` and `aobench render`
time with: the clock aobench.timing.choose_clock picks (on llvmpipe the wall clock around ctx.finish(),
GL timer queries not measuring its draws), one warm-up run discarded; the figure is the median of the
repeats, with the IQR (aobench.timing.timing_stats).

A method's ratio to its floor is taken pair by pair: each repeat times the method and its floor back to
back (in alternating order, so neither always runs first), and the ratio reported is the median of the
per-pair ratios with its 95% bootstrap interval (aobench.timing.median_ci), beside the ratio of the two
minima; the load average is read before and after each setting. A ratio of medians taken over a whole
run, as before, moved by 1.4x when the machine's load changed between the method's and the floor's runs.

Run with `make bench` or `python benchmarks/bench_methods.py [--repeats N] [--pairs N] [--methods a,b]`.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import statistics
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent


def _stats(times_ms: list[float]) -> dict:
    """The figures printed and written: aobench.timing.timing_stats, the run's statistics."""
    from aobench.timing import timing_stats

    stats = timing_stats(times_ms)
    return {
        "median_ms": stats["time_ms_median"],
        "iqr_ms": stats["time_ms_iqr"],
        "min_ms": stats["time_ms_min"],
        "runs": stats["repeats"],
    }


def time_pass(method, frame, params, repeats: int, clock: str) -> dict:
    """One pass timed alone by aobench.timing.timed_loop: one warm-up run, then ``repeats`` runs."""
    from aobench.timing import timed_loop

    p = method.prepare(frame, method.resolve(params, frame.definition))
    try:
        timed = timed_loop(frame.ctx, [p], clock, warmup=1, repeats=repeats, max_repeats=repeats, rel_ci=1.0)
    finally:
        p.release()
    return _stats(timed.times_ms)


def time_interleaved(entries: list, frame, repeats: int, clock: str) -> list[dict]:
    """Times of each (method, params) in ``entries``, taking turns repeat by repeat, each timed by
    aobench.timing.time_passes after one warm-up run."""
    from aobench.timing import time_passes

    passes = [m.prepare(frame, m.resolve(params, frame.definition)) for m, params in entries]
    times: list[list[float]] = [[] for _ in passes]
    try:
        for p in passes:
            time_passes(frame.ctx, [p], clock)
        for _ in range(repeats):
            for i, p in enumerate(passes):
                times[i].append(time_passes(frame.ctx, [p], clock))
    finally:
        for p in passes:
            p.release()
    return [_stats(t) for t in times]


def time_pairs(method, floor, frame, params, pairs: int, clock: str) -> dict:
    """``method`` and its ``floor`` at ``params``, timed back to back ``pairs`` times (the order
    alternating) by aobench.timing.time_passes after one warm-up run each: each pass's times, the
    per-pair ratios' median with its 95% bootstrap interval, the ratio of the minima, and the load
    average before and after."""
    from aobench.provenance import load_average
    from aobench.timing import median_ci, time_passes

    load_before = load_average()
    passes = [m.prepare(frame, m.resolve(params, frame.definition)) for m in (method, floor)]
    times: list[list[float]] = [[], []]
    try:
        for p in passes:
            time_passes(frame.ctx, [p], clock)
        for k in range(pairs):
            for i in (0, 1) if k % 2 == 0 else (1, 0):
                times[i].append(time_passes(frame.ctx, [passes[i]], clock))
    finally:
        for p in passes:
            p.release()
    ratios = [m / f for m, f in zip(*times, strict=True)]
    lo, hi = median_ci(ratios)
    return {
        "method": _stats(times[0]),
        "floor": _stats(times[1]),
        "ratio_median": statistics.median(ratios),
        "ratio_ci": [lo, hi],
        "ratio_of_minima": min(times[0]) / min(times[1]),
        "ratios": ratios,
        "load_before": load_before,
        "load_after": load_average(),
    }


class _CPUPass:
    """A NumPy computation in the shape of a prepared pass (execute, finish), so the timed loop
    times it by the wall clock as it times a Mitsuba method."""

    def __init__(self, compute) -> None:
        self.compute = compute

    def execute(self) -> None:
        self.compute()

    def finish(self) -> None:
        pass


# Per method, two sample settings, each timed against its own fetch-only floor.
FLOOR_CASES = {
    "hbao": [{"directions": 4, "steps": 4}, {"directions": 8, "steps": 8}],
    "hbao_plus": [{"directions": 8, "steps": 4}, {"directions": 8, "steps": 8}],
    "sao": [{"samples": 11, "turns": 7}, {"samples": 41, "turns": 13}],
    "alchemy": [{"samples": 12}, {"samples": 48}],
    "gtao": [{"slices": 2, "steps": 8}, {"slices": 4, "steps": 8}],
    "vbao": [{"slices": 2, "steps": 8}, {"slices": 4, "steps": 8}],
    "ssao": [{"samples": 16}, {"samples": 64}],
}
TARGETS = {
    ("hbao", '{"directions": 8, "steps": 8}'): 1.2,
    ("hbao_plus", '{"directions": 8, "steps": 4}'): 1.5,
    ("hbao_plus", '{"directions": 8, "steps": 8}'): 1.5,
    ("gtao", '{"slices": 2, "steps": 8}'): 1.5,
    ("gtao", '{"slices": 4, "steps": 8}'): 1.5,
}

# Placed after #version and the defines: every texel read of the shader (its includes too) goes
# through these, which add the value read into aob_fetched; the method's main is renamed, and the
# new main (FETCH_ONLY_MAIN) writes a value that depends on every fetch and on nothing else. The
# method's own output is then dead, and with it every operation that only fed it.
FETCH_ONLY_PRELUDE = """
float aob_fetched = 0.0;
vec4 aob_texelFetch(sampler2D s, ivec2 p, int lod) { vec4 v = texelFetch(s, p, lod); aob_fetched += v.x; return v; }
vec4 aob_texture(sampler2D s, vec2 uv) { vec4 v = texture(s, uv); aob_fetched += v.x; return v; }
vec4 aob_textureLod(sampler2D s, vec2 uv, float lod) { vec4 v = textureLod(s, uv, lod); aob_fetched += v.x; return v; }
#define texelFetch(s, p, lod) aob_texelFetch(s, p, lod)
#define texture(s, uv) aob_texture(s, uv)
#define textureLod(s, uv, lod) aob_textureLod(s, uv, lod)
#define main aob_method_main
"""
FETCH_ONLY_MAIN = """
#undef main
void main() {
    aob_method_main();
    out_accessibility = aob_fetched > -1.0 ? 1.0 : 0.0;  // keeps every fetch alive, and only them
}
"""


def fetch_only_source(source: str) -> str:
    """A method's expanded shader source as its fetch-only floor (FETCH_ONLY_PRELUDE)."""
    lines = source.split("\n")
    body = next(i for i, line in enumerate(lines) if not line.startswith(("#version", "#define")))
    return "\n".join([*lines[:body], FETCH_ONLY_PRELUDE, *lines[body:], FETCH_ONLY_MAIN])


def fetch_only(cls):
    """A method of class ``cls`` whose shader is its fetch-only floor (its prepare, uniforms and
    textures unchanged)."""

    class FetchOnly(cls):
        description = f"{cls.name}'s own texture fetches and nothing else"

        @classmethod
        def source_dir(klass):  # the method's shader folder, not this module's
            return cls.source_dir()

        def shader_source(self, path, defines):
            return fetch_only_source(super().shader_source(path, defines))

    return FetchOnly()


def headline_rows(reg, frame, cam, definition, args, clock: str) -> dict:
    """HBAO 8 x 8, SSAO 16, HBAO's fetch-only floor and HBAO's NumPy oracle, each timed alone."""
    from aobench_methods.hbao.oracle import hbao_oracle

    from aobench.timing import timed_loop

    hbao = reg.get("hbao")
    rows = {}
    hbao_params = {"directions": 8, "steps": 8}
    rows["hbao 8x8"] = time_pass(hbao(), frame, hbao_params, args.repeats, clock)
    if "ssao" in reg.methods:
        rows["ssao 16"] = time_pass(reg.get("ssao")(), frame, {"samples": 16}, args.repeats, clock)
    rows["hbao 8x8 fetch-only floor"] = time_pass(fetch_only(hbao), frame, hbao_params, args.repeats, clock)
    full = hbao.resolve(hbao_params, definition)
    oracle = _CPUPass(lambda: hbao_oracle(frame.gbuffer, cam, full))
    n = args.oracle_repeats
    timed = timed_loop(frame.ctx, [oracle], "wall", warmup=1, repeats=n, max_repeats=n, rel_ci=1.0)
    rows["hbao 8x8 NumPy oracle"] = _stats(timed.times_ms)

    print(f"{'pass':<32}{'median ms':>11}{'IQR ms':>9}{'min ms':>9}{'runs':>6}")
    for name, r in rows.items():
        print(f"{name:<32}{r['median_ms']:>11.1f}{r['iqr_ms']:>9.1f}{r['min_ms']:>9.1f}{r['runs']:>6}")
    h = rows["hbao 8x8"]["median_ms"]
    floor = rows["hbao 8x8 fetch-only floor"]["median_ms"]
    oracle = rows["hbao 8x8 NumPy oracle"]["median_ms"]
    print(f"HBAO / fetch-only floor: {h / floor:.2f}x (target <= 2.0)")
    print(f"NumPy oracle / HBAO: {oracle / h:.1f}x (target >= 8)")
    print(f"HBAO 8x8 median: {h:.1f} ms (target <= 150 ms)")
    print()
    return rows


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=15)
    parser.add_argument("--pairs", type=int, default=21, help="method/floor pairs per setting")
    parser.add_argument("--methods", help="comma-separated methods of the floor table (default: all)")
    parser.add_argument("--floors-only", action="store_true", help="only the floor table")
    parser.add_argument("--oracle-repeats", type=int, default=3)
    parser.add_argument("--json", type=Path)
    args = parser.parse_args()

    from aobench.definition import AODefinition
    from aobench.methods import discover
    from aobench.methods.api import make_frame
    from aobench.runtime import create_gl_context, gl_renderer
    from aobench.scene import load_scene
    from aobench.timing import choose_clock

    ctx = create_gl_context()
    scene = load_scene(ROOT / "scenes" / "sphere_on_plane.yaml")
    cam = dataclasses.replace(scene.camera(), resolution=(1024, 768))
    definition = AODefinition(1.0, "linear", "uniform")
    frame = make_frame(scene, cam, definition, ("view_depth", "view_normal"), ctx)
    reg = discover(entry_points=False)
    renderer = gl_renderer(ctx)
    clock = choose_clock("auto", "gl", renderer)
    print(f"{cam.width}x{cam.height} sphere_on_plane, {renderer}, clock: {clock}, first call discarded")
    print(f"G-buffer (depth + normals): {frame.gbuffer.time_ms:.1f} ms (one render)")
    rows = {} if args.floors_only else headline_rows(reg, frame, cam, definition, args, clock)
    print(
        f"each method against its own fetch-only floor ({args.pairs} interleaved pairs; ratio: median of the"
        " per-pair ratios [95% bootstrap interval], and min(method) / min(floor))"
    )
    print(
        f"{'method':<10}{'setting':<30}{'method ms':>10}{'floor ms':>9}{'ratio':>7}{'95% interval':>15}"
        f"{'min ratio':>10}{'load':>11}  target"
    )
    floors = {}
    wanted = set(args.methods.split(",")) if args.methods else None
    for name, cases in FLOOR_CASES.items():
        if name not in reg.methods or (wanted is not None and name not in wanted):
            continue
        cls = reg.get(name)
        for params in cases:
            r = time_pairs(cls(), fetch_only(cls), frame, params, args.pairs, clock)
            target = TARGETS.get((name, json.dumps(params)))
            floors[f"{name} {json.dumps(params)}"] = r
            interval = f"[{r['ratio_ci'][0]:.2f}, {r['ratio_ci'][1]:.2f}]"
            load = f"{r['load_before']:.1f}-{r['load_after']:.1f}"
            print(
                f"{name:<10}{json.dumps(params):<30}{r['method']['median_ms']:>10.1f}"
                f"{r['floor']['median_ms']:>9.1f}{r['ratio_median']:>7.2f}{interval:>15}"
                f"{r['ratio_of_minima']:>10.2f}{load:>11}  {'<= ' + str(target) if target else ''}"
            )
    print()
    posts = {} if args.floors_only else post_pass_times(reg, frame, args.repeats, clock)
    frame.release()
    if args.json:
        args.json.write_text(
            json.dumps(
                {
                    "renderer": renderer,
                    "resolution": [cam.width, cam.height],
                    "rows": rows,
                    "floors": floors,
                    "post": posts,
                },
                indent=2,
            )
        )
    return 0


POST_CASES: dict[str, list[dict]] = {
    "bilateral": [{"radius": 2}, {"radius": 8}],
    "edge_aware": [{"iterations": 1, "kernel": "3x3"}, {"iterations": 2, "kernel": "5x5"}],
}


def post_pass_times(reg, frame, repeats: int, clock: str) -> dict:
    """Each post pass's own time on HBAO 8 x 8's output, at two settings, interleaved with the
    HBAO pass it filters (so the ratio post/HBAO sees the same load)."""
    from aobench.methods.api import render
    from aobench.methods.post import source_texture

    print(f"post passes on HBAO 8x8's output (interleaved with HBAO, {repeats} repeats)")
    print(f"{'post pass':<14}{'setting':<40}{'post ms':>10}{'hbao ms':>10}{'post/hbao':>11}")
    hbao = reg.get("hbao")()
    source = source_texture(frame.ctx, render(hbao, frame, {"directions": 8, "steps": 8}))
    frame.source = source
    out = {}
    try:
        for name, cases in POST_CASES.items():
            if name not in reg.methods:
                continue
            for params in cases:
                post_stats, hbao_stats = time_interleaved(
                    [(reg.get(name)(), params), (hbao, {"directions": 8, "steps": 8})], frame, repeats, clock
                )
                ratio = post_stats["median_ms"] / hbao_stats["median_ms"]
                out[f"{name} {json.dumps(params)}"] = {"post": post_stats, "hbao": hbao_stats, "ratio": ratio}
                print(
                    f"{name:<14}{json.dumps(params):<40}{post_stats['median_ms']:>10.1f}"
                    f"{hbao_stats['median_ms']:>10.1f}{ratio:>11.2f}"
                )
    finally:
        frame.source = None
        source.release()
    return out


if __name__ == "__main__":
    sys.exit(main())
