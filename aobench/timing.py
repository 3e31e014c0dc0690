"""The timing protocol (docs/timing.md, "Timing"): which clock, how many repeats, and how sure we are.

Each timed task runs ``repeats`` timed repetitions after its warm-up, then keeps repeating until
the 95% bootstrap interval of the median is narrower than ``rel_ci`` of the median on each side,
or ``max_repeats`` is reached. Just before it, the worker reads the load average and the latest
reading of a fixed calibration kernel (the same GL draw every time), taken again once it is older
than :data:`CALIBRATION_INTERVAL_S` (:class:`CalibrationSchedule`), so contention shows as a number
beside each time instead of as unexplained drift; the machine's quiet reading of the same kernel
(:class:`QuietFigure`) turns it into a load-corrected time (:func:`load_corrected`; docs/timing.md,
"Load-corrected time"). :func:`timed_loop` is that protocol, the one loop the worker, `aobench
render` and the benchmarks time with.
"""

from __future__ import annotations

import contextlib
import hashlib
import json
import math
import os
import statistics
import sys
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from datetime import datetime, timezone
from pathlib import Path
from typing import Any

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


# ---------------------------------------------------------------- calibration at the rate load changes
#
# Timed before every task, the kernel cost as much as every timed method pass together (20 ms per
# task). Load changes when other processes start or stop, not per task: the kernel is read at most
# every CALIBRATION_INTERVAL_S, interleaved with the timed rows, and each row carries the latest
# reading (docs/timing.md, "Calibration and load"). 5 s is the period at which Linux itself samples
# the run queue for the load average (LOAD_FREQ, kernel/sched/loadavg.c) and costs about 1% of the
# default run (docs/measurements.md, "The load-corrected time and the calibration's cadence"); where
# load changes faster, AOBENCH_CALIBRATION_INTERVAL_S=0 reads it before every task.

CALIBRATION_INTERVAL_S = 5.0
# One reading now stands for every row timed within the interval, so it is the median of a few draws:
# a draw slowed by one preemption no longer decides several rows' corrections.
CALIBRATION_DRAWS = 3
# Overrides CALIBRATION_INTERVAL_S (seconds; 0 reads the kernel before every timed task), for
# benchmarks that compare the cadences (benchmarks/bench_load.py).
CALIBRATION_INTERVAL_ENV = "AOBENCH_CALIBRATION_INTERVAL_S"


def calibration_interval() -> float:
    """:data:`CALIBRATION_INTERVAL_ENV` when set to a number >= 0, else :data:`CALIBRATION_INTERVAL_S`."""
    value = os.environ.get(CALIBRATION_INTERVAL_ENV, "").strip()
    if not value:
        return CALIBRATION_INTERVAL_S
    try:
        interval = float(value)
    except ValueError:
        interval = math.nan
    if not interval >= 0.0:  # NaN fails too
        from aobench.errors import UserError

        raise UserError(f"{CALIBRATION_INTERVAL_ENV}={value!r} is not a number of seconds >= 0")
    return interval


@dataclass(frozen=True)
class CalibrationReading:
    """One reading of the kernel: the median of its draws (ms), the draws, and when it ended
    (the schedule's clock, seconds)."""

    ms: float
    draws_ms: tuple[float, ...]
    at: float


class CalibrationSchedule:
    """The kernel read at most every ``interval_s`` seconds: :meth:`reading` gives the latest reading,
    taking a new one (``draws`` draws, their median) when there is none yet or it is ``interval_s``
    old. ``draws`` counts the kernel's calls, ``readings`` the readings taken."""

    def __init__(
        self,
        kernel,
        interval_s: float | None = None,
        draws: int = CALIBRATION_DRAWS,
        clock: Callable[[], float] = time.perf_counter,
    ) -> None:
        self.kernel = kernel
        self.interval_s = calibration_interval() if interval_s is None else float(interval_s)
        self.draws_per_reading = int(draws)
        self.clock = clock
        self.last: CalibrationReading | None = None
        self.readings = 0
        self.draws = 0

    def reading(self) -> tuple[CalibrationReading, bool]:
        """(the latest reading, whether it was taken by this call)."""
        if self.last is not None and self.clock() - self.last.at < self.interval_s:
            return self.last, False
        draws = tuple(self.kernel.time_ms() for _ in range(self.draws_per_reading))
        self.draws += len(draws)
        self.readings += 1
        self.last = CalibrationReading(statistics.median(draws), draws, self.clock())
        return self.last, True


# ---------------------------------------------------------------- the machine's quiet figure
#
# The load-corrected time is time x quiet / calibration: what the row would have taken on this machine
# when it is quiet, assuming the method slows down by as much as the kernel does (both are llvmpipe
# work on the same cores). The quiet figure belongs to the machine, the GL renderer and the kernel, not
# to an output folder: it lives in a small JSON file in the per-user cache, keyed by their fingerprint
# (docs/timing.md, "Load-corrected time").

QUIET_FILE_ENV = "AOBENCH_CALIBRATION_FILE"  # the file instead of <cache>/calibration.json; "none": no quiet figure
QUIET_FILE_FORMAT = 1
# A dedicated measurement when the file has no figure for this machine: the median of this many
# back-to-back draws, the statistic a reading is (a median of draws), over a longer stretch.
QUIET_DRAWS = 15
# A reading lower than the stored figure by more than this replaces it (the figure was measured under
# load). Half of CALIBRATION_SPREAD_LIMIT: the readings of a run that counts as reliable lie within
# about this of their median, and a smaller margin would walk the figure down to the fastest tail of
# quiet readings, run after run.
QUIET_LOWER_BY = CALIBRATION_SPREAD_LIMIT / 2


def quiet_file() -> Path | None:
    """Where the quiet figures are kept: ``AOBENCH_CALIBRATION_FILE``, else ``calibration.json`` in
    aobench's cache folder (``$AOBENCH_CACHE_DIR``, else ``$XDG_CACHE_HOME/aobench``, else
    ``~/.cache/aobench``; docs/scenes.md); None when the variable says ``none`` (no quiet figure: the
    corrected times are NaN)."""
    value = os.environ.get(QUIET_FILE_ENV, "").strip()
    if value.lower() == "none":
        return None
    if value:
        return Path(value)
    from aobench.scene.meshio import cache_dir

    return cache_dir() / "calibration.json"


def kernel_signature() -> list[int]:
    """What fixes the kernel's work: a change to it makes old quiet figures another kernel's."""
    return [*CALIBRATION_SIZE, CALIBRATION_ITERATIONS]


def quiet_key(machine: dict[str, Any], renderer: str) -> str:
    """The fingerprint a quiet figure is kept under: the machine (aobench.provenance.machine), the GL
    renderer and the kernel, hashed (the entry repeats them in clear)."""
    text = json.dumps({"machine": machine, "renderer": renderer, "kernel": kernel_signature()}, sort_keys=True)
    return hashlib.sha256(text.encode()).hexdigest()[:16]


@dataclass(frozen=True)
class QuietFigure:
    """The kernel's time on a quiet machine (ms), how it was measured (``dedicated``: the median of
    QUIET_DRAWS back-to-back draws; ``lower reading``: a run's reading that undercut the stored figure
    by more than QUIET_LOWER_BY), when (ISO 8601, UTC) and at what 1-minute load average."""

    ms: float
    source: str
    measured: str
    load_avg: float

    FIELDS = ("quiet_ms", "source", "measured", "load_avg")  # an entry's keys for it

    def entry(self) -> dict[str, Any]:
        return dict(zip(self.FIELDS, (self.ms, self.source, self.measured, self.load_avg), strict=True))


def read_quiet_file(path: Path) -> dict[str, Any]:
    """The file's figures by key ({} when it is missing or not a quiet-figure file: it is a cache)."""
    try:
        data = json.loads(Path(path).read_text())
    except (OSError, ValueError):
        return {}
    if not isinstance(data, dict) or data.get("format") != QUIET_FILE_FORMAT:
        return {}
    if not isinstance(data.get("figures"), dict):
        return {}
    return data["figures"]


def read_quiet(path: Path, key: str) -> QuietFigure | None:
    """The figure kept under ``key``, or None (missing, or not a positive finite time)."""
    entry = read_quiet_file(path).get(key)
    if not isinstance(entry, dict):
        return None
    try:
        figure = QuietFigure(
            float(entry["quiet_ms"]), str(entry["source"]), str(entry["measured"]), float(entry["load_avg"])
        )
    except (TypeError, KeyError, ValueError):
        return None
    return figure if math.isfinite(figure.ms) and figure.ms > 0 else None


# Figures a key's entry remembers after they were replaced, so that a run folder's manifest can still
# say how the figure its rows used was measured (aobench/experiment/record/manifest.py quiet_summary).
QUIET_HISTORY = 8


def write_quiet(path: Path, key: str, figure: QuietFigure, machine: dict[str, Any], renderer: str) -> None:
    """Keep ``figure`` under ``key`` (the other keys' figures stay; the one it replaces goes to the
    entry's ``replaced``, the latest QUIET_HISTORY), written atomically."""
    from aobench.fileio import atomic_write

    figures = dict(read_quiet_file(path))
    old = figures.get(key)
    replaced = []
    if isinstance(old, dict):
        earlier = old.get("replaced")
        replaced = [e for e in earlier if isinstance(e, dict)] if isinstance(earlier, list) else []
        replaced = [*replaced, {k: old.get(k) for k in QuietFigure.FIELDS}][-QUIET_HISTORY:]
    figures[key] = {
        **figure.entry(),
        "machine": machine,
        "renderer": renderer,
        "kernel": kernel_signature(),
        "replaced": replaced,
    }
    text = json.dumps({"format": QUIET_FILE_FORMAT, "figures": figures}, indent=1, sort_keys=True) + "\n"
    atomic_write(path, lambda fh: fh.write(text.encode()))


def _now() -> str:
    return datetime.now(timezone.utc).isoformat(timespec="seconds")


class MachineQuiet:
    """The quiet figure a worker corrects its rows by: the file's figure for this machine and renderer,
    else a dedicated measurement made now and kept. ``figure`` stays what it was when the worker
    started, so every row a worker times uses one figure; :meth:`observe` lowers the kept figure for
    later workers when a reading undercuts it by more than QUIET_LOWER_BY (the lowest calibration seen
    on the machine, discounting the scatter of quiet readings). ``figure`` is None without a file
    (``AOBENCH_CALIBRATION_FILE=none``). A file that cannot be written is left as it is (a cache): the
    measured figure is still used."""

    def __init__(self, kernel, machine: dict[str, Any], renderer: str, path: Path | None) -> None:
        """``path``: the quiet-figure file (:func:`quiet_file`), None for none."""
        from aobench.provenance import load_average

        self.path = Path(path) if path is not None else None
        self.key = quiet_key(machine, renderer)
        self.machine, self.renderer = machine, renderer
        self.figure: QuietFigure | None = None
        self.kept: QuietFigure | None = None
        if self.path is None:
            return
        figure = read_quiet(self.path, self.key)
        if figure is None:
            load = load_average()
            draws = [kernel.time_ms() for _ in range(QUIET_DRAWS)]
            figure = QuietFigure(statistics.median(draws), "dedicated", _now(), load)
            self._keep(figure)
            cores = machine.get("cores") or 1
            if load > cores / 2:  # not quiet: say so once, where the figure is made
                print(
                    f"aobench: warning: the quiet calibration figure ({figure.ms:.1f} ms) was measured at load "
                    f"average {load:.2f} on {cores} cores; a later lower reading replaces it "
                    '(docs/timing.md, "Load-corrected time")',
                    file=sys.stderr,
                )
        self.figure = self.kept = figure

    def _keep(self, figure: QuietFigure) -> None:
        if self.path is None:
            return
        try:
            write_quiet(self.path, self.key, figure, self.machine, self.renderer)
        except OSError as exc:
            print(f"aobench: warning: the quiet calibration figure was not kept in {self.path}: {exc}", file=sys.stderr)
        self.kept = figure

    def observe(self, reading_ms: float, load_avg: float) -> None:
        """A new reading of this worker's kernel: kept as the figure when it undercuts the kept one."""
        if self.kept is not None and math.isfinite(reading_ms) and reading_ms < self.kept.ms * (1.0 - QUIET_LOWER_BY):
            self._keep(QuietFigure(reading_ms, "lower reading", _now(), load_avg))

    @property
    def ms(self) -> float:
        """The figure in ms, NaN without one."""
        return self.figure.ms if self.figure is not None else math.nan


def load_corrected(stats: dict[str, float | int], calibration_ms: float, quiet_ms: float) -> dict[str, float]:
    """The load-corrected median and its interval: ``stats`` (:func:`timing_stats`) x quiet /
    calibration, and the quiet figure used; NaN when either figure is missing. The interval is the raw
    one scaled: it does not include the calibration reading's own scatter (docs/timing.md,
    "Load-corrected time")."""
    ok = all(isinstance(v, int | float) and math.isfinite(v) and v > 0 for v in (calibration_ms, quiet_ms))
    scale = quiet_ms / calibration_ms if ok else math.nan
    return {
        "time_ms_corrected": float(stats["time_ms_median"]) * scale,
        "time_ms_corrected_ci_low": float(stats["time_ms_ci_low"]) * scale,
        "time_ms_corrected_ci_high": float(stats["time_ms_ci_high"]) * scale,
        "calibration_quiet_ms": float(quiet_ms),
    }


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
    the warm-up, just before the timed runs (``calibration_ms`` NaN without a calibration kernel).
    ``calibration_age_s``: how long before the timed runs that reading was taken (0 for a kernel read
    by the loop itself); ``calibration_cost_ms``: the kernel's draws this loop made (0 when it reused a
    schedule's reading)."""

    clock: str
    warmup_ms: list[float]
    load_avg: float
    calibration_ms: float
    times_ms: list[float]
    method_times_ms: list[float] = field(default_factory=list)
    post_times_ms: list[float] = field(default_factory=list)
    calibration_age_s: float = math.nan
    calibration_cost_ms: float = 0.0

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
    calibration: CalibrationSchedule | CalibrationKernel | None = None,
    split: int | None = None,
) -> LoopTimes:
    """The timing protocol (this module's docstring) on ``passes`` run in order by ``clock``.

    ``warmup`` runs first (the first one compiles and links what the driver left for the first
    draw), untimed for the result; then the load average and the calibration: a schedule's latest
    reading (taken now when it is stale), or one draw of a kernel; then, when ``split`` cuts
    ``passes`` into a method and its post passes, each side alone ``repeats`` times (method first);
    then every pass together, :func:`adaptive_times` from ``repeats`` up to ``max_repeats`` until the
    median's interval is within ``rel_ci``."""
    from aobench.provenance import load_average

    # the passes are plugin code, whose prints belong on stderr (docs/plugins.md, "What a plugin's
    # code may not do"); redirected once here, the passes' own guards find it done and swap nothing
    # inside the timed region (aobench.methods.api.plugin_output)
    with contextlib.redirect_stdout(sys.stderr):
        warm = [time_passes(ctx, passes, clock) for _ in range(warmup)]
        load = load_average()
        calibration_ms, age_s, cost_ms = _calibrate(calibration)
        method_ms: list[float] = []
        post_ms: list[float] = []
        if split is not None and 0 < split < len(passes):
            method_ms = [time_passes(ctx, passes[:split], clock) for _ in range(repeats)]
            post_ms = [time_passes(ctx, passes[split:], clock) for _ in range(repeats)]
        times = adaptive_times(lambda: time_passes(ctx, passes, clock), repeats, max_repeats, rel_ci)
    return LoopTimes(clock, warm, load, calibration_ms, times, method_ms, post_ms, age_s, cost_ms)


def _calibrate(calibration) -> tuple[float, float, float]:
    """(calibration ms, the reading's age in s, the kernel time spent now in ms) of ``calibration``:
    a :class:`CalibrationSchedule`, anything with ``time_ms()`` (read once, now), or None."""
    if calibration is None:
        return math.nan, math.nan, 0.0
    if isinstance(calibration, CalibrationSchedule):
        reading, new = calibration.reading()
        return reading.ms, max(0.0, calibration.clock() - reading.at), sum(reading.draws_ms) if new else 0.0
    ms = calibration.time_ms()
    return ms, 0.0, ms
