"""Finding methods: the built-ins in methods/ (shipped as ``aobench_methods``), the entry-point
group ``aobench.methods``, and folders named under ``plugin_paths``.

A plugin registers its class with one line at the end of its module,
``register_method(MyMethod)``; the declaration is checked there (pluggy's habit: fail at
registration, not at run time). Discovery imports each plugin on its own, so a broken one
(import error, bad declaration, no registration) is reported by name and the others load.

External plugins (folders and entry points) run their code when imported, so each is first imported
in a short-lived child interpreter under a time limit (PLUGIN_IMPORT_TIMEOUT_S): one that exits
(sys.exit, os._exit, a crash) or hangs while being imported is reported as broken and never imported
here; the others are then imported in this process. Built-ins are trusted and imported directly.

Whatever a plugin prints while being imported goes to stderr (aobench.methods.api.plugin_output), in
the vetting child too, where its output never reaches the pipe the child's verdict comes back on.
"""

from __future__ import annotations

import hashlib
import importlib
import importlib.util
import os
import selectors
import subprocess
import sys
import time
import traceback
from collections.abc import Iterable
from dataclasses import dataclass, field
from importlib import metadata
from pathlib import Path

from aobench.errors import UserError
from aobench.methods.api import Method, check_declaration, plugin_output

ENTRY_POINT_GROUP = "aobench.methods"
PLUGIN_PATH_ENV = "AOBENCH_PLUGIN_PATH"


def plugin_paths(values: list[str]) -> list[Path]:
    """``--plugin-path`` values as paths, each refused when empty or blank: ``Path("")`` is the current
    folder, whose every package would be loaded as a plugin (docs/cli.md, "Errors in input")."""
    for value in values:
        if not value.strip():
            raise UserError(f"--plugin-path {value!r} is an empty path: name a plugin folder (. is the current folder)")
    return [Path(value) for value in values]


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

    def of_kind(self, kind: str) -> dict[str, type[Method]]:
        """The registered plugins of one kind: "method" (what produces AO) or "post" (post passes)."""
        return {name: cls for name, cls in self.methods.items() if cls.kind == kind}

    def get(self, name: str) -> type[Method]:
        if name in self.methods:
            return self.methods[name]
        broken = [e for e in self.errors if e.plugin == name]
        if broken:
            raise UserError(f"method {name!r} failed to load: {broken[0].message}")
        from aobench.suggest import did_you_mean

        hint = did_you_mean(name, sorted(self.methods), listing="`aobench list` lists them", what="known methods")
        raise UserError(
            f"unknown method {name!r}{hint} (a plugin's methods load from its folder: --plugin-path DIR, "
            "or plugin_paths: [DIR] in an experiment file)"
        )

    def add(self, cls: type[Method], origin: str) -> None:
        if cls.name in self.methods and self.methods[cls.name] is not cls:
            self.errors.append(
                PluginError(cls.name, origin, f"the name is already taken by the method from {self.origins[cls.name]}")
            )
            return
        self.methods[cls.name] = cls
        self.origins[cls.name] = origin


PLUGIN_IMPORT_TIMEOUT_S = 30.0
"""How long an external plugin may take to import in the vetting child before it is killed (counted
from when the child has imported aobench itself)."""

PROBE_START_TIMEOUT_S = 120.0
"""How long the vetting child may take to start and import aobench (several start at once)."""

_MARK = "aobench-plugin-probe:"
# The verdict goes back on a copy of the child's stdout; descriptor 1 itself is pointed at stderr
# (discarded) first, so what the plugin writes to stdout (print, os.write(1, ...), a C library's
# printf) cannot pass for a verdict: one that printed "ok" and then called os._exit was imported.
_PROBE = f"""
import os, sys
verdict = os.fdopen(os.dup(1), "w")
os.dup2(2, 1)
sys.stdout = sys.stderr
from pathlib import Path
from aobench.methods import registry
def say(line):
    verdict.write("{_MARK} " + line + "\\n")
    verdict.flush()
kind, arg = sys.argv[1], sys.argv[2]
say("ready")
try:
    registry._import_folder(Path(arg)) if kind == "folder" else registry._load_entry_point(arg)
except SystemExit as exc:
    say("exit " + repr(exc.code))
except BaseException:
    say("raised")  # imported here too, the exception is reported the usual way
else:
    say("ok")
os._exit(0)  # no atexit handler of the plugin's runs
"""

_VETTED: dict[tuple[str, str], str | None] = {}
"""(kind, folder or entry point) -> None when it may be imported in this process, else why not."""

_REPORTED: set[str] = set()


def _vet(items: list[tuple[str, str]]) -> None:
    """Import each (kind, target) not yet vetted in its own child interpreter, all at once, each under
    PLUGIN_IMPORT_TIMEOUT_S; record in _VETTED whether it may be imported here."""
    todo = [i for i in dict.fromkeys(items) if i not in _VETTED]
    if not todo:
        return
    # the child sees the modules this process sees (sys.path may have been extended at run time)
    env = {**os.environ, "PYTHONPATH": os.pathsep.join(p for p in sys.path if p)}
    procs = {
        item: subprocess.Popen(
            [sys.executable, "-c", _PROBE, *item],
            stdin=subprocess.DEVNULL,
            stdout=subprocess.PIPE,
            stderr=subprocess.DEVNULL,
            env=env,
        )
        for item in todo
    }
    # each child's clock starts when it says it is ready (has imported aobench), so that children
    # starting side by side on a busy machine are not charged for each other's start-up
    start = time.monotonic()
    output = {item: "" for item in todo}
    ready: dict[tuple[str, str], float] = {}
    with selectors.DefaultSelector() as sel:
        for item, proc in procs.items():
            assert proc.stdout is not None  # stdout=PIPE
            sel.register(proc.stdout, selectors.EVENT_READ, item)
        while sel.get_map():
            for key, _ in sel.select(timeout=0.1):
                item = key.data
                chunk = os.read(key.fd, 65536)  # not readline: a plugin may print no newline
                if not chunk:  # the child is gone
                    sel.unregister(key.fileobj)
                    continue
                output[item] += chunk.decode(errors="replace")
                if item not in ready and f"{_MARK} ready\n" in output[item]:
                    ready[item] = time.monotonic()
            now = time.monotonic()
            for key in list(sel.get_map().values()):
                item = key.data
                late = now > ready[item] + PLUGIN_IMPORT_TIMEOUT_S if item in ready else now > start + PROBE_START_TIMEOUT_S
                if late:
                    procs[item].kill()
                    sel.unregister(key.fileobj)
                    _VETTED[item] = (
                        f"did not finish importing within {PLUGIN_IMPORT_TIMEOUT_S:g} s (it was stopped)"
                        if item in ready
                        else f"the child importing it did not start within {PROBE_START_TIMEOUT_S:g} s"
                    )
    for item, proc in procs.items():
        proc.wait()
        assert proc.stdout is not None
        proc.stdout.close()
        if item in _VETTED:
            continue
        verdict = [ln for ln in output[item].splitlines() if ln.startswith(_MARK) and ln != f"{_MARK} ready"][-1:]
        if verdict and verdict[0].split()[1] in ("ok", "raised"):
            _VETTED[item] = None
        elif verdict:
            code = verdict[0].split(" ", 2)[2]
            _VETTED[item] = f"called sys.exit({code}) while being imported"
        else:
            how = f"signal {-proc.returncode}" if proc.returncode < 0 else f"exit code {proc.returncode}"
            _VETTED[item] = f"ended the process while being imported ({how}: os._exit or a crash)"


def _report(reg: Registry, loaded: list[str]) -> None:
    """Once per process: which plugin folders run code here, and each broken plugin (stderr)."""
    new = [f for f in loaded if f not in _REPORTED]
    if new:
        print(f"aobench: loaded plugin folders (their code runs here): {', '.join(new)}", file=sys.stderr)
    for e in reg.errors:
        if str(e) not in _REPORTED:
            print(f"aobench: warning: broken plugin {e}", file=sys.stderr)
            new.append(str(e))
    _REPORTED.update(new)


def vetting_state() -> tuple[dict, set]:
    """What this process found vetting plugins and has reported, for a child process (adopt_vetting)."""
    return dict(_VETTED), set(_REPORTED)


def adopt_vetting(state: tuple[dict, set]) -> None:
    """Take over a parent's verdicts, so a child neither vets a plugin again nor repeats the reports."""
    _VETTED.update(state[0])
    _REPORTED.update(state[1])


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
        if spec is None or spec.loader is None:  # only for a file no import loader reads; __init__.py is one
            raise ImportError(f"cannot import {folder / '__init__.py'} as a package")
        module = importlib.util.module_from_spec(spec)
        sys.modules[name] = module
        try:
            with plugin_output():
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
            with plugin_output():
                importlib.import_module(module)
        except Exception as exc:
            reg.errors.append(PluginError(folder.name, f"built-in {folder}", _error_text(exc)))
            continue
        _collect(reg, folder.name, f"built-in {folder}", module)


def _load_entry_point(name: str):
    ep = next(ep for ep in metadata.entry_points(group=ENTRY_POINT_GROUP) if ep.name == name)
    with plugin_output():
        return ep.load()


def _entry_points(reg: Registry) -> None:
    eps = list(metadata.entry_points(group=ENTRY_POINT_GROUP))
    _vet([("entry_point", ep.name) for ep in eps])
    for ep in eps:
        origin = f"entry point {ep.name} = {ep.value}"
        refused = _VETTED[("entry_point", ep.name)]
        if refused:
            reg.errors.append(PluginError(ep.name, origin, refused))
            continue
        try:
            with plugin_output():
                obj = ep.load()
            if isinstance(obj, type):
                register_method(obj)
                reg.add(obj, origin)
            else:
                _collect(reg, ep.name, origin, obj.__name__)
        except (Exception, SystemExit) as exc:  # SystemExit: the child's verdict may not hold here
            reg.errors.append(PluginError(ep.name, origin, _error_text(exc)))


def discover(plugin_paths: Iterable[str | Path] = (), *, entry_points: bool = True) -> Registry:
    """Every method that loads, and an error per plugin that does not.

    ``plugin_paths`` (and the ``AOBENCH_PLUGIN_PATH`` environment variable, a
    ``os.pathsep``-separated list) name plugin folders or folders of plugin folders. External
    plugins are vetted in a child interpreter first (module docstring); the folders loaded and the
    broken plugins are reported on stderr, once per process.
    """
    reg = Registry()
    _builtin(reg)
    if entry_points:
        _entry_points(reg)
    paths = [Path(p) for p in plugin_paths]
    paths += [Path(p) for p in os.environ.get(PLUGIN_PATH_ENV, "").split(os.pathsep) if p]
    folders = [folder for path in paths for folder in plugin_folders(path)]
    _vet([("folder", str(f)) for f in folders])
    loaded = []
    for folder in folders:
        origin = str(folder)
        refused = _VETTED[("folder", origin)]
        if refused:
            reg.errors.append(PluginError(folder.name, origin, refused))
            continue
        loaded.append(origin)
        try:
            module = _import_folder(folder)
        except (Exception, SystemExit) as exc:  # SystemExit: the child's verdict may not hold here
            reg.errors.append(PluginError(folder.name, origin, _error_text(exc)))
            continue
        _collect(reg, folder.name, origin, module)
    _report(reg, loaded)
    return reg
