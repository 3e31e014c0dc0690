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
import fcntl
import functools
import json
import os
import signal
import sys
import threading
import time
from contextlib import contextmanager
from datetime import datetime, timezone
from pathlib import Path
from typing import Any

from aobench import __version__
from aobench.errors import UserError
from aobench.experiment.plan import MethodJob, Plan, ReferenceJob, make_plan
from aobench.experiment.task import ReferenceTask, RunOutcome, RunTask, ViewSpec
from aobench.fileio import atomic_write
from aobench.provenance import git_commit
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
from aobench.timing import load_average

EXIT_FAILED_ROWS = 3  # `aobench run` completed, but some rows failed (README, "Exit codes")
EXIT_INTERRUPTED = 130


class RunResult:
    """A finished run: its run folder, how many rows it has and how many failed, and its results
    table (pandas, one row per method run); unpacks as ``(table, run_dir)``. The table is read from
    the run folder's results.parquet when first asked for, so a caller that needs only the folder and
    the counts (``aobench run --quiet``) never imports pandas (README, "Set-up: two commands")."""

    def __init__(self, run_dir: Path | None, rows: int = 0, failures: int = 0) -> None:
        self.run_dir = run_dir
        self.rows = rows
        self.failures = failures

    @functools.cached_property
    def table(self):
        if self.run_dir is None:  # a dry run renders nothing
            import pandas as pd

            return pd.DataFrame()
        from aobench.results.folder import read_manifest, read_results

        return read_results(self.run_dir, tuple(read_manifest(self.run_dir)["metrics"]))[0]

    def __iter__(self):
        return iter((self.table, self.run_dir))


class RunInterrupted(UserError):
    """SIGINT or SIGTERM stopped the run; what finished is in the run folder."""

    exit_code = EXIT_INTERRUPTED


class _Stop(BaseException):
    """Raised by the SIGTERM handler (BaseException, like KeyboardInterrupt, so no ``except
    Exception`` on the way swallows it)."""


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
    writing through a link there)."""

    def __init__(self, plan: Plan, run_dir: Path) -> None:
        self.plan = plan
        self.run_dir = run_dir
        self.folders: dict[Path, Path] = {}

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
        if stem.parent not in self.folders:
            self.folders[stem.parent] = contained(self.run_dir, self.run_dir / stem.parent)
        folder = self.folders[stem.parent]
        atomic_write(folder / name.name, lambda fh: fh.write(entry.npz))
        png = folder / f"{stem.name}.png"
        if entry.preview is not None:  # the store's checked preview: bytes copied, not encoded again
            atomic_write(png, lambda fh: fh.write(entry.preview))
        elif kind != "score":  # an image stored before previews were: encoded from its arrays
            decoded = store.get(kind, key)
            if decoded is not None and "accessibility" in decoded.arrays:
                write_accessibility(png, decoded.arrays["accessibility"], {})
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


def _reference_name(ref: ReferenceJob, plan: Plan) -> str:
    return _definition_name("reference", ref.definition, plan)


def _definition_name(kind: str, d, plan: Plan) -> str:
    """The run folder's name of a reference: ``<kind>`` (reference, heightfield) for the experiment's
    primary definition, ``<kind>-r<radius>-<falloff>-<weighting>`` for another one (swept, or one a
    method estimates)."""
    return kind if d == plan.definition else f"{kind}-r{d.radius:g}-{d.falloff}-{d.weighting}"


# ---------------------------------------------------------------- the output folder's lock


@contextmanager
def output_lock(output: Path):
    """One run at a time per output folder: two runs sharing a machine time each other, and
    share one store. A second run is refused (README, "Execution"); the lock dies with its
    process (kill -9 included), so a killed run never blocks the next."""
    output.mkdir(parents=True, exist_ok=True)
    path = output / ".lock"
    fh = open(path, "a+")
    try:
        try:
            fcntl.flock(fh, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            fh.seek(0)
            holder = fh.read().strip() or "unknown"
            raise UserError(
                f"{output} is in use by another aobench run ({holder}); wait for it to finish or give "
                "another --out (two runs on one machine would time each other)"
            ) from None
        fh.seek(0)
        fh.truncate()
        fh.write(f"pid {os.getpid()} since {datetime.now(timezone.utc).isoformat(timespec='seconds')}")
        fh.flush()
        yield
    finally:
        fh.close()


@contextmanager
def _stop_on_sigterm():
    """SIGTERM ends a run as Ctrl-C does: cleanly, with the manifest saying so."""

    def stop(signum, frame):
        raise _Stop()

    if threading.current_thread() is not threading.main_thread():  # signals reach the main thread only
        yield
        return
    previous = signal.signal(signal.SIGTERM, stop)
    try:
        yield
    finally:
        signal.signal(signal.SIGTERM, previous)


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
    """Run an experiment (a YAML path or a dict in the same format); the results table and the run folder.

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
        return RunResult(None)
    label = str(plan.path) if plan.path else "<experiment>"
    try:
        plan.store.writable()
    except OSError as exc:
        raise UserError(f"{label}: output: cannot write to {plan.output} ({exc.strerror or exc})") from None
    if progress is None:
        progress = sys.stderr.isatty()
    with output_lock(plan.output), _stop_on_sigterm():
        result = _run(plan, force, progress, executor, address)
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
) -> Execution:
    """Run ``references``, then ``runs`` (jobs of ``plan``) through the executor ``pool`` into the plan's
    store, one row per run: what the store holds intact is read back unless ``fresh_after`` is set
    (``--force``), a run whose reference or native reference failed is a failed row, and temporal frames run
    after the frames they read (``_waves``). ``aobench run`` and ``aobench tune`` both run their jobs here
    (README, "Tuning": a trial is a run). ``run_dir``: copy each run's output there (the row's ``image``);
    ``on_row``: called with each row as it is made (the run folder's ``rows.jsonl``); ``done``: the
    Execution to fill, for a caller that keeps what finished when it is stopped."""
    done = done if done is not None else Execution()
    bar = bar or _Progress(0, enabled=False)
    force = fresh_after is not None

    def emit(row: dict) -> None:
        done.rows.append(row)
        if on_row is not None:
            on_row(row)

    images = _Images(plan, run_dir) if run_dir is not None else None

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


def _run(plan: Plan, force: bool, progress: bool, executor: str | None, address: str | None) -> RunResult:
    run_id = datetime.now(timezone.utc).strftime("%Y%m%d-%H%M%S") + f"-{os.getpid()}"
    run_dir = contained(plan.output, plan.output / plan.name / run_id)
    (run_dir / "images").mkdir(parents=True, exist_ok=True)
    fresh_after = time.time() if force else None
    manifest = {
        "experiment": plan.name,
        "run_id": run_id,
        "status": "running",
        "created": datetime.now(timezone.utc).isoformat(),
        "aobench_version": __version__,
        "git_commit": git_commit(),
        **plan.environment,
        "experiment_file": str(plan.path) if plan.path else None,
        "experiment_spec": plan.spec.model_dump(),
        "metrics": list(plan.metrics),
        "definitions": [d.as_dict() for d in plan.definitions],  # the first is the primary one
        "views": [v.record() for v in plan.views],
        "methods": plan.methods,
        "counts": {k: list(v) for k, v in plan.counts().items()},
        "executor": executor or plan.spec.executor,
        "force": force,
        "load_avg_before": load_average(),
    }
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
        pool = make_executor(
            executor or plan.spec.executor,
            str(store.root),
            [str(p) for p in plan.plugin_paths],
            address,
            plan.spec.timing.shared_host,
        )
        if getattr(pool, "cluster", None) is not None:  # the Ray cluster's nodes (README, "Ray")
            manifest["cluster"] = pool.cluster
            write_manifest(run_dir, manifest)
        execute(plan, pool, plan.references, plan.runs, done, fresh_after=fresh_after, run_dir=run_dir,
                on_row=log.append, bar=bar)  # fmt: skip
    except (KeyboardInterrupt, _Stop):
        status = "interrupted"
    except UserError as exc:  # the worker cannot start, the disk is full: keep what finished, say why
        status, fault = "failed", exc
    finally:
        if pool is not None:
            pool.close()
        bar.close()
        log.close()
    rows.sort(key=lambda row: order[row["task_key"]])  # plan order, whatever order tasks finished in
    images = _Images(plan, run_dir)
    for job in {j.heightfield["key"]: j for j in plan.runs if j.heightfield}.values():  # per view and definition
        name = _definition_name("heightfield", job.definition, plan)
        images.copy("heightfield", job.heightfield["key"], Path("images") / job.view.folder / name)
    for ref in plan.references:
        if ref.key not in reference_errors:
            images.copy("reference", ref.key, Path("images") / ref.view.folder / _reference_name(ref, plan))
    write_results(run_dir, rows, plan.metrics)
    if status == "complete":  # flicker and the rest need a path's frames in order (aobench/experiment/paths.py)
        from aobench.experiment.paths import path_summaries

        write_paths(run_dir, path_summaries(plan, rows))
    status_counts = collections.Counter(row["status"] for row in rows)  # the rows as results.parquet holds them
    failures = len(rows) - status_counts["ok"]
    manifest.update(
        {
            "status": status,
            "finished": datetime.now(timezone.utc).isoformat(),
            "wall_time_s": time.perf_counter() - t_start,
            "task_time_s": done.task_seconds,
            "rows": len(rows),
            "failures": failures,
            "status_counts": dict(status_counts.most_common()),
            "reference_failures": {
                f"{ref.view.folder}/{_reference_name(ref, plan)}": reference_errors[ref.key]
                for ref in plan.references
                if ref.key in reference_errors
            },
            "error": str(fault) if fault else None,
            "load_avg_after": load_average(),
            "calibration": calibration_summary(rows),
        }
    )
    write_manifest(run_dir, manifest)
    if fault is not None:
        raise fault
    if status == "interrupted":
        raise RunInterrupted(f"interrupted: {len(rows)} of {len(plan.runs)} rows finished and are kept in {run_dir}")
    return RunResult(run_dir, len(rows), failures)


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


class _Progress:
    """A rich progress bar (tasks done and left, ETA) on stderr, or nothing."""

    def __init__(self, total: int, enabled: bool) -> None:
        self.bar = None
        if enabled and total:
            from rich.console import Console
            from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeRemainingColumn

            self.bar = Progress(
                TextColumn("{task.description:<40}"),
                BarColumn(),
                MofNCompleteColumn(),
                TextColumn("ETA"),
                TimeRemainingColumn(),
                console=Console(stderr=True),
                transient=False,
            )
            self.bar.start()
            self.task = self.bar.add_task("planning", total=total)

    def describe(self, text: str) -> None:
        if self.bar:
            self.bar.update(self.task, description=text[:40])

    def advance(self, n: int = 1) -> None:
        if self.bar and n:
            self.bar.advance(self.task, n)

    def close(self) -> None:
        if self.bar:
            self.bar.update(self.task, description="done")
            self.bar.stop()
