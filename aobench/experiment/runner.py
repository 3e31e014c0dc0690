"""Run a planned experiment: execute what is not cached and write the run folder.

The run folder is written through its contract (aobench/results; README, "The run folder"):
``rows.jsonl`` as each task finishes (a killed run keeps what it finished), ``results.parquet``
and ``manifest.json`` at the end, and ``images/<view>/`` with copies of each view's reference
and of each run's accessibility, which the run folder owns (editing one changes no other run).

Rows come from the workers, which score every run they do; a row is cached only when the
run's stored output and its stored score both read back intact. The runner never scores.
"""

from __future__ import annotations

import collections
import json
import sys
import time
from datetime import datetime, timezone
from pathlib import Path
from typing import Any

from aobench import __version__
from aobench.errors import UserError
from aobench.experiment import replay
from aobench.experiment.output_folder import (
    RunInterrupted,
    Stop,
    new_run_folder,
    output_lock,
    run_identity,
    stop_on_sigterm,
)
from aobench.experiment.plan import MethodJob, Plan, ReferenceJob, make_plan
from aobench.experiment.progress import Progress as _Progress
from aobench.experiment.result import RunResult
from aobench.experiment.task import ReferenceTask, RunOutcome, RunTask, ViewSpec
from aobench.fileio import atomic_write
from aobench.provenance import load_average
from aobench.results import (
    RowLog,
    contained,
    flip_map_file,
    row_status,
    write_manifest,
    write_paths,
    write_results,
)
from aobench.results.contract import params_json

EXIT_FAILED_ROWS = 3  # `aobench run` completed, but some rows failed (README, "Exit codes")


# ---------------------------------------------------------------- tasks and rows


def _view_spec(view) -> ViewSpec:
    return ViewSpec(str(view.scene.path), view.camera.name, view.resolution_override)


def reference_task(job: ReferenceJob, plan: Plan, fresh_after: float | None) -> ReferenceTask:
    return ReferenceTask(
        view=_view_spec(job.view),
        key=job.key,
        definition=job.definition.as_dict(),
        target_stderr=job.target_stderr,
        max_spp=job.max_spp,
        seed=job.seed,
        time_limit_s=plan.spec.reference.time_limit_s,
        fresh_after=fresh_after,
        label=f"reference {job.view.label}",
        heightfield=plan.heightfields.get(job.key),
    )


def run_task(job: MethodJob, plan: Plan, fresh_after: float | None) -> RunTask:
    timing = plan.spec.timing
    return RunTask(
        view=_view_spec(job.view),
        key=job.key,
        definition=job.definition.as_dict(),
        method=job.base_method,
        params=job.params,
        gbuffer_key=job.gbuffer.key,
        channels=tuple(job.gbuffer.channels),
        reference_key=job.reference.key,
        score_key=job.score_key,
        warmup=timing.warmup,
        repeats=timing.repeats,
        clock=timing.clock,
        time_limit_s=timing.time_limit_s,
        fresh_after=fresh_after,
        label=f"{job.method} {job.view.label}",
        post=job.post,
        stage_key=job.stage_key,
        native_reference_key=job.native.key if job.native else None,
        calibrate=job.calibrate,
        max_repeats=max(timing.max_repeats, timing.repeats),
        rel_ci=timing.rel_ci,
        heightfield=job.heightfield,
        history=job.history,
    )


def _waves(jobs: list[MethodJob]) -> list[list[MethodJob]]:
    """``jobs`` in rounds: a temporal frame runs in the round after its previous frame, whose stored
    output it reads (README, "Post passes"), so no executor can start it first; plan order within each."""
    rounds: dict[str, int] = {}
    waves: list[list[MethodJob]] = []
    for job in jobs:  # plan order puts a path's frames in order
        r = rounds[job.history["key"]] + 1 if job.history and job.history["key"] in rounds else 0
        rounds[job.key] = r
        waves.extend([] for _ in range(r + 1 - len(waves)))
        waves[r].append(job)
    return waves


def _row(job: MethodJob, plan: Plan, status: str, error: str | None, outcome: RunOutcome | None, image) -> dict:
    from aobench.metrics import CALIBRATED_COLUMNS, HEIGHTFIELD_COLUMNS, METRIC_COLUMNS, NATIVE_COLUMNS

    meta = outcome.meta if outcome else {}
    metrics = outcome.metrics if outcome else {}
    if status == "ok":
        status, error = row_status(metrics)
    row: dict[str, Any] = {
        "scene": job.view.scene.name,
        "camera": job.view.camera.name,
        "view": job.view.folder,
        "width": job.view.camera.width,
        "height": job.view.camera.height,
        "path": job.view.camera.path,
        "frame": job.view.camera.frame,
        "method": job.method,
        "base_method": job.base_method,
        "post": json.dumps([{"name": name, "params": params} for name, params in job.post], sort_keys=True),
        "params": params_json(job.row_params),
        "seed": job.params.get("seed"),
        "ao_radius": job.definition.radius,
        "ao_falloff": job.definition.falloff,
        "ao_weighting": job.definition.weighting,
    }
    for col in ("time_ms_median", "time_ms_iqr", "time_ms_min", "method_time_ms", "post_time_ms"):
        row[col] = meta.get(col, float("nan"))
    for col in ("time_ms_ci_low", "time_ms_ci_high", "calibration_ms", "load_avg", "gbuffer_time_ms", "prepare_ms"):
        row[col] = meta.get(col, float("nan"))
    row["times_ms"] = list(meta.get("times_ms") or [])
    row["repeats"] = meta.get("repeats", len(row["times_ms"]) or None)
    row["clock"] = meta.get("clock")
    row["renderer"] = meta.get("renderer")
    for col in ("node", "host", "machine"):  # where it was rendered and timed (runs stored earlier may lack them)
        row[col] = meta.get(col)
    for m in METRIC_COLUMNS:
        if m in plan.metrics:
            row[m] = metrics.get(m, float("nan"))
    for m in (*NATIVE_COLUMNS, *CALIBRATED_COLUMNS, *HEIGHTFIELD_COLUMNS):
        row[m] = metrics.get(m, float("nan"))
    row.update({f"param_{k}": v for k, v in job.row_params.items() if k != "seed"})
    row.update(
        {
            "status": status,
            "error": error,
            "cache_hit": bool(outcome.cache_hit) if outcome else False,
            "task_key": job.key,
            "image": image,
        }
    )
    return row


# ---------------------------------------------------------------- the run folder's images


class _Images:
    """The run folder's copies of store entries, under ``images/`` (README, "The run folder"). Each
    folder is checked to lie inside the run folder once, not each file: resolving every path was a
    tenth of a cached rerun, and a file name is one component that atomic_write replaces (never
    writing through a link there). ``copies`` lists every file copied as (kind, key, suffix, the run
    folder's path); with no ``run_dir`` nothing is written and ``copies`` is what would be (a replay
    record's, aobench/experiment/replay.py), and ``encoded`` says whether a preview had to be encoded
    from an entry's arrays rather than copied."""

    def __init__(self, plan: Plan, run_dir: Path | None) -> None:
        self.plan = plan
        self.run_dir = run_dir
        self.folders: dict[Path, Path] = {}
        self.copies: list[tuple[str, str, str, str]] = []
        self.encoded = False

    def copy(self, kind: str, key: str, stem: Path, entry=None) -> str | None:
        """Copy a checked store entry's arrays into the run folder as ``stem``.npz and, for an image
        (not a score's FLIP map), its PNG preview; the run folder's relative path of the .npz, or None
        when the entry is not intact. ``entry``: the entry already read and checked (a cached run's),
        so it is not read again."""
        from aobench.output import write_accessibility

        store = self.plan.store
        if entry is None:  # copied as bytes: decoded only to encode a preview
            entry = store.get(kind, key, decode=False)
        if entry is None or entry.npz is None:
            return None
        name = stem.parent / f"{stem.name}.npz"  # not with_suffix: a radius such as 0.5 has a dot
        png = stem.parent / f"{stem.name}.png"
        self.copies.append((kind, key, ".npz", name.as_posix()))
        if entry.preview is not None:
            self.copies.append((kind, key, ".png", png.as_posix()))
        elif kind != "score":
            self.encoded = True
        if self.run_dir is None:
            return name.as_posix()
        if stem.parent not in self.folders:
            self.folders[stem.parent] = contained(self.run_dir, self.run_dir / stem.parent)
        folder = self.folders[stem.parent]
        atomic_write(folder / name.name, lambda fh: fh.write(entry.npz))
        if entry.preview is not None:  # the store's checked preview: bytes copied, not encoded again
            atomic_write(folder / png.name, lambda fh: fh.write(entry.preview))
        elif kind != "score":  # an image stored before previews were: encoded from its arrays
            decoded = store.get(kind, key)
            if decoded is not None and "accessibility" in decoded.arrays:
                write_accessibility(folder / png.name, decoded.arrays["accessibility"], {})
        return name.as_posix()

    def run(self, job: MethodJob, stored=None) -> str | None:
        """Copy a run's image and its score's FLIP map into the run folder; ``stored``: the (run, score)
        entries ``_cached`` has read and checked, else they are read here."""
        run, score = stored or (None, None)
        stem = Path("images") / job.view.folder / f"{job.method}-{job.key[:12]}"
        name = self.copy("run", job.key, stem, run)
        if name is not None:  # the score's FLIP map, for the report's grid (a score stored without one: none)
            self.copy("score", job.score_key, Path(flip_map_file(name)).with_suffix(""), score)
        return name

    def views(self, reference_errors: dict[str, str]) -> None:
        """Copy each view's references and height-field references (those that did not fail)."""
        plan = self.plan
        for job in {j.heightfield["key"]: j for j in plan.runs if j.heightfield}.values():  # per view and definition
            name = _definition_name("heightfield", job.definition, plan)
            self.copy("heightfield", job.heightfield["key"], Path("images") / job.view.folder / name)
        for ref in plan.references:
            if ref.key not in reference_errors:
                self.copy("reference", ref.key, Path("images") / ref.view.folder / _reference_name(ref, plan))


def _reference_name(ref: ReferenceJob, plan: Plan) -> str:
    return _definition_name("reference", ref.definition, plan)


def _definition_name(kind: str, d, plan: Plan) -> str:
    """The run folder's name of a reference: ``<kind>`` (reference, heightfield) for the experiment's
    primary definition, ``<kind>-r<radius>-<falloff>-<weighting>`` for another one (swept, or one a
    method estimates)."""
    return kind if d == plan.definition else f"{kind}-r{d.radius:g}-{d.falloff}-{d.weighting}"


# ---------------------------------------------------------------- executors


def make_executor(
    name: str, store_root: str, plugin_paths: list[str], address: str | None = None, shared_host: str = "refuse"
):
    if name == "local":
        if address:
            raise UserError("--address is for the ray executor (use --executor ray)")
        from aobench.experiment.executor import LocalExecutor

        return LocalExecutor(store_root, plugin_paths)
    if name == "ray":
        from aobench.experiment.ray_executor import RayExecutor

        return RayExecutor(store_root, plugin_paths, address, shared_host=shared_host)
    raise UserError(f"unknown executor {name!r} (local or ray)")


# ---------------------------------------------------------------- run


def run(
    source: str | Path | dict,
    out: str | Path | None = None,
    *,
    force: bool = False,
    dry_run: bool = False,
    progress: bool | None = None,
    executor: str | None = None,
    address: str | None = None,
    report: bool = False,
) -> RunResult:
    """Plan and run an experiment (a YAML path or a dict in the same format); the results table and the
    run folder. Never replays (:func:`aobench.experiment.run` does, when it can), and leaves the
    replay record of a complete run from a file (aobench/experiment/replay.py).

    Everything is validated before anything renders. Artifacts are keyed by the content of their
    inputs, so a rerun computes only what changed; ``force`` recomputes everything the run needs
    (G-buffers, references, method runs and scores). Raises RunInterrupted on SIGINT/SIGTERM.
    ``progress``: a progress bar on stderr; None (the default) shows it only when stderr is a
    terminal, so a script's or a pipe's log holds no bar (with it, the report's steps). ``report``:
    write report.md and report.html into the run folder at the end, as ``aobench run`` does unless
    ``--no-report``; off by default here, since a script mostly wants the table (README, "Python API").
    """
    plan = make_plan(source, out)
    if dry_run:
        print_plan(plan)
        print(f"  replay: {replay.status(source, out, executor, address)}")
        return RunResult(None)
    label = str(plan.path) if plan.path else "<experiment>"
    try:
        plan.store.writable()
    except OSError as exc:
        raise UserError(f"{label}: output: cannot write to {plan.output} ({exc.strerror or exc})") from None
    if progress is None:
        progress = sys.stderr.isatty()
    fingerprint = (
        None if isinstance(source, dict) else replay.fingerprint(plan, replay.replay_invocation(source, out, executor))
    )
    with output_lock(plan.output), stop_on_sigterm():
        result = _run(plan, force, progress, executor, address, fingerprint)
    if report:
        _write_report(result.run_dir, progress)
    return result


def _write_report(run_dir: Path, progress: bool) -> None:
    from aobench.report import report_run
    from aobench.report.cli import print_progress

    try:
        report_run(run_dir, progress=print_progress if progress else None)
    except UserError as exc:  # the run itself succeeded; say why there is no report
        print(f"aobench: warning: no report: {exc}", file=sys.stderr)


class Execution:
    """What ``execute`` has done so far: the rows in the order their tasks finished, each failed
    reference's message by its key, and the seconds its tasks took. Filled as tasks finish, so a
    caller stopped midway (Ctrl-C) keeps what finished."""

    def __init__(self) -> None:
        self.rows: list[dict] = []
        self.reference_errors: dict[str, str] = {}
        self.task_seconds = 0.0


def execute(
    plan: Plan,
    pool,
    references: list[ReferenceJob],
    runs: list[MethodJob],
    done: Execution | None = None,
    *,
    fresh_after: float | None = None,
    run_dir: Path | None = None,
    on_row=None,
    bar: _Progress | None = None,
    images: _Images | None = None,
) -> Execution:
    """Run ``references``, then ``runs`` (jobs of ``plan``) through the executor ``pool`` into the plan's
    store, one row per run: what the store holds intact is read back unless ``fresh_after`` is set
    (``--force``), a run whose reference or native reference failed is a failed row, and temporal frames run
    after the frames they read (``_waves``). ``aobench run`` and ``aobench tune`` both run their jobs here
    (README, "Tuning": a trial is a run). ``run_dir``: copy each run's output there (the row's ``image``);
    ``on_row``: called with each row as it is made (the run folder's ``rows.jsonl``); ``done``: the
    Execution to fill, for a caller that keeps what finished when it is stopped; ``images``: the
    _Images that copies (or, with no run folder, lists) each run's output, instead of one for ``run_dir``."""
    done = done if done is not None else Execution()
    bar = bar or _Progress(0, enabled=False)
    force = fresh_after is not None

    def emit(row: dict) -> None:
        done.rows.append(row)
        if on_row is not None:
            on_row(row)

    if images is None and run_dir is not None:
        images = _Images(plan, run_dir)

    def image(job: MethodJob, stored=None) -> str | None:
        return images.run(job, stored) if images is not None else None

    pending_refs = [r for r in references if force or not _reference_cached(r, plan)]
    bar.advance(len(references) - len(pending_refs))
    bar.describe("references")
    for ref, outcome, result in pool.map([(r, reference_task(r, plan, fresh_after)) for r in pending_refs]):
        if outcome == "ok":
            done.task_seconds += result.task_time_s
        else:
            done.reference_errors[ref.key] = f"the view's reference {outcome}: {result}"
        bar.advance()
    pending_runs = []
    for job in runs:
        errors = done.reference_errors
        failed = [errors[r.key] for r in (job.reference, job.native) if r and r.key in errors]
        if failed:
            emit(_row(job, plan, "failed", failed[0], None, None))
            bar.advance()
            continue
        cached = None if force else _cached(job, plan)
        if cached is None:
            pending_runs.append(job)
            continue
        outcome, stored = cached
        emit(_row(job, plan, "ok", None, outcome, image(job, stored)))
        bar.advance()
    bar.describe("method runs")
    for wave in _waves(pending_runs):
        for job, outcome, result in pool.map([(j, run_task(j, plan, fresh_after)) for j in wave]):
            bar.describe(f"{job.method} {job.view.label}")
            if outcome == "ok":
                done.task_seconds += result.task_time_s
                emit(_row(job, plan, "ok", None, result, image(job)))
            else:
                emit(_row(job, plan, outcome, str(result), None, None))
            bar.advance()
    return done


def _run(plan: Plan, force: bool, progress: bool, executor: str | None, address: str | None, fingerprint) -> RunResult:
    """Execute ``plan`` into a new run folder; ``fingerprint``: what the plan's replay record checks
    (aobench/experiment/replay.py), None for a plan that is not replayed."""
    run_id, run_dir = new_run_folder(plan.output, plan.name)
    fresh_after = time.time() if force else None
    executor_name = executor or plan.spec.executor
    manifest = _manifest_start(plan, executor_name, force)
    manifest.update(run_identity(run_id))
    write_manifest(run_dir, manifest)
    log = RowLog(run_dir)
    done = Execution()  # filled as tasks finish, so an interrupted run keeps what finished
    rows, reference_errors = done.rows, done.reference_errors
    store = plan.store
    t_start = time.perf_counter()
    bar = _Progress(len(plan.references) + len(plan.runs), enabled=progress)
    order = {job.key: i for i, job in enumerate(plan.runs)}

    pool = None
    status, fault = "complete", None
    try:
        pool = make_executor(executor_name, str(store.root), [str(p) for p in plan.plugin_paths], address,
                             plan.spec.timing.shared_host)  # fmt: skip
        if getattr(pool, "cluster", None) is not None:  # the Ray cluster's nodes (README, "Ray")
            manifest["cluster"] = pool.cluster
            write_manifest(run_dir, manifest)
        execute(plan, pool, plan.references, plan.runs, done, fresh_after=fresh_after, run_dir=run_dir,
                on_row=log.append, bar=bar)  # fmt: skip
    except (KeyboardInterrupt, Stop):
        status = "interrupted"
    except UserError as exc:  # the worker cannot start, the disk is full: keep what finished, say why
        status, fault = "failed", exc
    finally:
        if pool is not None:
            pool.close()
        bar.close()
        log.close()
    rows.sort(key=lambda row: order[row["task_key"]])  # plan order, whatever order tasks finished in
    _Images(plan, run_dir).views(reference_errors)
    write_results(run_dir, rows, plan.metrics)
    if status == "complete":  # flicker and the rest need a path's frames in order (aobench/experiment/paths.py)
        from aobench.experiment.paths import path_summaries

        write_paths(run_dir, path_summaries(plan, rows))
    manifest.update(_manifest_end(plan, rows, status, done, fault))
    manifest.update({"wall_time_s": time.perf_counter() - t_start, "load_avg_after": load_average()})
    write_manifest(run_dir, manifest)
    if fault is not None:
        raise fault
    if status == "interrupted":
        raise RunInterrupted(f"interrupted: {len(rows)} of {len(plan.runs)} rows finished and are kept in {run_dir}")
    if status == "complete" and manifest["failures"] == 0 and executor_name == "local" and fingerprint is not None:
        _record_replay(plan, fingerprint)
    return RunResult(run_dir, len(rows), manifest["failures"])


def _manifest_start(plan: Plan, executor_name: str, force: bool) -> dict[str, Any]:
    """The manifest's fields known before anything runs, but for the run's identity (run_identity)."""
    return {
        "experiment": plan.name,
        "status": "running",
        "aobench_version": __version__,
        **plan.environment,
        "experiment_file": str(plan.path) if plan.path else None,
        "experiment_spec": plan.spec.model_dump(),
        "metrics": list(plan.metrics),
        "definitions": [d.as_dict() for d in plan.definitions],  # the first is the primary one
        "views": [v.record() for v in plan.views],
        "methods": plan.methods,
        "counts": {k: list(v) for k, v in plan.counts().items()},
        "executor": executor_name,
        "force": force,
        "replayed": False,
    }


def _manifest_end(plan: Plan, rows: list[dict], status: str, done: Execution, fault) -> dict[str, Any]:
    """The manifest's fields written when the run ends, but for its wall time and load after."""
    errors = done.reference_errors
    status_counts = collections.Counter(row["status"] for row in rows)  # the rows as results.parquet holds them
    return {
        "status": status,
        "finished": datetime.now(timezone.utc).isoformat(),
        "task_time_s": done.task_seconds,
        "rows": len(rows),
        "failures": len(rows) - status_counts["ok"],
        "status_counts": dict(status_counts.most_common()),
        "reference_failures": {
            f"{ref.view.folder}/{_reference_name(ref, plan)}": errors[ref.key]
            for ref in plan.references
            if ref.key in errors
        },
        "error": str(fault) if fault else None,
        "calibration": calibration_summary(rows),
    }


class _NoPool:
    """The executor of a replay record's pass: everything is cached, so no task is started; one that
    is not (an entry damaged meanwhile) becomes a failed row, and the record is not written."""

    def map(self, tasks):
        return [(job, "failed", "not cached") for job, _ in tasks]


def _record_replay(plan: Plan, fingerprint: dict[str, Any]) -> None:
    """Write the replay record of this plan (aobench/experiment/replay.py): what a cached rerun would
    write, found by running the cached rerun's own pass over the store (nothing is copied), with every
    store entry that pass read. Not written when that pass is not all cache hits."""
    from aobench.experiment.paths import path_summaries

    plan.store.reads = {}
    try:
        images = _Images(plan, None)
        done = execute(plan, _NoPool(), plan.references, plan.runs, images=images)
        images.views(done.reference_errors)
        manifest = {**_manifest_start(plan, "local", False), **_manifest_end(plan, done.rows, "complete", done, None)}
        del manifest["finished"]  # a replay's own, as its run id and times are
        reads = plan.store.reads
    finally:
        plan.store.reads = None
    rows = done.rows
    if images.encoded or len(rows) != len(plan.runs) or not all(r["cache_hit"] and r["status"] == "ok" for r in rows):
        return
    try:
        replay.write_record(plan, fingerprint, manifest, rows, path_summaries(plan, rows), images.copies, reads)
    except UserError as exc:  # a full disk: the run is complete, only its replay is missing
        print(f"aobench: warning: no replay record: {exc}", file=sys.stderr)
    except (KeyboardInterrupt, Stop):  # the record is written last, whole or not at all
        print("aobench: interrupted writing the replay record; the run is complete", file=sys.stderr)


def calibration_summary(rows: list[dict]) -> dict[str, Any]:
    """The calibration kernel over the tasks this run timed (cached rows were timed earlier): its
    median, range, 10th and 90th percentiles and spread (p90 - p10) / median; a spread above
    CALIBRATION_SPREAD_LIMIT marks the run's timings unreliable (README, "Timing")."""
    import numpy as np

    from aobench.timing import CALIBRATION_SPREAD_LIMIT, calibration_spread

    fresh = [row.get("calibration_ms") for row in rows if not row.get("cache_hit")]
    values = np.array([v for v in fresh if v is not None], dtype=np.float64)
    values = values[~np.isnan(values)]
    if not values.size:
        return {"tasks": 0}
    spread = calibration_spread(values)
    p10, p90 = np.percentile(values, [10.0, 90.0])
    return {
        "tasks": int(values.size),
        "median_ms": float(np.median(values)),
        "min_ms": float(values.min()),
        "max_ms": float(values.max()),
        "p10_ms": float(p10),
        "p90_ms": float(p90),
        "spread": spread,
        "unreliable": bool(spread > CALIBRATION_SPREAD_LIMIT),
    }


def _reference_cached(ref: ReferenceJob, plan: Plan) -> bool:
    """The reference, and the height-field reference traced with it, both intact in the store (their
    bytes checked against their checksums; not decoded, as a cached run's are not)."""
    hf = plan.heightfields.get(ref.key)
    return plan.store.get("reference", ref.key, decode=False) is not None and (
        hf is None or plan.store.get("heightfield", hf["key"], decode=False) is not None
    )


def _cached(job: MethodJob, plan: Plan):
    """The stored outcome of a method run and its (run, score) store entries, both intact, or None. The
    arrays are checked against their checksums, not decoded: the run folder's copy takes these entries'
    bytes as they are, without reading them again."""
    run = plan.store.get("run", job.key, decode=False)
    score = plan.store.get("score", job.score_key, decode=False) if run is not None else None
    if run is None or score is None or not isinstance(score.metadata.get("metrics"), dict):
        return None
    return RunOutcome(run.metadata, score.metadata["metrics"], cache_hit=True), (run, score)


def print_plan(plan: Plan, file=None) -> None:
    file = file or sys.stdout
    counts = plan.counts()
    print(
        f"experiment {plan.name}: {len(plan.views)} views (scene x camera x resolution), "
        f"AO {', '.join(str(d.as_dict()) for d in plan.definitions)}",
        file=file,
    )
    for kind, (total, cached) in counts.items():
        print(f"  {kind}: {total} ({cached} cached, {total - cached} to compute)", file=file)
    by_method: dict[str, int] = {}
    for j in plan.runs:
        by_method[j.method] = by_method.get(j.method, 0) + 1
    for name, n in by_method.items():
        print(f"  {name}: {n // max(1, len(plan.views))} settings per view", file=file)
