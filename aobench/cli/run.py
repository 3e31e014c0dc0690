"""The ``aobench run`` verb: plan an experiment, render what the store lacks, score, report, tabulate
(docs/cli.md; docs/experiments.md).

Only the command line's small modules load with it (``aobench`` builds every verb's parser on every call,
``--help`` included); what the verb runs loads when it runs.
"""

from __future__ import annotations

import argparse
import json
import math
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
        print_summary(result.table, run_dir)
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


def print_summary(table, run_dir: Path | None = None) -> None:
    """Per view and method: the best setting as the report picks it (the lowest error averaged over
    seeds, aobench/report/analysis.py: settings and best_setting, one function for both), its mean
    errors and median time, runs and failures; a camera path's frames as one table per path
    (docs/cli.md, "The summary of a run")."""
    from aobench.report import analysis as an

    con = console()
    if table.empty:
        con.print("no results")
        return
    metric = an.primary_metric(table)
    framed = table["path"].notna() if "path" in table.columns else None
    fixed = table if framed is None else table[~framed]
    for (scene, camera, width, height), group in fixed.groupby(["scene", "camera", "width", "height"], sort=False):
        t = _summary_table(f"{scene}/{camera} {width}x{height}", metric)
        for method, m in group.groupby("method", sort=False):
            t.add_row(*_summary_row(an, method, m, metric))
        con.print(t)
    if framed is not None and framed.any():
        print_path_summary(table[framed], metric, con, run_dir)
    failures = table[table["status"] != "ok"]
    shown = 0
    for _, f in failures.iterrows():
        if shown == FAILURES_SHOWN:
            con.print(
                f"... and {len(failures) - shown} more failed rows (the status and error columns of results.parquet)"
            )
            break
        con.print(f"[red]{f['status']}[/red] {f['scene']}/{f['camera']} {f['method']} {f['params']}: {f['error']}")
        shown += 1


FAILURES_SHOWN = 20
"""Failed rows listed after the summary at most (a temporal run's frames can fail by the hundred)."""


def _summary_table(title: str, metric: str | None, path: bool = False):
    from rich.table import Table

    error = metric or "error"
    columns = ["method", "best setting", error, "mae", "bias"]
    if path:
        columns += ["worst frame", "flicker"]
    columns += ["time ms", "runs", "failed"]
    if error == "mae":
        columns.remove("mae")
    return Table(*columns, title=title, title_justify="left")


def _summary_row(an, method: str, m, metric: str | None, path_rows=None) -> list[str]:
    """One method's row: the report's best setting (seeds averaged) with its mean errors."""
    failed = str(int((m["status"] != "ok").sum()))
    settings = an.settings(m, metric) if metric is not None else []
    best = an.best_setting(settings)
    extra = 2 if path_rows is not None else 0
    blanks = 3 + extra - (1 if metric == "mae" else 0)
    if best is None:
        return [method, "-", *["-"] * blanks, "-", str(len(m)), failed]
    swept = [k for k in an.swept_params(m) if k not in an.SEED_PARAMS]
    seeds = best.rows["params"].nunique()  # a path's frames share one setting's parameters: count seeds only
    setting = an.setting_text(an.params_of(best.row), swept) + (f" ({seeds} seeds)" if seeds > 1 else "")
    values = [f"{best.error:.4f}"]
    if metric != "mae":
        values.append(_number(best.mean("mae"), "{:.4f}"))
    values.append(_number(best.mean("bias"), "{:+.4f}"))
    if path_rows is not None:
        values += path_rows(best)
    return [method, setting, *values, f"{best.time_ms:.2f}", str(len(m)), failed]


def _number(value: float, form: str) -> str:
    return form.format(value) if math.isfinite(value) else "-"


def print_path_summary(rows, metric: str | None, con, run_dir: Path | None = None) -> None:
    """A camera path's frames as one table per path, scene and resolution (not a table per frame): per
    method its best setting over the path, judged as the report judges a view's (the lowest error
    averaged over the frames and seeds), the worst frame's error and the mean flicker of paths.parquet
    where the run wrote it (docs/metrics.md, "Per-path metrics")."""
    from aobench.report import analysis as an

    flicker = _flicker_of(run_dir, an.SEED_PARAMS)
    for (scene, path, width, height), group in rows.groupby(["scene", "path", "width", "height"], sort=False):
        frames = group["camera"].nunique()
        t = _summary_table(f"{scene}/{path} {width}x{height}: {frames} frames, errors over them", metric, True)

        def path_cells(best, key=(scene, path, int(width), int(height))) -> list[str]:
            worst = float(best.rows[metric].max())
            return [f"{worst:.4f}", _number(flicker.get((*key, best.method, best.key), math.nan), "{:.4f}")]

        for method, m in group.groupby("method", sort=False):
            t.add_row(*_summary_row(an, method, m, metric, path_cells))
        con.print(t)


def _flicker_of(run_dir: Path | None, seed_params: tuple[str, ...]) -> dict:
    """The mean flicker over seeds per (scene, path, width, height, method, setting without the seed)
    from the run folder's paths.parquet (aobench/results/folder.py); empty when it has none."""
    from aobench.results.folder import read_paths

    paths = read_paths(run_dir) if run_dir is not None else None
    if paths is None or "flicker" not in paths.columns:
        return {}
    values: dict[tuple, list[float]] = {}
    for r in paths.itertuples(index=False):
        params = {k: v for k, v in json.loads(r.params).items() if k not in seed_params}
        key = (r.scene, r.path, int(r.width), int(r.height), r.method, json.dumps(params, sort_keys=True))
        if math.isfinite(float(r.flicker)):
            values.setdefault(key, []).append(float(r.flicker))
    return {k: sum(v) / len(v) for k, v in values.items() if v}
