"""The one timed loop (aobench.timing.timed_loop) that the worker, `aobench render` and the benchmarks
time with: its order of work (warm-up, load and calibration, the passes apart, then together) and
its adaptive repeats, on recording fake passes so the test needs no GL."""

from __future__ import annotations

import math

import pytest

from aobench.timing import LoopTimes, converged, time_passes, timed_loop


class FakePass:
    """A prepared pass that records each call in ``log``."""

    def __init__(self, name: str, log: list[str]) -> None:
        self.name, self.log = name, log

    def execute(self) -> None:
        self.log.append(f"{self.name}.execute")

    def finish(self) -> None:
        self.log.append(f"{self.name}.finish")


class FakeCalibration:
    def __init__(self, log: list[str]) -> None:
        self.log = log

    def time_ms(self) -> float:
        self.log.append("calibration")
        return 20.0


def test_time_passes_runs_every_pass_in_order_and_finishes_the_last():
    log: list[str] = []
    t = time_passes(None, [FakePass("a", log), FakePass("b", log)], "wall_finish")
    assert log == ["a.execute", "b.execute", "b.finish"] and t >= 0.0


def test_the_loop_warms_up_reads_the_machine_then_times_apart_and_together():
    log: list[str] = []
    passes = [FakePass("m", log), FakePass("post", log)]
    timed = timed_loop(
        None, passes, "wall", warmup=2, repeats=3, max_repeats=3, rel_ci=0.05, calibration=FakeCalibration(log), split=1
    )
    together = ["m.execute", "post.execute", "post.finish"]
    expected = 2 * together + ["calibration"] + 3 * ["m.execute", "m.finish"]
    expected += 3 * ["post.execute", "post.finish"] + 3 * together
    assert log == expected
    assert isinstance(timed, LoopTimes) and timed.clock == "wall" and timed.calibration_ms == 20.0
    assert len(timed.warmup_ms) == 2 and len(timed.times_ms) == 3
    assert len(timed.method_times_ms) == 3 and len(timed.post_times_ms) == 3
    assert timed.stats()["repeats"] == 3


def test_one_pass_is_not_split_and_no_kernel_means_no_calibration():
    log: list[str] = []
    timed = timed_loop(None, [FakePass("m", log)], "wall", warmup=0, repeats=2, max_repeats=2, rel_ci=0.05, split=1)
    assert log == 2 * ["m.execute", "m.finish"]
    assert timed.method_times_ms == [] and timed.post_times_ms == [] and math.isnan(timed.calibration_ms)


@pytest.mark.parametrize("max_repeats", [4, 40])
def test_the_loop_repeats_adaptively_up_to_max_repeats(monkeypatch, max_repeats):
    """Timings that alternate 1 and 3 ms (a made-up clock) never narrow the interval to 1%: the loop
    runs until ``max_repeats``; equal timings stop it at ``repeats``."""
    times = iter([1.0, 3.0] * 100)
    monkeypatch.setattr("aobench.timing.time_passes", lambda ctx, passes, clock: next(times))
    timed = timed_loop(None, [object()], "wall", warmup=0, repeats=3, max_repeats=max_repeats, rel_ci=0.01)
    assert len(timed.times_ms) == max_repeats and not converged(timed.times_ms, 0.01)
    monkeypatch.setattr("aobench.timing.time_passes", lambda ctx, passes, clock: 2.0)
    timed = timed_loop(None, [object()], "wall", warmup=0, repeats=3, max_repeats=max_repeats, rel_ci=0.01)
    assert timed.times_ms == [2.0, 2.0, 2.0]


def test_render_times_with_the_loop_as_run_does(tmp_path, scene_dir, capsys):
    """`aobench render` reports what the loop measured: the warm-up as the compiling first run, the load
    average and the calibration draw read before the timed runs, the median's interval; --max-repeats
    lets it repeat adaptively as `aobench run` does (at least --repeats, at most --max-repeats)."""
    import json

    import numpy as np

    from aobench.cli import main

    out = tmp_path / "a.npz"
    args = ["render", str(scene_dir / "groove.yaml"), "--method", "hbao", "--resolution", "32", "24"]
    assert main([*args, "--repeats", "2", "--max-repeats", "6", "--rel-ci", "0.5", "--out", str(out)]) == 0
    printed = capsys.readouterr().out
    with np.load(out) as data:
        meta = json.loads(str(data["metadata"]))
    assert 2 <= meta["repeats"] == len(meta["times_ms"]) <= 6
    assert meta["first_time_ms"] > 0 and meta["calibration_ms"] > 0 and meta["load_avg"] >= 0
    assert meta["time_ms_ci_low"] <= meta["time_ms"] <= meta["time_ms_ci_high"]
    assert f"load {meta['load_avg']:.2f}, calibration {meta['calibration_ms']:.1f} ms) -> {out}" in printed
