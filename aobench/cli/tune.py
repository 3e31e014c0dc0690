"""The ``aobench tune`` verb: tune a method's parameters on training views under time budgets (docs/tuning.md).

Only the command line's small modules load with it (``aobench`` builds every verb's parser on every call,
``--help`` included); what the verb runs loads when it runs.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from aobench.cli.common import console


def add_parser(subparsers) -> argparse.ArgumentParser:
    p = subparsers.add_parser(
        "tune",
        help="tune a method's parameters on training views, scored on held-out views, under time budgets",
    )
    p.add_argument("experiment", type=Path, help="an experiment file (its tune: section), or a shipped one's name")
    p.add_argument("--method", required=True, help="the method to tune")
    p.add_argument(
        "--budget-ms", type=float, nargs="+", default=None, metavar="B", help="time budgets (override tune.budgets_ms)"
    )
    p.add_argument("--trials", type=int, default=None, help="how many trials (override tune.trials)")
    p.add_argument(
        "--out",
        default=None,
        help="the study's folder, refused when it holds a study already (default: a new folder per study, "
        "<output>/<experiment>/tune-<method>/<study-id>, named by tune-<method>/latest)",
    )
    p.add_argument("-q", "--quiet", action="store_true", help="stdout holds only the output folder's path")
    p.set_defaults(func=cmd_tune)
    return p


def cmd_tune(args: argparse.Namespace) -> int:
    from aobench import catalog
    from aobench.report.tuning import report_tuning
    from aobench.tune import run_study

    if args.out is not None:  # the study checks its folder too, but only once it is planned
        from aobench.fileio import check_output_dir

        args.out = check_output_dir(args.out, "--out")
    experiment, named = catalog.find("experiments", args.experiment)
    # a shipped experiment tuned by name keeps its store and results under ./results, as `aobench run NAME`
    output = Path("results") if named else None
    result = run_study(
        experiment,
        args.method,
        budgets_ms=args.budget_ms,
        trials=args.trials,
        out=args.out,
        output=output,
        progress=not args.quiet,
    )
    report_tuning(result.out)  # the report sits above the study: asked for here, never by the study
    if not args.quiet:
        import pandas as pd
        from rich.table import Table

        t = Table("budget (ms)", "setting", "train", "test", "test / train", "time (ms)", "status", "parameters")
        for row in result.best.to_dict("records"):
            budget = "none" if pd.isna(row["budget_ms"]) else f"{row['budget_ms']:g}"
            cells = [f"{row[k]:.5g}" for k in ("train_error", "test_error", "gap", "time_ms")]
            t.add_row(budget, row["setting"], *cells, row["status"], params_text(row["params"]))
        console().print(t)
        print(f"{result.cache_hits} of {len(result.trials)} trials read from the store", file=sys.stderr)
    print(f"tune: {result.out}")
    if not args.quiet:
        print(f"report: {result.out / 'report.html'}")
    return 0


def params_text(params: str) -> str:
    """A trial's parameters (JSON) as an experiment file writes them, numbers as people write them:
    ``directions: 8, max_radius_px: 11515.4`` (six significant digits; the trials table keeps every digit)."""
    import json

    try:
        values = json.loads(params)
    except (TypeError, ValueError):
        return str(params)
    if not isinstance(values, dict):
        return str(params)

    def shown(value) -> str:
        if isinstance(value, bool):
            return "true" if value else "false"
        if isinstance(value, float):
            return f"{value:.6g}"
        return str(value)

    return ", ".join(f"{k}: {shown(v)}" for k, v in values.items())
