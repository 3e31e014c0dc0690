"""Read a run folder as the runner left it: the manifest, the results table and what is missing.

A complete run has ``manifest.json`` (status ``complete``), ``results.parquet`` and the reference
images. A run killed mid-way (``kill -9``, a crash, a full disk) has a manifest with status
``running``, the rows it finished in ``rows.jsonl`` (one JSON object per line, flushed as each
task ends) and no ``results.parquet``; its references are linked into ``images/`` only at the
end, so they are missing too. Such a run is still reported: from ``rows.jsonl``, with a list of
what is missing. A folder that is no run folder, or one of another schema version, is refused
with one message (``UserError``).
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from aobench.errors import UserError

# The manifest schema this reader understands (the runner's SCHEMA_VERSION when this was written;
# tests/test_report.py fails when the runner moves on, so the reader is updated with it).
READ_SCHEMA_VERSION = 1
MANIFEST_KIND = "aobench.run"

# Listing every missing setting of a large sweep would bury the report: this many, then a count.
MAX_MISSING_LISTED = 40


@dataclass
class RunFolder:
    """One run folder, loaded: what the report reads, and what it could not find."""

    path: Path
    manifest: dict[str, Any]
    table: Any  # pandas.DataFrame: results.parquet, or the rows of rows.jsonl for an incomplete run
    source: str  # "results.parquet" or "rows.jsonl"
    missing: list[str] = field(default_factory=list)  # what an incomplete run lacks, one line each
    notes: list[str] = field(default_factory=list)  # what the reader had to work around

    @property
    def complete(self) -> bool:
        return self.manifest.get("status") == "complete" and self.source == "results.parquet" and not self.missing

    @property
    def label(self) -> str:
        return f"{self.manifest.get('experiment', '?')}/{self.manifest.get('run_id', self.path.name)}"

    @property
    def spec(self) -> dict[str, Any]:
        return self.manifest.get("experiment_spec") or {}

    @property
    def definition(self) -> dict[str, Any]:
        ao = self.spec.get("ao") or {}
        return {
            "radius": ao.get("radius", 1.0),
            "falloff": ao.get("falloff", "linear"),
            "weighting": ao.get("weighting", "uniform"),
        }

    @property
    def machine(self) -> dict[str, Any]:
        return self.manifest.get("machine") or {}

    @property
    def renderer(self) -> str:
        return str(self.manifest.get("renderer") or "unknown renderer")

    def views(self) -> list[tuple[str, str]]:
        """(scene, camera) in the order the run wrote them."""
        if self.table.empty:
            return []
        pairs = self.table[["scene", "camera"]].drop_duplicates()
        return [(str(s), str(c)) for s, c in pairs.itertuples(index=False)]

    def view_folder(self, scene: str, camera: str) -> Path:
        return self.path / "images" / f"{scene}__{camera}"

    def reference_file(self, scene: str, camera: str) -> Path:
        return self.view_folder(scene, camera) / "reference.npz"


def machine_text(machine: dict[str, Any]) -> str:
    """'AMD EPYC, 2 cores, Linux, Python 3.11.7' from the manifest's machine record."""
    if not machine:
        return "unknown machine"
    parts = [str(machine.get("cpu") or "unknown CPU")]
    if machine.get("cores"):
        parts.append(f"{machine['cores']} cores")
    if machine.get("system"):
        parts.append(str(machine["system"]))
    if machine.get("python"):
        parts.append(f"Python {machine['python']}")
    return ", ".join(parts)


def load_run(path: str | Path) -> RunFolder:
    """Load a run folder; a UserError when it is not one or is of another schema version."""
    import pandas as pd

    path = Path(path)
    if not path.exists():
        raise UserError(f"{path}: no such run folder")
    if not path.is_dir():
        raise UserError(f"{path}: not a folder (give a run folder, results/<experiment>/<run-id>/)")
    manifest_file = path / "manifest.json"
    if not manifest_file.is_file():
        raise UserError(f"{path}: not an aobench run folder (no manifest.json)")
    try:
        manifest = json.loads(manifest_file.read_text())
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise UserError(f"{manifest_file}: cannot read the manifest ({exc})") from None
    if not isinstance(manifest, dict) or manifest.get("kind") != MANIFEST_KIND:
        kind = manifest.get("kind") if isinstance(manifest, dict) else type(manifest).__name__
        raise UserError(f"{manifest_file}: not an aobench run manifest (kind {kind!r}, expected {MANIFEST_KIND!r})")
    version = manifest.get("schema_version")
    if version != READ_SCHEMA_VERSION:
        raise UserError(
            f"{manifest_file}: run folder of schema version {version!r}; this aobench reads version "
            f"{READ_SCHEMA_VERSION} (report it with the aobench version that wrote it, "
            f"{manifest.get('aobench_version', 'unknown')}, or rerun the experiment)"
        )

    missing: list[str] = []
    notes: list[str] = []
    status = manifest.get("status")
    if status != "complete":
        missing.append(
            f"the run did not finish: manifest status {status!r} (killed, crashed, or still running); "
            "no finish time, wall time or failure count"
        )
    parquet = path / "results.parquet"
    rows_file = path / "rows.jsonl"
    table = None
    source = "results.parquet"
    if parquet.is_file():
        try:
            table = pd.read_parquet(parquet)
        except Exception as exc:  # pyarrow raises several types for a truncated or foreign file
            missing.append(f"results.parquet is unreadable ({type(exc).__name__}: {exc})")
    else:
        missing.append("results.parquet (written when a run ends)")
    if table is None:
        source = "rows.jsonl"
        table = _read_rows(rows_file, missing, notes)
        if rows_file.is_file():
            notes.append(f"rows read from rows.jsonl ({len(table)} rows): results.parquet is missing or unreadable")
    run = RunFolder(path, manifest, table, source, missing, notes)
    _check_columns(run)
    _missing_runs(run)
    _missing_images(run)
    return run


def _read_rows(rows_file: Path, missing: list[str], notes: list[str]):
    import pandas as pd

    if not rows_file.is_file():
        missing.append("rows.jsonl: no method run finished before the run stopped")
        return pd.DataFrame()
    rows = []
    lines = rows_file.read_text(errors="replace").splitlines()
    for number, line in enumerate(lines, 1):
        if not line.strip():
            continue
        try:
            rows.append(json.loads(line))
        except json.JSONDecodeError:
            # Only the last line can be cut off (the runner flushes each whole line): a kill while
            # writing it. Any other bad line is damage worth naming.
            where = "the last line" if number == len(lines) else f"line {number}"
            notes.append(f"rows.jsonl: {where} is not whole JSON and was skipped (cut off when the run stopped?)")
    return pd.DataFrame(rows)


REQUIRED_COLUMNS = ("scene", "camera", "method", "params", "status")


def _check_columns(run: RunFolder) -> None:
    if run.table.empty:
        return
    absent = [c for c in REQUIRED_COLUMNS if c not in run.table.columns]
    if absent:
        raise UserError(f"{run.path / run.source}: the results lack the columns {absent}: not an aobench results table")


def _missing_runs(run: RunFolder) -> None:
    """Which planned method runs have no row: from the manifest's counts and the experiment's sweeps."""
    counts = run.manifest.get("counts") or {}
    planned = counts.get("method runs")
    total = int(planned[0]) if planned else None
    done = len(run.table)
    if total is None or done >= total:
        return
    run.missing.append(f"{total - done} of {total} planned method runs have no row")
    listed = _missing_settings(run)
    shown = listed[:MAX_MISSING_LISTED]
    run.missing.extend(f"no row: {item}" for item in shown)
    if len(listed) > len(shown):
        run.missing.append(f"... and {len(listed) - len(shown)} more settings")
    views_planned = int(counts["gbuffers"][0]) if counts.get("gbuffers") else None
    views_seen = len(run.views())
    if views_planned is not None and views_seen < views_planned:
        run.missing.append(f"{views_planned - views_seen} of {views_planned} views (scene x camera) have no row at all")


def _missing_settings(run: RunFolder) -> list[str]:
    """'scene/camera method setting' for each planned setting without a row, on the views that have rows.

    The settings are the experiment's sweeps expanded as the planner does and completed with the
    methods' declared defaults; if a method can no longer be found, its settings are not listed."""
    if run.table.empty:
        return []
    settings = planned_settings(run)
    present = {
        (r.scene, r.camera, r.method, r.params) for r in run.table[["scene", "camera", "method", "params"]].itertuples()
    }
    out = []
    for scene, camera in run.views():
        for method, method_settings in settings.items():
            for params in method_settings:
                key = json.dumps(params, sort_keys=True)
                if (scene, camera, method, key) not in present:
                    out.append(f"{scene}/{camera} {method} {_short(params, method_settings)}")
    return out


def planned_settings(run: RunFolder) -> dict[str, list[dict[str, Any]]]:
    """Every parameter setting the experiment planned, per method, as the rows store them."""
    from aobench.definition import AODefinition
    from aobench.experiment.plan import expand_sweep

    registry = method_registry(run)
    definition = AODefinition(**run.definition)
    out: dict[str, list[dict[str, Any]]] = {}
    for i, entry in enumerate(run.spec.get("methods") or []):
        name = entry.get("name")
        try:
            cls = registry.get(name) if registry else None
            if cls is None:
                continue
            for setting in expand_sweep(
                dict(entry.get("params") or {}), [list(g) for g in entry.get("zip") or []], f"methods[{i}]"
            ):
                out.setdefault(name, []).append(cls.resolve(setting, definition))
        except UserError:
            continue
    return out


def method_registry(run: RunFolder):
    """The method registry with the run's plugin paths (relative to its experiment file), or None."""
    from aobench.methods import discover

    base = Path(run.manifest.get("experiment_file") or ".").parent
    paths = [p if Path(p).is_absolute() else base / p for p in run.spec.get("plugin_paths") or []]
    try:
        return discover([p for p in paths if Path(p).is_dir()])
    except UserError:
        return None


def _short(params: dict[str, Any], siblings: list[dict[str, Any]]) -> str:
    """The parameters that vary among a method's settings: 'directions=8, jitter=hash'."""
    varying = [k for k in params if len({json.dumps(s.get(k)) for s in siblings}) > 1]
    return ", ".join(f"{k}={params[k]}" for k in varying) or "(the only setting)"


def _missing_images(run: RunFolder) -> None:
    if run.table.empty:
        return
    finished = run.manifest.get("status") == "complete"
    why = (
        "its reference failed (see Failures) or was removed"
        if finished
        else "references are linked into the run folder when a run ends"
    )
    for scene, camera in run.views():
        ref = run.reference_file(scene, camera)
        if not ref.is_file():
            run.missing.append(f"{ref.relative_to(run.path)} ({why}): no error maps for this view")
    if "image" in run.table.columns:
        for image in run.table["image"]:
            if isinstance(image, str) and image and not (run.path / image).is_file():
                run.missing.append(f"{image} (a method image named in the results)")
