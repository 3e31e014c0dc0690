"""The report's FLIP on every core (aobench/report/flip.py: one_thread; aobench/report/build.py): with
flip-evaluator's OpenMP held to one thread a forked helper computes maps too, the same bit for bit;
each grid computes its maps once; the queue's first job runs in this process; the per-setting means
of the decomposition table are pandas' own.

Reference values: ``aobench.metrics.flip_map`` called in this process outside the block (the default
thread count), and pandas' ``Series.mean`` per group (aobench/report/decomposition.py computed them
so before)."""

from __future__ import annotations

import os
import time

import numpy as np
import pandas as pd
import pytest

import aobench.metrics
from aobench.report import flip as flip_module
from aobench.report.parallel import run_jobs


def _images(seed: int = 3):
    rng = np.random.default_rng(seed)
    reference = rng.uniform(0.1, 0.9, (24, 32))
    estimate = np.clip(reference + rng.normal(0, 0.08, reference.shape), 0, 1)
    mask = np.ones(reference.shape, bool)
    mask[:4, :6] = False  # background: filled before FLIP, NaN in the map
    return estimate, reference, mask


def _wait(pid: int, seconds: float) -> int | None:
    """The child's exit code, or None (and the child killed) when it has not ended within ``seconds``."""
    end = time.monotonic() + seconds
    while time.monotonic() < end:
        done, status = os.waitpid(pid, os.WNOHANG)
        if done:
            return os.waitstatus_to_exitcode(status)
        time.sleep(0.02)
    os.kill(pid, 9)
    os.waitpid(pid, 0)
    return None


def test_a_forked_helper_computes_flip_within_one_thread(tmp_path):
    """This process has run FLIP on its default threads (its OpenMP pool started) before forking; within
    the block a helper's map is the same bit for bit as this process's, and the thread count is
    restored after it."""
    assert aobench.metrics.flip_available()  # a dependency (pyproject.toml)
    images = _images()
    expected = aobench.metrics.flip_map(*images)  # default threads: the pool is started
    runtime = flip_module._openmp_runtime()
    assert runtime is not None, "flip-evaluator's wheel bundles its libgomp"
    before = runtime.omp_get_max_threads()
    out = tmp_path / "child.npy"
    with flip_module.one_thread() as shared:
        assert shared and runtime.omp_get_max_threads() == 1
        pid = os.fork()
        if pid == 0:
            code = 1
            try:
                np.save(out, aobench.metrics.flip_map(*images))
                code = 0
            finally:
                os._exit(code)
        here = aobench.metrics.flip_map(*images)
        assert _wait(pid, 60) == 0, "the helper's FLIP did not finish"
    assert runtime.omp_get_max_threads() == before
    np.testing.assert_array_equal(here, expected)
    np.testing.assert_array_equal(np.load(out), expected)


def test_an_unwritable_cache_is_said_once_over_the_processes(tmp_path):
    """Within one_thread, this process and a forked helper both failing to write one run folder's cache:
    one of them says so."""
    folder = tmp_path / "run"
    with flip_module.one_thread() as shared:
        assert shared
        read, write = os.pipe()
        pid = os.fork()
        if pid == 0:
            os.close(read)
            os.write(write, b"1" if flip_module._first_to_say(folder) else b"0")
            os._exit(0)
        os.close(write)
        assert _wait(pid, 30) == 0
        child = os.read(read, 1)
        os.close(read)
        here = flip_module._first_to_say(folder)
        assert [child == b"1", here].count(True) == 1
        assert flip_module._first_to_say(tmp_path / "other")  # another run folder is said on its own


def test_each_grid_computes_its_maps_once(monkeypatch):
    """The page's grid and the full one (and --paper's) draw the same maps: FLIP once per cell."""
    from aobench.report.images import Cell, grid_image, grid_maps

    estimate, reference, mask = _images()
    calls = []
    real = aobench.metrics.flip_map
    monkeypatch.setattr(aobench.metrics, "flip_map", lambda *a: calls.append(1) or real(*a))
    maps = grid_maps({"accessibility": reference, "mask": mask}, [Cell("a", estimate), Cell("b", estimate * 0.9)])
    grid_image(maps, "t", "", panels=(0, 1, 3))
    first = list(maps.flips)
    grid_image(maps, "t", "")
    assert len(calls) == 2 and all(a is b for a, b in zip(first, maps.flips, strict=True))
    np.testing.assert_array_equal(maps.flips[1], real(estimate, reference, mask & np.isfinite(estimate)))


def test_the_first_job_runs_here(tmp_path):
    """first_here: jobs[0] is this process's before any helper starts; every job runs once."""

    def writer(i):
        return lambda: (tmp_path / f"{i}.{os.getpid()}").write_text("")

    run_jobs([writer(i) for i in range(12)], workers=2, first_here=True)
    names = sorted(p.name for p in tmp_path.iterdir())
    assert sorted(int(n.split(".")[0]) for n in names) == list(range(12))
    assert f"0.{os.getpid()}" in names


@pytest.mark.parametrize("seed", range(5))
def test_setting_means_are_pandas_means(seed):
    """decomposition._setting_means: each setting's mean per column, NaN left out, first-seen order,
    bit for bit pandas' Series.mean of the group's column."""
    from aobench.report.decomposition import _setting_means

    rng = np.random.default_rng(seed)
    n = 60
    rows = pd.DataFrame(
        {
            "setting": rng.choice(["b", "a", "c", "d"], n),
            "x": rng.random(n) * 10.0 ** rng.uniform(-6, 3, n),
            "y": rng.random(n),
            "z": np.nan,
        }
    )
    rows.loc[rng.random(n) < 0.3, "y"] = np.nan
    expected = rows.groupby("setting", sort=False)[["x", "y", "z"]].agg(lambda c: c.astype(float).mean())
    got = _setting_means(rows, ["x", "y", "z"])
    assert list(got) == list(expected.index)
    for setting, values in got.items():
        np.testing.assert_array_equal(values, expected.loc[setting].to_numpy())
