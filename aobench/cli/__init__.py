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
import os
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


class Parser(argparse.ArgumentParser):
    """argparse's parser with "did you mean ...?" for a misspelt verb, choice or option (aobench/suggest.py),
    as git and Python 3.14's ``suggest_on_error`` say it; the usage line and exit code 2 stay argparse's."""

    def parse_known_args(self, args=None, namespace=None):  # type: ignore[no-untyped-def]
        # [*args], not list(args): importing the verb aobench.cli.list binds "list" in this module
        given = sys.argv[1:] if args is None else [*args]
        if self._subparsers is not None and given and given[0].startswith("--"):
            # an unknown option before the verb would otherwise read "the following arguments are required: VERB"
            name = given[0].split("=", 1)[0]
            if not any(o.startswith(name) for o in _options(self)):
                self.error(_unknown_option(given[0], self, given[:1]))
        parsed, extras = super().parse_known_args(args, namespace)
        # the top-level parser reports what a verb's parser left over: suggest from that verb's options
        if extras and self._subparsers is not None and getattr(parsed, "verb", None):
            verb = self._verb_parser(parsed.verb)
            unknown = [a for a in extras if a.startswith("-")]
            if verb is not None and unknown:
                verb.error(_unknown_option(unknown[0], verb, extras))
        return parsed, extras

    def _verb_parser(self, name: str) -> argparse.ArgumentParser | None:
        for action in self._actions:
            if isinstance(action, argparse._SubParsersAction):
                return action.choices.get(name)
        return None

    def error(self, message: str):  # type: ignore[no-untyped-def]
        super().error(_suggested(message, self))


def _options(parser: argparse.ArgumentParser) -> list[str]:
    return [o for a in parser._actions for o in a.option_strings if o.startswith("--")]


def _unknown_option(option: str, parser: argparse.ArgumentParser, extras: list[str]) -> str:
    from aobench.suggest import did_you_mean

    name = option.split("=", 1)[0]
    hint = did_you_mean(name, _options(parser), listing=f"`{parser.prog} --help` lists them", what="its options are")
    others = [a for a in extras if a != option]
    also = f" (and {' '.join(others)} left over)" if others else ""
    return f"unknown option {name}{hint}{also}"


def _suggested(message: str, parser: argparse.ArgumentParser) -> str:
    """argparse's message with the closest names: ``invalid choice: 'rnu' (choose from ...)`` becomes
    ``unknown verb 'rnu'; did you mean 'run'?``; an unknown option suggests the known ones."""
    import re

    from aobench.suggest import did_you_mean

    choice = re.fullmatch(r"argument (\S+): invalid choice: '(.*)' \(choose from (.*)\)", message, re.S)
    if choice:
        what, given, listed = choice.groups()
        known = re.findall(r"'([^']*)'", listed)
        if what == "VERB":
            hint = did_you_mean(given, known, listing="`aobench --help` lists them", what="the verbs are")
            return f"unknown verb {given!r}{hint}"
        return f"argument {what}: {given!r} is not a choice{did_you_mean(given, known, what='the choices are')}"
    unrecognized = re.fullmatch(r"unrecognized arguments: (.*)", message, re.S)
    if unrecognized:
        extras = unrecognized.group(1).split()
        unknown = [a for a in extras if a.startswith("-")]
        if unknown:
            return _unknown_option(unknown[0], parser, extras)
    return message


def build_parser() -> argparse.ArgumentParser:
    from aobench import __version__

    parser = Parser(prog="aobench", description="Ambient occlusion benchmark suite")
    parser.add_argument("--version", action="version", version=f"aobench {__version__}", help="print the version")
    parser.add_argument(
        "--gl-device",
        default=None,
        metavar="INDEX",
        help="the EGL device GL renders and times on (an index; default: AOBENCH_GL_DEVICE, else EGL's first; "
        'docs/timing.md, "Choosing the GL device")',
    )
    sub = parser.add_subparsers(dest="verb", required=True, metavar="VERB", help="what to do (aobench VERB --help)")
    for module in VERBS:
        importlib.import_module(module).add_parser(sub)
    return parser


def _choose_gl_device(text: str) -> None:
    """Set AOBENCH_GL_DEVICE for ``--gl-device`` once the machine is known to have that device."""
    from aobench.runtime.gl import GL_DEVICE_ENV, check_gl_device, parse_gl_device

    check_gl_device(parse_gl_device(text))
    os.environ[GL_DEVICE_ENV] = text.strip()


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    try:
        if args.gl_device is not None:  # through the environment: the worker processes inherit it
            _choose_gl_device(args.gl_device)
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
