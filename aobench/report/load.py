"""Read a run folder through its contract (aobench/results): the manifest, the results table, what is missing.

A complete run has ``manifest.json`` (status ``complete``), ``results.parquet`` and the reference
images. A run killed mid-way (``kill -9``, a crash) has a manifest with status ``running``, the
rows it finished in ``rows.jsonl`` (one JSON object per line, flushed as each task ends) and no
``results.parquet``; its references are copied into ``images/`` only at the end, so they are
missing too. (An interrupted run, Ctrl-C or SIGTERM, writes both and says ``interrupted``.) Such a run is still reported: from ``rows.jsonl``, with a list of
what is missing. A folder that is no run folder, or one of another schema version, is refused
with one message (``UserError``).
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from aobench.definition import DEFAULT_RADIUS, AODefinition
from aobench.errors import UserError
from aobench.results import layout
from aobench.results.folder import UNREADABLE, read_manifest, read_results, resolve_run_folder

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
    # the files that are there but cannot be read, by run-folder-relative name: what is wrong with each
    # and what the report left out for it (docs/reports.md, "Damaged run folders")
    damaged: dict[str, Damage] = field(default_factory=dict)

    @property
    def complete(self) -> bool:
        return (
            self.manifest.get("status") == "complete"
            and self.source == "results.parquet"
            and not self.missing
            and not self.damaged
        )

    def damage(self, path: Path | str, why: str, lost: str | None = None) -> None:
        """Record that ``path`` (in the run folder) is damaged (``why``) and that the report left ``lost``
        out (None: nothing yet; whatever reads it later adds what it leaves out)."""
        name = self.relative(path)
        entry = self.damaged.setdefault(name, Damage(name, why))
        if lost is not None and lost not in entry.lost:
            entry.lost.append(lost)

    def on_damage(self, path: Path | str, lost: str):
        """The ``on_damage`` callback of aobench.report.images' loaders for ``path``: ``lost`` is what the
        caller leaves out without the file; a loader that could read part of it says what it lost instead."""
        return lambda why, partly=None: self.damage(path, why, partly or lost)

    def relative(self, path: Path | str) -> str:
        path = Path(path)
        try:
            return path.relative_to(self.path).as_posix()
        except ValueError:
            return path.as_posix()

    @property
    def left_out(self) -> list[str]:
        """One line per damaged file: its name, what is wrong with it, what the report left out."""
        return [d.line() for d in self.damaged.values()]

    @property
    def label(self) -> str:
        return f"{self.manifest.get('experiment', '?')}/{self.manifest.get('run_id', self.path.name)}"

    @property
    def spec(self) -> dict[str, Any]:
        return self.manifest.get("experiment_spec") or {}

    @property
    def definition(self) -> dict[str, Any]:
        """The primary AO definition (the first; the one of images/<view>/reference.npz)."""
        return self.definitions[0]

    @property
    def definitions(self) -> list[dict[str, Any]]:
        """Every AO definition the run scored against, as the manifest records them."""
        return list(self.manifest.get("definitions") or [AODefinition().as_dict()])

    @property
    def machine(self) -> dict[str, Any]:
        return self.manifest.get("machine") or {}

    @property
    def renderer(self) -> str:
        return str(self.manifest.get("renderer") or "unknown renderer")

    def views(self) -> list[View]:
        """The views that have rows, in plan order (the manifest's record of each)."""
        if self.table.empty:
            return []
        seen = {
            (r.view, float(r.ao_radius), r.ao_falloff, r.ao_weighting)
            for r in self.table[["view", "ao_radius", "ao_falloff", "ao_weighting"]].itertuples()
        }
        several = len(self.definitions) > 1
        out = []
        for d in self.definitions:
            for v in self.manifest["views"]:
                if (v["view"], float(d["radius"]), d["falloff"], d["weighting"]) in seen:
                    out.append(View(v["view"], v["scene"], v["camera"], v["width"], v["height"], d, several))
        return out

    def view_rows(self, view: View):
        t = self.table
        d = view.definition
        return t[
            (t["view"] == view.id)
            & (t["ao_radius"] == d["radius"])
            & (t["ao_falloff"] == d["falloff"])
            & (t["ao_weighting"] == d["weighting"])
        ]

    def reference_file(self, view: View, kind: str = layout.REFERENCE) -> Path:
        """images/<view>/reference.npz for the primary definition, reference-r<R>-<falloff>-<weighting>.npz
        else (aobench/results/layout.py names them for the writer too); ``kind`` heightfield: the
        height-field reference's."""
        d = view.definition
        stem = layout.reference_stem(kind, view.id, d["radius"], d["falloff"], d["weighting"], d == self.definition)
        return self.path / layout.npz(stem)

    def heightfield_file(self, view: View) -> Path:
        """images/<view>/heightfield.npz (the height-field reference) for the primary definition,
        heightfield-r<R>-<falloff>-<weighting>.npz else (docs/definition.md, "The height-field reference")."""
        return self.reference_file(view, layout.HEIGHTFIELD)

    def method_defaults(self, method: str) -> dict[str, Any] | None:
        """The method's declared defaults, resolved for the run's definition (from the manifest)."""
        info = (self.manifest.get("methods") or {}).get(method)
        return info.get("defaults") if info else None


@dataclass
class Damage:
    """One damaged file of a run folder: what is wrong with it and what the report left out for it."""

    file: str  # relative to the run folder
    why: str
    lost: list[str] = field(default_factory=list)

    def line(self) -> str:
        return f"{self.file}: {self.why}; left out: {'; '.join(self.lost) or 'nothing'}"


@dataclass(frozen=True, eq=False)
class View:
    """One view of a run: scene, camera and resolution; ``id`` is its folder under images/."""

    id: str
    scene: str
    camera: str
    width: int
    height: int
    definition: dict[str, Any] = field(default_factory=dict)
    several_definitions: bool = False  # the run scores several: the title says which

    def __eq__(self, other: object) -> bool:
        return isinstance(other, View) and (self.id, self._definition()) == (other.id, other._definition())

    def __hash__(self) -> int:
        return hash((self.id, self._definition()))

    def _definition(self) -> tuple:
        d = self.definition
        return (float(d.get("radius", DEFAULT_RADIUS)), d.get("falloff"), d.get("weighting"))

    @property
    def key(self) -> str:
        """Unique among a run's views and definitions: a file-name part."""
        if not self.several_definitions:
            return self.id
        d = self.definition
        return f"{self.id}__r{d['radius']:g}-{d['falloff']}-{d['weighting']}"

    @property
    def title(self) -> str:
        text = f"{self.scene} / {self.camera} ({self.width}x{self.height})"
        if self.several_definitions:
            d = self.definition
            text += f", R = {d['radius']:g}, {d['falloff']} falloff, {d['weighting']} weighting"
        return text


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
    """Load a run folder; a UserError when it is not one or is of another schema version. An
    experiment's folder (``results/default``) or its ``latest`` pointer loads the run that finished last
    in it (docs/experiments.md, "The latest run")."""
    path = resolve_run_folder(path)
    manifest = read_manifest(path)
    missing: list[str] = []
    status = manifest.get("status")
    if status != "complete":
        missing.append(
            f"the run did not finish: manifest status {status!r} (interrupted, killed, crashed, or still "
            "running); no finish time, wall time or failure count"
        )
    table, source, unread, notes = read_results(path, tuple(manifest.get("metrics") or ()))
    run = RunFolder(path, manifest, table, source, missing, notes)
    _check_manifest(run)
    for line in unread:
        _results_damage(run, line)
    _rows_damage(run)
    _no_rows(run)
    _check_columns(run)
    _check_rows(run)
    _missing_runs(run)
    _missing_images(run)
    return run


def _no_rows(run: RunFolder) -> None:
    """A UserError when no row can be read of a run that has some: results.parquet and rows.jsonl
    damaged or gone. (A run killed before its first row has none, and is still reported.)"""
    if not run.table.empty:
        return
    recorded = run.manifest.get("rows") if run.manifest.get("status") == "complete" else None
    rows_file = run.path / layout.ROWS
    if isinstance(recorded, int) and recorded > 0 and run.source == layout.ROWS and rows_file.is_file():
        run.damage(rows_file, f"holds no whole row; the manifest records {recorded}", "every row")
    damaged = [d.line() for name, d in run.damaged.items() if name in (layout.RESULTS, layout.ROWS)]
    if damaged:
        raise UserError(f"{run.path}: nothing to report, no row can be read: " + "; ".join(damaged))
    if isinstance(recorded, int) and recorded > 0:
        raise UserError(
            f"{run.path}: nothing to report: the manifest records {recorded} rows, but there is neither "
            f"{layout.RESULTS} nor {layout.ROWS}"
        )


def _rows_damage(run: RunFolder) -> None:
    """rows.jsonl read in place of results.parquet for a run that finished: a line that is not whole
    JSON is damage (only a killed run can leave its last line cut off), recorded with the row it lost."""
    if run.source != layout.ROWS or run.manifest.get("status") != "complete":
        return
    prefix = f"{layout.ROWS}: "
    for note in list(run.notes):
        where, sep, _ = note.removeprefix(prefix).partition(" is not whole JSON")
        if note.startswith(prefix) and sep:
            run.notes.remove(note)
            run.damage(run.path / layout.ROWS, f"{where} is not whole JSON", f"the row of {where}")


def _check_manifest(run: RunFolder) -> None:
    """The manifest's record of the views and definitions, which every part of the report reads: one
    message naming manifest.json and the key when a hand edit (or a flipped bit) broke it."""
    file = run.path / layout.MANIFEST
    views, definitions = run.manifest.get("views"), run.manifest.get("definitions")
    view_keys, definition_keys = ("view", "scene", "camera", "width", "height"), ("radius", "falloff", "weighting")
    if not isinstance(views, list) or not all(isinstance(v, dict) and all(k in v for k in view_keys) for v in views):
        raise UserError(f"{file}: 'views' is not a list of views with {', '.join(view_keys)}: the manifest is damaged")
    if definitions is not None and not (
        isinstance(definitions, list)
        and definitions
        and all(isinstance(d, dict) and all(k in d for k in definition_keys) for d in definitions)
    ):
        raise UserError(
            f"{file}: 'definitions' is not a list of AO definitions with {', '.join(definition_keys)}: "
            "the manifest is damaged"
        )


def _results_damage(run: RunFolder, line: str) -> None:
    """A line of read_results' ``missing``: a damaged results.parquet or rows.jsonl goes to the damaged
    files (what the report left out for it), anything else stays missing."""
    name, sep, why = line.partition(UNREADABLE)
    if not sep or name not in (layout.RESULTS, layout.ROWS):
        run.missing.append(line)
        return
    why = why.strip().removeprefix("(").removesuffix(")")
    if not why.startswith("a folder"):
        why = f"not a readable {'Parquet file' if name == layout.RESULTS else 'file'} ({why})"
    if name == layout.RESULTS and run.source == layout.ROWS and not run.table.empty:
        lost = f"nothing: its {len(run.table)} rows read from {layout.ROWS} instead"
    else:
        lost = "every row"
    run.damage(run.path / name, why, lost)


REQUIRED_COLUMNS = ("scene", "camera", "view", "method", "params", "status")


def _check_columns(run: RunFolder) -> None:
    if run.table.empty:
        return
    absent = [c for c in REQUIRED_COLUMNS if c not in run.table.columns]
    if absent:
        raise UserError(f"{run.path / run.source}: the results lack the columns {absent}: not an aobench results table")


def _check_rows(run: RunFolder) -> None:
    """Rows whose ``params`` (or ``post``) is not the JSON the runner wrote (a flipped bit inside the
    string leaves the line JSON): left out, each recorded as damage of the file it came from."""
    if run.table.empty:
        return
    bad = []
    for i, row in enumerate(run.table.to_dict("records"), 1):
        params, post = row.get("params"), row.get("post")
        if not _json_is(params, dict) or (isinstance(post, str) and not _json_is(post, list)):
            bad.append(i)
            run.damage(
                run.path / run.source,
                "some rows' params or post are not JSON",
                f"row {i} ({row.get('view')} {row.get('method')})",
            )
    if bad:
        run.table = run.table.drop(index=run.table.index[[i - 1 for i in bad]]).reset_index(drop=True)


def _json_is(text: Any, kind: type) -> bool:
    try:
        return isinstance(json.loads(text), kind)
    except (TypeError, ValueError):
        return False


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
        run.missing.append(f"{views_planned - views_seen} of {views_planned} views have no row at all")


def _missing_settings(run: RunFolder) -> list[str]:
    """'scene/camera method setting' for each planned setting without a row, on the views that have rows.

    The settings are those the manifest records: the sweeps as the planner expanded and resolved them."""
    if run.table.empty:
        return []
    settings = planned_settings(run)
    present = {(r.view, r.method, r.params) for r in run.table[["view", "method", "params"]].itertuples()}
    out = []
    for view in run.views():
        for method, method_settings in settings.items():
            for params in method_settings:
                key = json.dumps(params, sort_keys=True)
                if (view.id, method, key) not in present:
                    out.append(f"{view.id} {method} {_short(params, method_settings)}")
    return out


def planned_settings(run: RunFolder) -> dict[str, list[dict[str, Any]]]:
    """Every parameter setting the experiment planned, per method, as the runner resolved them
    (the manifest's record: no plugin or experiment file is needed to read a run)."""
    return {name: list(info.get("settings") or []) for name, info in (run.manifest.get("methods") or {}).items()}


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
        else "references are copied into the run folder when a run ends"
    )
    for view in run.views():
        ref = run.reference_file(view)
        if _not_a_file(run, ref):  # what is left out for it: said where it would be read
            continue
        if not ref.is_file():
            run.missing.append(f"{ref.relative_to(run.path)} ({why}): no error maps for this view")
        hf = run.heightfield_file(view)
        if not _not_a_file(run, hf) and finished and not hf.is_file() and _has_hf(run, view):
            run.missing.append(
                f"{hf.relative_to(run.path)} (the height-field reference, scored against by rmse_hf): "
                "no representation image for this view"
            )
    if "image" in run.table.columns:
        for image in run.table["image"]:
            if isinstance(image, str) and image and not (run.path / image).is_file():
                if not _not_a_file(run, run.path / image):
                    run.missing.append(f"{image} (a method image named in the results)")
    paths = run.path / layout.PATHS
    if (
        not _not_a_file(run, paths, "the temporal stability section")
        and finished
        and not paths.is_file()
        and _has_paths(run)
    ):
        run.missing.append(f"{layout.PATHS} (the per-path summary): no temporal stability section")


def _not_a_file(run: RunFolder, path: Path, lost: str | None = None) -> bool:
    """Whether ``path`` is there but is no file (a folder in its place): recorded as damaged."""
    if path.exists() and not path.is_file():
        run.damage(path, "a folder, not a file" if path.is_dir() else "not a regular file", lost)
        return True
    return False


def _has_hf(run: RunFolder, view: View) -> bool:
    """Whether the view's rows were scored against a height-field reference (so its file should be there)."""
    rows = run.view_rows(view)
    return "rmse_hf" in rows and bool(rows["rmse_hf"].notna().any())


def _has_paths(run: RunFolder) -> bool:
    """Whether some row is a frame of a camera path (so paths.parquet should be there)."""
    return "path" in run.table and bool((run.table["path"].fillna("").astype(str) != "").any())
