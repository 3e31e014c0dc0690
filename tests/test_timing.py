"""The timing protocol (aobench/timing.py): the bootstrap interval of the median, adaptive repeats
driven by a fake clock with injected noise, and the calibration kernel."""

from __future__ import annotations

import numpy as np
import pytest

from aobench.timing import (
    CALIBRATION_ITERATIONS,
    CALIBRATION_SPREAD_LIMIT,
    CalibrationKernel,
    adaptive_times,
    calibration_spread,
    converged,
    median_ci,
    timing_stats,
)


class FakeClock:
    """Times of 2 ms with multiplicative log-normal noise of ``sigma`` (seeded)."""

    def __init__(self, sigma: float, seed: int = 0) -> None:
        self.rng = np.random.default_rng(seed)
        self.sigma = sigma
        self.calls = 0

    def __call__(self) -> float:
        self.calls += 1
        return 2.0 * float(np.exp(self.rng.normal(0.0, self.sigma)))


def test_a_noise_free_clock_stops_at_the_minimum_repeats():
    times = adaptive_times(lambda: 3.0, repeats=5, max_repeats=50, rel_ci=0.05)
    assert times == [3.0] * 5
    assert median_ci(times) == (3.0, 3.0)


@pytest.mark.parametrize("seed", range(5))
def test_adaptive_repeats_stop_at_the_first_narrow_interval(seed):
    """With 10% noise the interval needs more than 5 repeats to be within 5%: the loop stops at the
    first count where it is, and not one earlier."""
    clock = FakeClock(0.10, seed)
    times = adaptive_times(clock, repeats=5, max_repeats=200, rel_ci=0.05)
    assert 5 < len(times) < 200 and clock.calls == len(times)
    assert converged(times, 0.05)
    assert not converged(times[:-1], 0.05)


def test_very_noisy_times_stop_at_max_repeats():
    clock = FakeClock(1.0)
    times = adaptive_times(clock, repeats=3, max_repeats=12, rel_ci=0.01)
    assert len(times) == 12 and not converged(times, 0.01)


def test_the_interval_covers_the_true_median_about_95_percent_of_the_time():
    """Coverage over 300 seeded samples of 25 log-normal times (true median exp(0) * 2 = 2): the
    percentile bootstrap's coverage for the median at n = 25 is close to nominal; a band of
    0.90-0.985 fails an interval of the wrong width (a 68% one covers ~70%, a 99.9% one ~100%)."""
    rng = np.random.default_rng(7)
    hits = 0
    for _ in range(300):
        times = list(2.0 * np.exp(rng.normal(0.0, 0.2, 25)))
        lo, hi = median_ci(times)
        hits += lo <= 2.0 <= hi
    assert 0.90 <= hits / 300 <= 0.985


def test_timing_stats_report_the_interval_and_the_count():
    stats = timing_stats([1.0, 2.0, 3.0, 4.0, 100.0])
    assert stats["time_ms_median"] == 3.0 and stats["repeats"] == 5 and stats["time_ms_min"] == 1.0
    assert stats["time_ms_ci_low"] <= 3.0 <= stats["time_ms_ci_high"]


def test_the_calibration_kernel_compiles_and_times_a_draw(ctx):
    kernel = CalibrationKernel(ctx)
    t = kernel.time_ms()
    assert np.isfinite(t) and t > 0.0
    # it draws what its shader says: pixel (0, 0) holds the closed-form value of the loop at p = (0.0005, 0.0005)
    p, s = np.array([0.0005, 0.0005]), 0.0
    for _ in range(CALIBRATION_ITERATIONS):
        p = np.array([np.sin(p[0] * 1.3 + p[1]), np.cos(p[1] * 0.7 - p[0])])
        s += p[0] * p[1]
    drawn = np.frombuffer(kernel.target.read(), dtype=np.float32).reshape(256, 256)
    assert drawn[0, 0] == pytest.approx(s, rel=1e-4)


def test_calibration_spread_is_the_p10_to_p90_range_over_the_median():
    # 1..11 ms: with linear percentiles p10 = 2, p90 = 10 and the median 6 (closed form), so 8 / 6
    assert calibration_spread(np.arange(1.0, 12.0)) == pytest.approx(8.0 / 6.0)


def test_an_idle_machine_passes_and_a_busy_one_is_flagged():
    """Idle: 200 tasks of 20 ms with 1% noise and three preempted tasks at 3x: the range would be
    200%, the robust spread stays under the limit. Busy: the last third of the run at 1.5x (another
    job started): flagged."""
    rng = np.random.default_rng(7)
    idle = 20.0 * np.exp(rng.normal(0.0, 0.01, 200))
    idle[[10, 90, 150]] *= 3.0
    assert (idle.max() - idle.min()) / np.median(idle) > 1.5
    assert calibration_spread(idle) < CALIBRATION_SPREAD_LIMIT
    busy = idle.copy()
    busy[-70:] *= 1.5
    assert calibration_spread(busy) > CALIBRATION_SPREAD_LIMIT


# ---------------------------------------------------------------- parameters without effect


@pytest.mark.parametrize("method", ["hbao", "gtao", "vbao"])
def test_a_seed_without_jitter_changes_nothing_so_it_is_planned_once(tmp_path, ctx, method):
    """The declaration (seed unused_when jitter none) is checked against the shader: two seeds with
    jitter none render bit-identical images; so a plan sweeping both seeds and both jitter modes
    has 3 runs per view, not 4 (the jittered ones differ by seed)."""
    import dataclasses

    from aobench.definition import AODefinition
    from aobench.experiment import make_plan
    from aobench.methods import discover, render
    from aobench.methods.api import make_frame
    from aobench.scene import load_scene
    from tests.conftest import SCENES

    cls = discover([]).get(method)
    scene = load_scene(SCENES / "groove.yaml")
    cam = dataclasses.replace(scene.cameras[0], resolution=(32, 24))
    frame = make_frame(scene, cam, AODefinition(), cls.channels, ctx)
    try:
        images = {
            (jitter, seed): render(cls(), frame, {"jitter": jitter, "seed": seed})
            for jitter in ("none", "hash")
            for seed in (0, 1)
        }
    finally:
        frame.release()
    np.testing.assert_array_equal(images[("none", 0)], images[("none", 1)])
    assert not np.array_equal(images[("hash", 0)], images[("hash", 1)], equal_nan=True)
    spec = {
        "name": "collapse",
        "scenes": [{"path": str(SCENES / "groove.yaml"), "resolution": [32, 24]}],
        "methods": [{"name": method, "params": {"jitter": ["none", "hash"], "seed": [0, 1]}}],
        "output": str(tmp_path / "out"),
    }
    plan = make_plan(spec)
    assert sorted((j.params["jitter"], j.params["seed"]) for j in plan.runs) == [("hash", 0), ("hash", 1), ("none", 0)]


def test_the_manifest_summary_counts_only_fresh_tasks():
    """Cached rows were timed by an earlier run: left out. Values hand-picked: fresh 1..11 ms
    (spread 8/6 as above, unreliable), a cached 1000 ms row that would change every number, and a
    fresh row without a calibration (NaN), which is not a timing."""
    from aobench.experiment.record.manifest import calibration_summary

    rows = [{"calibration_ms": float(v), "cache_hit": False} for v in np.arange(1.0, 12.0)]
    rows += [{"calibration_ms": 1000.0, "cache_hit": True}, {"calibration_ms": float("nan"), "cache_hit": False}]
    summary = calibration_summary(rows)
    assert summary["tasks"] == 11 and summary["median_ms"] == 6.0
    assert (summary["min_ms"], summary["max_ms"], summary["p10_ms"], summary["p90_ms"]) == (1.0, 11.0, 2.0, 10.0)
    assert summary["spread"] == pytest.approx(8.0 / 6.0) and summary["unreliable"] is True
