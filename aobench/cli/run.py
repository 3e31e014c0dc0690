"""The ``aobench run`` verb: plan an experiment, render what the store lacks, score, report, tabulate
(docs/cli.md; docs/experiments.md).

Only the command line's small modules load with it (``aobench`` builds every verb's parser on every call,
``--help`` included); what the verb runs loads when it runs.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from aobench.cli.common import console


def add_parser(subparsers) -> argparse.ArgumentParser:
    p = subparsers.add_parser("run", help="run an experiment file: plan, render what is not cached, score, tabulate")
    p.add_argument("experiment", type=Path, help="an experiment file, or a shipped experiment's name")
    p.add_argument("--out", default=None, help="output folder (default: the file's output key; ./results for a name)")
    p.add_argument("--force", action="store_true", help="recompute everything, ignoring the cache")
    p.add_argument("--dry-run", action="store_true", help="print the plan and what is cached; render nothing")
    p.add_argument("--executor", default=None, choices=("local", "ray"), help="override the file's executor")
    p.add_argument("--address", default=None, help="a Ray cluster to join (with --executor ray)")
    bar = p.add_mutually_exclusive_group()
    bar.add_argument("--progress", action="store_true", help="a progress bar on stderr even when it is no terminal")
    bar.add_argument("--no-progress", action="store_true", help="no progress bar (default: one on a terminal only)")
    p.add_argument(
        "--no-report", action="store_true", help="do not write report.md and report.html into the run folder"
    )
    p.add_argument(
        "-q",
        "--quiet",
        action="store_true",
        help="no progress bar, no summary tables: stdout holds only the results path, stderr only problems",
    )
    p.set_defaults(func=cmd_run)
    return p


def cmd_run(args: argparse.Namespace) -> int:
    from aobench import catalog
    from aobench.experiment import run
    from aobench.results import layout

    if args.out is not None:  # before anything, a replay included (docs/cli.md, "Errors in input")
        from aobench.fileio import check_output_dir

        args.out = check_output_dir(args.out, "--out")
    experiment, named = catalog.find("experiments", args.experiment)
    # a shipped experiment run by name writes under the current folder, never inside the installed package
    out = Path("results") if named and args.out is None else args.out
    # the bar: --progress forces it, --no-progress and --quiet hide it, otherwise only on a terminal
    progress = False if (args.quiet or args.no_progress) else (True if args.progress else None)
    result = run(
        experiment,
        out,
        force=args.force,
        dry_run=args.dry_run,
        progress=progress,
        executor=args.executor,
        address=args.address,
        quiet=args.quiet,
    )
    if args.dry_run:
        return 0
    run_dir = result.run_dir
    assert run_dir is not None, "only a dry run has no run folder"
    if not args.no_report:  # the report sits above the run: asked for here, never by the runner
        from aobench.report.cli import report_after_run

        report_after_run(run_dir, progress)
    if not args.quiet:
        print_summary(result.table)
        if result.replayed:  # docs/experiments.md, "A cached rerun is replayed"
            print(f"replayed: all {result.rows} rows from the store, nothing planned or run (--force recomputes)")
    print(f"results: {run_dir / layout.RESULTS}")
    report = run_dir / layout.REPORT_HTML  # written above (aobench.report.report_run)
    if not args.no_report and not args.quiet and report.is_file():
        print(f"report: {report}")
    if result.failures:
        from aobench.experiment.runner import EXIT_FAILED_ROWS

        where = "the status and error columns of results.parquet" if args.quiet else "above"
        print(f"aobench: {result.failures} of {result.rows} rows failed (see {where})", file=sys.stderr)
        return EXIT_FAILED_ROWS
    return 0


def print_summary(table) -> None:
    """Per scene and method: the best setting by RMSE, its errors and time, and failures."""
    from rich.table import Table

    con = console()
    if table.empty:
        con.print("no results")
        return
    for (scene, camera, width, height), group in table.groupby(["scene", "camera", "width", "height"], sort=False):
        t = Table(
            "method",
            "best setting",
            "rmse",
            "mae",
            "bias",
            "time ms",
            "runs",
            "failed",
            title=f"{scene}/{camera} {width}x{height}",
            title_justify="left",
        )
        for method, m in group.groupby("method", sort=False):
            ok = m[m["status"] == "ok"]
            failed = str(int((m["status"] != "ok").sum()))
            if ok.empty or "rmse" not in ok or ok["rmse"].isna().all():
                t.add_row(method, "-", "-", "-", "-", "-", str(len(m)), failed)
                continue
            best = ok.loc[ok["rmse"].idxmin()]
            settings = [json.loads(p) for p in m["params"]]
            swept = [k for k in settings[0] if len({json.dumps(s.get(k)) for s in settings}) > 1]
            setting = ", ".join(f"{k}={v}" for k, v in json.loads(best["params"]).items() if k in swept) or "default"
            t.add_row(
                method,
                setting,
                f"{best['rmse']:.4f}",
                f"{best['mae']:.4f}",
                f"{best['bias']:+.4f}",
                f"{best['time_ms_median']:.2f}",
                str(len(m)),
                failed,
            )
        con.print(t)
    failures = table[table["status"] != "ok"]
    for _, f in failures.iterrows():
        con.print(f"[red]{f['status']}[/red] {f['scene']}/{f['camera']} {f['method']} {f['params']}: {f['error']}")
