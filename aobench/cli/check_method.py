"""The ``aobench check-method`` verb: the plugin contract of one method, in a time-limited child
(docs/plugins.md).

Only the command line's small modules load with it (``aobench`` builds every verb's parser on every call,
``--help`` included); what the verb runs loads when it runs.
"""

from __future__ import annotations

import argparse
from pathlib import Path

from aobench.cli.common import plugin_paths
from aobench.timelimit import DEFAULT_TIME_LIMIT_S


def add_parser(subparsers) -> argparse.ArgumentParser:
    p = subparsers.add_parser("check-method", help="run the plugin contract on a method")
    p.add_argument("name", help="a registered method's name (built-in or from a plugin folder)")
    p.add_argument("--plugin-path", action="append", default=[], help="a plugin folder (repeatable)")
    p.add_argument(
        "--time-limit",
        type=float,
        default=DEFAULT_TIME_LIMIT_S,
        metavar="SECONDS",
        help=f"stop the contract when it runs longer (default {DEFAULT_TIME_LIMIT_S:g})",
    )
    p.set_defaults(func=cmd_check_method)
    return p


def _contract_of(name: str, plugin_paths: list[Path], vetting) -> list:
    """The plugin contract of one method (run in the time-limited child of check-method)."""
    from aobench.methods import discover, registry
    from aobench.methods.contract import check_method

    registry.adopt_vetting(vetting)
    return check_method(discover(plugin_paths).get(name))


def cmd_check_method(args: argparse.Namespace) -> int:
    from aobench.methods import discover, registry
    from aobench.timelimit import check_time_limit, run_with_time_limit

    limit = check_time_limit(args.time_limit)
    args.plugin_path = plugin_paths(args.plugin_path)
    discover(args.plugin_path).get(args.name)  # an unknown or broken method is one message, here
    checks = run_with_time_limit(
        _contract_of, (args.name, args.plugin_path, registry.vetting_state()), limit, f"method {args.name!r}"
    )
    for c in checks:
        mark = "PASS" if c.passed else "FAIL"
        print(f"{mark}  {c.name}" + (f": {c.detail}" if c.detail else ""))
    failed = sum(not c.passed for c in checks)
    print(f"{args.name}: {len(checks) - failed} of {len(checks)} checks passed")
    return 1 if failed else 0
