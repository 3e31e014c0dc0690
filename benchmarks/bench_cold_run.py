"""Benchmark of a whole cold run against another source tree's, side by side (prints figures; not a test).

A cold run is `aobench run EXPERIMENT --out DIR --quiet` into an empty folder (nothing cached), with its
report unless `--no-report`, as a whole process tree: the runner, its worker, the report's FLIP
processes. Per run: the wall clock; the CPU time (user + sys) of the tree, read from the children's
resource usage; and the peak of the tree's summed resident memory, polled from /proc every
`--poll-s` seconds (a sum of VmRSS counts a page two processes share twice, so it is an upper bound
of what the tree holds). The two trees are alternated, the order swapped every pair, so that load
drift falls on both; the 1-minute load average is printed with every run. Ratios are this tree over
the baseline, per pair, and their median.

`--baseline-src DIR`: a folder holding another `aobench` package, for instance
`git archive <commit> aobench methods scenes experiments | tar -x -C DIR` with
`ln -s methods DIR/aobench_methods`. It is run from that folder with PYTHONPATH set to it, and reads
its own shipped experiment of the same file name (its `experiments/`), so each tree runs the
experiment as it shipped it; without `--baseline-src` this tree alone is timed.

Run with `python benchmarks/bench_cold_run.py [--baseline-src DIR] [--pairs N] [--experiment NAME]
[--no-report]` (docs/measurements.md, "A cold default run and the height-field reference on a quiet
machine (2026-12-25)").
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


def tree_rss_kib(root: int) -> int:
    """The summed VmRSS (KiB) of process ``root`` and its descendants, from /proc (0 where it is gone)."""
    children: dict[int, list[int]] = {}
    for entry in os.listdir("/proc"):
        if not entry.isdigit():
            continue
        try:
            stat = Path(f"/proc/{entry}/stat").read_text()
        except OSError:
            continue
        parent = int(stat[stat.rfind(")") + 2 :].split()[1])  # the field after the state
        children.setdefault(parent, []).append(int(entry))
    total, stack = 0, [root]
    while stack:
        pid = stack.pop()
        try:
            for line in Path(f"/proc/{pid}/status").read_text().splitlines():
                if line.startswith("VmRSS:"):
                    total += int(line.split()[1])
                    break
        except OSError:
            pass
        stack += children.get(pid, [])
    return total


def cold_run(experiment: str, out: Path, source: Path | None, report: bool, poll_s: float) -> dict[str, float]:
    """One cold run into the empty folder ``out``: wall s, CPU s of the process tree, peak MiB, load."""
    env = dict(os.environ)
    if source is not None:
        env["PYTHONPATH"] = str(source)
    command = [sys.executable, "-m", "aobench", "run", experiment, "--out", str(out), "--quiet"]
    if not report:
        command.append("--no-report")
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    t0 = time.perf_counter()
    # `python -m` puts the working directory first on sys.path: run from the baseline's folder, or this
    # checkout's aobench/ would shadow it
    proc = subprocess.Popen(command, stdout=subprocess.DEVNULL, env=env, cwd=source if source is not None else ROOT)
    peak = 0
    while proc.poll() is None:
        peak = max(peak, tree_rss_kib(proc.pid))
        time.sleep(poll_s)
    wall = time.perf_counter() - t0
    if proc.returncode != 0:
        raise SystemExit(f"the run of {source or ROOT} failed with exit code {proc.returncode}")
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    cpu = (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)
    return {"wall": wall, "cpu": cpu, "peak_mib": peak / 1024, "load": os.getloadavg()[0]}


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--experiment", default="default.yaml", help="a file name under each tree's experiments/")
    parser.add_argument("--baseline-src", type=Path, default=None, help="a folder with another aobench package")
    parser.add_argument("--pairs", type=int, default=2, help="cold runs of each tree, alternated")
    parser.add_argument("--no-report", action="store_true", help="runs without their report")
    parser.add_argument("--poll-s", type=float, default=0.1, help="how often the tree's memory is read")
    args = parser.parse_args()
    trees: dict[str, Path | None] = {"this tree": None}
    if args.baseline_src is not None:
        trees["baseline"] = args.baseline_src.resolve()
    print(f"{args.experiment}: {os.cpu_count()} cores, report {'off' if args.no_report else 'on'}; load average "
          + ", ".join(f"{x:.2f}" for x in os.getloadavg()))  # fmt: skip
    results: dict[str, list[dict[str, float]]] = {name: [] for name in trees}
    with tempfile.TemporaryDirectory() as tmp:
        for k in range(args.pairs):
            order = list(trees) if k % 2 == 0 else list(reversed(trees))
            for name in order:
                source = trees[name]
                experiment = str((source or ROOT) / "experiments" / args.experiment)
                out = Path(tmp) / f"{name.replace(' ', '-')}-{k}"
                r = cold_run(experiment, out, source, not args.no_report, args.poll_s)
                results[name].append(r)
                print(f"pair {k + 1} {name:9s}: wall {r['wall']:6.1f} s, CPU {r['cpu']:6.1f} s, "
                      f"peak {r['peak_mib']:5.0f} MiB, load {r['load']:.2f}", flush=True)  # fmt: skip
    if "baseline" in trees:
        for key, label in (("wall", "wall"), ("cpu", "CPU")):
            ratios = [a[key] / b[key] for a, b in zip(results["this tree"], results["baseline"], strict=True)]
            shown = ", ".join(f"{x:.2f}" for x in ratios)
            print(f"this tree / baseline, {label}: {shown} (median {statistics.median(ratios):.2f})")
        peaks = [max(r["peak_mib"] for r in results[name]) for name in trees]
        print(f"peak memory of the tree, the largest of its runs: this tree {peaks[0]:.0f} MiB, baseline {peaks[1]:.0f} MiB")
    return 0


if __name__ == "__main__":
    sys.exit(main())
