"""HBAO 8 x 8, GTAO and HBAO+ at 1920 x 1080 on this machine's GL device, in ms, with their counted
fetches per pixel (prints figures; not a test). Made for the first GPU; on llvmpipe it runs the same
way and says that its figures are llvmpipe's, a CPU rasterizer's.

The protocol a GPU performance engineer expects (docs/timing.md, "Clocks", "Counted cost"): the
clock aobench.timing.choose_clock picks (GL timer queries, GL_TIME_ELAPSED, wherever the renderer is
not a CPU rasterizer; the wall clock around ctx.finish() on llvmpipe, whose draws timer queries do
not measure); each method compiled and run twice before timing (the first call discarded: it
compiles and uploads); then rounds of one timed run per method, the order rotating each round so no
method always runs first or last, until ``--repeats`` rounds or the time budget (``--budget-s``,
default 240 s so that the whole script stays under 5 minutes). Per method: the median, its 95%
bootstrap interval (aobench.timing.median_ci), the IQR, the minimum, and the outliers beyond Tukey's
fences (1.5 IQR) counted, not removed. The GPU's name, driver and clocks (aobench/provenance.py
``gpu``) and the 1-minute load average before and after are printed with them. The fetch counts come
from one untimed render of each method's fetch-counting build (aobench/cost.py), after the timing.

``python benchmarks/bench_gpu.py [--gl-device N] [--repeats N] [--budget-s S] [--resolution WxH]``
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import statistics
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
CASES = [
    ("hbao 8x8", "hbao", {"directions": 8, "steps": 8}),
    ("gtao", "gtao", {}),
    ("hbao+", "hbao_plus", {}),
]


def tukey_outliers(times: list[float]) -> int:
    """How many times lie beyond Tukey's fences, 1.5 IQR outside the quartiles (counted, not removed)."""
    if len(times) < 4:
        return 0
    q1, _, q3 = statistics.quantiles(times, n=4, method="inclusive")
    fence = 1.5 * (q3 - q1)
    return sum(1 for t in times if t < q1 - fence or t > q3 + fence)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--gl-device", type=str, default=None, help="EGL device index (default: AOBENCH_GL_DEVICE)")
    parser.add_argument("--repeats", type=int, default=50, help="timed rounds at most (default 50)")
    parser.add_argument("--budget-s", type=float, default=240.0, help="stop the rounds after this long (default 240)")
    parser.add_argument("--resolution", default="1920x1080", help="WxH (default 1920x1080)")
    args = parser.parse_args(argv)
    sys.path.insert(0, str(ROOT))

    from aobench.cost import CostUnavailable, count_fetches, shader_instructions
    from aobench.definition import AODefinition
    from aobench.errors import UserError
    from aobench.methods import discover
    from aobench.methods.api import make_frame
    from aobench.provenance import gpu, load_average
    from aobench.runtime.gl import (
        check_gl_device,
        create_gl_context,
        gl_renderer,
        is_software_renderer,
        parse_gl_device,
    )
    from aobench.scene import load_scene
    from aobench.timing import choose_clock, median_ci, time_passes

    try:
        device = parse_gl_device(args.gl_device) if args.gl_device is not None else None
        if device is not None:
            check_gl_device(device)
        width, height = (int(v) for v in args.resolution.lower().split("x"))
        ctx = create_gl_context(device_index=device)
    except (UserError, ValueError) as exc:
        print(f"bench_gpu: error: {exc}", file=sys.stderr)
        return 1
    renderer = gl_renderer(ctx)
    software = is_software_renderer(renderer)
    clock = choose_clock("auto", "gl", renderer)
    print(f"renderer: {renderer}; GL {ctx.info.get('GL_VERSION')}; clock: {clock}")
    info = gpu(ctx)
    if info:
        print(f"GPU: {json.dumps(info, sort_keys=True)}")
    if software:
        print(
            "NOTE: these figures are llvmpipe's (Mesa's CPU rasterizer), not a GPU's: a texel fetch there is a "
            "function call, so the times say how the methods run on this CPU, not on graphics hardware."
        )

    registry = discover(entry_points=False)
    scene = load_scene(ROOT / "scenes" / "sphere_on_plane.yaml")
    cam = dataclasses.replace(scene.camera("main"), resolution=(width, height))
    definition = AODefinition(1.0, "linear", "uniform")
    channels = tuple(dict.fromkeys(c for _, name, _ in CASES for c in registry.get(name).channels))
    frame = make_frame(scene, cam, definition, channels, ctx)
    entries = []
    for label, name, params in CASES:
        cls = registry.get(name)
        method = cls()
        resolved = cls.resolve(params, definition)
        entries.append((label, method, resolved, method.prepare(frame, resolved)))
    load_before = load_average()
    times: dict[str, list[float]] = {label: [] for label, *_ in entries}
    try:
        for _ in range(2):  # compile, upload, first calls: discarded
            for _, _, _, p in entries:
                time_passes(ctx, [p], clock)
        start = time.perf_counter()
        rounds = 0
        while rounds < args.repeats and time.perf_counter() - start < args.budget_s:
            k = rounds % len(entries)
            for label, _, _, p in entries[k:] + entries[:k]:
                times[label].append(time_passes(ctx, [p], clock))
            rounds += 1
    finally:
        for *_, p in entries:
            p.release()
    load_after = load_average()
    print(
        f"{width} x {height}, sphere_on_plane main; {rounds} rounds; load average {load_before:.2f} -> {load_after:.2f}"
    )
    header = f"{'method':<10}{'median ms':>11}{'95% interval':>20}{'IQR':>9}{'min':>9}{'outliers':>9}"
    print(header + f"{'fetches/px':>12}{'max':>6}{'depth/px':>10}{'SPIR-V instr':>14}")
    for label, method, resolved, _ in entries:
        t = times[label]
        lo, hi = median_ci(t)
        q = statistics.quantiles(t, n=4, method="inclusive") if len(t) > 1 else [t[0]] * 3
        counts = count_fetches(method, frame, resolved)
        try:
            source = method.shader_source(method.source_dir() / method.shader, method.defines(frame, resolved))
            instructions = str(shader_instructions(source)[0])
        except CostUnavailable:
            instructions = "n/a"
        print(
            f"{label:<10}{statistics.median(t):>11.3f}{f'[{lo:.3f}, {hi:.3f}]':>20}{q[2] - q[0]:>9.3f}{min(t):>9.3f}"
            f"{tukey_outliers(t):>9}{counts.mean():>12.1f}{counts.max():>6.0f}{counts.mean('u_view_depth'):>10.1f}"
            f"{instructions:>14}"
        )
    frame.release()
    if software:
        print(
            "(llvmpipe figures: run this on a GPU machine for the GPU's; these settings' fetch counts are the "
            "same there: at most 32 steps, both shader variants fetch alike)"
        )
    return 0


if __name__ == "__main__":
    sys.exit(main())
