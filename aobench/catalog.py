"""The shipped scene and experiment files, found by name (docs/scenes.md, "Names and paths").

A checkout (an editable install) keeps them at the repository root, in scenes/ (meshes in
scenes/meshes/) and experiments/; a wheel carries the same folders inside the package as
aobench/shipped/scenes/ and aobench/shipped/experiments/ (pyproject.toml). The paths between them
(an experiment's ../scenes/bunny.yaml, a scene's meshes/bunny.off) hold in both layouts.
"""

from __future__ import annotations

from pathlib import Path

from aobench.errors import ConfigError

NOUNS = {"scenes": "scene", "experiments": "experiment"}
_PACKAGE = Path(__file__).resolve().parent
# the wheel's copy first, so an installed package never reads a scenes/ folder that happens to sit beside it
_ROOTS = (_PACKAGE / "shipped", _PACKAGE.parent)


def shipped_dir(kind: str) -> Path:
    """The folder of the shipped ``kind`` ("scenes" or "experiments")."""
    for root in _ROOTS:
        if (root / "scenes").is_dir():
            return root / kind
    raise ConfigError(f"no shipped scenes in {' or '.join(str(r / 'scenes') for r in _ROOTS)}: a broken install")


def names(kind: str) -> list[str]:
    """The shipped names: the file names of shipped_dir(kind)/*.yaml without the suffix."""
    return sorted(p.stem for p in shipped_dir(kind).glob("*.yaml"))


def _unknown(kind: str, name: str) -> str:
    """'no shipped scene named 'bunnny'; did you mean 'bunny'?' (aobench/suggest.py), else the names
    plainly, with where they live and how to list them."""
    from aobench.suggest import did_you_mean

    hint = did_you_mean(name, names(kind), what=f"the shipped {kind} are")
    if "did you mean" not in hint:
        hint += f" (in {shipped_dir(kind)}; `aobench list` lists them)"
    return f"no shipped {NOUNS[kind]} named {name!r}{hint}"


def _placed(where: str, name: str) -> str:
    """``where`` ("exp.yaml: scenes[0].name", a file and a key path) with the line and column of that key's
    value in the file ("exp.yaml:3:13: scenes[0].name"), as every YAML error of aobench; as it is when it
    names no readable file or the key is not there (docs/cli.md, "Errors in input")."""
    import re

    label, sep, dotted = where.partition(": ")
    if not sep or not label.endswith((".yaml", ".yml")) or not Path(label).is_file():
        return where
    from aobench.scene.messages import compose_file, position

    loc = tuple(int(i) if i else k for k, i in re.findall(r"([A-Za-z_]\w*)|\[(\d+)\]", dotted))
    placed = position(label, compose_file(label), loc, value=name)
    return f"{placed}: {dotted}"


def shipped(kind: str, name: str, where: str) -> Path:
    """The shipped file called ``name``, or one error naming ``where`` and the closest shipped names."""
    if name in names(kind):
        return shipped_dir(kind) / f"{name}.yaml"
    raise ConfigError(f"{_placed(where, name)}: {_unknown(kind, name)}")


def find(
    kind: str, ref: str | Path, base: Path | None = None, where: str | None = None, by_name: bool = True
) -> tuple[Path, bool]:
    """Resolve a path or a shipped name; the file and whether it was found by name.

    The order (docs/scenes.md, "Scene files"): a file that exists at ``base / ref`` (base: the current folder)
    wins; a ``ref`` ending in .yaml or .yml or holding a / is a path even when missing (so is every
    ``ref`` when not ``by_name``), returned for its reader to report; otherwise a shipped name;
    otherwise one error that suggests the closest shipped names.
    """
    ref = str(ref)
    path = Path(ref) if base is None else (base / ref).resolve()
    if path.is_file() or not by_name or ref.endswith((".yaml", ".yml")) or "/" in ref:
        return path, False
    where = where or f"{NOUNS[kind]} {ref!r}"
    if ref in names(kind):
        return shipped_dir(kind) / f"{ref}.yaml", True
    raise ConfigError(f"{_placed(where, ref)}: no file {path.resolve()}, and {_unknown(kind, ref)}")
