"""What one horizon sample's arithmetic costs against its texel fetch on this machine's GL (prints figures; not a test).

HBAO 8 x 8's fetches at its own addresses (its shader's jitter, snapped steps and clamp, on bench_methods'
1024 x 768 sphere_on_plane G-buffer; a direction's fetches before its arithmetic, as in hbao.frag.glsl),
each sample then given one piece of per-sample work: nothing but a sum (the fetch-only floor of
bench_methods), a chain of 2, 4 or 8 dependent multiply-adds, one inverse square root, the least a horizon
search needs (the sample's offset, its squared length, the inverse square root that normalises the elevation
and a running maximum: GTAO's search, background and border masks left out) and the least HBAO's per-sample
attenuation needs (Bavoil, Sainz and Dimitrov 2008: W(r_i) (sin h_i - sin h_{i-1}) per rise, so r and sin h
of every sample; the per-direction tangent replaced by the image plane). Each is a fragment pass timed round
by round with the others (the order rotating, first calls discarded); the ratio to the floor is the median
of the per-round ratios with its 95% bootstrap interval (aobench.timing.median_ci), beside min / min(floor),
with the load average before and after. A method within 1.2x of its floor has the per-sample budget of the
work that reads 1.2 here (docs/methods.md, "What one sample costs").

Run with `python benchmarks/bench_sample_cost.py [--rounds N] [--resolution WxH]`.
"""

from __future__ import annotations

import argparse
import dataclasses
import statistics
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent

# HBAO's addressing (methods/hbao/hbao.frag.glsl with its defines), @SAMPLE@ after each depth fetch.
TEMPLATE = """#version 430
#include "screen_pass.glsl"
#include "pcg3d.glsl"
#include "jitter.glsl"
#include "march.glsl"
void main() {
    ivec2 px = ivec2(gl_FragCoord.xy);
    float z = texelFetch(u_view_depth, px, 0).r;
    if (!(z > 0.0) || isinf(z)) {
        out_accessibility = 1.0;
        return;
    }
    float acc = texelFetch(u_view_normal, px, 0).x;
    vec3 ray0 = aob_view_ray(gl_FragCoord.xy);
    vec2 ray_per_px = aob_view_ray_per_px();
    float step_px = min(float(RADIUS) * u_focal_px / z, float(MAX_RADIUS_PX)) / float(STEPS);
    vec2 jitter = aob_jitter(px);
    ivec2 size = ivec2(u_resolution);
    int k = 0;
    do {  // as hbao.frag.glsl: a rolled for loop would run its body once more on llvmpipe
        float theta = 6.28318530717958647692 * (float(k) + jitter.x) / float(DIRECTIONS);
        vec2 dir = vec2(cos(theta), sin(theta));
        vec2 step_vec = floor(dir * (step_px * (0.5 + jitter.y)) + 0.5);
        if (step_vec == vec2(0.0)) step_vec = floor(dir + 0.5);
        float depth[STEPS];  // the direction's fetches before its arithmetic, as hbao.frag.glsl
        for (int j = 0; j < STEPS; ++j) {
            ivec2 texel = ivec2(floor(gl_FragCoord.xy + step_vec * float(j + 1)));
            depth[j] = texelFetch(u_view_depth, clamp(texel, ivec2(0), size - 1), 0).r;
        }
        @DIRECTION@
        for (int j = 0; j < STEPS; ++j) {
            float t = float(j + 1);
            float zs = depth[j];
            @SAMPLE@
        }
        @END@
    } while (++k < DIRECTIONS);
    out_accessibility = acc;
}
"""

# per-direction set-up of the two searches: the slice frame and the on-screen count (aobench/glsl/march.glsl)
_FRAME = (
    "AobMarchFrame frame = aob_march_frame(ray0.xy, step_vec * ray_per_px);"
    " float steps_inside = aob_steps_on_screen(px, step_vec, size).x;"
    " float h = 0.0, occ = 0.0;"
)
_OFFSET = (
    "float dz = z - zs; float d_along = aob_march_along(frame, z, zs, t);"
    " float r2 = d_along * d_along + frame.cross_scale * (dz * dz);"
    " float inv_r = inversesqrt(r2); float s = dz * inv_r;"
)


def _horner(n: int) -> str:
    steps = "".join(f" a = a * zs + {0.5 + 0.01 * i:.2f};" for i in range(n))
    return f"float a = zs;{steps} acc += a;"


WORKS = {
    "fetch only (floor)": ("", "acc += zs;", ""),
    "+ 2 multiply-adds": ("", _horner(2), ""),
    "+ 4 multiply-adds": ("", _horner(4), ""),
    "+ 8 multiply-adds": ("", _horner(8), ""),
    "+ inversesqrt": ("", "acc += inversesqrt(zs);", ""),
    "+ horizon search": (_FRAME, _OFFSET + " h = max(h, s);", "acc += h;"),
    "+ HBAO per-sample W": (
        _FRAME,
        _OFFSET + " float r = r2 * inv_r; float rise = s - h;"
        " bool rises = t <= steps_inside && zs > 0.0 && r < float(RADIUS) && rise > 1e-4;"
        " occ += rises ? (1.0 - r * (1.0 / float(RADIUS))) * rise : 0.0; h = rises ? s : h;",
        "acc += occ;",
    ),
}


def sample_work_method(hbao_cls, work: tuple[str, str, str]):
    """HBAO's class (its parameters, defines and textures) with the shader TEMPLATE filled with ``work``."""
    direction, sample, end = work
    text = TEMPLATE.replace("@DIRECTION@", direction).replace("@SAMPLE@", sample).replace("@END@", end)

    class SampleWork(hbao_cls):
        @classmethod
        def source_dir(klass):
            return hbao_cls.source_dir()

        def shader_source(self, path, defines):
            from aobench.glsl.source import load_shader

            with tempfile.TemporaryDirectory() as tmp:
                shader = Path(tmp) / "sample_work.frag.glsl"
                shader.write_text(text)
                return load_shader(shader, defines)

    return SampleWork()


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--rounds", type=int, default=21)
    parser.add_argument("--resolution", default="1024x768")
    args = parser.parse_args()

    from aobench.definition import AODefinition
    from aobench.methods import discover
    from aobench.methods.api import make_frame
    from aobench.provenance import load_average
    from aobench.runtime import create_gl_context, gl_renderer
    from aobench.scene import load_scene
    from aobench.timing import median_ci

    width, height = (int(v) for v in args.resolution.lower().split("x"))
    ctx = create_gl_context()
    scene = load_scene(ROOT / "scenes" / "sphere_on_plane.yaml")
    cam = dataclasses.replace(scene.camera(), resolution=(width, height))
    frame = make_frame(scene, cam, AODefinition(1.0, "linear", "uniform"), ("view_depth", "view_normal"), ctx)
    hbao = discover(entry_points=False).get("hbao")
    params = {"directions": 8, "steps": 8}
    names = list(WORKS)
    methods = [sample_work_method(hbao, WORKS[n]) for n in names]
    passes = [m.prepare(frame, m.resolve(params, frame.definition)) for m in methods]
    times: list[list[float]] = [[] for _ in passes]
    load_before = load_average()
    try:
        for p in passes:
            p.execute()
            p.finish()
        for r in range(args.rounds):
            for i in [*range(r % len(passes), len(passes)), *range(r % len(passes))]:
                t0 = time.perf_counter()
                passes[i].execute()
                passes[i].finish()
                times[i].append((time.perf_counter() - t0) * 1e3)
    finally:
        for p in passes:
            p.release()
        frame.release()
    load_after = load_average()
    print(f"{width}x{height} sphere_on_plane, {gl_renderer(ctx)}: HBAO 8x8's 64 fetches per pixel, each followed by")
    print(f"{args.rounds} interleaved rounds, load {load_before:.1f}-{load_after:.1f}")
    print(f"{'per-sample work':<24}{'median ms':>10}{'/ floor':>9}{'95% interval':>16}{'min ratio':>11}")
    floor = times[0]
    for name, t in zip(names, times, strict=True):
        ratios = [a / b for a, b in zip(t, floor, strict=True)]
        lo, hi = median_ci(ratios)
        print(
            f"{name:<24}{statistics.median(t):>10.1f}{statistics.median(ratios):>9.2f}"
            f"{f'[{lo:.2f}, {hi:.2f}]':>16}{min(t) / min(floor):>11.2f}"
        )
    return 0


if __name__ == "__main__":
    sys.exit(main())
