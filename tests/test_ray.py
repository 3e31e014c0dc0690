"""The ray executor on a two-node Ray cluster (ray.cluster_utils.Cluster, each node with its own
temporary folder): joined through ``--address`` and through ``RAY_ADDRESS``, it gives the local
executor's images bit for bit and its metrics, both nodes run tasks, each worker fills its own store
(no shared filesystem), failures are rows, and a node lost mid-run costs no row.

The nodes of a test cluster share this host, so the experiments say ``timing: {shared_host: allow}``
(docs/ray.md, "Ray").
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
import yaml

from aobench.experiment import run
from tests.test_runner import FAULTY, FAULTY_SHADER

ray = pytest.importorskip("ray", reason="the ray extra is installed by make test")

METRICS = ["rmse", "mae", "bias", "psnr", "ssim", "flip", "relmse", "mse_debiased", "noise_floor"]

# a unit cube as OBJ, so the scene ships a mesh file (named from another folder, ../meshes/)
CUBE_OBJ = "\n".join(
    [
        *(f"v {x} {y} {z}" for x in (-0.5, 0.5) for y in (0, 1) for z in (-0.5, 0.5)),
        "f 1 3 4 2",
        "f 5 6 8 7",
        "f 1 2 6 5",
        "f 3 7 8 4",
        "f 1 5 7 3",
        "f 2 4 8 6",
    ]
)
SCENE = {
    "name": "cube_on_floor",
    "objects": [{"shape": "plane", "size": [8, 8]}, {"shape": "mesh", "path": "../meshes/cube.obj"}],
    "cameras": [{"name": "main", "eye": [2, 2, 3], "target": [0, 0.4, 0], "resolution": [24, 18]}],
}


def _experiment(tmp_path: Path, output: Path, methods=None, timing=None) -> dict:
    scene = tmp_path / "scenes" / "cube.yaml"
    if not scene.exists():
        (tmp_path / "meshes").mkdir(parents=True, exist_ok=True)
        (tmp_path / "meshes" / "cube.obj").write_text(CUBE_OBJ)
        scene.parent.mkdir(parents=True, exist_ok=True)
        scene.write_text(yaml.safe_dump(SCENE))
    return {
        "name": "tiny",
        "scenes": [str(scene)],
        "reference": {"target_stderr": 0.02, "max_spp": 64},
        "methods": methods
        or [
            {"name": "hbao", "params": {"directions": [4, 8], "steps": 4}},
            {"name": "ssao", "params": {"samples": [4, 8]}},
        ],
        "timing": timing or {"warmup": 0, "repeats": 1, "max_repeats": 1, "shared_host": "allow"},
        "output": str(output),
    }


@pytest.fixture(scope="module")
def cluster(tmp_path_factory):
    from ray.cluster_utils import Cluster

    temp = tmp_path_factory.mktemp("ray-nodes")
    (temp / "head").mkdir()
    (temp / "worker").mkdir()
    try:
        c = Cluster(
            initialize_head=True,
            head_node_args={"num_cpus": 1, "include_dashboard": False, "env_vars": {"TMPDIR": str(temp / "head")}},
        )
        c.add_node(num_cpus=1, env_vars={"TMPDIR": str(temp / "worker")})
        c.wait_for_nodes()
    except Exception as exc:  # no Ray here (ports, shared memory): say so instead of failing
        pytest.skip(f"Ray cannot start a two-node cluster here: {type(exc).__name__}: {exc}")
    c.temp = temp
    yield c
    c.shutdown()


@pytest.fixture(scope="module")
def local_run(tmp_path_factory):
    """The same experiment with the local executor: what every Ray run must reproduce."""
    tmp = tmp_path_factory.mktemp("local")
    table, run_dir = run(_experiment(tmp, tmp / "out"), progress=False)
    assert (table["status"] == "ok").all()
    return table, run_dir


def _cli(spec: dict, tmp_path: Path, *args: str, env: dict | None = None) -> subprocess.CompletedProcess:
    path = tmp_path / "exp.yaml"
    path.write_text(yaml.safe_dump(spec))
    return subprocess.run(
        [sys.executable, "-m", "aobench", "run", str(path), "--no-progress", "--no-report", *args],
        capture_output=True,
        text=True,
        env={**os.environ, **(env or {})},
        timeout=600,
    )


def _run_dir(output: Path) -> Path:
    (run_dir,) = [p for p in (output / "tiny").iterdir() if p.name != "latest"]
    return run_dir


def _assert_same_as_local(run_dir: Path, local) -> pd.DataFrame:
    local_table, local_dir = local
    table = pd.read_parquet(run_dir / "results.parquet")
    assert (table["status"] == "ok").all(), table[["method", "error"]]
    assert not table["cache_hit"].any()
    assert list(table["task_key"]) == list(local_table["task_key"])  # same plan, same keys, same order
    for mine, theirs in zip(table["image"], local_table["image"], strict=True):
        a, b = np.load(run_dir / mine)["accessibility"], np.load(local_dir / theirs)["accessibility"]
        assert np.array_equal(a, b, equal_nan=True), mine
    pd.testing.assert_frame_equal(table[METRICS], local_table[METRICS])
    for ref in sorted(local_dir.glob("images/*/reference.npz")):
        other = run_dir / ref.relative_to(local_dir)
        np.testing.assert_array_equal(np.load(ref)["accessibility"], np.load(other)["accessibility"])
    return table


def test_cli_address_runs_on_both_nodes_with_the_local_executors_results(cluster, local_run, tmp_path):
    out = tmp_path / "out"
    done = _cli(_experiment(tmp_path, out), tmp_path, "--executor", "ray", "--address", cluster.address)
    assert done.returncode == 0, done.stderr
    run_dir = _run_dir(out)
    table = _assert_same_as_local(run_dir, local_run)
    manifest = json.loads((run_dir / "manifest.json").read_text())
    nodes = {n["node"] for n in manifest["cluster"]["nodes"]}
    assert len(nodes) == 2 and set(table["node"]) == nodes  # both nodes of the cluster ran tasks
    assert table["host"].notna().all() and table["renderer"].str.contains("llvmpipe").all()
    assert all(json.loads(m)["cores"] >= 1 for m in table["machine"])
    assert "2 Ray nodes, which time each other" in done.stderr  # the shared host is warned about


def test_ray_address_with_no_shared_filesystem_gives_complete_identical_results(cluster, local_run, tmp_path):
    out = tmp_path / "out"
    done = _cli(_experiment(tmp_path, out), tmp_path, "--executor", "ray", env={"RAY_ADDRESS": cluster.address})
    assert done.returncode == 0, done.stderr
    run_dir = _run_dir(out)
    _assert_same_as_local(run_dir, local_run)
    cluster_record = json.loads((run_dir / "manifest.json").read_text())["cluster"]
    assert cluster_record["store"] == "private"
    # each node's worker filled its own store, in its node's temporary folder, not the driver's
    roots = {n["node"]: n["store_root"] for n in cluster_record["nodes"]}
    temps = {str(cluster.temp / "head"), str(cluster.temp / "worker")}
    assert len(set(roots.values())) == 2
    assert {str(Path(r).parents[1]) for r in roots.values()} == temps
    # what the workers stored came back: the driver's store holds every entry the rows read
    from aobench.experiment.store import ArtifactStore

    store = ArtifactStore(out / ".store")
    table = pd.read_parquet(run_dir / "results.parquet")
    assert all(store.get("run", key) is not None for key in table["task_key"])


def test_an_unreachable_address_is_one_message_within_30_s(tmp_path):
    spec = _experiment(tmp_path, tmp_path / "out")
    t0 = time.monotonic()
    done = _cli(spec, tmp_path, "--executor", "ray", "--address", "127.0.0.1:9")  # discard port: nothing listens
    assert time.monotonic() - t0 < 60  # the join is bounded at 30 s; the rest is Python and Ray importing
    assert done.returncode == 1
    assert "no Ray cluster answers at 127.0.0.1:9 (--address)" in done.stderr
    assert "Traceback" not in done.stderr


def test_timing_on_a_shared_host_is_refused_unless_the_experiment_allows_it(cluster, tmp_path):
    spec = _experiment(tmp_path, tmp_path / "out", timing={"warmup": 0, "repeats": 1})  # shared_host: refuse
    done = _cli(spec, tmp_path, "--executor", "ray", "--address", cluster.address)
    assert done.returncode == 1
    assert "runs 2 Ray nodes, which time each other" in done.stderr
    assert "set timing: {shared_host: allow} in the experiment" in done.stderr and "Traceback" not in done.stderr


def test_ray_worker_faults_become_rows_and_the_run_goes_on(cluster, tmp_path):
    folder = tmp_path / "plugins" / "faulty"
    folder.mkdir(parents=True)
    (folder / "__init__.py").write_text(FAULTY)
    (folder / "faulty.frag.glsl").write_text(FAULTY_SHADER)
    spec = _experiment(
        tmp_path,
        tmp_path / "out",
        methods=[{"name": "faulty", "params": {"mode": ["raise", "hang", "crash", "ok"]}}],
        timing={"warmup": 0, "repeats": 1, "max_repeats": 1, "time_limit_s": 8, "shared_host": "allow"},
    )
    spec["plugin_paths"] = [str(tmp_path / "plugins")]  # shipped to the workers by value
    done = _cli(spec, tmp_path, "--executor", "ray", "--address", cluster.address)
    assert done.returncode == 3, done.stderr  # completed, with failure rows
    table = pd.read_parquet(_run_dir(tmp_path / "out") / "results.parquet")
    status = {json.loads(p)["mode"]: s for p, s in zip(table["params"], table["status"], strict=True)}
    assert status == {"raise": "failed", "crash": "failed", "hang": "timeout", "ok": "ok"}
    errors = dict(zip(table["params"].map(lambda p: json.loads(p)["mode"]), table["error"], strict=True))
    assert "broken on purpose" in errors["raise"] and "time limit of 8 s" in errors["hang"]
    assert "Ray worker died during the task" in errors["crash"] and "on 2 actors" in errors["crash"]


SLOW = """
import time
from aobench.methods import GLScreenMethod, Param, register_method

class Slow(GLScreenMethod):
    name = "slow"
    description = "reads 1 everywhere after a second of untimed set-up"
    channels = ("view_depth",)
    shader = "slow.frag.glsl"
    params = (Param("index", int, 0, "tells the tasks apart", range=(0, 1000)),)

    def prepare(self, frame, params):
        time.sleep(1.0)
        return super().prepare(frame, params)

register_method(Slow)
"""


def test_a_node_lost_mid_run_costs_no_row_and_a_node_that_joins_gets_tasks(cluster, tmp_path):
    """Last in this file: it replaces the second node by a third."""
    folder = tmp_path / "plugins" / "slow"
    folder.mkdir(parents=True)
    (folder / "__init__.py").write_text(SLOW)
    (folder / "slow.frag.glsl").write_text(FAULTY_SHADER)
    spec = _experiment(tmp_path, tmp_path / "out", methods=[{"name": "slow", "params": {"index": list(range(40))}}])
    spec["plugin_paths"] = [str(tmp_path / "plugins")]
    path = tmp_path / "exp.yaml"
    path.write_text(yaml.safe_dump(spec))
    command = [sys.executable, "-m", "aobench", "run", str(path), "--no-progress", "--no-report"]
    proc = subprocess.Popen(
        [*command, "--executor", "ray", "--address", cluster.address],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    rows = tmp_path / "out" / "tiny"
    deadline = time.monotonic() + 300
    while not any(f.read_text() for f in rows.glob("*/rows.jsonl")):
        assert proc.poll() is None and time.monotonic() < deadline, "the run ended before a row was written"
        time.sleep(0.2)
    (lost,) = [n for n in cluster.list_all_nodes() if n is not cluster.head_node]
    cluster.remove_node(lost)  # its raylet and its actor go
    joined = cluster.add_node(num_cpus=1, env_vars={"TMPDIR": str(cluster.temp / "worker")})
    _, stderr = proc.communicate(timeout=600)
    assert proc.returncode == 0, stderr
    run_dir = _run_dir(tmp_path / "out")
    table = pd.read_parquet(run_dir / "results.parquet")
    assert len(table) == 40 and (table["status"] == "ok").all() and table["error"].isna().all()
    manifest = json.loads((run_dir / "manifest.json").read_text())
    assert manifest["status"] == "complete" and manifest["failures"] == 0
    records = {n["node"]: n for n in manifest["cluster"]["nodes"]}
    assert records[lost.node_id]["actor"] is False and "until" in records[lost.node_id]  # dropped mid-run
    assert joined.node_id in set(table["node"])  # the node that joined mid-run got an actor and ran tasks
