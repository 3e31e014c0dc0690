"""The ``aobench new-method`` verb: write a working method folder (docs/plugins.md).

Only the command line's small modules load with it (``aobench`` builds every verb's parser on every call,
``--help`` included); what the verb runs loads when it runs.
"""

from __future__ import annotations

import argparse
from pathlib import Path

import aobench

# the folder above the aobench package: a checkout's root, whose methods/ are the built-in methods
CHECKOUT = Path(aobench.__file__).resolve().parent.parent


def add_parser(subparsers) -> argparse.ArgumentParser:
    p = subparsers.add_parser("new-method", help="write a working method skeleton (wrapper, shader, test)")
    p.add_argument("name", help="the method's name (a Python identifier): the folder's and the registered name")
    p.add_argument("--dir", default=None, help="parent folder (default: ./methods if present, else .)")
    p.set_defaults(func=cmd_new_method)
    return p


def cmd_new_method(args: argparse.Namespace) -> int:
    from aobench.fileio import check_output_dir
    from aobench.methods.skeleton import new_method

    directory = args.dir if args.dir is not None else ("methods" if Path("methods").is_dir() else ".")
    directory = check_output_dir(directory, "--dir")
    folder = new_method(args.name, directory)
    print(f"wrote {folder}/: __init__.py (declaration), {args.name}.frag.glsl (shader), test_{args.name}.py")
    hint = "" if folder.parent.resolve() == (CHECKOUT / "methods").resolve() else f" --plugin-path {folder.parent}"
    print(f"check it with: aobench check-method {args.name}{hint}")
    return 0
