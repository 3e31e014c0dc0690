"""The `aobench` command: a thin layer over functions a script can call, one module per verb.

Each verb's module owns its sub-parser (``add_parser(subparsers)``) and its handler; ``VERBS`` lists them
in the order ``aobench --help`` shows them, and the report and stress verbs live beside what they run
(aobench/report/cli.py, aobench/stress/cli.py). Every call builds every verb's parser, ``--help``
included, so a verb's module imports only argparse and small aobench modules when it loads; what the
verb runs loads when it runs (a replayed rerun imports neither numpy nor pydantic: docs/experiments.md,
"A cached rerun is replayed").

User errors (bad files, bad parameters, a missing GL context) print one message and exit
with code 1; anything else is a bug and keeps its traceback.
"""

from __future__ import annotations

import argparse
import importlib
import sys

from aobench.errors import UserError

# the verbs' modules, in the order of `aobench --help` (docs/cli.md, "Command line")
VERBS = (
    "aobench.cli.run",
    "aobench.cli.tune",
    "aobench.cli.scene",
    "aobench.cli.list",
    "aobench.cli.new_method",
    "aobench.cli.check_method",
    "aobench.cli.reference",
    "aobench.cli.render",
    "aobench.stress.cli",
    "aobench.cli.preview",
    "aobench.cli.schema",
    "aobench.report.cli",
)


def build_parser() -> argparse.ArgumentParser:
    from aobench import __version__

    parser = argparse.ArgumentParser(prog="aobench", description="Ambient occlusion benchmark suite")
    parser.add_argument("--version", action="version", version=f"aobench {__version__}", help="print the version")
    sub = parser.add_subparsers(dest="verb", required=True, metavar="VERB", help="what to do (aobench VERB --help)")
    for module in VERBS:
        importlib.import_module(module).add_parser(sub)
    return parser


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    try:
        return args.func(args)
    except KeyboardInterrupt:
        print("aobench: interrupted", file=sys.stderr)
        return 130
    except UserError as exc:
        print(f"aobench: error: {exc}", file=sys.stderr)
        return getattr(exc, "exit_code", 1)
    except OSError as exc:
        # a full disk (or a read-only folder) met by a writer that does not go through atomic_write
        # (matplotlib's figures, say) is the environment's fault, not a bug: one message naming the file
        from aobench.fileio import write_error

        error = write_error(exc)
        if error is None:
            raise
        print(f"aobench: error: {error}", file=sys.stderr)
        return 1
