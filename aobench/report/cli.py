"""The ``report`` verb: ``aobench report RUN_DIR [RUN_DIR_B] [--allow-mixed-devices] [--out DIR]
[--formats png,svg,pdf] [--error-scale shared|per-view] [--cost time|fetches|instructions] [--mix-gpu-cpu]
[--paper]``.

This module imports nothing heavy at import time (``aobench`` builds its parser from it on every
call, ``--help`` included): the report's modules, pandas and Pillow load when the verb runs.

``add_parser(subparsers)`` adds it to the ``aobench`` command; ``main`` runs it alone
(``python -m aobench.report``) with the same error handling as ``aobench``: a UserError is one
message on stderr and exit code 1.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from aobench.errors import UserError
from aobench.fileio import check_output_dir


def add_parser(subparsers) -> argparse.ArgumentParser:
    p = subparsers.add_parser(
        "report",
        help="write report.md and a self-contained report.html of a run folder, or compare two runs",
        description="Tables, plots and image grids from what a run stored (it renders nothing). With two run "
        "folders: errors and times side by side, refused when they were timed on different devices.",
    )
    p.add_argument("run_dir", type=Path, help="a run folder, results/<experiment>/<run-id>/")
    p.add_argument("run_dir_b", type=Path, nargs="?", default=None, help="a second run folder to compare with")
    p.add_argument(
        "--allow-mixed-devices",
        action="store_true",
        help="compare runs timed on different machines or renderers (the report says which timed what)",
    )
    p.add_argument(
        "--out",
        default=None,
        help="output folder (default: the run folder; for a comparison RUN_DIR/compare-<experiment>__<run-id of B>)",
    )
    p.add_argument(
        "--formats",
        default=None,
        help="copies of every figure, comma-separated from png, svg, pdf, beside its own format (plots are SVG, "
        "image grids PNG; report.html embeds those)",
    )
    p.add_argument(
        "--error-scale",
        choices=("shared", "per-view"),
        default="shared",
        help="the image grids' error colour bars: one scale shared by every view (default) or each view's own",
    )
    p.add_argument(
        "--cost",
        choices=("time", "fetches", "instructions"),
        default="time",
        help="the cost axis of the leaderboard, the overview, the equal-cost tables and the time-error figures: the "
        "measured time (default; fetches per pixel beside it), the texture fetches per pixel the shaders counted, "
        "or the compiled shaders' static instruction count (their size, not the work per pixel: a loop counts "
        'once); docs/reports.md, "Cost axes"',
    )
    p.add_argument(
        "--mix-gpu-cpu",
        action="store_true",
        help="rank GL rows timed on a GPU and on a CPU rasterizer (llvmpipe) in one leaderboard (refused otherwise)",
    )
    p.add_argument(
        "--paper",
        action="store_true",
        help="also every figure as PDF and SVG sized for one and two columns, with the LaTeX tables and a "
        "figures.tex beside them, in report/paper/ (docs/reports.md, \"Figures for a paper\")",
    )
    p.set_defaults(func=cmd_report)
    return p


def print_progress(message: str) -> None:
    """One of the report's steps, on stderr."""
    print(f"aobench report: {message}", file=sys.stderr, flush=True)


def report_after_run(run_dir: Path, progress: bool | None = None) -> None:
    """report.md and report.html of a run that just ended, as ``aobench run`` and ``aobench.run(report=True)``
    write them: the report's steps on stderr when ``progress`` (None: when stderr is a terminal). A run
    whose report cannot be made still succeeded, so a UserError here is a warning, not a failure."""
    from aobench.report.run_report import report_run

    if progress is None:
        progress = sys.stderr.isatty()
    try:
        report_run(run_dir, progress=print_progress if progress else None)
    except UserError as exc:
        print(f"aobench: warning: no report: {exc}", file=sys.stderr)


def terminal_progress():
    """print_progress when stderr is a terminal (a log or a pipe gets none)."""
    return print_progress if sys.stderr.isatty() else None


def cmd_report(args: argparse.Namespace) -> int:
    # the default output is inside the run folder: checked only when it exists, so that a missing run
    # folder is still reported as such by the loader (and not created here)
    from aobench.report.figures import parse_formats

    formats = parse_formats(args.formats) if args.formats is not None else ()
    if args.out is not None:  # the option's text: an empty one is refused (docs/cli.md, "Errors in input")
        args.out = check_output_dir(args.out, "--out")
    elif args.run_dir.is_dir():
        check_output_dir(args.run_dir, "run folder")
    if args.run_dir_b is None:
        if args.allow_mixed_devices:
            raise UserError("--allow-mixed-devices needs two run folders to compare")
    elif args.paper:
        raise UserError("--paper: figures for a paper are written from one run folder's report, not a comparison")
    elif args.cost != "time" or args.mix_gpu_cpu:
        raise UserError("--cost and --mix-gpu-cpu shape one run folder's report, not a comparison")
    if args.run_dir_b is None:
        from aobench.report.run_report import write_report

        files = write_report(
            args.run_dir, args.out, formats=formats, error_scale=args.error_scale, progress=terminal_progress(),
            paper=args.paper, cost=args.cost, mix_gpu_cpu=args.mix_gpu_cpu,
        )  # fmt: skip
    else:
        from aobench.report.compare import write_comparison

        files = write_comparison(
            args.run_dir, args.run_dir_b, args.out, allow_mixed_devices=args.allow_mixed_devices, formats=formats
        )
    for line in files.left_out:
        # Still exit 0: the report of every part of the run folder that could be read is written, and
        # says what it left out (docs/reports.md, "Damaged run folders").
        print(f"aobench: warning: damaged file, left out of the report: {line}", file=sys.stderr)
    if files.missing:
        # Still exit 0: the report of what the run has is written, and lists what it lacks.
        print(
            f"aobench: warning: incomplete run, reported what it stored; missing: {files.missing[0]}"
            + (f" (and {len(files.missing) - 1} more, listed in the report)" if len(files.missing) > 1 else ""),
            file=sys.stderr,
        )
    kinds = sorted({p.suffix[1:].upper() for f in files.figures for p in f.paths.values()})
    assert files.html is not None  # Files.write_documents wrote it
    print(
        f"wrote {files.markdown} and {files.html.name} ({len(files.figures)} figures as {', '.join(kinds) or 'none'}; "
        f"{len(files.tables) // 2} tables as CSV and LaTeX) under {files.out}"
    )
    if files.paper_files:
        print(f"for a paper: {len(files.paper_files)} files (figures.tex, each figure's PDF and SVG at 1 and 2 columns, "
              f"the tables' LaTeX) under {files.paper_dir}")  # fmt: skip
    return 0


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="aobench")
    add_parser(parser.add_subparsers(dest="verb", required=True))
    return parser


def main(argv: list[str] | None = None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    args = build_parser().parse_args(["report", *argv])
    try:
        return args.func(args)
    except UserError as exc:
        print(f"aobench: error: {exc}", file=sys.stderr)
        return 1
