"""A cached rerun's replay: write the run folder a fully cached rerun would write, without planning.

A complete run with no failed row leaves a replay record in its store (``<store>/replay/``): the
run folder a cached rerun of the same command would write (its rows.jsonl, results.parquet,
paths.parquet and manifest, and which store entry each file under images/ copies) together with
everything that run folder depends on:

- the command: the experiment file as named, the current folder, ``--out`` and ``--executor``;
- the bytes of the experiment file, of every scene file it plans and of their meshes (and, for a
  scene named without a path, that no file of that name has appeared beside the experiment);
- the bytes of every file of the aobench package, of the built-in methods and of every plugin
  folder (``plugin_paths`` and ``AOBENCH_PLUGIN_PATH``), and that no plugin is installed through an
  entry point;
- the installed versions, the machine, the GL renderer and a forced Mitsuba variant, which the store
  keys name;
- the SHA-256 of every store entry the cached rerun reads (each entry's JSON holds the checksums of
  its arrays and preview), and which entries it only counts.

``replay`` checks all of it and then copies the entries' checked bytes into a new run folder, whose
manifest says ``"replayed": true``; if anything differs or cannot be read it returns None and the
command plans and runs as usual (docs/experiments.md, "A cached rerun is replayed"). This module imports neither
numpy nor pydantic: a replay costs a small part of a planned cached rerun, most of which was
importing and validating.
"""

from __future__ import annotations

import hashlib
import json
import os
import time
from collections.abc import Callable
from datetime import datetime, timezone
from pathlib import Path
from typing import Any, BinaryIO

from aobench.experiment.record.output_folder import (
    DEFAULT_OUTPUT,
    RunInterrupted,
    Stop,
    new_run_folder,
    output_lock,
    point_latest,
    run_identity,
    stop_on_sigterm,
)
from aobench.experiment.record.result import RunResult
from aobench.experiment.store import ArtifactStore, content_key
from aobench.fileio import atomic_write
from aobench.results.contract import contained

FORMAT = 1
KIND = "replay"


def replay_invocation(source: str | Path, out: str | Path | None, executor: str | None) -> dict[str, Any]:
    """What of the command names the run folder's content: the experiment as named (the manifest's
    experiment_file), ``out`` as given, the executor asked for, and the current folder where a
    relative path is read from it."""
    relative = not Path(source).is_absolute() or (out is not None and not Path(out).is_absolute())
    return {
        "experiment": str(source),
        "cwd": os.getcwd() if relative else None,
        "out": None if out is None else str(out),
        "executor": executor,
    }


def _sha256(path: str | Path) -> str | None:
    try:
        with open(path, "rb") as fh:
            return hashlib.sha256(fh.read()).hexdigest()  # hashlib.file_digest is Python 3.11's
    except OSError:
        return None


def tree_digest(root: str | Path) -> str:
    """SHA-256 over every file under ``root`` (names relative to it, sizes and bytes, in sorted order),
    byte code caches left out: a file edited, added, removed or renamed changes it."""
    digest = hashlib.sha256()
    for folder, subfolders, files in os.walk(root):
        subfolders[:] = sorted(d for d in subfolders if d != "__pycache__")
        for name in sorted(files):
            if name.endswith(".pyc"):
                continue
            path = os.path.join(folder, name)
            try:
                with open(path, "rb") as fh:
                    data = fh.read()
            except OSError:
                data = b"\0unreadable"
            digest.update(f"{os.path.relpath(path, root)}\0{len(data)}\0".encode() + data)
    return digest.hexdigest()


def _checksum(record: dict) -> str:
    return hashlib.sha256(json.dumps(record, sort_keys=True, separators=(",", ":")).encode()).hexdigest()


def _writing(data: bytes) -> Callable[[BinaryIO], object]:
    """What atomic_write calls to write ``data``: bound per file, so a loop's writer keeps its own bytes."""
    return lambda fh: fh.write(data)


def _output(source: Path, raw: bytes, out: str | Path | None) -> Path | None:
    """The output folder, as make_plan finds it: ``out``, else the experiment's ``output:`` key
    (relative to the file's folder); None when the file does not say it plainly."""
    if out is not None:
        return Path(out)
    from aobench.yamlio import load_yaml

    try:
        data = load_yaml(raw)  # the bytes, as strictly as the planner reads them (UTF-8 only)
    except Exception:  # any YAML error: the planner reports it
        return None
    output = data.get("output", DEFAULT_OUTPUT) if isinstance(data, dict) else None
    return source.parent / output if isinstance(output, str) else None


def _record_key(invocation: dict[str, Any]) -> str:
    """A record's name: one per command, so an edited experiment's record replaces the last one."""
    return content_key(KIND, FORMAT, invocation)


def _entry_points(group: str) -> list[str]:
    """The entry points of ``group`` installed now (the registry's plugins installed as packages)."""
    from importlib import metadata

    return sorted(f"{ep.name} = {ep.value}" for ep in metadata.entry_points(group=group))


# ---------------------------------------------------------------- writing a record (the runner)


def fingerprint(plan, invocation: dict[str, Any]) -> dict[str, Any] | None:
    """What a replay record of ``plan`` checks (module docstring), taken as the run starts, right
    after planning: a file edited while the run goes on is then seen as changed by the next rerun.
    None when the plan cannot be replayed (an experiment given as a dict, a plugin installed through
    an entry point)."""
    import aobench_methods

    import aobench
    from aobench.methods.registry import ENTRY_POINT_GROUP, PLUGIN_PATH_ENV
    from aobench.provenance import versions
    from aobench.runtime.mitsuba_variant import VARIANT_ENV

    if plan.path is None or _entry_points(ENTRY_POINT_GROUP):  # entry points' code lies outside any folder here
        return None
    try:
        raw = Path(plan.path).read_bytes()
    except OSError:
        return None
    inputs = [plan.path, *(f for view in plan.views for f in (view.scene.path, *view.scene.mesh_files))]
    absent = []
    for entry in plan.spec.scenes:  # a bare name finds a shipped scene only while no such file is beside
        if entry.path is not None and entry._bare:
            candidate = (plan.path.parent / entry.path).resolve()
            if not candidate.is_file():
                absent.append(str(candidate))
    env_value = os.environ.get(PLUGIN_PATH_ENV)
    folders = [Path(aobench.__file__).parent, Path(aobench_methods.__file__).resolve().parent]
    # each plugin path whole (a folder of plugin folders: one added beside the others counts too)
    folders += [Path(p) for p in (*plan.plugin_paths, *(env_value or "").split(os.pathsep)) if p]
    return {
        "format": FORMAT,
        "key": _record_key(invocation),
        "experiment_sha256": hashlib.sha256(raw).hexdigest(),
        "invocation": invocation,
        "output": str(plan.output),
        "experiment": plan.name,
        "inputs": sorted({str(Path(p).resolve()): _sha256(p) for p in inputs}.items()),
        "absent": sorted(set(absent)),
        "trees": sorted({str(f.resolve()): tree_digest(f) for f in folders}.items()),
        "environment": {
            "variables": {PLUGIN_PATH_ENV: env_value, VARIANT_ENV: os.environ.get(VARIANT_ENV)},
            "entry_point_group": ENTRY_POINT_GROUP,  # none installed
            "versions": versions(),
            "machine": plan.environment["machine"],
            "renderer": plan.environment["renderer"],
        },
    }


def write_record(plan, fingerprint, manifest, rows, path_rows, copies, reads) -> None:
    """Write the replay record of ``plan`` (a complete run's, see :func:`replay`): its ``fingerprint``
    and what a cached rerun writes, ``manifest``, ``rows`` and ``path_rows``; ``copies``: (kind, key,
    suffix, run-folder path) of each file under images/; ``reads``: the store entries that rerun
    reads (ArtifactStore.reads)."""
    from aobench.results import layout
    from aobench.results.contract import paths_arrow, results_arrow
    from aobench.results.folder import parquet_bytes, row_line

    files = {  # the run folder's files a cached rerun writes, named by the layout
        layout.ROWS: "".join(row_line(row) for row in rows).encode(),
        layout.RESULTS: parquet_bytes(results_arrow(rows, plan.metrics)),
        layout.PATHS: parquet_bytes(paths_arrow(path_rows)) if path_rows else None,
    }
    key = fingerprint["key"]
    stem = os.path.join(plan.store.root, KIND, key[:2], key)
    record = {
        **fingerprint,
        "store": sorted([kind, key, value] for (kind, key), value in reads.items()),
        "copies": [list(c) for c in copies],
        "files": {},
        "manifest": manifest,
        "rows": len(rows),
    }
    for name, data in files.items():
        if data is not None:
            atomic_write(f"{stem}.{name}", _writing(data))
            record["files"][name] = hashlib.sha256(data).hexdigest()
    record = json.loads(json.dumps(record, default=str))  # as it reads back
    record["checksum"] = _checksum(record)
    text = json.dumps(record, indent=1).encode()
    atomic_write(f"{stem}.json", lambda fh: fh.write(text))  # last: a record exists once it is whole


# ---------------------------------------------------------------- replaying one


class _Refused(Exception):
    """Why a command is not replayed (the message); the command is planned instead."""


def replay(
    source: str | Path | dict, out: str | Path | None = None, executor: str | None = None, address: str | None = None
) -> RunResult | None:
    """The run folder of a cached rerun written from its replay record, or None when there is no
    record for this command or anything it depends on has changed (module docstring): then the caller
    plans and runs. A dict experiment, another executor than local and ``address`` are never replayed."""
    t_start = time.perf_counter()
    try:
        record, store, stem, output = _checked_record(source, out, executor, address)
        with output_lock(output), stop_on_sigterm():
            files, copies = _read_entries(record, store, stem)
            return _write(record, files, copies, output, t_start)
    except _Refused:
        return None


def status(
    source: str | Path | dict, out: str | Path | None = None, executor: str | None = None, address: str | None = None
) -> str:
    """Whether the command would be replayed, or why not (``aobench run --dry-run``). The store's
    entries are not read, since reading a damaged one removes it and a dry run changes nothing."""
    try:
        _checked_record(source, out, executor, address)
    except _Refused as why:
        return f"not replayed: {why}"
    return "replayed from its record, if the store entries it names are intact"


def _checked_record(source, out, executor, address) -> tuple[dict[str, Any], ArtifactStore, str, Path]:
    """:func:`_find_record`'s record once its inputs and the GL renderer are checked (the renderer
    read from a GL context made in a thread meanwhile: it names the keys)."""
    record, store, stem, output = _find_record(source, out, executor, address)
    from aobench.runtime.gl import RendererProbe

    probe = RendererProbe()
    try:
        _check_inputs(record)
        _check_renderer(probe, record)
    finally:
        probe.join()
    return record, store, stem, output


def _find_record(source, out, executor, address) -> tuple[dict[str, Any], ArtifactStore, str, Path]:
    """The command's record, its store, the record's path less its suffix and the output folder."""
    if isinstance(source, dict):
        raise _Refused("an experiment given as a dict is always planned")
    if executor not in (None, "local") or address:
        raise _Refused("the ray executor always plans")
    path = Path(source)
    try:
        raw = path.read_bytes()
    except OSError:
        raise _Refused(f"{path} cannot be read") from None  # the planner says why
    output = _output(path, raw, out)
    if output is None:
        raise _Refused(f"{path}: no plain output: key")
    key = _record_key(replay_invocation(source, out, executor))
    store = ArtifactStore(output / ".store")
    stem = os.path.join(store.root, KIND, key[:2], key)
    record = _read_record(stem + ".json", key)
    if record is None:
        raise _Refused(f"no replay record of this command in {store.root / KIND}")
    if record["output"] != str(output):
        raise _Refused(f"the record is of the output folder {record['output']}")
    if record["experiment_sha256"] != hashlib.sha256(raw).hexdigest():
        raise _Refused(f"{path} changed since the record")
    return record, store, stem, output


def _read_record(path: str, key: str) -> dict[str, Any] | None:
    try:
        with open(path, "rb") as fh:
            record = json.loads(fh.read())
    except (OSError, ValueError):
        return None
    if not isinstance(record, dict) or record.get("format") != FORMAT or record.get("key") != key:
        return None
    if record.pop("checksum", None) != _checksum(record):
        return None
    return record


def _check_inputs(record: dict[str, Any]) -> None:
    """Refused unless the files, folders, variables, versions and machine the record names are as they were."""
    from aobench.provenance import machine, versions

    env = record["environment"]
    for name, value in env["variables"].items():
        if os.environ.get(name) != value:
            raise _Refused(f"{name} is {os.environ.get(name)!r}, was {value!r}")
    for path, digest in record["inputs"]:
        now = _sha256(path)
        if now != digest:
            raise _Refused(f"{path} {'is missing' if now is None else 'changed'}")
    for path in record["absent"]:
        if os.path.isfile(path):
            raise _Refused(f"{path} appeared (a bare scene name finds it now)")
    for folder, digest in record["trees"]:
        if tree_digest(folder) != digest:
            raise _Refused(f"a file under {folder} changed, appeared or went")
    installed = versions()
    if installed != env["versions"]:
        changed = ", ".join(
            f"{k} {env['versions'].get(k)} -> {v}" for k, v in installed.items() if env["versions"].get(k) != v
        )
        raise _Refused(f"installed versions changed ({changed})")
    if machine() != env["machine"]:
        raise _Refused("the machine changed")
    if _entry_points(env["entry_point_group"]):
        raise _Refused("a plugin is installed through an entry point")


def _check_renderer(probe, record: dict[str, Any]) -> None:
    try:
        renderer = probe.result()
    except Exception:  # no GL context: the planner reports it
        raise _Refused("no GL context") from None
    if renderer != record["environment"]["renderer"]:
        raise _Refused(f"the GL renderer is {renderer!r}, was {record['environment']['renderer']!r}")


def _read_entries(record: dict[str, Any], store: ArtifactStore, stem: str):
    """Every store entry the record lists, checked (a damaged one is reported and removed by the
    store), and the record's own files: the run folder's files as (name, bytes)."""
    entries = {}
    for kind, key, expected in record["store"]:
        if isinstance(expected, bool):
            if store.has(kind, key) != expected:
                raise _Refused(f"the store's {kind} entry {key[:12]} {'went' if expected else 'appeared'}")
            continue
        entry = store.get(kind, key, decode=False, known=expected)
        if entry is None or entry.digest != expected:
            raise _Refused(f"the store's {kind} entry {key[:12]} {'is missing' if entry is None else 'changed'}")
        entries[(kind, key)] = entry
    files = {}
    for name, digest in record["files"].items():
        try:
            with open(f"{stem}.{name}", "rb") as fh:
                data = fh.read()
        except OSError:
            raise _Refused(f"the record's {name} is missing") from None
        if hashlib.sha256(data).hexdigest() != digest:
            raise _Refused(f"the record's {name} changed")
        files[name] = data
    copies = []
    for kind, key, suffix, name in record["copies"]:
        entry = entries[(kind, key)]  # every copied entry was read above
        copied = entry.npz if suffix == ".npz" else entry.preview
        if copied is None:
            raise _Refused(f"the store's {kind} entry {key[:12]} has no {suffix}")
        copies.append((name, copied))
    return files, copies


def _write(record, files, copies, output: Path, t_start: float) -> RunResult:
    """The run folder from the record's files and the entries' bytes; a run stopped meanwhile (Ctrl-C,
    SIGTERM) keeps its folder with a manifest that says so, as a planned run's does (docs/experiments.md, "Interrupts")."""
    from aobench.provenance import load_average
    from aobench.results.folder import write_manifest

    run_id, run_dir = new_run_folder(output, record["experiment"])
    manifest = {**record["manifest"], **run_identity(run_id), "status": "running", "replayed": True}
    write_manifest(run_dir, manifest)
    status = record["manifest"]["status"]
    try:
        folders: dict[str, Path] = {}
        for name, data in copies:
            parent, _, leaf = name.rpartition("/")
            if parent not in folders:
                folders[parent] = contained(run_dir, run_dir / parent)
            atomic_write(os.path.join(folders[parent], leaf), _writing(data))
        for name, data in files.items():
            atomic_write(run_dir / name, _writing(data))
    except (KeyboardInterrupt, Stop):
        status = "interrupted"
    manifest.update(
        {
            "status": status,
            "finished": datetime.now(timezone.utc).isoformat(),
            "wall_time_s": time.perf_counter() - t_start,
            "load_avg_after": load_average(),
        }
    )
    write_manifest(run_dir, manifest)
    point_latest(run_dir)  # as a planned run's folder (docs/experiments.md, "The latest run")
    if status == "interrupted":
        raise RunInterrupted(f"interrupted while {run_dir} was copied from the store; rerun to replay it whole")
    return RunResult(run_dir, record["rows"], 0, replayed=True)
