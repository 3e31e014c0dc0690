"""The ``aobench scene`` verb: a scene's objects, triangle counts, bounds and cameras (docs/scenes.md).

Only the command line's small modules load with it (``aobench`` builds every verb's parser on every call,
``--help`` included); what the verb runs loads when it runs.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from aobench.cli.common import console, scene_file


def add_parser(subparsers) -> argparse.ArgumentParser:
    p = subparsers.add_parser("scene", help="print a scene's objects, triangle counts, bounds and cameras")
    p.add_argument("file", type=Path, help="a scene file, or a shipped scene's name")
    p.add_argument("--json", action="store_true", help="print JSON instead of tables")
    p.set_defaults(func=cmd_scene)
    return p


def cmd_scene(args: argparse.Namespace) -> int:
    from aobench.scene import load_scene

    scene = load_scene(scene_file(args.file))
    info = scene.summary()
    if args.json:
        print(json.dumps(info, indent=2))
        return 0
    from rich.table import Table

    con = console()
    con.print(f"[bold]{info['name']}[/bold]  {info['path']}\n{info['description']}")
    con.print(
        f"{info['triangles']} triangles, bounds {_fmt_bounds(info['bounds'])}, content {info['content_hash'][:12]}"
    )
    t = Table("object", "shape", "triangles", "normals", "bounds", title="objects")
    for o in info["objects"]:
        extra = f" ({o['dropped_degenerate']} degenerate dropped)" if o["dropped_degenerate"] else ""
        t.add_row(o["name"], o["shape"], f"{o['triangles']}{extra}", o["normals"], _fmt_bounds(o["bounds"]))
    con.print(t)
    t = Table("camera", "eye", "target", "up", "fov_y", "resolution", "near", "far", title="cameras")
    for c in info["cameras"]:
        t.add_row(
            c["name"],
            _fmt_vec(c["eye"]),
            _fmt_vec(c["target"]),
            _fmt_vec(c["up"]),
            f"{c['fov_y']:g}",
            "x".join(map(str, c["resolution"])),
            f"{c['near']:g}",
            f"{c['far']:g}",
        )
    con.print(t)
    return 0


def _fmt_vec(v) -> str:
    return "(" + ", ".join(f"{x:.4g}" for x in v) + ")"


def _fmt_bounds(b) -> str:
    return f"{_fmt_vec(b[0])} .. {_fmt_vec(b[1])}"
