"""The ``aobench preview`` verb: depth and normal previews (PNG) of scenes.

Only the command line's small modules load with it (``aobench`` builds every verb's parser on every call,
``--help`` included); what the verb runs loads when it runs.
"""

from __future__ import annotations

import argparse
from pathlib import Path

from aobench.cli.common import scene_file, shipped_scene_files


def add_parser(subparsers) -> argparse.ArgumentParser:
    p = subparsers.add_parser("preview", help="write depth and normal previews (PNG) of scenes")
    p.add_argument(
        "scenes", nargs="*", type=Path, help="scene files or shipped scene names (default: every shipped scene)"
    )
    p.add_argument("--out", default="results/previews", help="output folder (default results/previews)")
    p.set_defaults(func=cmd_preview)
    return p


def cmd_preview(args: argparse.Namespace) -> int:
    from aobench.fileio import check_output_dir
    from aobench.preview import write_previews
    from aobench.runtime import shared_gl_context
    from aobench.scene import load_scene

    check_output_dir(args.out, "--out")
    files = [scene_file(f) for f in args.scenes] or shipped_scene_files()
    scenes = [load_scene(f) for f in files]
    # one context per process: another would become current
    written = write_previews(scenes, Path(args.out), shared_gl_context())
    print(f"wrote {len(written)} previews of {len(scenes)} scenes to {args.out}")
    return 0
