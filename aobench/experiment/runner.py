"""The orchestrator: plan an experiment, turn its jobs into tasks, execute them through an executor
and record the run folder.

Planning is aobench/experiment/plan, execution aobench/experiment/execute (the tasks, the worker, the
executors), recording aobench/experiment/record (rows, images, the manifest, per-path summaries, the
replay record), and the run folder's files are written only through aobench/results, which names
them (docs/experiments.md, "The run folder"). This module joins them and does nothing else: rows come
from the workers, which score every run they do; a row is cached only when the run's stored output
and its stored score both read back intact. Nothing here writes a report (the command line and
:func:`aobench.run` ask for it).
"""

from __future__ import annotations

import sys
import time
from pathlib import Path
from typing import TYPE_CHECKING, Any, cast

from aobench.errors import UserError
from aobench.experiment.execute.task import ReferenceTask, RunMeta, RunOutcome, RunTask, ViewSpec
from aobench.experiment.plan import MethodJob, Plan, ReferenceJob, make_plan
from aobench.experiment.progress import Progress as _Progress
from aobench.experiment.record import replay
from aobench.experiment.record.images import RunImages
from aobench.experiment.record.manifest import manifest_end, manifest_start
from aobench.experiment.record.output_folder import (
    RunInterrupted,
    RunSignals,
    Stop,
    new_run_folder,
    output_lock,
    point_latest,
    run_identity,
)
from aobench.experiment.record.result import RunResult
from aobench.experiment.record.rows import method_row
from aobench.provenance import load_average
from aobench.results import (
    RowLog,
    write_manifest,
    write_paths,
    write_results,
)

if TYPE_CHECKING:
    from aobench.experiment.execute.executor import Executor

EXIT_FAILED_ROWS = 3  # `aobench run` completed, but some rows failed (docs/experiments.md, "Exit codes")


# ---------------------------------------------------------------- tasks and rows


def _view_spec(view) -> ViewSpec:
    return ViewSpec(str(view.scene.path), view.camera.name, view.resolution_override)


def reference_task(job: ReferenceJob, plan: Plan, fresh_after: float | None) -> ReferenceTask:
    return ReferenceTask(
        view=_view_spec(job.view),
        key=job.key,
        definition=job.definition,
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
        definition=job.definition,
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
        limit=job.limit,
        skip_metrics=plan.skipped_metrics,
    )


def _waves(jobs: list[MethodJob]) -> list[list[MethodJob]]:
    """``jobs`` in rounds: a temporal frame runs in the round after its previous frame, whose stored
    output it reads (docs/methods.md, "Post passes"), so no executor can start it first; plan order within each."""
    rounds: dict[str, int] = {}
    waves: list[list[MethodJob]] = []
    for job in jobs:  # plan order puts a path's frames in order
        r = rounds[job.history["key"]] + 1 if job.history and job.history["key"] in rounds else 0
        rounds[job.key] = r
        waves.extend([] for _ in range(r + 1 - len(waves)))
        waves[r].append(job)
    return waves


# ---------------------------------------------------------------- run


def plan_and_run(
    source: str | Path | dict,
    out: str | Path | None = None,
    *,
    force: bool = False,
    dry_run: bool = False,
    progress: bool | None = None,
    executor: str | None = None,
    address: str | None = None,
    quiet: bool = False,
) -> RunResult:
    """:func:`aobench.experiment.run` without its replay: plan ``source`` and execute it into a new run
    folder (the options are that function's), leaving the replay record of a complete run from a file
    (aobench/experiment/record/replay.py). ``quiet``: the Ray executor keeps Ray's own log lines below
    ERROR off stderr (docs/ray.md, "Which cluster")."""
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
    with output_lock(plan.output):
        return _run(plan, force, progress, executor, address, fingerprint, quiet)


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
    pool: Executor,
    references: list[ReferenceJob],
    runs: list[MethodJob],
    done: Execution | None = None,
    *,
    fresh_after: float | None = None,
    run_dir: Path | None = None,
    on_row=None,
    bar: _Progress | None = None,
    images: RunImages | None = None,
) -> Execution:
    """Run ``references``, then ``runs`` (jobs of ``plan``) through the executor ``pool`` into the plan's
    store, one row per run: what the store holds intact is read back unless ``fresh_after`` is set
    (``--force``), a run whose reference or native reference failed is a failed row, and temporal frames run
    after the frames they read (``_waves``). ``aobench run`` and ``aobench tune`` both run their jobs here
    (docs/tuning.md, "Tuning": a trial is a run). ``run_dir``: copy each run's output there (the row's ``image``);
    ``on_row``: called with each row as it is made (the run folder's ``rows.jsonl``); ``done``: the
    Execution to fill, for a caller that keeps what finished when it is stopped; ``images``: the
    RunImages that copies (or, with no run folder, lists) each run's output, instead of one for ``run_dir``."""
    done = done if done is not None else Execution()
    bar = bar or _Progress(0, enabled=False)
    force = fresh_after is not None

    def emit(row: dict) -> None:
        done.rows.append(row)
        if on_row is not None:
            on_row(row)

    if images is None and run_dir is not None:
        images = RunImages(plan, run_dir)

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
            emit(method_row(job, plan, "failed", failed[0], None, None))
            bar.advance()
            continue
        cached = None if force else _cached(job, plan)
        if cached is None:
            pending_runs.append(job)
            continue
        outcome, stored = cached
        emit(method_row(job, plan, "ok", None, outcome, image(job, stored)))
        bar.advance()
    bar.describe("method runs")
    for wave in _waves(pending_runs):
        for job, outcome, result in pool.map([(j, run_task(j, plan, fresh_after)) for j in wave]):
            bar.describe(f"{job.method} {job.view.label}")
            if outcome == "ok":
                done.task_seconds += result.task_time_s
                emit(method_row(job, plan, "ok", None, result, image(job)))
            else:
                emit(method_row(job, plan, outcome, str(result), None, None))
            bar.advance()
    return done


def _run(plan: Plan, force: bool, progress: bool, executor: str | None, address: str | None, fingerprint,
         quiet: bool = False) -> RunResult:  # fmt: skip
    """Execute ``plan`` into a new run folder; ``fingerprint``: what the plan's replay record checks
    (aobench/experiment/record/replay.py), None for a plan that is not replayed. SIGINT and SIGTERM stop
    the tasks, never the making or finishing of the folder (RunSignals). The Ray executor joins its
    cluster first: a run that never started (no cluster answers, no node can be reserved) leaves no
    run folder (docs/ray.md, "Which cluster")."""
    executor_name = executor or plan.spec.executor
    pool = None
    if executor_name == "ray":
        try:
            pool = _make_pool(plan, executor_name, address, quiet)
        except KeyboardInterrupt:
            raise RunInterrupted("interrupted while joining the Ray cluster; no run folder was made") from None
    try:
        with RunSignals().installed() as signals:
            run_dir, rows, manifest, status = _run_folder(plan, force, progress, executor_name, address, signals, pool)
    finally:
        if pool is not None:  # closed by _run_folder, unless it failed before its tasks
            pool.close()
        late = bool(signals.noted)  # a signal while the folder was finished
    if status == "interrupted":
        raise RunInterrupted(f"interrupted: {len(rows)} of {len(plan.runs)} rows finished and are kept in {run_dir}")
    if late:  # nothing was lost, but the caller asked to stop: no replay record, and exit as interrupted
        raise RunInterrupted(f"interrupted after the run completed: its {len(rows)} rows are kept in {run_dir}")
    if status == "complete" and manifest["failures"] == 0 and executor_name == "local" and fingerprint is not None:
        _record_replay(plan, fingerprint)
    return RunResult(run_dir, len(rows), manifest["failures"])


def _make_pool(plan: Plan, executor_name: str, address: str | None, quiet: bool = False) -> Executor:
    from aobench.experiment.execute.executor import make_executor  # a cached rerun starts no worker

    return make_executor(executor_name, str(plan.store.root), [str(p) for p in plan.plugin_paths], address,
                         plan.spec.timing.shared_host, quiet=quiet)  # fmt: skip


def _run_folder(plan: Plan, force: bool, progress: bool, executor_name: str, address: str | None,
                signals: RunSignals, pool: Executor | None = None) -> tuple[Path, list[dict], dict[str, Any], str]:  # fmt: skip
    """The run folder of ``plan``, made, filled and finished, with its rows, manifest and status
    (complete, failed or interrupted); raises a failed run's UserError once the folder is finished.
    ``signals`` is held while the folder is made and finished, and released while tasks execute."""
    run_id, run_dir = new_run_folder(plan.output, plan.name)
    fresh_after = time.time() if force else None
    manifest = manifest_start(plan, executor_name, force)
    manifest.update(run_identity(run_id))
    write_manifest(run_dir, manifest)
    log = RowLog(run_dir)
    done = Execution()  # filled as tasks finish, so an interrupted run keeps what finished
    rows, reference_errors = done.rows, done.reference_errors
    t_start = time.perf_counter()
    bar = _Progress(len(plan.references) + len(plan.runs), enabled=progress)
    order = {job.key: i for i, job in enumerate(plan.runs)}

    status, fault = "complete", None
    try:
        signals.release()  # a signal noted while the folder was made stops the run here
        if pool is None:  # the Ray executor's is made before the folder (_run)
            pool = _make_pool(plan, executor_name, address)
        if getattr(pool, "cluster", None) is not None:  # the Ray cluster's nodes (docs/ray.md, "Ray")
            manifest["cluster"] = pool.cluster
            write_manifest(run_dir, manifest)
        execute(plan, pool, plan.references, plan.runs, done, fresh_after=fresh_after, run_dir=run_dir,
                on_row=log.append, bar=bar)  # fmt: skip
    except (KeyboardInterrupt, Stop):
        status = "interrupted"
    except UserError as exc:  # the worker cannot start, the disk is full: keep what finished, say why
        status, fault = "failed", exc
    finally:
        signals.hold()  # a signal from here on is noted: the folder is finished whole
        if pool is not None:
            pool.close()
        bar.close()
        log.close()
    rows.sort(key=lambda row: order[row["task_key"]])  # plan order, whatever order tasks finished in
    RunImages(plan, run_dir).views(reference_errors)
    write_results(run_dir, rows, plan.metrics)
    if status == "complete":  # flicker and the rest need a path's frames in order (aobench/experiment/record/paths.py)
        from aobench.experiment.record.paths import path_summaries

        write_paths(run_dir, path_summaries(plan, rows))
    manifest.update(manifest_end(plan, rows, status, done.reference_errors, done.task_seconds, fault))
    manifest.update({"wall_time_s": time.perf_counter() - t_start, "load_avg_after": load_average()})
    write_manifest(run_dir, manifest)
    point_latest(run_dir)  # the folder is finished: <output>/<experiment>/latest names it
    if fault is not None:
        raise fault
    return run_dir, rows, manifest, status


class _NoPool:
    """The executor of a replay record's pass: everything is cached, so no task is started; one that
    is not (an entry damaged meanwhile) becomes a failed row, and the record is not written."""

    name = "none"
    cluster = None

    def close(self) -> None:
        pass

    def map(self, tasks):
        return [(job, "failed", "not cached") for job, _ in tasks]


def _record_replay(plan: Plan, fingerprint: dict[str, Any]) -> None:
    """Write the replay record of this plan (aobench/experiment/record/replay.py): what a cached rerun would
    write, found by running the cached rerun's own pass over the store (nothing is copied), with every
    store entry that pass read. Not written when that pass is not all cache hits."""
    from aobench.experiment.record.paths import path_summaries

    plan.store.reads = {}
    try:
        images = RunImages(plan, None)
        done = execute(plan, _NoPool(), plan.references, plan.runs, images=images)
        images.views(done.reference_errors)
        manifest = {
            **manifest_start(plan, "local", False),
            **manifest_end(plan, done.rows, "complete", done.reference_errors, done.task_seconds, None),
        }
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
    return RunOutcome(cast(RunMeta, run.metadata), score.metadata["metrics"], cache_hit=True), (run, score)


def print_plan(plan: Plan, file=None) -> None:
    file = file or sys.stdout
    counts = plan.counts()
    print(
        f"experiment {plan.name}: {len(plan.views)} views (scene x camera x resolution), "
        # as the experiment file writes it (ao: {radius: 1, ...}), not as a Python dict
        "ao: "
        + "; ".join(
            f"{{radius: {d.radius:g}, falloff: {d.falloff}, weighting: {d.weighting}}}" for d in plan.definitions
        ),
        file=file,
    )
    for kind, (total, cached) in counts.items():
        print(f"  {kind}: {total} ({cached} cached, {total - cached} to compute)", file=file)
    by_method: dict[str, int] = {}
    for j in plan.runs:
        by_method[j.method] = by_method.get(j.method, 0) + 1
    for name, n in by_method.items():
        print(f"  {name}: {n // max(1, len(plan.views))} settings per view", file=file)
