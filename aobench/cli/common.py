"""What several verbs share: a scene argument, the shipped scene files, the console for tables."""

from __future__ import annotations

from pathlib import Path


def shipped_scene_files(scene_dir: Path | None = None) -> list[Path]:
    """The scene files in ``scene_dir``, by default the shipped ones (aobench/catalog.py)."""
    from aobench import catalog

    return sorted((scene_dir or catalog.shipped_dir("scenes")).glob("*.yaml"))


def scene_file(ref: Path) -> Path:
    """A scene argument: a file that exists, else a shipped scene's name (docs/scenes.md, "Scene files")."""
    from aobench import catalog

    return catalog.find("scenes", ref)[0]


def plugin_paths(values: list[str]) -> list[Path]:
    """``--plugin-path`` values as paths (aobench.methods.registry.plugin_paths, imported when a verb
    loads plugins: a replayed rerun imports neither numpy nor the registry)."""
    from aobench.methods.registry import plugin_paths as checked

    return checked(values)


def console():
    """stdout's console for tables. rich reads NO_COLOR (and FORCE_COLOR, TERM) from the environment
    itself, so nothing here may set ``color_system``, ``no_color`` or ``force_terminal``."""
    import shutil

    from rich.console import Console

    # a pipe or a file gets a wide table instead of rich's 80 columns
    return Console(highlight=False, width=shutil.get_terminal_size((160, 24)).columns)
