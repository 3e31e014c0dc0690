"""Benchmark of the load-corrected time (prints figures; not a test; docs/timing.md, "Load-corrected time").

The same small experiment (HBAO at 4 and 8 directions, SSAO at 8 and 16 samples and GTAO, on
sphere_on_plane and groove at 128 x 96, a coarse reference), each run in a fresh output folder so
every row is timed, at the machine's own load ("quiet") and with ``--busy`` busy-loop processes
(default: one per core, "busy"), quiet and busy runs alternating (``--pairs`` of each, so a drift
of the other load on the machine falls on both alike). Printed per method setting (over its views
and pairs): the median of the rows' raw medians (``time_ms_median``) and of their load-corrected
medians (``time_ms_corrected``), and busy / quiet of each (the median of the per-row ratios, each
row matched with the same view and setting of the paired quiet run), the corrected ones at one quiet
figure (the file's at the end: a run that lowers the figure would otherwise put the change into its
pair's ratio; the count of such pairs is printed). Target: corrected busy / quiet within 15% of 1,
where raw busy / quiet is far from it.

For each of ``--intervals`` (``AOBENCH_CALIBRATION_INTERVAL_S``; default: CALIBRATION_INTERVAL_S and
0, a reading before every timed task), so the correction of the cheaper cadence is compared with the
per-task one; each run's calibration cost is printed: the kernel's time (the manifest's
``calibration.kernel_s``) as a share of the run's wall time, beside the timed runs' own time
(``calibration.timed_s``) and the cost of the protocol before (one draw before every timed task: the
tasks times the median reading). Every run shares one quiet-figure file in a temporary folder
(``AOBENCH_CALIBRATION_FILE``), measured and settled by a first quiet run that is not counted (its
worker measures the figure, and a lower reading of that run replaces it); the figures each run used
are printed. The 1-minute load average is printed before and after each run.

Run with `python benchmarks/bench_load.py [--pairs N] [--busy N] [--intervals default,0]`.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

EXPERIMENT = """\
name: bench_load
scenes:
  - {name: sphere_on_plane, cameras: [main], resolution: [128, 96]}
  - {name: groove, resolution: [128, 96]}
ao: {radius: 1.0, falloff: linear, weighting: uniform}
reference: {target_stderr: 0.02, max_spp: 256}
methods:
  - {name: hbao, params: {directions: [4, 8]}}
  - {name: ssao, params: {samples: [8, 16]}}
  - gtao
"""

from aobench.timing import CALIBRATION_INTERVAL_S  # noqa: E402 (after the checkout is on the path)

BUSY_LOOP = "while True:\n    pass\n"


def load() -> str:
    return ", ".join(f"{x:.2f}" for x in os.getloadavg())


def run_once(experiment: Path, out: Path, env: dict[str, str]) -> Path:
    """One `aobench run` into the fresh folder ``out``; its run folder."""
    cmd = [sys.executable, "-m", "aobench", "run", str(experiment), "--out", str(out), "--no-report", "--quiet"]
    subprocess.run(cmd, check=True, env=env, cwd=ROOT, stdout=subprocess.DEVNULL)
    (manifest,) = [m for m in out.glob("*/*/manifest.json") if not m.parent.is_symlink()]  # not latest/
    return manifest.parent


def start_busy(n: int) -> list[subprocess.Popen]:
    procs = [subprocess.Popen([sys.executable, "-c", BUSY_LOOP]) for _ in range(n)]
    time.sleep(2.0)  # let the scheduler spread them before the run starts
    return procs


def stop_busy(procs: list[subprocess.Popen]) -> None:
    for p in procs:
        p.terminate()
    for p in procs:
        p.wait()


def row_key(row) -> tuple[str, str]:
    return row["view"], f"{row['method']} {row['params']}"


def setting_name(method: str, params: str) -> str:
    shown = {k: v for k, v in json.loads(params).items() if k in ("directions", "samples")}
    return method + "".join(f" {k}={v}" for k, v in shown.items())


def cadence(name: str, interval: str, pairs: int, busy: int, experiment: Path, work: Path, env: dict) -> dict:
    """Quiet and busy runs alternating; the figures of one cadence."""
    import aobench

    env = {**env, "AOBENCH_CALIBRATION_INTERVAL_S": interval}
    runs: dict[str, list] = {"quiet": [], "busy": []}
    for i in range(pairs):
        for kind in ("quiet", "busy"):
            before = load()
            procs = start_busy(busy) if kind == "busy" else []
            try:
                run_dir = run_once(experiment, work / f"{name}-{kind}-{i}", env)
            finally:
                stop_busy(procs)
            manifest = json.loads((run_dir / "manifest.json").read_text())
            table = aobench.load(run_dir)
            cal = manifest["calibration"]
            quiet = [f["quiet_ms"] for f in cal["quiet"]["figures"]]
            print(
                f"  {name:>8} {kind:>5} run {i}: load {before} -> {load()}, wall {manifest['wall_time_s']:.1f} s, "
                f"{cal['tasks']} tasks, {cal['readings']} readings (median {cal['median_ms']:.1f} ms), "
                f"quiet figure {', '.join(f'{q:.2f}' for q in quiet)} ms",
                flush=True,
            )
            runs[kind].append((table, manifest))
    return runs


def summarise(name: str, runs: dict, quiet_ms: float) -> None:
    """Per setting: raw and corrected medians and busy / quiet. The corrected times are the rows'
    ``time_ms_corrected`` rescaled to one quiet figure, ``quiet_ms`` (the file's at the end): a worker
    that found a lower reading lowered the figure for the runs after it (docs/timing.md, "Load-corrected
    time"), which would otherwise enter the ratio of a pair whose runs used different figures."""
    raw: dict[str, dict[str, list[float]]] = {}
    ratios: dict[str, dict[str, list[float]]] = {}
    differed = 0
    for (quiet, _), (busy, _) in zip(runs["quiet"], runs["busy"], strict=True):
        q = {row_key(r): r for _, r in quiet.iterrows()}
        for _, b in busy.iterrows():
            a = q[row_key(b)]
            differed += a["calibration_quiet_ms"] != b["calibration_quiet_ms"]
            s = setting_name(b["method"], b["params"])
            ca = a["time_ms_corrected"] * quiet_ms / a["calibration_quiet_ms"]
            cb = b["time_ms_corrected"] * quiet_ms / b["calibration_quiet_ms"]
            cell = raw.setdefault(s, {"quiet_raw": [], "busy_raw": [], "quiet_corr": [], "busy_corr": []})
            cell["quiet_raw"].append(a["time_ms_median"])
            cell["busy_raw"].append(b["time_ms_median"])
            cell["quiet_corr"].append(ca)
            cell["busy_corr"].append(cb)
            r = ratios.setdefault(s, {"raw": [], "corr": []})
            r["raw"].append(b["time_ms_median"] / a["time_ms_median"])
            r["corr"].append(cb / ca)
    print(
        f"\n{name}: medians over views and pairs (ms), busy / quiet = median of per-row ratios; corrected at "
        f"one quiet figure, {quiet_ms:.2f} ms ({differed} row pairs had used different figures)"
    )
    print(
        f"  {'setting':<22} {'quiet raw':>9} {'busy raw':>9} {'ratio':>6}   {'quiet corr':>10} {'busy corr':>9} {'ratio':>6}"
    )
    all_raw, all_corr = [], []
    for s in sorted(raw):
        c, r = raw[s], ratios[s]
        all_raw += r["raw"]
        all_corr += r["corr"]
        print(
            f"  {s:<22} {statistics.median(c['quiet_raw']):9.3f} {statistics.median(c['busy_raw']):9.3f} "
            f"{statistics.median(r['raw']):6.2f}   {statistics.median(c['quiet_corr']):10.3f} "
            f"{statistics.median(c['busy_corr']):9.3f} {statistics.median(r['corr']):6.2f}"
        )
    worst = max(abs(statistics.median(ratios[s]["corr"]) - 1.0) for s in ratios)
    print(
        f"  all rows: raw busy/quiet {statistics.median(all_raw):.2f} [{min(all_raw):.2f}, {max(all_raw):.2f}], "
        f"corrected {statistics.median(all_corr):.2f} [{min(all_corr):.2f}, {max(all_corr):.2f}]; "
        f"worst setting's corrected ratio off 1 by {worst:.1%} (target 15%)"
    )
    print(f"{name}: calibration cost per run (kernel time / wall time; timed runs' time beside)")
    for kind in ("quiet", "busy"):
        for i, (_table, manifest) in enumerate(runs[kind]):
            cal, wall = manifest["calibration"], manifest["wall_time_s"]
            before = cal["tasks"] * cal["median_ms"] / 1e3  # one draw before every timed task
            print(
                f"  {kind:>5} run {i}: kernel {cal['kernel_s']:.3f} s = {cal['kernel_s'] / wall:.2%} of {wall:.1f} s "
                f"({cal['readings']} readings for {cal['tasks']} tasks); timed runs {cal['timed_s']:.3f} s; "
                f"one draw per task (before) {before:.3f} s = {before / wall:.2%}"
            )


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--pairs", type=int, default=2, help="quiet/busy run pairs per cadence (default 2)")
    parser.add_argument("--busy", type=int, default=os.cpu_count() or 2, help="busy-loop processes (default: cores)")
    parser.add_argument(
        "--intervals",
        default="default,0",
        help="kernel intervals to compare, in seconds, comma-separated; default: CALIBRATION_INTERVAL_S and 0 (per task)",
    )
    args = parser.parse_args()
    print(f"bench_load: {os.cpu_count()} cores, {args.busy} busy loops, load average {load()}", flush=True)
    with tempfile.TemporaryDirectory(prefix="aobench-bench-load-") as tmp:
        work = Path(tmp)
        experiment = work / "bench_load.yaml"
        experiment.write_text(EXPERIMENT)
        env = {**os.environ, "AOBENCH_CALIBRATION_FILE": str(work / "calibration.json")}
        cadences = []
        for value in args.intervals.split(","):
            interval = str(CALIBRATION_INTERVAL_S) if value.strip() == "default" else value.strip()
            name = "per task" if float(interval) == 0 else f"every {float(interval):g} s"
            cadences.append((name, interval))
        print(f"  settling the quiet figure: one quiet run, not counted (load {load()})", flush=True)
        run_once(experiment, work / "settle", env)
        results = [(name, cadence(name, iv, args.pairs, args.busy, experiment, work, env)) for name, iv in cadences]
        figures = json.loads((work / "calibration.json").read_text())["figures"]
        (figure,) = figures.values()
        for name, runs in results:
            summarise(name, runs, figure["quiet_ms"])
        print(f"\nquiet figure at the end: {json.dumps(figure)}")
    print(f"load average at the end {load()}")


if __name__ == "__main__":
    main()
