"""Benchmark of the ray executor against the local one (prints figures; not a test).

The default experiment run cold (a fresh output folder each) as whole processes, side by side and
interleaved:

1. one host: the local executor against a one-node Ray cluster of this machine joined with
   ``--address`` (private stores, results through the object store: the multi-node code path);
   target: Ray at most 1.1x the local executor's wall time. Also shown: ``--executor ray`` with no
   address, which starts a local instance inside the run (its start-up included);
2. two nodes: a two-node Ray cluster of this machine (its cores split between the nodes, so
   ``timing: {shared_host: allow}``) against the local executor.

Run with `make bench` or `python benchmarks/bench_ray.py [--experiment FILE] [--rounds N]`.
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import yaml

ROOT = Path(__file__).resolve().parent.parent


def copy(experiment: Path, folder: Path, shared_host: bool, quick: bool) -> Path:
    """The experiment with its paths made absolute; ``shared_host``: with ``timing.shared_host:
    allow``; ``quick``: every scene at 128 x 96, the reference at a standard error of 0.01 and each
    swept list cut to its first two values (for a machine too busy for the full experiment)."""
    spec = yaml.safe_load(experiment.read_text())
    base = experiment.parent
    spec["scenes"] = [
        {**s, "path": str((base / s["path"]).resolve())} if isinstance(s, dict) and "path" in s else s
        for s in spec["scenes"]
    ]
    spec["plugin_paths"] = [str((base / p).resolve()) for p in spec.get("plugin_paths", [])]
    if shared_host:
        spec["timing"] = {**spec.get("timing", {}), "shared_host": "allow"}
    if quick:
        spec["scenes"] = [
            {**(s if isinstance(s, dict) else {"name": s}), "resolution": [128, 96]} for s in spec["scenes"]
        ]
        spec["reference"] = {**spec.get("reference", {}), "target_stderr": 0.01}
        for m in spec["methods"]:
            m["params"] = {k: v[:2] if isinstance(v, list) else v for k, v in m.get("params", {}).items()}
    path = folder / f"{'shared-' if shared_host else ''}{experiment.name}"
    path.write_text(yaml.safe_dump(spec, sort_keys=False))
    return path


def cold_run(experiment: Path, executor: str, address: str | None = None) -> tuple[float, dict]:
    """Whole-process wall time of a cold run, and its manifest."""
    with tempfile.TemporaryDirectory() as tmp:
        command = [sys.executable, "-m", "aobench", "run", str(experiment), "--out", tmp]
        command += ["--no-progress", "--no-report", "--executor", executor]
        if address:
            command += ["--address", address]
        env = {k: v for k, v in os.environ.items() if k != "RAY_ADDRESS"}
        t0 = time.perf_counter()
        done = subprocess.run(command, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True, env=env)
        if done.returncode not in (0, 3):  # 3: completed with failure rows (a busy machine's timeouts)
            raise SystemExit(f"{' '.join(command)} failed ({done.returncode}):\n{done.stderr[-2000:]}")
        wall = time.perf_counter() - t0
        (manifest,) = Path(tmp).glob("*/*/manifest.json")
        return wall, json.loads(manifest.read_text())


def cluster(nodes: int):
    from ray.cluster_utils import Cluster

    cpus = os.cpu_count() or 1
    share = max(1, cpus // nodes)
    c = Cluster(initialize_head=True, head_node_args={"num_cpus": share, "include_dashboard": False})
    for _ in range(nodes - 1):
        c.add_node(num_cpus=share)
    c.wait_for_nodes()
    return c


def load() -> str:
    return " ".join(f"{x:.1f}" for x in os.getloadavg())


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--experiment", type=Path, default=ROOT / "experiments" / "default.yaml")
    parser.add_argument("--rounds", type=int, default=1, help="interleaved local/ray pairs per comparison")
    parser.add_argument("--quick", action="store_true", help="a cut-down copy of the experiment (see copy())")
    args = parser.parse_args()
    folder = Path(tempfile.mkdtemp(prefix="bench-ray-"))
    shared = copy(args.experiment, folder, shared_host=True, quick=args.quick)
    args.experiment = copy(args.experiment, folder, shared_host=False, quick=args.quick)
    name = args.experiment.name + (" (--quick)" if args.quick else "")
    print(f"{name}, cold runs, whole process; load average before: {load()}")

    one = cluster(1)
    try:
        local, ray = [], []
        for _ in range(args.rounds):
            local.append(cold_run(args.experiment, "local")[0])
            ray.append(cold_run(args.experiment, "ray", one.address)[0])
        lo, ra = statistics.median(local), statistics.median(ray)
        print(
            f"one host: local {lo:.2f} s, ray (1-node cluster, --address) {ra:.2f} s, ray / local {ra / lo:.2f}x (target <= 1.1)"
        )
        # Ray's fixed cost (importing Ray, joining, asking each node its machine, reserving it, starting
        # its actor): what a one-node cluster adds to the same tasks; docs/ray.md, "What Ray costs"
        print(f"one host: ray's extra wall time {ra - lo:.2f} s (median of {args.rounds} interleaved pairs)")
    finally:
        one.shutdown()
    started, _ = cold_run(args.experiment, "ray")
    print(f"one host: ray with no address (starts a local instance in the run) {started:.2f} s")

    two = cluster(2)
    try:
        local, ray, nodes = [], [], set()
        for _ in range(args.rounds):
            local.append(cold_run(shared, "local")[0])
            wall, manifest = cold_run(shared, "ray", two.address)
            ray.append(wall)
            nodes |= {n["node"] for n in manifest["cluster"]["nodes"] if n.get("actor") or "until" in n}
        lo, ra = statistics.median(local), statistics.median(ray)
        print(
            f"two nodes on this host ({len(nodes)} actors): local {lo:.2f} s, ray {ra:.2f} s, "
            f"ray / local {ra / lo:.2f}x"
        )
    finally:
        two.shutdown()
    shutil.rmtree(folder, ignore_errors=True)
    print(f"load average after: {load()}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
