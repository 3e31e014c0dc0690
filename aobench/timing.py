"""The timing protocol (docs/timing.md, "Timing"): which clock, how many repeats, and how sure we are.

Each timed task runs ``repeats`` timed repetitions after its warm-up, then keeps repeating until
the 95% bootstrap interval of the median is narrower than ``rel_ci`` of the median on each side,
or ``max_repeats`` is reached. Just before it, the worker times a fixed calibration kernel (the
same GL draw every time) and reads the load average, so contention shows as a number beside
each time instead of as unexplained drift. :func:`timed_loop` is that protocol, the one loop the
worker, `aobench render` and the benchmarks time with.
"""

from __future__ import annotations

import contextlib
import statistics
import sys
import time
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

# The protocol's defaults, read by the experiment schema (``timing:``), the task and the report:
# warm-up runs discarded (the first compiles the shader), timed repeats at least, at most, and the
# interval's half-width relative to the median at which the repeats stop.
DEFAULT_WARMUP = 1
DEFAULT_REPEATS = 5
DEFAULT_MAX_REPEATS = 30
DEFAULT_REL_CI = 0.05

BOOTSTRAP_RESAMPLES = 2000
BOOTSTRAP_SEED = 20081  # fixed: the same times give the same interval


def choose_clock(requested: str, backend: str, renderer: str) -> str:
    """On a real GPU, GL timer queries; on a software rasterizer (llvmpipe) they do not measure
    draws, so the wall clock around ctx.finish(); Mitsuba work: the wall clock."""
    if backend != "gl":
        return "wall"
    if requested != "auto":
        return requested
    software = any(name in renderer.lower() for name in ("llvmpipe", "softpipe", "swrast"))
    return "wall_finish" if software else "gl_query"


def median_ci(times_ms: list[float], level: float = 0.95) -> tuple[float, float]:
    """The percentile-bootstrap interval of the median (Efron and Tibshirani 1993, ch. 13)."""
    a = np.asarray(times_ms, dtype=np.float64)
    if a.size < 2:
        return float(a[0]), float(a[0])
    rng = np.random.default_rng(BOOTSTRAP_SEED)
    medians = np.median(a[rng.integers(0, a.size, (BOOTSTRAP_RESAMPLES, a.size))], axis=1)
    tail = (1.0 - level) / 2.0 * 100.0
    lo, hi = np.percentile(medians, [tail, 100.0 - tail])
    return float(lo), float(hi)


def converged(times_ms: list[float], rel_ci: float) -> bool:
    """Whether the interval of the median lies within ``rel_ci`` of the median on both sides."""
    if len(times_ms) < 2:
        return False
    median = statistics.median(times_ms)
    lo, hi = median_ci(times_ms)
    return median - lo <= rel_ci * median and hi - median <= rel_ci * median


def adaptive_times(measure: Callable[[], float], repeats: int, max_repeats: int, rel_ci: float) -> list[float]:
    """``repeats`` timings of ``measure``, then more, one at a time, until :func:`converged` or
    ``max_repeats`` timings."""
    times = [measure() for _ in range(repeats)]
    while len(times) < max_repeats and not converged(times, rel_ci):
        times.append(measure())
    return times


def timing_stats(times_ms: list[float]) -> dict[str, float | int]:
    """Median, IQR, minimum, the median's 95% interval and the count of ``times_ms``."""
    q = statistics.quantiles(times_ms, n=4, method="inclusive") if len(times_ms) > 1 else [times_ms[0]] * 3
    lo, hi = median_ci(times_ms)
    return {
        "time_ms_median": statistics.median(times_ms),
        "time_ms_iqr": q[2] - q[0],
        "time_ms_min": min(times_ms),
        "time_ms_ci_low": lo,
        "time_ms_ci_high": hi,
        "repeats": len(times_ms),
    }


# A fixed amount of per-pixel arithmetic at a fixed resolution: on llvmpipe it runs on the CPU
# cores that GL methods use, so it slows down exactly when they would.
_CALIBRATION_SHADER = """#version 430
#define CALIBRATION_ITERATIONS {iterations}
out float value;
void main() {
    vec2 p = gl_FragCoord.xy * 0.001;
    float s = 0.0;
    for (int i = 0; i < CALIBRATION_ITERATIONS; ++i) {
        p = vec2(sin(p.x * 1.3 + p.y), cos(p.y * 0.7 - p.x));
        s += p.x * p.y;
    }
    value = s;
}
"""
_CALIBRATION_VERTEX = """#version 430
void main() {
    vec2 p = vec2(float((gl_VertexID << 1) & 2), float(gl_VertexID & 2));
    gl_Position = vec4(p * 2.0 - 1.0, 0.0, 1.0);
}
"""
# 256 x 256 pixels of 96 iterations: about 20 ms on llvmpipe on this project's 2-core machine at a
# load average below 2 (64 iterations: 14 ms). Long enough to span several scheduler time slices, so
# one task's reading is the machine's speed and not the jitter of waking llvmpipe's threads (a
# 128 x 128, 32-iteration kernel took about 3 ms, and its readings over a quiet run spread by 1.6x).
CALIBRATION_SIZE = (256, 256)
CALIBRATION_ITERATIONS = 96

# Above this spread of the kernel's times over a run, the run's timings are flagged unreliable.
CALIBRATION_SPREAD_LIMIT = 0.10


def calibration_spread(times_ms) -> float:
    """(p90 - p10) / median of the calibration kernel's times over a run's tasks (linear
    percentiles): robust to a few tasks that a single preemption slowed down, which the range
    (max - min) is not, while a machine whose speed changed for more than a tenth of the run
    still widens it."""
    a = np.asarray(times_ms, dtype=np.float64)
    median = float(np.median(a)) if a.size else 0.0
    if median <= 0:
        return float("nan")
    p10, p90 = np.percentile(a, [10.0, 90.0])
    return float(p90 - p10) / median


class CalibrationKernel:
    """The calibration kernel: one fixed full-screen draw, timed by the wall clock around finish."""

    def __init__(self, ctx) -> None:
        self.ctx = ctx
        self.program = ctx.program(
            vertex_shader=_CALIBRATION_VERTEX,
            fragment_shader=_CALIBRATION_SHADER.replace("{iterations}", str(CALIBRATION_ITERATIONS)),
        )
        self.target = ctx.texture(CALIBRATION_SIZE, 1, dtype="f4")
        self.fbo = ctx.framebuffer(color_attachments=[self.target])
        self.vao = ctx.vertex_array(self.program, [])
        self._draw()  # compiles on first use: not timed

    def _draw(self) -> float:
        t0 = time.perf_counter()
        self.fbo.use()
        self.ctx.viewport = (0, 0, *CALIBRATION_SIZE)
        self.vao.render(vertices=3)
        self.ctx.finish()
        return (time.perf_counter() - t0) * 1e3

    def time_ms(self) -> float:
        """One draw, in ms (long enough on its own; :func:`calibration_spread` discounts outliers)."""
        return self._draw()


# ---------------------------------------------------------------- the timed loop
#
# The one loop every timed figure of aobench comes from: the worker's runs (`aobench run`),
# `aobench render` and the benchmarks (benchmarks/bench_methods.py). Timing them by different
# loops made the same method's time depend on the verb that measured it (docs/timing.md).


def time_passes(ctx, passes, clock: str) -> float:
    """One timed execution of ``passes`` (prepared passes: ``execute``, ``finish``) in order, in ms.

    ``gl_query``: a GL timer query around the draws; otherwise (``wall_finish``, ``wall``) the wall
    clock from the first ``execute`` to the last pass's ``finish`` (choose_clock says which)."""
    if clock == "gl_query":
        query = ctx.query(time=True)
        with query:
            for p in passes:
                p.execute()
        passes[-1].finish()
        return query.elapsed / 1e6
    t0 = time.perf_counter()
    for p in passes:
        p.execute()
    passes[-1].finish()
    return (time.perf_counter() - t0) * 1e3


@dataclass(frozen=True)
class LoopTimes:
    """What :func:`timed_loop` measured, in ms; ``load_avg`` and ``calibration_ms`` were read after
    the warm-up, just before the timed runs (``calibration_ms`` NaN without a calibration kernel)."""

    clock: str
    warmup_ms: list[float]
    load_avg: float
    calibration_ms: float
    times_ms: list[float]
    method_times_ms: list[float] = field(default_factory=list)
    post_times_ms: list[float] = field(default_factory=list)

    def stats(self) -> dict[str, float | int]:
        """:func:`timing_stats` of the timed runs."""
        return timing_stats(self.times_ms)


def timed_loop(
    ctx,
    passes,
    clock: str,
    *,
    warmup: int,
    repeats: int,
    max_repeats: int,
    rel_ci: float,
    calibration: CalibrationKernel | None = None,
    split: int | None = None,
) -> LoopTimes:
    """The timing protocol (this module's docstring) on ``passes`` run in order by ``clock``.

    ``warmup`` runs first (the first one compiles and links what the driver left for the first
    draw), untimed for the result; then the load average and one draw of ``calibration``; then,
    when ``split`` cuts ``passes`` into a method and its post passes, each side alone ``repeats``
    times (method first); then every pass together, :func:`adaptive_times` from ``repeats`` up to
    ``max_repeats`` until the median's interval is within ``rel_ci``."""
    from aobench.provenance import load_average

    # the passes are plugin code, whose prints belong on stderr (docs/plugins.md, "What a plugin's
    # code may not do"); redirected once here, the passes' own guards find it done and swap nothing
    # inside the timed region (aobench.methods.api.plugin_output)
    with contextlib.redirect_stdout(sys.stderr):
        warm = [time_passes(ctx, passes, clock) for _ in range(warmup)]
        load = load_average()
        calibration_ms = calibration.time_ms() if calibration is not None else float("nan")
        method_ms: list[float] = []
        post_ms: list[float] = []
        if split is not None and 0 < split < len(passes):
            method_ms = [time_passes(ctx, passes[:split], clock) for _ in range(repeats)]
            post_ms = [time_passes(ctx, passes[split:], clock) for _ in range(repeats)]
        times = adaptive_times(lambda: time_passes(ctx, passes, clock), repeats, max_repeats, rel_ci)
    return LoopTimes(clock, warm, load, calibration_ms, times, method_ms, post_ms)
