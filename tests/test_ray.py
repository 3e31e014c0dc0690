"""The ray executor on a local Ray instance: the same images bit for bit, the same metrics, and
failures as rows, as with the local executor."""

from __future__ import annotations

import json

import numpy as np
import pandas as pd
import pytest

from aobench.experiment import run
from tests.test_runner import _experiment, faulty_experiment

ray = pytest.importorskip("ray", reason="the ray extra is installed by make test")


@pytest.fixture(scope="module")
def local_ray():
    ray.init(num_cpus=2, resources={"aobench_node": 1}, include_dashboard=False, log_to_driver=False)
    yield
    ray.shutdown()


def _images(table, run_dir):
    return {
        key: np.load(run_dir / image)["accessibility"]
        for key, image in zip(table["task_key"], table["image"], strict=True)
    }


def test_ray_gives_the_same_images_and_metrics_as_the_local_executor(tmp_path, local_ray):
    spec = _experiment(tmp_path / "local")
    local, local_dir = run(spec, progress=False)
    spec_ray = {**spec, "output": str(tmp_path / "ray"), "executor": "ray"}  # a fresh store: nothing cached
    remote, remote_dir = run(spec_ray, progress=False)
    assert (local["status"] == "ok").all() and (remote["status"] == "ok").all()
    assert not remote["cache_hit"].any()
    assert list(remote["task_key"]) == list(local["task_key"])  # same plan, same keys, same row order
    a, b = _images(local, local_dir), _images(remote, remote_dir)
    for key in a:
        assert np.array_equal(a[key], b[key], equal_nan=True), key
    metric_cols = ["rmse", "mae", "bias", "psnr", "ssim", "flip", "relmse", "mse_debiased", "noise_floor"]
    pd.testing.assert_frame_equal(remote[metric_cols], local[metric_cols])
    refs = sorted(local_dir.glob("images/*/reference.npz"))
    for ref in refs:
        other = remote_dir / ref.relative_to(local_dir)
        np.testing.assert_array_equal(np.load(ref)["accessibility"], np.load(other)["accessibility"])
    assert json.loads((remote_dir / "manifest.json").read_text())["executor"] == "ray"


def test_ray_worker_faults_become_rows_and_the_run_goes_on(tmp_path, local_ray):
    spec = faulty_experiment(tmp_path, executor="ray")
    table, _ = run(spec, progress=False)
    status = {json.loads(p).get("mode", "hbao"): s for p, s in zip(table["params"], table["status"], strict=True)}
    assert status == {"raise": "failed", "crash": "failed", "hang": "timeout", "ok": "ok", "hbao": "ok"}
    errors = " ".join(str(e) for e in table["error"])
    assert "broken on purpose" in errors and "time limit of 8 s" in errors
    assert "Ray worker died during the task" in errors and "2 attempts" in errors  # retried once, then a row
