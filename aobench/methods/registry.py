"""Finding methods: the built-ins in methods/ (shipped as ``aobench_methods``), the entry-point
group ``aobench.methods``, and folders named under ``plugin_paths``.

A plugin registers its class with one line at the end of its module,
``register_method(MyMethod)``; the declaration is checked there (pluggy's habit: fail at
registration, not at run time). Discovery imports each plugin on its own, so a broken one
(import error, bad declaration, no registration) is reported by name and the others load.
"""

from __future__ import annotations

import hashlib
import importlib
import importlib.util
import os
import sys
import traceback
from collections.abc import Iterable
from dataclasses import dataclass, field
from importlib import metadata
from pathlib import Path

from aobench.errors import UserError
from aobench.methods.api import Method, check_declaration

ENTRY_POINT_GROUP = "aobench.methods"
PLUGIN_PATH_ENV = "AOBENCH_PLUGIN_PATH"

# module name -> method classes registered while it was imported (kept across discoveries,
# since a module is imported once per process)
_REGISTERED: dict[str, list[type[Method]]] = {}


def register_method(cls: type[Method]) -> type[Method]:
    """Register a method class (one line at the end of its module; usable as a decorator).

    Raises DeclarationError when the declaration is incomplete or malformed, which
    discovery reports as a broken plugin by name.
    """
    check_declaration(cls)
    bucket = _REGISTERED.setdefault(cls.__module__, [])
    if cls not in bucket:
        bucket.append(cls)
    return cls


@dataclass(frozen=True)
class PluginError:
    plugin: str
    origin: str
    message: str

    def __str__(self) -> str:
        return f"{self.plugin} ({self.origin}): {self.message}"


@dataclass
class Registry:
    methods: dict[str, type[Method]] = field(default_factory=dict)
    origins: dict[str, str] = field(default_factory=dict)
    errors: list[PluginError] = field(default_factory=list)

    def get(self, name: str) -> type[Method]:
        if name in self.methods:
            return self.methods[name]
        broken = [e for e in self.errors if e.plugin == name]
        if broken:
            raise UserError(f"method {name!r} failed to load: {broken[0].message}")
        raise UserError(f"unknown method {name!r} (known: {sorted(self.methods)})")

    def add(self, cls: type[Method], origin: str) -> None:
        if cls.name in self.methods and self.methods[cls.name] is not cls:
            self.errors.append(
                PluginError(cls.name, origin, f"the name is already taken by the method from {self.origins[cls.name]}")
            )
            return
        self.methods[cls.name] = cls
        self.origins[cls.name] = origin


def _collect(reg: Registry, plugin: str, origin: str, module_name: str) -> None:
    found = [
        cls
        for mod, classes in _REGISTERED.items()
        if mod == module_name or mod.startswith(module_name + ".")
        for cls in classes
    ]
    if not found:
        reg.errors.append(
            PluginError(plugin, origin, "registered no method (end its module with register_method(YourMethod))")
        )
    for cls in found:
        reg.add(cls, origin)


def _error_text(exc: BaseException) -> str:
    last = traceback.extract_tb(exc.__traceback__)[-1:] if exc.__traceback__ else []
    where = f" at {Path(last[0].filename).name}:{last[0].lineno}" if last else ""
    return f"{type(exc).__name__}: {exc}{where}"


def _import_folder(folder: Path) -> str:
    """Import a plugin folder (a package) under a name unique to its path; the module name."""
    digest = hashlib.sha1(str(folder.resolve()).encode()).hexdigest()[:10]
    name = f"aobench_plugin_{digest}_{folder.name}"
    if name not in sys.modules:
        spec = importlib.util.spec_from_file_location(
            name, folder / "__init__.py", submodule_search_locations=[str(folder)]
        )
        module = importlib.util.module_from_spec(spec)
        sys.modules[name] = module
        try:
            spec.loader.exec_module(module)
        except BaseException:
            del sys.modules[name]
            raise
    return name


def load_plugin_folder(folder: str | Path) -> list[type[Method]]:
    """Import one plugin folder and return the method classes it registered (for its own tests)."""
    folder = Path(folder)
    module = _import_folder(folder)
    found = [
        c for mod, classes in _REGISTERED.items() if mod == module or mod.startswith(module + ".") for c in classes
    ]
    if not found:
        raise UserError(f"{folder} registered no method (end its module with register_method(YourMethod))")
    return found


def plugin_folders(path: Path) -> list[Path]:
    """The plugin folders a path names: itself if it is one, else its sub-folders that are."""
    path = Path(path)
    if (path / "__init__.py").is_file():
        return [path]
    if not path.is_dir():
        raise UserError(f"plugin path {path} is not a folder")
    return _package_subfolders(path)


def _package_subfolders(path: Path) -> list[Path]:
    return sorted(p for p in path.iterdir() if (p / "__init__.py").is_file() and not p.name.startswith((".", "_")))


def _builtin(reg: Registry) -> None:
    try:
        import aobench_methods
    except ImportError as exc:
        reg.errors.append(PluginError("aobench_methods", "built-in", f"the built-in methods are not installed ({exc})"))
        return
    for folder in _package_subfolders(Path(aobench_methods.__file__).parent):
        module = f"aobench_methods.{folder.name}"
        try:
            importlib.import_module(module)
        except Exception as exc:
            reg.errors.append(PluginError(folder.name, f"built-in {folder}", _error_text(exc)))
            continue
        _collect(reg, folder.name, f"built-in {folder}", module)


def _entry_points(reg: Registry) -> None:
    for ep in metadata.entry_points(group=ENTRY_POINT_GROUP):
        origin = f"entry point {ep.name} = {ep.value}"
        try:
            obj = ep.load()
            if isinstance(obj, type):
                register_method(obj)
                reg.add(obj, origin)
            else:
                _collect(reg, ep.name, origin, obj.__name__)
        except Exception as exc:
            reg.errors.append(PluginError(ep.name, origin, _error_text(exc)))


def discover(plugin_paths: Iterable[str | Path] = (), *, entry_points: bool = True) -> Registry:
    """Every method that loads, and an error per plugin that does not.

    ``plugin_paths`` (and the ``AOBENCH_PLUGIN_PATH`` environment variable, a
    ``os.pathsep``-separated list) name plugin folders or folders of plugin folders.
    """
    reg = Registry()
    _builtin(reg)
    if entry_points:
        _entry_points(reg)
    paths = [Path(p) for p in plugin_paths]
    paths += [Path(p) for p in os.environ.get(PLUGIN_PATH_ENV, "").split(os.pathsep) if p]
    for path in paths:
        for folder in plugin_folders(path):
            origin = str(folder)
            try:
                module = _import_folder(folder)
            except Exception as exc:
                reg.errors.append(PluginError(folder.name, origin, _error_text(exc)))
                continue
            _collect(reg, folder.name, origin, module)
    return reg
