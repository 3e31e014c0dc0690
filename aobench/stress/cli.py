"""The ``aobench stress`` verb: ``add_parser(subparsers)`` adds it to aobench's command line.

Exit code (docs/stress.md, "Exit codes"): 0 when every row passed; 1 when a row is not sane (a NaN,
inf or out-of-[0, 1] value on a hit pixel, or the method raised or timed out), or on a user error (an
unknown method, a bad --out); EXIT_FAILED_STRESSORS when every row is sane but some miss their error
threshold, so a script or CI notices a stressor that a method does not survive.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from aobench.errors import UserError
from aobench.fileio import check_output_dir

DEFAULT_OUT = Path("results/stress")
EXIT_FAILED_STRESSORS = 3  # as `aobench run` with failed rows: the suite ran, but a stressor failed


def add_parser(subparsers) -> argparse.ArgumentParser:
    p = subparsers.add_parser(
        "stress",
        help="run the numerical stability stress suite against every method; table, JSON and stability summary",
        description="Run every stressor (depth precision, scale and offset, radius extremes, grazing angles, "
        "degenerate triangles and normals, NaN and infinite texels, resolutions) and the invariance checks against "
        "every registered method. Exit code 1 when a method outputs NaN, inf or values outside [0, 1] on a hit pixel "
        f"or raises; {EXIT_FAILED_STRESSORS} when every output is sane but a stressor fails its threshold; 0 when "
        "every row passed.",
    )
    p.add_argument(
        "--methods",
        default=None,
        metavar="NAMES",
        help="comma-separated method names (default: every registered method)",
    )
    p.add_argument(
        "--quick",
        action="store_true",
        help="leave out the expensive settings (images above 512 x 384, the finest pixel sizes): seconds, not minutes",
    )
    p.add_argument(
        "--out",
        default=DEFAULT_OUT,
        help=f"folder for stress.json, stress.csv, stress.md (default {DEFAULT_OUT})",
    )
    p.add_argument("--json", action="store_true", help="print the JSON document instead of the summary")
    p.add_argument("--plugin-path", action="append", default=[], help="a plugin folder (repeatable)")
    p.add_argument(
        "--stressors",
        default=None,
        metavar="NAMES",
        help="comma-separated stressors (default: all; an unknown name is refused with the list of known ones)",
    )
    p.add_argument(
        "--time-limit",
        type=float,
        default=None,
        metavar="SECONDS",
        help="run each method's rows in its own child process, stopped after SECONDS (its rows then fail with "
        "status timeout); default: no limit, one process",
    )
    p.set_defaults(func=cmd_stress)
    return p


def cmd_stress(args: argparse.Namespace) -> int:
    from aobench.methods.registry import plugin_paths
    from aobench.stress.output import stability_summary, summary_table, write_outputs
    from aobench.stress.runner import run_stress
    from aobench.stress.stressors import STRESSOR_NAMES

    methods = None if args.methods is None else args.methods.split(",")
    if methods is not None and not any(m.strip() for m in methods):
        raise UserError("--methods names no method (give comma-separated names, e.g. hbao,ssao)")
    stressors = None if args.stressors is None else [s.strip() for s in args.stressors.split(",") if s.strip()]
    if stressors is not None and not stressors:
        raise UserError(f"--stressors names no stressor (the stressors are: {', '.join(STRESSOR_NAMES)})")
    args.plugin_path = plugin_paths(args.plugin_path)  # the options' text: an empty one is refused
    args.out = check_output_dir(args.out, "--out")
    tty = sys.stderr.isatty() and not args.json

    def progress(stressor: str) -> None:
        if tty:
            print(f"stress: {stressor}", file=sys.stderr, flush=True)

    options = {"quick": args.quick, "plugin_paths": args.plugin_path, "stressors": stressors, "progress": progress}
    if args.time_limit is None:
        doc = run_stress(methods, **options)
    else:
        from aobench.stress.runner import run_stress_limited
        from aobench.timelimit import check_time_limit

        doc = run_stress_limited(methods, check_time_limit(args.time_limit), **options)
    written = write_outputs(doc, args.out)
    rows = doc["rows"]
    insane = [r for r in rows if not r["sane"]]
    if args.json:
        print(json.dumps(doc, indent=1, allow_nan=False))
    else:
        print(summary_table(stability_summary(doc)))
        failed = [r for r in rows if not r["passed"]]
        for r in failed:
            error = "-" if r["error"] is None else f"{r['error']:.4g}"
            limit = "-" if r["threshold"] is None else f"{r['threshold']:.4g}"
            print(
                f"FAIL {r['stressor']} / {r['setting']} / {r['method']}: error {error} (threshold {limit}) {r['message']}"
            )
        print(
            f"{len(rows)} rows, {len(rows) - len(failed)} passed, {len(insane)} not sane, "
            f"{doc['wall_s']:.1f} s; wrote {', '.join(str(p) for p in written.values())}"
        )
    if insane:
        return 1
    return EXIT_FAILED_STRESSORS if any(not r["passed"] for r in rows) else 0
