"""Benchmark of the experiment runner (prints figures; not a test).

1. Runner overhead: the wall time of a cold run of the default experiment (a fresh output
   folder, so nothing is cached; the whole `aobench run` process) divided by the sum of the task
   times the worker measured (G-buffers, references, method runs with their warm-ups and repeats,
   scoring). Target at most 1.15.
2. A fully cached rerun (the same command on the same output folder: every entry read from the
   store, checked and copied into a new run folder) as a fraction of the cold run's wall time, over
   `--rounds` reruns (median and minimum). Target at most 1%.
Every run is `aobench run EXPERIMENT --out DIR --no-report --quiet` as a whole process (imports
included; README, "Set-up"), timed by its wall clock and by its CPU time (user + sys, less sensitive
to other load on the machine); the 1-minute load average is printed before and after each part.
Whether Python may write byte code is printed too: with PYTHONDONTWRITEBYTECODE set and no
__pycache__ in the checkout, every run compiles aobench's modules again.

`--baseline-src DIR`: also time the cached rerun of another source tree's `aobench` package (e.g.
`git archive <commit> aobench methods | tar -x -C DIR`, with `ln -s methods DIR/aobench_methods`),
interleaved with this one, so a speed-up is measured under the same load. The baseline has its own
output folder, filled by one cold run first (its keys may differ from this code's). The report's
time is printed at the end (`aobench report` of the cold run), unless `--no-report`.

Run with `make bench` or `python benchmarks/bench_runner.py [--experiment FILE] [--rounds N]
[--baseline-src DIR] [--no-report]`.
"""

from __future__ import annotations

import argparse
import json
import os
import resource
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import pyarrow.parquet as pq

ROOT = Path(__file__).resolve().parent.parent


def load() -> str:
    return "load average " + ", ".join(f"{x:.2f}" for x in os.getloadavg())


def timed_run(experiment: Path, out: Path, source: Path | None = None) -> tuple[float, float]:
    """(wall s, CPU s) of one `aobench run` process and its workers; ``source``: a folder holding
    another `aobench` package to run instead of this checkout's."""
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    env = {**os.environ, "PYTHONPATH": str(source)} if source is not None else None
    t0 = time.perf_counter()
    # `python -m` puts the working directory first on sys.path, before PYTHONPATH: run from the
    # baseline's folder, or this checkout's aobench/ would shadow it.
    subprocess.run(
        [sys.executable, "-m", "aobench", "run", str(experiment), "--out", str(out), "--no-report", "--quiet"],
        check=True,
        stdout=subprocess.DEVNULL,
        env=env,
        cwd=source if source is not None else ROOT,
    )
    wall = time.perf_counter() - t0
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    return wall, (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)


def latest_run(out: Path) -> Path:
    return sorted(out.glob("*/*/manifest.json"), key=lambda p: p.stat().st_mtime)[-1].parent


def summary(label: str, times: list[tuple[float, float]]) -> str:
    walls, cpus = [w for w, _ in times], [c for _, c in times]
    return (
        f"{label}: wall median {statistics.median(walls):.2f} s (min {min(walls):.2f}), "
        f"CPU median {statistics.median(cpus):.2f} s, over {len(times)} reruns"
    )


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--experiment", type=Path, default=ROOT / "experiments" / "default.yaml")
    parser.add_argument("--rounds", type=int, default=5, help="cached reruns (each of this code and the baseline)")
    parser.add_argument("--baseline-src", type=Path, default=None, help="a folder with another aobench package")
    parser.add_argument("--no-report", action="store_true", help="do not time `aobench report` at the end")
    args = parser.parse_args()
    experiment = args.experiment.resolve()
    baseline = args.baseline_src.resolve() if args.baseline_src is not None else None
    bytecode = "not written (PYTHONDONTWRITEBYTECODE)" if os.environ.get("PYTHONDONTWRITEBYTECODE") else "written"
    print(f"{experiment.name}: {os.cpu_count()} cores; Python byte code {bytecode}")
    with tempfile.TemporaryDirectory() as tmp:
        out, out_baseline = Path(tmp) / "out", Path(tmp) / "baseline"
        print(f"cold run, before: {load()}")
        cold, cold_cpu = timed_run(experiment, out)
        print(f"cold run, after:  {load()}")
        manifest = json.loads((latest_run(out) / "manifest.json").read_text())
        cold_dir = latest_run(out)
        if baseline is not None:
            timed_run(experiment, out_baseline, baseline)  # the baseline's own store
        print(f"cached reruns, before: {load()}")
        reruns: dict[str, list[tuple[float, float]]] = {"this code": []}
        if baseline is not None:
            reruns["baseline"] = []
        for _ in range(args.rounds):
            reruns["this code"].append(timed_run(experiment, out))
            if baseline is not None:
                reruns["baseline"].append(timed_run(experiment, out_baseline, baseline))
        print(f"cached reruns, after:  {load()}")
        cached_dir = latest_run(out)
        hits = all(pq.read_table(cached_dir / "results.parquet", columns=["cache_hit"])["cache_hit"].to_pylist())
        report = None
        if not args.no_report:
            t0 = time.perf_counter()
            subprocess.run(
                [sys.executable, "-m", "aobench", "report", str(cold_dir)],
                check=True,
                stdout=subprocess.DEVNULL,
                cwd=ROOT,
            )
            report = time.perf_counter() - t0
    tasks = manifest["task_time_s"]
    print(f"{manifest['rows']} method runs, {manifest['counts']}")
    print(
        f"cold run: {cold:.2f} s wall, CPU {cold_cpu:.2f} s (whole process); worker task time {tasks:.2f} s; "
        f"overhead {cold / tasks:.3f}x (target <= 1.15)"
    )
    print(summary("cached rerun", reruns["this code"]) + f" (every row from the store: {hits})")
    median = statistics.median(w for w, _ in reruns["this code"])
    print(f"cached / cold: {100 * median / cold:.2f}% by the median, target <= 1%")
    if baseline is not None:
        print(summary("baseline cached rerun", reruns["baseline"]))
        base = statistics.median(w for w, _ in reruns["baseline"])
        base_cpu = statistics.median(c for _, c in reruns["baseline"])
        this_cpu = statistics.median(c for _, c in reruns["this code"])
        print(f"baseline / this code, cached rerun: wall {base / median:.2f}x, CPU {base_cpu / this_cpu:.2f}x")
    if report is not None:
        print(f"(runs with --no-report; writing the report of the cold run: {report:.2f} s, done by default)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
