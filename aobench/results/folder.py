"""Writing and reading a run folder's files: the manifest, rows.jsonl and results.parquet.

Every write is atomic (aobench.fileio) except rows.jsonl, which is appended one whole line per
finished task and flushed, so a run killed mid-way keeps every row it finished; a reader skips a
last line cut off by the kill.
"""

from __future__ import annotations

import json
import os
from pathlib import Path
from typing import Any

from aobench.errors import UserError
from aobench.fileio import atomic_write, writing
from aobench.results.contract import MANIFEST_KIND, SCHEMA_VERSION, paths_arrow, results_arrow, tidy_table
from aobench.results.layout import LATEST, MANIFEST, PATHS, RESULTS, ROWS, TUNE_KIND, TUNE_MANIFEST, TUNE_SCHEMA_VERSION
from aobench.results.migrate import can_migrate, migrate_manifest, migrate_rows, with_contract_columns


def check_kind(document: Any, where: str | Path, kind: str, what: str) -> dict[str, Any]:
    """``document`` when it is a JSON object of ``kind`` (a run manifest, a tuning study, a stress
    document); else one UserError naming ``where`` and the kind found."""
    if not isinstance(document, dict) or document.get("kind") != kind:
        found = document.get("kind") if isinstance(document, dict) else type(document).__name__
        raise UserError(f"{where}: not {what} (kind {found!r}, expected {kind!r})")
    return document


def write_latest(folder: Path, name: str) -> Path:
    """Point ``<folder>/latest`` at ``<folder>/<name>`` (a run folder, a tuning study's folder), replacing
    the pointer atomically: a relative symbolic link (``cd results/default/latest`` works, and moving the
    output folder keeps it), or, where the file system or the system's rights make no links (Windows
    without developer mode, some network and FUSE mounts), a file of one line, the name
    (docs/experiments.md, "The latest run"). A UserError naming the pointer when it cannot be written."""
    folder = Path(folder)
    link = folder / LATEST
    if link.is_dir() and not link.is_symlink():
        raise UserError(f"{link}: a folder, not aobench's pointer to the latest run; remove or rename it")
    tmp = folder / f".{LATEST}.{os.getpid()}.tmp"
    try:
        try:
            os.unlink(tmp)
        except FileNotFoundError:
            pass
        os.symlink(name, tmp)
    except (OSError, NotImplementedError):  # no links here: the one-line file every system can write
        atomic_write(link, lambda fh: fh.write(f"{name}\n".encode()))
        return link
    try:
        os.replace(tmp, link)  # a link or a file of an earlier pointer replaced, never written through
    except OSError as exc:
        os.unlink(tmp)
        raise UserError(f"{link}: cannot update the pointer to the latest run ({exc})") from None
    return link


def read_latest(folder: Path, marker: str = MANIFEST) -> Path | None:
    """The folder ``<folder>/latest`` names when it holds ``marker`` (a run's manifest.json, a study's
    tune.json); else the newest such sub-folder (the pointer lost, stale, or from before pointers were
    written: run ids begin with their UTC start time, so the newest sorts last); None when there is none."""
    folder = Path(folder)
    link = folder / LATEST
    name = None
    if link.is_symlink():
        name = os.readlink(link)
    elif link.is_file():
        try:
            name = link.read_text(errors="replace").strip()
        except OSError:
            name = None
    if name and "/" not in name and "\\" not in name and name not in (".", "..") and (folder / name / marker).is_file():
        return folder / name
    found = [p for p in _sub_folders(folder) if p.name != LATEST and (p / marker).is_file()]
    return max(found, key=lambda p: (p.name[:15], _mtime(p / marker), p.name)) if found else None


def _sub_folders(folder: Path) -> list[Path]:
    try:
        return [p for p in folder.iterdir() if p.is_dir() and not p.is_symlink()]
    except OSError:
        return []


def _mtime(path: Path) -> float:
    try:
        return path.stat().st_mtime
    except OSError:
        return 0.0


def run_folders(folder: Path, marker: str = MANIFEST) -> list[Path]:
    """The run folders (``marker``: or the studies) directly in ``folder``, an experiment's output
    ``<output>/<experiment>/``, oldest first; the ``latest`` pointer is none of them."""
    found = [p for p in _sub_folders(Path(folder)) if p.name != LATEST and (p / marker).is_file()]
    return sorted(found, key=lambda p: (p.name[:15], _mtime(p / marker), p.name))


def resolve_run_folder(path: str | Path, marker: str = MANIFEST) -> Path:
    """The run folder ``path`` names: itself when it holds ``marker`` (manifest.json; tune.json for a
    study); ``<experiment folder>/latest`` or the experiment folder itself (``results/default``): the
    latest run in it (:func:`read_latest`); anything else unchanged, for the reader to refuse in its words
    (docs/experiments.md, "The latest run")."""
    path = Path(path)
    if path.name == LATEST and (path.is_symlink() or path.is_file()):
        return read_latest(path.parent, marker) or path
    if not path.is_dir() or (path / marker).exists():
        return path
    return read_latest(path, marker) or path


def write_json(path: Path, data: dict) -> None:
    text = json.dumps(data, indent=2, default=str).encode()
    atomic_write(path, lambda fh: fh.write(text))


def write_manifest(run_dir: Path, manifest: dict) -> None:
    write_json(Path(run_dir) / MANIFEST, {"schema_version": SCHEMA_VERSION, "kind": MANIFEST_KIND, **manifest})


def read_manifest(run_dir: Path) -> dict[str, Any]:
    """The manifest of a run folder, one of an older schema version migrated forward (results/migrate.py);
    a UserError when it is not one or is of a newer schema version."""
    path = Path(run_dir)
    if not path.exists():
        raise UserError(f"{path}: no such run folder")
    if not path.is_dir():
        raise UserError(f"{path}: not a folder (give a run folder, results/<experiment>/<run-id>/)")
    manifest_file = path / MANIFEST
    if manifest_file.exists() and not manifest_file.is_file():
        raise UserError(f"{manifest_file}: cannot read the manifest (a folder, not a file)")
    if not manifest_file.is_file():
        raise UserError(
            f"{path}: not an aobench run folder (no {MANIFEST}) and holds none; give "
            "results/<experiment>/<run-id>/, or results/<experiment>/ for its latest run"
        )
    try:
        manifest = json.loads(manifest_file.read_text())
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise UserError(f"{manifest_file}: cannot read the manifest ({exc})") from None
    manifest = check_kind(manifest, manifest_file, MANIFEST_KIND, "an aobench run manifest")
    version = manifest.get("schema_version")
    if version == SCHEMA_VERSION:
        return manifest
    if can_migrate(version, SCHEMA_VERSION):  # an older folder, read as this version (results/migrate.py)
        return migrate_manifest(manifest, _written_rows(path), SCHEMA_VERSION)
    raise UserError(
        f"{manifest_file}: run folder of schema version {version!r}; this aobench reads versions up to "
        f"{SCHEMA_VERSION} (report it with the aobench version that wrote it, "
        f"{manifest.get('aobench_version', 'unknown')}, or rerun the experiment)"
    )


def _folder_version(path: Path) -> Any:
    """The schema version a run folder's manifest says it was written in (None when unreadable)."""
    try:
        manifest = json.loads((path / MANIFEST).read_text())
    except (OSError, UnicodeDecodeError, json.JSONDecodeError):
        return None
    return manifest.get("schema_version") if isinstance(manifest, dict) else None


def _records(table) -> list[dict[str, Any]]:
    """A table's rows as dicts, pandas' missing values (NA, NaT) as None."""
    import pandas as pd

    return [{k: (None if v is pd.NA else v) for k, v in row.items()} for row in table.to_dict("records")]


def _written_rows(path: Path) -> list[dict[str, Any]]:
    """A run folder's rows as its version wrote them: results.parquet's, else rows.jsonl's whole lines."""
    import pandas as pd

    try:
        return _records(pd.read_parquet(path / RESULTS))
    except Exception:  # missing, truncated or foreign: the rows of rows.jsonl, as read_results falls back
        pass
    try:
        lines = (path / ROWS).read_text(errors="replace").splitlines()
    except OSError:
        return []
    rows = []
    for line in lines:
        try:
            rows.append(json.loads(line))
        except json.JSONDecodeError:
            continue
    return [row for row in rows if isinstance(row, dict)]


def row_line(row: dict) -> str:
    """One line of rows.jsonl."""
    return json.dumps(row, default=str) + "\n"


class RowLog:
    """rows.jsonl: one JSON object per line, appended and flushed as each task ends."""

    def __init__(self, run_dir: Path) -> None:
        self.path = Path(run_dir) / ROWS
        self.file = open(self.path, "a")

    def append(self, row: dict) -> None:
        with writing(self.path):  # a full disk: the message names rows.jsonl
            self.file.write(row_line(row))
            self.file.flush()

    def close(self) -> None:
        with writing(self.path):
            self.file.close()


def write_results(run_dir: Path, rows: list[dict], metrics: tuple[str, ...]) -> Path:
    """results.parquet with the contract's columns and dtypes (read it back with :func:`read_results`)."""
    return _write_parquet(Path(run_dir) / RESULTS, results_arrow(rows, metrics))


def _write_parquet(path: Path, table) -> Path:
    """An Arrow table with its pandas metadata as pandas' DataFrame.to_parquet(index=False) writes it
    (pyarrow's writer, snappy), without importing pandas."""
    data = parquet_bytes(table)
    return atomic_write(path, lambda fh: fh.write(data))


def parquet_bytes(table) -> bytes:
    """The Parquet file of an Arrow table, as :func:`_write_parquet` writes it."""
    import pyarrow as pa
    import pyarrow.parquet as pq

    sink = pa.BufferOutputStream()
    pq.write_table(table, sink, compression="snappy")
    return sink.getvalue().to_pybytes()


# How read_results' ``missing`` says that a file is there but cannot be read: "<file> is unreadable (<why>)".
UNREADABLE = " is unreadable "


def read_results(run_dir: Path, metrics: tuple[str, ...]) -> tuple[Any, str, list[str], list[str]]:
    """(table, source, missing, notes): results.parquet, or rows.jsonl for a run that did not finish."""
    import pandas as pd

    path = Path(run_dir)
    missing: list[str] = []
    notes: list[str] = []
    version = _folder_version(path)
    old = version != SCHEMA_VERSION and can_migrate(version, SCHEMA_VERSION)  # read forward (results/migrate.py)
    parquet = path / RESULTS
    if parquet.is_file():
        try:
            table = pd.read_parquet(parquet)
        except Exception as exc:  # pyarrow raises several types for a truncated or foreign file
            missing.append(f"{RESULTS}{UNREADABLE}({type(exc).__name__}: {exc})")
        else:
            if old:
                table = tidy_table(migrate_rows(_records(table), version, SCHEMA_VERSION), metrics)
                notes.append(f"a run folder of schema version {version}, read as version {SCHEMA_VERSION}")
            else:  # columns the contract added since the folder was written read as missing
                table = with_contract_columns(table, metrics)
            return table, RESULTS, missing, notes
    elif parquet.exists():  # a folder (or a device) where the table should be
        missing.append(f"{RESULTS}{UNREADABLE}(a folder, not a file)")
    else:
        missing.append(f"{RESULTS} (written when a run ends)")
    rows_file = path / ROWS
    if rows_file.exists() and not rows_file.is_file():
        missing.append(f"{ROWS}{UNREADABLE}(a folder, not a file)")
        return pd.DataFrame(), ROWS, missing, notes
    if not rows_file.is_file():
        missing.append(f"{ROWS}: no method run finished before the run stopped")
        return pd.DataFrame(), ROWS, missing, notes
    rows = []
    try:
        lines = rows_file.read_text(errors="replace").splitlines()
    except OSError as exc:
        missing.append(f"{ROWS}{UNREADABLE}({exc})")
        return pd.DataFrame(), ROWS, missing, notes
    for number, line in enumerate(lines, 1):
        if not line.strip():
            continue
        try:
            rows.append(json.loads(line))
        except json.JSONDecodeError:
            # Only the last line can be cut off (each whole line is flushed): a kill while
            # writing it. Any other bad line is damage worth naming.
            where = "the last line" if number == len(lines) else f"line {number}"
            notes.append(f"{ROWS}: {where} is not whole JSON and was skipped (cut off when the run stopped?)")
    notes.append(f"rows read from {ROWS} ({len(rows)} rows): {RESULTS} is missing or unreadable")
    if old:
        rows = migrate_rows(rows, version, SCHEMA_VERSION)
        notes.append(f"a run folder of schema version {version}, read as version {SCHEMA_VERSION}")
    return (tidy_table(rows, metrics) if rows else pd.DataFrame()), ROWS, missing, notes


def write_paths(run_dir: Path, rows: list[dict]) -> None:
    """paths.parquet, the per-path summary (docs/metrics.md, "Per-path metrics"); nothing when no row is of a path."""
    if rows:
        _write_parquet(Path(run_dir) / PATHS, paths_arrow(rows))


def read_paths(run_dir: Path):
    """The per-path summary of a run folder, or None when it has none (no camera path, or the run
    stopped before it ended)."""
    import pandas as pd

    path = Path(run_dir) / PATHS
    return pd.read_parquet(path) if path.is_file() else None


def read_tune_manifest(folder: Path) -> dict[str, Any]:
    """A tuning study's tune.json (aobench/results/layout.py names the study's files); a UserError when
    it is not one or is of a newer schema version. A study written before tune.json carried a
    version is version 1, the layout it has."""
    path = Path(folder) / TUNE_MANIFEST
    try:
        manifest = json.loads(path.read_text())
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise UserError(f"{folder}: not a complete tune output folder ({exc})") from None
    manifest = check_kind(manifest, path, TUNE_KIND, "an aobench tuning study")
    version = manifest.setdefault("schema_version", 1)
    if not isinstance(version, int) or version > TUNE_SCHEMA_VERSION:
        raise UserError(
            f"{path}: tuning study of schema version {version!r}; this aobench reads versions up to "
            f"{TUNE_SCHEMA_VERSION} (read it with the aobench that wrote it, or tune again)"
        )
    return manifest
