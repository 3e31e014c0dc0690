"""Benchmark of the ray executor against the local one (prints figures; not a test).

The default experiment run cold (a fresh output folder each) with the local executor and with
Ray (a local instance started by the run) on this machine, side by side, whole-process wall
times. Target: Ray at most 1.3x the local executor's wall time on one 2-core machine.

Run with `make bench` or `python benchmarks/bench_ray.py [--experiment FILE]`.
"""

from __future__ import annotations

import argparse
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent


def cold_run(experiment: Path, executor: str) -> float:
    with tempfile.TemporaryDirectory() as tmp:
        t0 = time.perf_counter()
        subprocess.run(
            [
                sys.executable,
                "-m",
                "aobench",
                "run",
                str(experiment),
                "--out",
                tmp,
                "--no-progress",
                "--executor",
                executor,
                "--no-report",
            ],
            check=True,
            stdout=subprocess.DEVNULL,
            stderr=subprocess.DEVNULL,
        )
        return time.perf_counter() - t0


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--experiment", type=Path, default=ROOT / "experiments" / "default.yaml")
    args = parser.parse_args()
    local = cold_run(args.experiment, "local")
    ray = cold_run(args.experiment, "ray")
    print(
        f"{args.experiment.name}, cold, whole process: local {local:.2f} s, ray {ray:.2f} s, "
        f"ray / local {ray / local:.2f}x (target <= 1.3)"
    )
    return 0


if __name__ == "__main__":
    sys.exit(main())
