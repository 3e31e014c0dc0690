"""Benchmark of the report (prints figures; not a test).

The time `aobench report RUN_DIR` takes on a run of experiments/default.yaml (the report `aobench
run` writes at the end), as a whole process (imports included): the default (each figure in its own
format: SVG) and `--formats png,svg,pdf` (PNG and PDF copies converted from the SVG too), measured
side by side, interleaved, `--rounds` times each; wall time and the child's CPU time
(user + sys, less sensitive to other load on the machine). Target: at most 3 s wall on 2 cores.
The machine's load (`uptime`) is printed before and after.

Run with `make bench` or `python benchmarks/bench_report.py [--run-dir DIR] [--rounds N]
[--baseline-src DIR]`; without --run-dir it runs the default experiment first (into a temporary
folder, with --no-report). `--baseline-src DIR`: also time the default report of another source
tree's `aobench` package (e.g. `git archive <commit> aobench | tar -x -C DIR`), interleaved with
this one, so a speed-up is measured under the same load.
"""

from __future__ import annotations

import argparse
import os
import resource
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent


def uptime() -> str:
    try:
        return subprocess.run(["uptime"], capture_output=True, text=True, check=True).stdout.strip()
    except (OSError, subprocess.CalledProcessError):
        return f"load average {os.getloadavg()}"


def timed_report(run_dir: Path, out: Path, formats: str | None, source: Path | None = None) -> tuple[float, float]:
    """(wall s, CPU s of the child and its helpers) of one `aobench report` process; ``source``: a
    folder holding another `aobench` package to run instead of this checkout's."""
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    t0 = time.perf_counter()
    command = [sys.executable, "-m", "aobench", "report", str(Path(run_dir).resolve()), "--out", str(Path(out).resolve())]
    env = {**os.environ, "PYTHONPATH": str(source)} if source is not None else None
    # `python -m` puts the working directory first on sys.path, before PYTHONPATH: run from the
    # baseline's folder, or a checkout's own aobench/ would shadow it (both would time this code).
    subprocess.run(
        command + (["--formats", formats] if formats else []),
        check=True,
        stdout=subprocess.DEVNULL,
        env=env,
        cwd=source if source is not None else ROOT,
    )
    wall = time.perf_counter() - t0
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    return wall, (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--run-dir", type=Path, default=None, help="a run folder of the default experiment")
    parser.add_argument("--rounds", type=int, default=3)
    parser.add_argument("--baseline-src", type=Path, default=None, help="a folder with another aobench package")
    args = parser.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        run_dir = args.run_dir
        if run_dir is None:
            out = Path(tmp) / "out"
            experiment = ROOT / "experiments" / "default.yaml"
            subprocess.run(
                [
                    sys.executable,
                    "-m",
                    "aobench",
                    "run",
                    str(experiment),
                    "--out",
                    str(out),
                    "--no-progress",
                    "--no-report",
                ],
                check=True,
                stdout=subprocess.DEVNULL,
            )
            run_dir = next(out.glob("*/*/manifest.json")).parent
        print(f"run folder: {run_dir}; {os.cpu_count()} cores")
        print(f"before: {uptime()}")
        kinds = {"default": (None, None), "--formats png,svg,pdf": ("png,svg,pdf", None)}
        if args.baseline_src is not None:
            kinds["baseline default"] = (None, args.baseline_src.resolve())
        results: dict[str, list[tuple[float, float]]] = {k: [] for k in kinds}
        for r in range(args.rounds):
            for i, (label, (formats, source)) in enumerate(kinds.items()):
                results[label].append(timed_report(run_dir, Path(tmp) / f"report-{r}-{i}", formats, source))
        print(f"after:  {uptime()}")
        for label, times in results.items():
            walls = [w for w, _ in times]
            cpus = [c for _, c in times]
            print(
                f"{label:24s} wall median {statistics.median(walls):6.2f} s (min {min(walls):.2f}), "
                f"CPU median {statistics.median(cpus):6.2f} s over {len(times)} rounds"
            )
        default = statistics.median(w for w, _ in results["default"])
        every = statistics.median(w for w, _ in results["--formats png,svg,pdf"])
        print(f"default / every format: {default / every:.2f}; target: default <= 3 s wall on 2 cores")
        if args.baseline_src is not None:
            base = results["baseline default"]
            print(
                f"baseline / this, default: wall {statistics.median(w for w, _ in base) / default:.2f}x, CPU "
                f"{statistics.median(c for _, c in base) / statistics.median(c for _, c in results['default']):.2f}x"
            )
    return 0


if __name__ == "__main__":
    sys.exit(main())
