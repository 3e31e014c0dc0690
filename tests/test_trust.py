"""Regression tests for results you can trust: a bad run never poisons the cache, views never merge,
names never lead outside the output folder, failures are never reported as success, and a run
stops cleanly (docs/experiments.md, "Experiment files": the cache, execution, the run folder, exit codes)."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
import yaml

from aobench.cli import main
from aobench.experiment import make_plan, run
from aobench.experiment.store import ArtifactStore

ROOT = Path(__file__).resolve().parent.parent
GROOVE = str(ROOT / "scenes" / "groove.yaml")


def _spec(tmp_path: Path, **overrides) -> dict:
    spec = {
        "name": "trust",
        "scenes": [{"path": GROOVE, "resolution": [24, 18]}],
        "reference": {"target_stderr": 0.02, "max_spp": 64},
        "methods": [{"name": "hbao", "params": {"directions": [2, 4]}}],
        "timing": {"warmup": 0, "repeats": 1, "time_limit_s": 60},
        "output": str(tmp_path / "out"),
    }
    spec.update(overrides)
    return spec


def _write(tmp_path: Path, spec: dict, name: str = "exp.yaml") -> Path:
    path = tmp_path / name
    path.write_text(yaml.safe_dump(spec, sort_keys=False))
    return path


WRONG_SHAPE = """
import numpy as np
from aobench.methods import GLScreenMethod, register_method

class WrongShape(GLScreenMethod):
    name = "wrong_shape"
    description = "a constant pass whose read() returns one row too many"
    channels = ("view_depth",)
    shader = "wrong_shape.frag.glsl"

    def prepare(self, frame, params):
        p = super().prepare(frame, params)
        read = p.read
        p.read = lambda: np.pad(read(), ((0, 1), (0, 0)))
        return p

register_method(WrongShape)
"""

CONSTANT_SHADER = """#version 430
#include "screen_pass.glsl"
void main() { out_accessibility = 1.0; }
"""


def _plugin(tmp_path: Path, name: str, source: str) -> Path:
    folder = tmp_path / "plugins" / name
    folder.mkdir(parents=True)
    (folder / "__init__.py").write_text(source)
    (folder / f"{name}.frag.glsl").write_text(CONSTANT_SHADER)
    return tmp_path / "plugins"


# ---------------------------------------------------------------- a bad run never poisons the cache


def test_an_output_that_cannot_be_scored_is_a_failed_row_and_never_cached(tmp_path, capsys):
    plugins = _plugin(tmp_path, "wrong_shape", WRONG_SHAPE)
    spec = _spec(
        tmp_path,
        plugin_paths=[str(plugins)],
        methods=[{"name": "wrong_shape"}, {"name": "hbao", "params": {"directions": 2}}],
    )
    path = _write(tmp_path, spec)
    for _attempt in range(2):  # the second run finds nothing poisoned: the same failed row, no traceback
        assert main(["run", str(path), "--no-progress", "--no-report"]) == 3
        err = capsys.readouterr().err
        assert "Traceback" not in err and "1 of 2 rows failed" in err
        run_dir = max((tmp_path / "out" / "trust").iterdir())
        manifest = json.loads((run_dir / "manifest.json").read_text())
        assert manifest["status"] == "complete" and manifest["failures"] == 1
    plan = make_plan(spec)
    bad = next(j for j in plan.runs if j.method == "wrong_shape")
    assert plan.store.get("run", bad.key) is None and plan.store.get("score", bad.score_key) is None
    import pandas as pd

    table = pd.read_parquet(run_dir / "results.parquet")
    row = table[table["method"] == "wrong_shape"].iloc[0]
    assert row["status"] == "failed" and "returned an image of shape (19, 24)" in row["error"]


# ---------------------------------------------------------------- views never merge


def test_one_scene_at_two_resolutions_is_two_views(tmp_path):
    spec = _spec(
        tmp_path,
        scenes=[{"path": GROOVE, "resolution": [24, 18]}, {"path": GROOVE, "resolution": [32, 24]}],
    )
    table, run_dir = run(spec, progress=False)
    assert set(table["view"]) == {"groove__main__24x18", "groove__main__32x24"}
    for view, shape in (("groove__main__24x18", (18, 24)), ("groove__main__32x24", (24, 32))):
        ref = np.load(run_dir / "images" / view / "reference.npz")
        assert ref["accessibility"].shape == shape
        for image in table.loc[table["view"] == view, "image"]:
            assert np.load(run_dir / image)["accessibility"].shape == shape


def test_two_scene_files_with_one_name_are_refused_naming_both(tmp_path, capsys):
    other = tmp_path / "groove_copy.yaml"
    text = Path(GROOVE).read_text()
    other.write_text(text.replace("opening_deg: 90", "opening_deg: 60"))  # another scene, the same name
    spec = _spec(
        tmp_path, scenes=[{"path": GROOVE, "resolution": [24, 18]}, {"path": str(other), "resolution": [24, 18]}]
    )
    assert main(["run", str(_write(tmp_path, spec)), "--no-progress"]) == 1
    err = capsys.readouterr().err
    assert "scenes[1]" in err and "scenes[0]" in err and "different view" in err and str(other) in err
    assert not (tmp_path / "out" / "trust").exists()


def test_the_same_view_listed_twice_is_refused(tmp_path, capsys):
    spec = _spec(tmp_path, scenes=[{"path": GROOVE, "resolution": [24, 18]}] * 2)
    assert main(["run", str(_write(tmp_path, spec)), "--dry-run"]) == 1
    assert "is already planned by" in capsys.readouterr().err


# ---------------------------------------------------------------- names are not paths


@pytest.mark.parametrize("name", ["..", "."])
def test_an_experiment_named_dot_or_dotdot_is_refused(tmp_path, capsys, name):
    spec = _spec(tmp_path, name=name)
    assert main(["run", str(_write(tmp_path, spec)), "--no-progress"]) == 1
    err = capsys.readouterr().err
    assert "name" in err and "folder name" in err and "Traceback" not in err
    assert not (tmp_path / "out").exists() or not any((tmp_path / "out").iterdir())


def test_the_dry_run_creates_no_store(tmp_path, capsys):
    spec = _spec(tmp_path)
    assert main(["run", str(_write(tmp_path, spec)), "--dry-run"]) == 0
    assert not (tmp_path / "out").exists()


# ---------------------------------------------------------------- failures are failures


def test_a_failed_reference_fails_its_views_rows_visibly(tmp_path, capsys):
    """A reference past its own time limit (reference.time_limit_s, 0.2 s here: a 1024-spp trace of
    a 64x48 view takes seconds) fails every row of its view with the reference's error; exit 3."""
    spec = _spec(
        tmp_path,
        scenes=[{"path": GROOVE, "resolution": [64, 48]}],
        reference={"target_stderr": 1e-4, "max_spp": 1024, "time_limit_s": 0.2},
    )
    path = _write(tmp_path, spec)
    assert main(["run", str(path), "--no-progress", "--no-report"]) == 3
    import pandas as pd

    run_dir = max((tmp_path / "out" / "trust").iterdir())
    table = pd.read_parquet(run_dir / "results.parquet")
    assert (table["status"] == "failed").all() and len(table) == 2
    assert table["error"].str.contains("the view's reference timeout: exceeded the task time limit of 0.2 s").all()
    manifest = json.loads((run_dir / "manifest.json").read_text())
    assert manifest["failures"] == 2 and manifest["reference_failures"] == {
        "groove__main__64x48/reference": table["error"][0]
    }
    assert not (run_dir / "images" / "groove__main__64x48" / "reference.npz").exists()


def test_raising_a_time_limit_recomputes_nothing(tmp_path):
    spec = _spec(tmp_path)
    run(spec, progress=False)
    looser = _spec(
        tmp_path, timing={**spec["timing"], "time_limit_s": 600}, reference={**spec["reference"], "time_limit_s": 7200}
    )
    plan = make_plan(looser)
    assert all(total == cached for total, cached in plan.counts().values())
    table, _ = run(looser, progress=False)
    assert table["cache_hit"].all()


def test_a_row_with_nan_metrics_is_not_ok(tmp_path):
    from aobench.results import row_status

    status, why = row_status({"rmse": float("nan"), "mae": 0.1, "bias": 0.0, "pixels": 0, "nan_count": 0})
    assert status == "failed" and "rmse" in why
    assert row_status({"rmse": 0.1, "mae": 0.1, "bias": 0.0})[0] == "ok"


# ---------------------------------------------------------------- faults of the machine


def test_a_worker_that_cannot_start_is_one_message_with_its_stderr(tmp_path, capsys, monkeypatch):
    """The worker is its own program: a sitecustomize on its PYTHONPATH makes it die at start-up
    (as a missing GL driver would), printing to stderr. The runner's process is not affected."""
    site = tmp_path / "site"
    site.mkdir()
    (site / "sitecustomize.py").write_text(
        "import os, sys\n"
        "if 'aobench.experiment.execute.worker' in sys.orig_argv:\n"
        "    print('no GL driver on this machine (injected)', file=sys.stderr, flush=True)\n"
        "    os._exit(7)\n"
    )
    monkeypatch.setenv("PYTHONPATH", str(site))
    path = _write(tmp_path, _spec(tmp_path))
    assert main(["run", str(path), "--no-progress", "--no-report"]) == 1
    err = capsys.readouterr().err
    assert "the worker process failed to start (exit code 7)" in err and "no GL driver on this machine" in err
    assert "Traceback" not in err and "EOFError" not in err
    run_dir = max((tmp_path / "out" / "trust").iterdir())
    manifest = json.loads((run_dir / "manifest.json").read_text())
    assert manifest["status"] == "failed" and "failed to start" in manifest["error"]


def _start(path: Path, *extra: str) -> subprocess.Popen:
    return subprocess.Popen(
        [sys.executable, "-m", "aobench", "run", str(path), "--no-progress", "--no-report", *extra],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )


def _wait_for_rows(run_root: Path, n: int, timeout_s: float = 120) -> None:
    deadline = time.time() + timeout_s
    while time.time() < deadline:
        rows = list(run_root.glob("*/rows.jsonl"))
        if rows and len(rows[0].read_text().splitlines()) >= n:
            return
        time.sleep(0.05)
    raise AssertionError(f"no {n} rows within {timeout_s} s")


@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM], ids=["SIGINT", "SIGTERM"])
def test_an_interrupted_run_stops_cleanly_and_keeps_its_rows(tmp_path, sig):
    spec = _spec(tmp_path, methods=[{"name": "hbao", "params": {"directions": list(range(1, 33))}}])
    path = _write(tmp_path, spec)
    proc = _start(path)
    _wait_for_rows(tmp_path / "out" / "trust", 2)
    proc.send_signal(sig)
    _out, err = proc.communicate(timeout=60)
    assert proc.returncode == 130, err
    assert "Traceback" not in err and "KeyboardInterrupt" not in err
    assert err.strip().splitlines()[-1].startswith("aobench: error: interrupted:")
    run_dir = next((tmp_path / "out" / "trust").iterdir())
    manifest = json.loads((run_dir / "manifest.json").read_text())
    assert manifest["status"] == "interrupted" and 2 <= manifest["rows"] < 32
    import pandas as pd

    assert len(pd.read_parquet(run_dir / "results.parquet")) == manifest["rows"]


def test_a_second_run_on_a_busy_output_folder_is_refused(tmp_path):
    spec = _spec(tmp_path, methods=[{"name": "hbao", "params": {"directions": list(range(1, 33))}}])
    path = _write(tmp_path, spec)
    first = _start(path)
    _wait_for_rows(tmp_path / "out" / "trust", 1)
    second = _start(path)
    _out, err = second.communicate(timeout=120)
    first.send_signal(signal.SIGINT)
    first.communicate(timeout=60)
    assert second.returncode == 1
    assert "is in use by another aobench run (pid" in err and "Traceback" not in err


def test_store_entries_and_run_folder_images_are_readable_by_others(tmp_path):
    """Files follow the umask (0644 under the usual 022), not tempfile's private 0600."""
    old = os.umask(0o022)
    try:
        table, run_dir = run(_spec(tmp_path), progress=False)
    finally:
        os.umask(old)
    store = ArtifactStore(tmp_path / "out" / ".store")
    files = [*store.root.glob("*/*/*.*"), run_dir / table["image"][0], run_dir / "results.parquet"]
    for f in files:
        assert f.stat().st_mode & 0o777 == 0o644, f


def test_force_recomputes_every_entry_the_run_needs(tmp_path):
    """--force recomputes G-buffers, references, method runs and scores (docs/experiments.md, "Experiment files"):
    after a forced run every entry the plan names was written again, and the rows are the same."""
    spec = _spec(tmp_path)
    first, _ = run(spec, progress=False)
    plan = make_plan(spec)
    keys = [("gbuffer", plan.gbuffers[0].key), ("reference", plan.references[0].key)]
    keys += [(kind, key) for j in plan.runs for kind, key in (("run", j.key), ("score", j.score_key))]
    before = {k: plan.store.get(*k).metadata["created"] for k in keys}
    forced, _ = run(spec, progress=False, force=True)
    after = {k: plan.store.get(*k).metadata["created"] for k in keys}
    assert all(after[k] > before[k] for k in keys), [k for k in keys if after[k] <= before[k]]
    assert not forced["cache_hit"].any()
    assert list(forced["rmse"]) == list(first["rmse"])  # deterministic: the same numbers again
