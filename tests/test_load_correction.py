"""The load-corrected time (docs/timing.md, "Load-corrected time") and the calibration read at the rate
load changes ("Calibration and load"): the corrected columns of a real tiny run against the formula
computed from the same row's columns, the kernel's readings counted against the rows, the machine's
quiet figure (measured, kept, lowered, missing), and run folders written before the columns."""

from __future__ import annotations

import json
import math
import shutil

import numpy as np
import pandas as pd
import pytest

import aobench
from aobench.errors import UserError
from aobench.provenance import machine
from aobench.timing import (
    CALIBRATION_DRAWS,
    CALIBRATION_INTERVAL_ENV,
    QUIET_DRAWS,
    QUIET_FILE_ENV,
    QUIET_LOWER_BY,
    CalibrationKernel,
    CalibrationSchedule,
    MachineQuiet,
    calibration_interval,
    load_corrected,
    quiet_key,
    read_quiet,
    timed_loop,
)
from tests.conftest import SCENES

CORRECTED = ("time_ms_corrected", "time_ms_corrected_ci_low", "time_ms_corrected_ci_high")
NEW_COLUMNS = ("calibration_age_s", "calibration_cost_ms", "calibration_quiet_ms", *CORRECTED)


def _spec(tmp_path) -> dict:
    """The smallest real run: two views at 32 x 24, HBAO and SSAO (experiments/smoke.yaml's)."""
    return {
        "name": "load",
        "scenes": [
            {"path": str(SCENES / "groove.yaml"), "resolution": [32, 24]},
            {"path": str(SCENES / "sphere_on_plane.yaml"), "cameras": ["main"], "resolution": [32, 24]},
        ],
        "ao": {"radius": 1.0},
        "reference": {"target_stderr": 0.05, "max_spp": 64},
        "methods": ["hbao", "ssao"],
        "timing": {"warmup": 1, "repeats": 2, "max_repeats": 2},
        "output": str(tmp_path / "out"),
    }


def _run(tmp_path, env: dict[str, str]):
    with pytest.MonkeyPatch.context() as mp:  # the worker process inherits them
        for k, v in env.items():
            mp.setenv(k, v)
        table, run_dir = aobench.run(_spec(tmp_path), progress=False)
    return table, run_dir, json.loads((run_dir / "manifest.json").read_text())


@pytest.fixture(scope="module")
def one_reading(tmp_path_factory):
    """A run whose kernel interval outlasts it (one reading for every row), with its own quiet file."""
    tmp = tmp_path_factory.mktemp("one_reading")
    quiet = tmp / "calibration.json"
    return (*_run(tmp, {QUIET_FILE_ENV: str(quiet), CALIBRATION_INTERVAL_ENV: "3600"}), quiet)


@pytest.fixture(scope="module")
def per_task_no_quiet(tmp_path_factory):
    """A run that reads the kernel before every task (interval 0) on a machine with no quiet figure."""
    tmp = tmp_path_factory.mktemp("per_task")
    return _run(tmp, {QUIET_FILE_ENV: "none", CALIBRATION_INTERVAL_ENV: "0"})


# ---------------------------------------------------------------- the corrected time on a real run


def test_the_corrected_time_is_time_times_quiet_over_calibration(one_reading):
    """Every row of a real run: the corrected median and interval are the raw ones x quiet / the row's
    calibration (recomputed here from the row's own columns), and the quiet figure is the one the
    machine's file holds, named with it in the manifest."""
    table, _run_dir, manifest, quiet_path = one_reading
    assert len(table) == 4 and (table["status"] == "ok").all()
    file = json.loads(quiet_path.read_text())
    ((key, entry),) = file["figures"].items()
    assert entry["source"] == "dedicated" and entry["kernel"] == [256, 256, 96]
    assert key == quiet_key(entry["machine"], entry["renderer"])
    assert entry["machine"] == machine() and entry["renderer"] == table["renderer"].iloc[0]
    assert (table["calibration_quiet_ms"] == entry["quiet_ms"]).all()
    scale = table["calibration_quiet_ms"] / table["calibration_ms"]
    for corrected, raw in zip(CORRECTED, ("time_ms_median", "time_ms_ci_low", "time_ms_ci_high"), strict=True):
        assert np.isfinite(table[corrected]).all()
        np.testing.assert_allclose(table[corrected], table[raw] * scale, rtol=1e-12)
    quiet = manifest["calibration"]["quiet"]
    assert quiet["file"] == str(quiet_path)
    assert quiet["figures"] == [
        {
            "quiet_ms": entry["quiet_ms"],
            "rows": 4,
            "source": "dedicated",
            "measured": entry["measured"],
            "load_avg": entry["load_avg"],
            "renderer": entry["renderer"],
        }
    ]


def test_one_reading_serves_every_row_timed_within_the_interval(one_reading):
    """Interval longer than the run: the kernel was read once (CALIBRATION_DRAWS draws, on the first
    timed row), and every row carries that reading, the later ones older."""
    table, _run_dir, manifest, _quiet = one_reading
    cal = manifest["calibration"]
    assert cal["tasks"] == 4 and cal["readings"] == 1
    assert table["calibration_ms"].nunique() == 1
    assert (table["calibration_cost_ms"] > 0).sum() == 1 and (table["calibration_cost_ms"] == 0).sum() == 3
    first = table["calibration_cost_ms"].idxmax()
    assert table.loc[first, "calibration_cost_ms"] >= CALIBRATION_DRAWS * 0.5 * table.loc[first, "calibration_ms"]
    assert math.isclose(cal["kernel_s"] * 1e3, table["calibration_cost_ms"].sum())
    assert (table["calibration_age_s"] >= 0).all() and table["calibration_age_s"].max() > 0
    assert cal["timed_s"] == pytest.approx(sum(sum(t) for t in table["times_ms"]) / 1e3)


def test_interval_zero_reads_before_every_task_and_no_quiet_figure_is_nan(per_task_no_quiet):
    """``AOBENCH_CALIBRATION_INTERVAL_S=0``: a reading per timed task (the cadence before); with
    ``AOBENCH_CALIBRATION_FILE=none`` there is no quiet figure: the corrected columns are NaN, the rows
    still ok, and the manifest says there was no file."""
    table, _run_dir, manifest = per_task_no_quiet
    assert (table["status"] == "ok").all()
    assert manifest["calibration"]["readings"] == manifest["calibration"]["tasks"] == len(table) == 4
    assert (table["calibration_cost_ms"] > 0).all() and (table["calibration_age_s"] < 1.0).all()
    for column in ("calibration_quiet_ms", *CORRECTED):
        assert table[column].isna().all(), column
    assert manifest["calibration"]["quiet"] == {"file": None, "figures": []}


def test_a_cached_rerun_keeps_each_rows_correction_and_times_nothing(one_reading, tmp_path):
    """Every row cached: the rows carry the corrections made when they were timed (stored with the run),
    and the manifest counts no task and no reading of this run."""
    table, run_dir, _manifest, quiet_path = one_reading
    spec = json.loads((run_dir / "manifest.json").read_text())["experiment_spec"]
    with pytest.MonkeyPatch.context() as mp:
        mp.setenv(QUIET_FILE_ENV, str(quiet_path))
        again, again_dir = aobench.run(spec, progress=False)
    assert again["cache_hit"].all()
    columns = ["task_key", "time_ms_median", "calibration_ms", *NEW_COLUMNS]
    pd.testing.assert_frame_equal(again[columns], table[columns])
    cal = json.loads((again_dir / "manifest.json").read_text())["calibration"]
    assert cal["tasks"] == 0 and cal["quiet"]["figures"][0]["rows"] == 4


def test_a_folder_written_before_the_columns_reads_them_as_missing(one_reading, tmp_path):
    """A run folder of this schema version without the new columns (written before they existed): its
    results.parquet and, for a run that did not finish, its rows.jsonl read with the columns NaN."""
    _table, run_dir, _manifest, _quiet = one_reading
    old = tmp_path / "old"
    shutil.copytree(run_dir, old)
    written = pd.read_parquet(old / "results.parquet")
    written.drop(columns=list(NEW_COLUMNS)).to_parquet(old / "results.parquet", index=False)
    table = aobench.load(old)
    for column in NEW_COLUMNS:
        assert table[column].isna().all(), column
    np.testing.assert_array_equal(table["time_ms_median"], written["time_ms_median"])
    (old / "results.parquet").unlink()
    lines = [json.loads(line) for line in (old / "rows.jsonl").read_text().splitlines()]
    (old / "rows.jsonl").write_text(
        "".join(json.dumps({k: v for k, v in row.items() if k not in NEW_COLUMNS}) + "\n" for row in lines)
    )
    table = aobench.load(old)
    assert len(table) == 4 and all(table[c].isna().all() for c in NEW_COLUMNS)


# ---------------------------------------------------------------- the schedule


class CountingKernel:
    """A kernel that counts its draws; draw i takes ``times[i % len(times)]`` ms."""

    def __init__(self, times=(20.0,)) -> None:
        self.times, self.calls = list(times), 0

    def time_ms(self) -> float:
        self.calls += 1
        return self.times[(self.calls - 1) % len(self.times)]


class FakeClock:
    def __init__(self) -> None:
        self.now = 0.0

    def __call__(self) -> float:
        return self.now


class NoPass:
    def execute(self) -> None:
        pass

    def finish(self) -> None:
        pass


def test_the_kernel_is_read_once_per_interval_not_once_per_row():
    """Twelve timed rows one (fake) second apart, interval 5 s: readings at 0, 5 and 10 s, so the kernel
    is drawn 3 x CALIBRATION_DRAWS times for 12 rows; each row carries the latest reading, aged by its
    distance from it, and only a row that took a reading pays for it."""
    kernel, clock = CountingKernel(), FakeClock()
    schedule = CalibrationSchedule(kernel, interval_s=5.0, clock=clock)
    rows = []
    for second in range(12):
        clock.now = float(second)
        rows.append(
            timed_loop(None, [NoPass()], "wall", warmup=0, repeats=1, max_repeats=1, rel_ci=0.05, calibration=schedule)
        )
    assert kernel.calls == 3 * CALIBRATION_DRAWS and schedule.readings == 3 and schedule.draws == kernel.calls
    assert [r.calibration_age_s for r in rows] == [float(s % 5) for s in range(10)] + [0.0, 1.0]
    assert [r.calibration_cost_ms > 0 for r in rows] == [s % 5 == 0 for s in range(12)]
    assert rows[0].calibration_cost_ms == 20.0 * CALIBRATION_DRAWS


def test_a_reading_is_the_median_of_its_draws():
    """A draw slowed by a preemption (60 ms among 20s) does not move the reading: the median of 3."""
    schedule = CalibrationSchedule(CountingKernel([20.0, 60.0, 21.0]), interval_s=5.0, clock=FakeClock())
    reading, new = schedule.reading()
    assert new and reading.ms == 21.0 and reading.draws_ms == (20.0, 60.0, 21.0)
    assert schedule.reading() == (reading, False)


def test_the_schedule_draws_the_real_kernel(ctx):
    """On the GL kernel: one reading of CALIBRATION_DRAWS real draws, then reused within the interval."""
    kernel = CalibrationKernel(ctx)
    schedule = CalibrationSchedule(kernel, interval_s=3600.0)
    first = [schedule.reading() for _ in range(4)]
    assert first[0][1] and not any(new for _, new in first[1:]) and schedule.draws == CALIBRATION_DRAWS
    assert first[0][0].ms > 0 and all(r is first[0][0] for r, _ in first)


@pytest.mark.parametrize("value", ["-1", "soon", "nan"])
def test_a_bad_interval_is_one_clear_error(monkeypatch, value):
    monkeypatch.setenv(CALIBRATION_INTERVAL_ENV, value)
    with pytest.raises(UserError, match=f"{CALIBRATION_INTERVAL_ENV}='{value}'"):
        calibration_interval()


# ---------------------------------------------------------------- the machine's quiet figure

MACHINE = {"cpu": "test cpu", "cores": 2, "system": "Linux", "python": "3"}


def test_the_quiet_figure_is_measured_once_kept_and_read_back(tmp_path):
    """No figure for this machine: the median of QUIET_DRAWS draws, kept; the next worker reads it and
    draws nothing; another renderer is another machine."""
    path = tmp_path / "cache" / "calibration.json"
    kernel = CountingKernel([float(v) for v in range(10, 10 + QUIET_DRAWS)])
    quiet = MachineQuiet(kernel, MACHINE, "llvmpipe", path)
    assert kernel.calls == QUIET_DRAWS and quiet.ms == float(np.median(range(10, 10 + QUIET_DRAWS)))
    assert quiet.figure is not None and quiet.figure.source == "dedicated"
    again = MachineQuiet(CountingKernel(), MACHINE, "llvmpipe", path)
    assert again.ms == quiet.ms and again.figure == quiet.figure
    other = CountingKernel([5.0])
    assert MachineQuiet(other, MACHINE, "another renderer", path).ms == 5.0 and other.calls == QUIET_DRAWS
    assert len(json.loads(path.read_text())["figures"]) == 2


def test_a_lower_reading_replaces_the_figure_for_later_workers_only(tmp_path):
    """A reading within QUIET_LOWER_BY of the figure leaves it; one further below replaces the kept
    figure (source "lower reading"), while the running worker keeps correcting by the figure it started
    with."""
    path = tmp_path / "calibration.json"
    quiet = MachineQuiet(CountingKernel([30.0]), MACHINE, "llvmpipe", path)
    quiet.observe(30.0 * (1 - QUIET_LOWER_BY) + 0.01, 0.5)
    assert read_quiet(path, quiet.key).ms == 30.0
    quiet.observe(20.0, 0.25)
    kept = read_quiet(path, quiet.key)
    assert kept.ms == 20.0 and kept.source == "lower reading" and kept.load_avg == 0.25
    assert quiet.ms == 30.0
    assert MachineQuiet(CountingKernel(), MACHINE, "llvmpipe", path).ms == 20.0
    (entry,) = json.loads(path.read_text())["figures"].values()
    assert [(e["quiet_ms"], e["source"]) for e in entry["replaced"]] == [(30.0, "dedicated")]


def test_the_manifest_says_how_each_figure_used_was_measured(tmp_path, monkeypatch):
    """Rows corrected by a figure the file has since replaced still find how it was measured (the
    entry keeps what it replaced); a figure the file never held (another node's) is listed with its
    rows alone."""
    from aobench.experiment.record.manifest import quiet_summary

    path = tmp_path / "calibration.json"
    monkeypatch.setenv(QUIET_FILE_ENV, str(path))
    quiet = MachineQuiet(CountingKernel([30.0]), MACHINE, "llvmpipe", path)
    quiet.observe(20.0, 0.25)
    rows = [{"calibration_quiet_ms": 30.0}] * 2 + [{"calibration_quiet_ms": 20.0}, {"calibration_quiet_ms": 11.0}]
    rows += [{"calibration_quiet_ms": math.nan}, {}]
    summary = quiet_summary(rows)
    assert summary["file"] == str(path)
    assert [(f["quiet_ms"], f["rows"], f.get("source")) for f in summary["figures"]] == [
        (11.0, 1, None),
        (20.0, 1, "lower reading"),
        (30.0, 2, "dedicated"),
    ]
    assert summary["figures"][2]["renderer"] == "llvmpipe"


def test_a_damaged_or_unwritable_quiet_file_is_no_crash(tmp_path, capsys):
    """The file is a cache: not JSON, or not a figure, reads as no figure (measured again); a folder that
    cannot be written keeps nothing but the figure is still used, with a warning."""
    path = tmp_path / "calibration.json"
    path.write_text("{not json")
    assert MachineQuiet(CountingKernel([7.0]), MACHINE, "llvmpipe", path).ms == 7.0
    key = quiet_key(MACHINE, "llvmpipe")
    path.write_text(json.dumps({"format": 1, "figures": {key: {"quiet_ms": "fast"}}}))
    assert read_quiet(path, key) is None
    blocker = tmp_path / "file"
    blocker.write_text("")
    quiet = MachineQuiet(CountingKernel([9.0]), MACHINE, "llvmpipe", blocker / "calibration.json")
    assert quiet.ms == 9.0 and "was not kept" in capsys.readouterr().err


def test_no_quiet_figure_or_no_calibration_gives_nan_not_a_crash(tmp_path):
    stats = {"time_ms_median": 2.0, "time_ms_ci_low": 1.5, "time_ms_ci_high": 2.5}
    assert load_corrected(stats, 20.0, 10.0) == {
        "time_ms_corrected": 1.0,
        "time_ms_corrected_ci_low": 0.75,
        "time_ms_corrected_ci_high": 1.25,
        "calibration_quiet_ms": 10.0,
    }
    for calibration, quiet in ((20.0, math.nan), (math.nan, 10.0), (0.0, 10.0)):
        out = load_corrected(stats, calibration, quiet)
        assert all(math.isnan(out[c]) for c in CORRECTED)
    none = MachineQuiet(CountingKernel(), MACHINE, "llvmpipe", None)
    assert none.figure is None and math.isnan(none.ms)
    none.observe(1.0, 0.0)  # nothing to lower, nothing written
