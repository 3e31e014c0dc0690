"""The ``aobench schema`` verb: the JSON Schema of experiment or scene files (for editors and checkers).

Only the command line's small modules load with it (``aobench`` builds every verb's parser on every call,
``--help`` included); what the verb runs loads when it runs.
"""

from __future__ import annotations

import argparse
import sys

from aobench.schemas import KINDS


def add_parser(subparsers) -> argparse.ArgumentParser:
    p = subparsers.add_parser(
        "schema", help="print the JSON Schema of experiment or scene files (for editors and checkers)"
    )
    p.add_argument("kind", choices=KINDS, help="which file format: experiment or scene")
    p.add_argument(
        "--plugin-path",
        action="append",
        default=[],
        help="a plugin folder whose methods the experiment schema lists too (repeatable)",
    )
    p.set_defaults(func=cmd_schema)
    return p


def cmd_schema(args: argparse.Namespace) -> int:
    from aobench.cli.common import plugin_paths
    from aobench.schemas import schema_text

    sys.stdout.write(schema_text(args.kind, plugin_paths(args.plugin_path)))
    return 0
