"""The hand-made cluster recipe of docs/ray.md, run as written (docs/ray.md, "Recipes"): ``ray start --head``,
``ray start --address`` for a second node, then ``aobench run ... --executor ray --address HEAD:PORT``.
The run must use both nodes and give the local executor's images bit for bit.

Each ``ray start`` runs with ``--block`` in its own process group with its own temporary folder, and
is stopped by a signal to that group: ``ray stop`` would stop every Ray process on the machine,
including other runs' clusters.
"""

from __future__ import annotations

import os
import re
import shutil
import signal
import socket
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
import yaml

pytest.importorskip("ray", reason="the ray extra is installed by make test")

RAY = Path(sys.executable).with_name("ray")
EXPERIMENT = {
    "name": "recipe",
    "scenes": [{"name": "sphere_on_plane", "cameras": ["main"], "resolution": [32, 24]}],
    "reference": {"target_stderr": 0.02, "max_spp": 64},
    "methods": [{"name": "hbao", "params": {"directions": [4, 8], "steps": 4}}, "ssao"],
    # both nodes share this host, so timing there must be allowed (docs/ray.md, "Ray")
    "timing": {"warmup": 0, "repeats": 1, "max_repeats": 1, "shared_host": "allow"},
}


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("", 0))
        return s.getsockname()[1]


def _ray_start(args: list[str], tmp: Path, log: Path) -> subprocess.Popen:
    tmp.mkdir(parents=True, exist_ok=True)
    env = {**os.environ, "TMPDIR": str(tmp)}
    return subprocess.Popen(
        [str(RAY), "start", *args, "--num-cpus", "1", "--block"],
        stdout=log.open("w"),
        stderr=subprocess.STDOUT,
        env=env,
        start_new_session=True,
    )


def _wait_for(log: Path, pattern: str, proc: subprocess.Popen, timeout: float = 120) -> re.Match:
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        found = re.search(pattern, log.read_text())
        if found:
            return found
        if proc.poll() is not None:
            break
        time.sleep(0.5)
    pytest.fail(f"ray start did not print {pattern!r}:\n{log.read_text()[-3000:]}")


def _stop(proc: subprocess.Popen) -> None:
    """SIGTERM to ``ray start --block``, which then stops its node's processes; whatever of its
    process group lingers after that is killed."""
    if proc.poll() is None:
        proc.terminate()
    try:
        proc.wait(timeout=60)
    except subprocess.TimeoutExpired:
        pass
    try:
        os.killpg(proc.pid, signal.SIGKILL)
    except ProcessLookupError:
        pass
    proc.wait(timeout=30)


def _run(tmp_path: Path, out: Path, *args: str) -> Path:
    path = tmp_path / "exp.yaml"
    path.write_text(yaml.safe_dump(EXPERIMENT))
    done = subprocess.run(
        [sys.executable, "-m", "aobench", "run", str(path), "--out", str(out), "--no-progress", "--no-report", *args],
        capture_output=True,
        text=True,
        timeout=600,
    )
    assert done.returncode == 0, done.stderr[-3000:]
    (run_dir,) = [p for p in (out / "recipe").iterdir() if p.name != "latest"]
    return run_dir


@pytest.fixture
def short_tmp():
    """Ray's socket paths must stay under 107 bytes: pytest's tmp_path is too deep for them."""
    path = Path(tempfile.mkdtemp(prefix="aob-ray-"))
    yield path
    shutil.rmtree(path, ignore_errors=True)


def test_the_readme_hand_made_cluster_recipe(tmp_path, short_tmp):
    port = _free_port()
    head = _ray_start(
        ["--head", "--port", str(port), "--include-dashboard", "false", "--temp-dir", str(short_tmp / "h" / "ray")],
        short_tmp / "h",
        tmp_path / "head.log",
    )
    nodes = [head]
    try:
        # the head prints the line the second command of docs/ray.md, "Recipes", is: ray start --address='IP:PORT'
        address = _wait_for(tmp_path / "head.log", r"ray start --address='([^']+)'", head).group(1)
        assert address.endswith(f":{port}")
        _wait_for(tmp_path / "head.log", r"Ray runtime started", head)
        worker = _ray_start(["--address", address], short_tmp / "w", tmp_path / "worker.log")
        nodes.append(worker)
        _wait_for(tmp_path / "worker.log", r"Ray runtime started", worker)

        run_dir = _run(tmp_path, tmp_path / "ray", "--executor", "ray", "--address", address)
        local_dir = _run(tmp_path, tmp_path / "local")
    finally:
        for proc in reversed(nodes):
            _stop(proc)

    table = pd.read_parquet(run_dir / "results.parquet")
    local = pd.read_parquet(local_dir / "results.parquet")
    assert (table["status"] == "ok").all(), table[["method", "error"]]
    assert table["node"].nunique() == 2, table[["method", "node"]]  # both nodes ran tasks
    assert list(table["task_key"]) == list(local["task_key"])
    for mine, theirs in zip(table["image"], local["image"], strict=True):
        a = np.load(run_dir / mine)["accessibility"]
        b = np.load(local_dir / theirs)["accessibility"]
        assert np.array_equal(a, b, equal_nan=True), mine
    pd.testing.assert_frame_equal(table[["rmse", "mae", "bias"]], local[["rmse", "mae", "bias"]])
