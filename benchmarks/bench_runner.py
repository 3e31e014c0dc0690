"""Benchmark of the experiment runner (prints figures; not a test).

1. Runner overhead: the wall time of a cold run of the default experiment (a fresh output
   folder, so nothing is cached; the whole `aobench run` process) divided by the sum of the task
   times the worker measured (G-buffers, references, method runs with their warm-ups and repeats,
   scoring). Target at most 1.15.
2. A fully cached rerun (the same command on the same output folder) as a fraction of the cold
   run's wall time, over `--rounds` reruns (median and minimum). Target at most 1%. Two kinds,
   interleaved: replayed (the default: the run's replay record checked and its entries copied,
   docs/experiments.md, "A cached rerun is replayed") and planned (the record removed before each rerun, so the
   experiment is planned and every entry read from the store, checked and copied; the rerun writes
   the record again). Each rerun's manifest is checked to say which it was.
Every run is `aobench run EXPERIMENT --out DIR --no-report --quiet` as a whole process (imports
included; docs/measurements.md, "The default experiment: a cold run and its cached reruns"), timed by its wall clock and by its CPU time (user + sys,
less sensitive to other load on the machine); the 1-minute load average is printed before and after
each part. Python's byte code: where PYTHONDONTWRITEBYTECODE is set (and the checkout has no
__pycache__), every run compiles the modules it imports again, so the reruns are timed both as the
environment has it and with byte code kept under a temporary PYTHONPYCACHEPREFIX (what a Python
without that variable does after its first run), interleaved.

`--baseline-src DIR`: also time the cached rerun of another source tree's `aobench` package (e.g.
`git archive <commit> aobench methods scenes | tar -x -C DIR`, with `ln -s methods DIR/aobench_methods`;
its shipped scenes are found beside its package),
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
import shutil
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


def timed_run(
    experiment: Path, out: Path, source: Path | None, env: dict[str, str], planned: bool = False
) -> tuple[float, float]:
    """(wall s, CPU s) of one `aobench run` process and its workers; ``source``: a folder holding
    another `aobench` package to run instead of this checkout's; ``planned``: the replay record
    removed first (untimed), so a cached rerun is planned."""
    if planned:
        shutil.rmtree(out / ".store" / "replay", ignore_errors=True)
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    env = {**env, "PYTHONPATH": str(source)} if source is not None else env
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


def all_cached(out: Path) -> bool:
    """Whether every row of the latest run folder under ``out`` was read from the store."""
    return all(pq.read_table(latest_run(out) / "results.parquet", columns=["cache_hit"])["cache_hit"].to_pylist())


def median(times: list[tuple[float, float]], which: int = 0) -> float:
    return statistics.median(t[which] for t in times)


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--experiment", type=Path, default=ROOT / "experiments" / "default.yaml")
    parser.add_argument("--rounds", type=int, default=5, help="cached reruns of each kind")
    parser.add_argument("--baseline-src", type=Path, default=None, help="a folder with another aobench package")
    parser.add_argument("--no-report", action="store_true", help="do not time `aobench report` at the end")
    args = parser.parse_args()
    experiment = args.experiment.resolve()
    sources = {"this code": None}
    if args.baseline_src is not None:
        sources["baseline"] = args.baseline_src.resolve()
    print(f"{experiment.name}: {os.cpu_count()} cores")
    with tempfile.TemporaryDirectory() as tmp:
        envs = {"byte code as here": dict(os.environ)}
        if os.environ.get("PYTHONDONTWRITEBYTECODE"):
            envs["byte code kept"] = {
                **{k: v for k, v in os.environ.items() if k != "PYTHONDONTWRITEBYTECODE"},
                "PYTHONPYCACHEPREFIX": str(Path(tmp) / "pycache"),
            }
            print("PYTHONDONTWRITEBYTECODE is set: reruns timed with it, and with byte code kept in a temporary folder")
        outs = {label: Path(tmp) / label.replace(" ", "-") for label in sources}
        print(f"cold run, before: {load()}")
        cold, cold_cpu = timed_run(experiment, outs["this code"], None, envs["byte code as here"])
        print(f"cold run, after:  {load()}")
        cold_dir = latest_run(outs["this code"])
        manifest = json.loads((cold_dir / "manifest.json").read_text())
        if "baseline" in sources:
            timed_run(experiment, outs["baseline"], sources["baseline"], envs["byte code as here"])  # its own store
        for env in envs.values():  # a first rerun writes the kept byte code; not timed
            for label, source in sources.items():
                timed_run(experiment, outs[label], source, env)
        print(f"cached reruns, before: {load()}")
        modes = {"this code": ("replayed", "planned"), "baseline": ("planned",)}  # the baseline may not replay
        reruns: dict[tuple[str, str, str], list[tuple[float, float]]] = {
            (s, e, m): [] for s in sources for e in envs for m in modes[s]
        }
        as_said: dict[tuple[str, str, str], bool] = dict.fromkeys(reruns, True)
        for _ in range(args.rounds):
            for (label, kind, mode), times in reruns.items():
                times.append(timed_run(experiment, outs[label], sources[label], envs[kind], mode == "planned"))
                replayed = json.loads((latest_run(outs[label]) / "manifest.json").read_text()).get("replayed", False)
                as_said[(label, kind, mode)] &= replayed == (mode == "replayed") or label == "baseline"
        print(f"cached reruns, after:  {load()}")
        hits = {label: all_cached(outs[label]) for label in sources}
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
    for (label, kind, mode), times in reruns.items():
        print(
            f"cached rerun, {label}, {kind}, {mode}: wall median {median(times):.3f} s "
            f"(min {min(w for w, _ in times):.3f}), CPU median {median(times, 1):.3f} s; "
            f"{100 * median(times) / cold:.2f}% of the cold run by the median (target <= 1%); every row from "
            f"the store: {hits[label]}; every manifest says {mode}: {as_said[(label, kind, mode)]}"
        )
    for kind in envs:
        replayed, planned = reruns[("this code", kind, "replayed")], reruns[("this code", kind, "planned")]
        print(f"planned / replayed, {kind}: wall {median(planned) / median(replayed):.2f}x")
    if "baseline" in sources:
        for kind in envs:
            this, base = reruns[("this code", kind, "replayed")], reruns[("baseline", kind, "planned")]
            print(
                f"baseline / this code, cached rerun, {kind}: wall {median(base) / median(this):.2f}x, "
                f"CPU {median(base, 1) / median(this, 1):.2f}x"
            )
    if report is not None:
        print(f"(runs with --no-report; writing the report of the cold run: {report:.2f} s, done by default)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
