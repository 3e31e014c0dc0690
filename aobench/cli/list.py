"""The ``aobench list`` verb: the methods with their parameters and presets, the shipped scenes and
the shipped experiments.

Only the command line's small modules load with it (``aobench`` builds every verb's parser on every call,
``--help`` included); what the verb runs loads when it runs.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path
from typing import Any

from aobench.cli.common import console, plugin_paths, shipped_scene_files
from aobench.errors import UserError


def add_parser(subparsers) -> argparse.ArgumentParser:
    p = subparsers.add_parser(
        "list", help="list methods with their parameters, the shipped scenes and the shipped experiments"
    )
    p.add_argument("--plugin-path", action="append", default=[], help="a plugin folder (repeatable)")
    p.add_argument("--scenes", default=None, help="folder of scene files (default: the shipped scenes)")
    p.add_argument("--json", action="store_true", help="print JSON instead of tables")
    p.set_defaults(func=cmd_list)
    return p


def scene_folder(value: str) -> Path:
    """``--scenes``: a folder holding scene files (``*.yaml``), else one message naming the value, as
    a listing of nothing would look like an empty folder (docs/cli.md, "Errors in input")."""
    from aobench import catalog

    folder = Path(value)
    if not value.strip():
        raise UserError(f"--scenes {value!r} is an empty path: name a folder of scene files (. is the current folder)")
    if folder.is_dir():
        if not any(folder.glob("*.yaml")):
            raise UserError(f"--scenes {value}: the folder holds no scene files (*.yaml)")
        return folder
    if folder.exists():
        hint = f" (`aobench scene {value}` shows a scene file)" if folder.suffix in (".yaml", ".yml") else ""
        raise UserError(f"--scenes {value} is a file, not a folder of scene files{hint}")
    if value in catalog.names("scenes"):
        raise UserError(
            f"--scenes {value}: no such folder; {value} is a shipped scene (`aobench scene {value}` shows it)"
        )
    raise UserError(f"--scenes {value}: no such folder")


def cmd_list(args: argparse.Namespace) -> int:
    from aobench import catalog
    from aobench.methods import discover
    from aobench.scene import load_scene

    scene_dir = catalog.shipped_dir("scenes") if args.scenes is None else scene_folder(args.scenes)
    reg = discover(plugin_paths(args.plugin_path))
    scenes: list[dict[str, Any]] = []
    for f in shipped_scene_files(scene_dir):
        try:
            s = load_scene(f)
            scenes.append(
                {
                    "name": s.name,
                    "file": str(f),
                    "triangles": s.triangle_count,
                    "cameras": [c.name for c in s.cameras],
                    "description": s.description,
                    "tags": list(s.tags),
                }
            )
        except UserError as exc:
            scenes.append({"name": f.stem, "file": str(f), "error": str(exc)})
    methods: list[dict[str, Any]] = [
        {
            "name": cls.name,
            "description": cls.description,
            "kind": cls.kind,
            "backend": cls.backend,
            "channels": list(cls.channels),
            "estimates": cls.estimates.text() if cls.kind == "method" else "a post pass (runs on a method's output)",
            "paper": cls.paper,
            "origin": reg.origins[name],
            "params": [
                {
                    "name": p.name,
                    "type": p.kind.__name__,
                    "default": p.describe_default(),
                    "range": p.describe_range(),
                    "meaning": p.meaning,
                }
                for p in cls.params
            ],
            "presets": cls.presets,
        }
        for name, cls in sorted(reg.methods.items())
    ]
    errors = [{"plugin": e.plugin, "origin": e.origin, "error": e.message} for e in reg.errors]
    experiment_dir = catalog.shipped_dir("experiments")
    experiments = shipped_experiments(experiment_dir)
    if args.json:
        listing = {"methods": methods, "broken_plugins": errors, "scene_dir": str(scene_dir), "scenes": scenes}
        listing.update({"experiment_dir": str(experiment_dir), "experiments": experiments})
        print(json.dumps(listing, indent=2))
        return 0
    from rich.table import Table

    con = console()
    for m in methods:
        t = Table(
            "parameter",
            "type",
            "default",
            "range",
            "meaning",
            title=f"[bold]{m['name']}[/bold] ({m['backend']}; reads {', '.join(m['channels']) or 'nothing'}): "
            f"{m['description']}\nestimates {m['estimates']}" + (f"; paper: {m['paper']}" if m["paper"] else ""),
            title_justify="left",
        )
        for p in m["params"]:
            t.add_row(p["name"], p["type"], p["default"], p["range"], p["meaning"])
        con.print(t)
        for preset, values in m["presets"].items():  # docs/methods.md, "Built-in methods", presets
            con.print(f"  preset {preset}: " + ", ".join(f"{k} {v}" for k, v in values.items()))
    if not methods:
        con.print("no methods found")
    for e in errors:
        con.print(f"[red]broken plugin[/red] {e['plugin']} ({e['origin']}): {e['error']}")
    title = f"scenes (in {scene_dir})" if args.scenes else f"shipped scenes (in {scene_dir}; run them by name)"
    t = Table("scene", "triangles", "cameras", "description", title=title, title_justify="left")
    for row in scenes:
        if "error" in row:
            t.add_row(row["name"], "-", "-", f"[red]{row['error']}[/red]")
        else:
            tags = f" [{', '.join(row['tags'])}]" if row["tags"] else ""
            t.add_row(row["name"], str(row["triangles"]), ", ".join(row["cameras"]), row["description"] + tags)
    con.print(t)
    t = Table(
        "experiment",
        "methods",
        "description",
        title=f"shipped experiments (in {experiment_dir}; `aobench run NAME` runs one)",
        title_justify="left",
    )
    for row in experiments:
        if "error" in row:
            t.add_row(row["name"], "-", f"[red]{row['error']}[/red]")
        else:
            t.add_row(row["name"], ", ".join(row["methods"]), row["description"])
    con.print(t)
    return 0


def shipped_experiments(folder: Path) -> list[dict[str, Any]]:
    """The shipped experiment files (aobench/catalog.py) by name: file, description, the methods they
    run and their scenes; a file that does not validate is listed with its error."""
    from aobench.experiment.plan.schema import ExperimentFile
    from aobench.scene.loader import parse_yaml

    out: list[dict[str, Any]] = []
    for f in sorted(folder.glob("*.yaml")):
        try:
            spec, _ = parse_yaml(f, ExperimentFile)
        except UserError as exc:
            out.append({"name": f.stem, "file": str(f), "error": str(exc)})
            continue
        out.append(
            {
                "name": f.stem,
                "file": str(f),
                "description": " ".join(spec.description.split()),
                "methods": list(dict.fromkeys(m.name for m in spec.methods)),
                "scenes": [e.name or e.path for e in spec.scenes],
            }
        )
    return out
