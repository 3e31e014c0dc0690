"""Benchmark of the experiment runner (prints figures; not a test).

1. Runner overhead: the wall time of a cold run of the default experiment (a fresh output
   folder, so nothing is cached; the whole `aobench run` process) divided by the sum of the task
   times the worker measured (G-buffers, references, method runs with their warm-ups and repeats,
   scoring). Target at most 1.15.
2. A fully cached rerun's wall time as a fraction of the cold run's. Target at most 5%.
Both runs skip the report (--no-report); its time is printed apart.

Run with `make bench` or `python benchmarks/bench_runner.py [--experiment FILE]`.
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent


def timed_run(experiment: Path, out: Path) -> tuple[float, dict]:
    t0 = time.perf_counter()
    subprocess.run(
        [sys.executable, "-m", "aobench", "run", str(experiment), "--out", str(out), "--no-progress", "--no-report"],
        check=True,
        stdout=subprocess.DEVNULL,
    )
    wall = time.perf_counter() - t0
    manifests = sorted(out.glob("*/*/manifest.json"), key=lambda p: p.stat().st_mtime)
    return wall, json.loads(manifests[-1].read_text())


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--experiment", type=Path, default=ROOT / "experiments" / "default.yaml")
    args = parser.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp) / "out"
        cold, manifest = timed_run(args.experiment, out)
        cached, _ = timed_run(args.experiment, out)
        run_dir = sorted(out.glob("*/*/manifest.json"), key=lambda p: p.stat().st_mtime)[-1].parent
        t0 = time.perf_counter()
        subprocess.run([sys.executable, "-m", "aobench", "report", str(run_dir)], check=True, stdout=subprocess.DEVNULL)
        report = time.perf_counter() - t0
    tasks = manifest["task_time_s"]
    print(f"{args.experiment.name}: {manifest['rows']} method runs, {manifest['counts']}")
    print(
        f"cold run: {cold:.2f} s wall (whole process); worker task time {tasks:.2f} s; "
        f"overhead {cold / tasks:.3f}x (target <= 1.15)"
    )
    print(f"cached rerun: {cached:.2f} s wall, {100 * cached / cold:.1f}% of the cold run (target <= 5%)")
    print(f"(both runs with --no-report; writing the report of the run: {report:.2f} s, done by default after a run)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
