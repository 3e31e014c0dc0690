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
    p.set_defaults(func=cmd_schema)
    return p


def cmd_schema(args: argparse.Namespace) -> int:
    from aobench.schemas import schema_text

    sys.stdout.write(schema_text(args.kind))
    return 0
