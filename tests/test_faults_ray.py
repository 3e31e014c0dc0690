"""Ray faults on a hand-made two-node cluster of this machine, loopback only (docs/ray.md, "Faults"):
``ray start --head`` and ``ray start --address ... --node-ip-address 127.0.0.2``, each ``--block``
in its own process group with its own temporary folder, so a node is killed by a signal to its
group (as tests/test_ray_recipe.py does; ``ray stop`` would stop every Ray process here).

The cases, in the order they run (the last two kill the nodes): two nodes behind two addresses on one
machine; ``--quiet`` and a connection that is refused; a worker node killed mid-run; the head killed
mid-run.
"""

from __future__ import annotations

import json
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

import pandas as pd
import pytest
import yaml

from tests.test_ray import SLOW
from tests.test_ray_recipe import _stop, _wait_for
from tests.test_runner import FAULTY_SHADER

pytest.importorskip("ray", reason="the ray extra is installed by make test")

RAY = Path(sys.executable).with_name("ray")
RAY_LOG_LINE = re.compile(r"\b(INFO|WARNING)\b \S+\.py:\d+ -- ")  # Ray's Python logger's format


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("", 0))
        return s.getsockname()[1]


class _Node:
    def __init__(self, args: list[str], tmp: Path) -> None:
        tmp.mkdir(parents=True, exist_ok=True)
        self.log = tmp / "node.log"
        self.proc = subprocess.Popen(
            [str(RAY), "start", *args, "--num-cpus", "1", "--block"],
            stdout=self.log.open("w"),
            stderr=subprocess.STDOUT,
            env={**os.environ, "TMPDIR": str(tmp)},
            start_new_session=True,
        )
        _wait_for(self.log, r"Ray runtime started", self.proc)

    def kill(self) -> None:
        """SIGKILL to the node's process group: its raylet (and, on the head, the GCS) and workers go at once."""
        try:
            os.killpg(self.proc.pid, signal.SIGKILL)
        except ProcessLookupError:
            pass
        self.proc.wait(timeout=30)


@pytest.fixture(scope="module")
def cluster():
    """A head on 127.0.0.1 and a worker node on 127.0.0.2 (another loopback address of this machine)."""
    root = Path(tempfile.mkdtemp(prefix="aob-fr-"))  # Ray's socket paths must stay under 107 bytes
    port = _free_port()
    address = f"127.0.0.1:{port}"
    nodes: list[_Node] = []
    try:
        nodes.append(_Node(["--head", "--port", str(port), "--node-ip-address", "127.0.0.1",
                            "--include-dashboard", "false", "--temp-dir", str(root / "h" / "ray")], root / "h"))  # fmt: skip
        nodes.append(_Node(["--address", address, "--node-ip-address", "127.0.0.2"], root / "w"))
    except BaseException:
        for node in reversed(nodes):
            _stop(node.proc)
        shutil.rmtree(root, ignore_errors=True)
        raise
    yield {"address": address, "head": nodes[0], "worker": nodes[1], "nodes": nodes, "root": root}
    for node in reversed(nodes):
        _stop(node.proc)
    shutil.rmtree(root, ignore_errors=True)


def _spec(tmp_path: Path, methods=None, **timing) -> Path:
    spec = {
        "name": "faults",
        "scenes": [{"name": "sphere_on_plane", "cameras": ["main"], "resolution": [24, 18]}],
        "reference": {"target_stderr": 0.05, "max_spp": 16},
        "methods": methods or [{"name": "ssao", "params": {"samples": [4, 8]}}],
        "timing": {"warmup": 0, "repeats": 1, "max_repeats": 1, **timing},
    }
    if methods:
        folder = tmp_path / "plugins" / "slow"
        folder.mkdir(parents=True)
        (folder / "__init__.py").write_text(SLOW)
        (folder / "slow.frag.glsl").write_text(FAULTY_SHADER)
        spec["plugin_paths"] = [str(tmp_path / "plugins")]
    path = tmp_path / "exp.yaml"
    path.write_text(yaml.safe_dump(spec))
    return path


def _command(path: Path, out: Path, address: str, *args: str) -> list[str]:
    return [sys.executable, "-m", "aobench", "run", str(path), "--out", str(out), "--no-progress", "--no-report",
            "--executor", "ray", "--address", address, *args]  # fmt: skip


def _cli(path: Path, out: Path, address: str, *args: str) -> subprocess.CompletedProcess:
    return subprocess.run(_command(path, out, address, *args), capture_output=True, text=True, timeout=300)


def _start_then_wait_for_a_row(path: Path, out: Path, address: str, *args: str) -> subprocess.Popen:
    proc = subprocess.Popen(_command(path, out, address, *args), stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            text=True)  # fmt: skip
    deadline = time.monotonic() + 240
    while not any(f.read_text() for f in out.glob("faults/*/rows.jsonl")):
        if proc.poll() is not None or time.monotonic() > deadline:
            proc.kill()
            pytest.fail(f"the run ended before a row was written:\n{proc.communicate()[1][-3000:]}")
        time.sleep(0.2)
    return proc


def test_two_nodes_behind_two_addresses_on_one_machine_share_it_and_a_run_that_never_started_leaves_no_folder(
    cluster, tmp_path
):
    """Two nodes on one machine with different IP addresses: found to share the machine (its boot id,
    aobench/provenance.py machine_identity), so under ``shared_host: refuse`` the run is refused as on
    any shared host, and a run refused before it started leaves no run folder."""
    import ray

    assert not ray.is_initialized()
    out = tmp_path / "out"
    done = _cli(_spec(tmp_path), out, cluster["address"])
    assert done.returncode == 1, done.stderr
    assert re.search(r"the machine at 127\.0\.0\.2 and \S+ runs 2 Ray nodes, which time each other", done.stderr)
    assert "aobench: error: every host of the Ray cluster runs several Ray nodes" in done.stderr
    assert not (out / "faults").exists()  # nothing started: no folder marked failed


def test_quiet_keeps_rays_log_lines_off_stderr_and_a_refused_connection_leaves_no_folder(cluster, tmp_path):
    """Under ``--quiet`` Ray's INFO and WARNING lines do not reach stderr; a connection that is
    refused leaves no run folder (docs/ray.md, "Which cluster")."""
    out = tmp_path / "out"
    refused = _cli(_spec(tmp_path), out, "127.0.0.1:9", "--quiet")  # the discard port: nothing listens
    assert refused.returncode == 1 and "no Ray cluster answers at 127.0.0.1:9" in refused.stderr
    assert not (out / "faults").exists()
    done = _cli(tmp_path / "exp.yaml", out, cluster["address"], "--quiet")
    assert done.returncode == 1  # shared machine, refused (the case above): Ray is joined before that
    assert not RAY_LOG_LINE.search(done.stderr), done.stderr
    loud = _cli(tmp_path / "exp.yaml", out, cluster["address"])  # the same join without --quiet shows them
    assert RAY_LOG_LINE.search(loud.stderr), loud.stderr


def test_a_worker_node_killed_mid_run_is_said_and_recorded_with_the_tasks_that_moved(cluster, tmp_path):
    """After a worker node is killed, the run finishes with no failure rows, stderr names the lost
    node, and the manifest's ``cluster`` records when it was lost and which tasks moved."""
    path = _spec(tmp_path, [{"name": "slow", "params": {"index": list(range(10))}}], shared_host="allow")
    out = tmp_path / "out"
    proc = _start_then_wait_for_a_row(path, out, cluster["address"])
    lost_at = time.time()
    cluster["worker"].kill()
    _, stderr = proc.communicate(timeout=300)
    assert proc.returncode == 0, stderr
    (run_dir,) = [d for d in (out / "faults").iterdir() if d.name != "latest"]
    table = pd.read_parquet(run_dir / "results.parquet")
    assert len(table) == 10 and (table["status"] == "ok").all()
    assert "aobench: ray: node lost: node 127.0.0.2" in stderr, stderr
    manifest = json.loads((run_dir / "manifest.json").read_text())
    (record,) = [n for n in manifest["cluster"]["nodes"] if n["host"] == "127.0.0.2"]
    assert record["actor"] is False and record["alive"] is False and record["lost_at"] >= lost_at
    (event,) = [e for e in manifest["cluster"]["events"] if e["event"] == "node lost"]
    assert event["node"] == record["node"] and event["at"] >= lost_at
    assert all(label.startswith("slow ") for label in event["moved"])  # the tasks it held, handed on


def test_the_head_killed_mid_run_is_aobenchs_message_a_failed_folder_and_the_rows_done(cluster, tmp_path):
    """Killing the head (GCS and raylet) mid-run: aobench's own ``aobench: error:`` line well before
    Ray's core gives up (60 s), the run folder marked failed, and the rows that finished written as
    its results table. (Run after the case above, the head is the cluster's last node.)"""
    path = _spec(tmp_path, [{"name": "slow", "params": {"index": list(range(10))}}], shared_host="allow")
    out = tmp_path / "out"
    proc = _start_then_wait_for_a_row(path, out, cluster["address"])
    t0 = time.monotonic()
    cluster["head"].kill()
    _, stderr = proc.communicate(timeout=120)
    assert time.monotonic() - t0 < 45, stderr  # Ray's own end comes at 60 s
    assert proc.returncode == 1, stderr
    assert "aobench: error: lost the Ray cluster's head" in stderr
    assert "Failed to connect to GCS" not in stderr and "Traceback" not in stderr, stderr
    (run_dir,) = [d for d in (out / "faults").iterdir() if d.name != "latest"]
    manifest = json.loads((run_dir / "manifest.json").read_text())
    assert manifest["status"] == "failed" and "lost the Ray cluster's head" in manifest["error"]
    assert manifest["cluster"]["events"][-1]["event"] == "head lost"
    table = pd.read_parquet(run_dir / "results.parquet")
    logged = [json.loads(line) for line in (run_dir / "rows.jsonl").read_text().splitlines() if line]
    assert 1 <= len(table) == len(logged) < 10 and (table["status"] == "ok").all()
    # the store kept what finished: a local rerun reads those rows back and computes only the rest
    rerun = subprocess.run([sys.executable, "-m", "aobench", "run", str(path), "--out", str(out), "--no-progress",
                            "--no-report", "--executor", "local"], capture_output=True, text=True, timeout=300)  # fmt: skip
    assert rerun.returncode == 0, rerun.stderr
    (again,) = [d for d in (out / "faults").iterdir() if d != run_dir and d.name != "latest"]
    local = pd.read_parquet(again / "results.parquet")
    assert (local["status"] == "ok").all() and set(local[local["cache_hit"]]["task_key"]) == set(table["task_key"])
