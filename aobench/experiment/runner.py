"""Run a planned experiment: execute what is not cached, score it, and write the run folder.

``results/<experiment>/<run-id>/`` gets ``rows.jsonl`` (one line per task as it finishes, so a
killed run keeps what it finished), ``results.parquet`` and ``manifest.json`` at the end, and
``images/`` (each task's NPZ and PNG preview, linked from the artifact store).
"""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
import time
from datetime import datetime, timezone
from pathlib import Path
from typing import Any, NamedTuple

import numpy as np

from aobench import __version__
from aobench.experiment.plan import MethodJob, Plan, make_plan
from aobench.experiment.worker import compute_score
from aobench.fileio import atomic_write

SCHEMA_VERSION = 1


class RunResult(NamedTuple):
    table: Any  # pandas.DataFrame, one row per method run
    run_dir: Path | None


def _git_commit() -> str | None:
    try:
        here = Path(__file__).resolve().parent
        out = subprocess.run(["git", "rev-parse", "HEAD"], cwd=here, capture_output=True, text=True, timeout=5)
        return out.stdout.strip() or None
    except (OSError, subprocess.SubprocessError):
        return None


def _write_json(path: Path, data: dict) -> None:
    text = json.dumps(data, indent=2, default=str).encode()
    atomic_write(path, lambda fh: fh.write(text))


def _link(src: Path, dst: Path) -> None:
    if not src.is_file():
        return
    dst.parent.mkdir(parents=True, exist_ok=True)
    dst.unlink(missing_ok=True)
    try:
        os.link(src, dst)
    except OSError:
        shutil.copyfile(src, dst)


def _task(job, plan: Plan, force: bool) -> dict:
    view = job.view
    base = {
        "scene_path": str(view.scene.path),
        "camera": view.camera.name,
        "resolution": list(view.resolution_override) if view.resolution_override else None,
        "definition": plan.definition.as_dict(),
        "key": job.key,
        "force": force,
    }
    if isinstance(job, MethodJob):
        return {
            **base,
            "kind": "run",
            "method": job.method,
            "params": job.params,
            "gbuffer_key": job.gbuffer.key,
            "channels": list(job.gbuffer.channels),
            "reference_key": job.reference.key,
            "timing": plan.spec.timing.model_dump(),
        }
    return {**base, "kind": "reference", "target_stderr": job.target_stderr, "max_spp": job.max_spp, "seed": job.seed}


def _row(
    job: MethodJob,
    plan: Plan,
    status: str,
    meta: dict | None,
    error: str | None,
    cache_hit: bool,
    metrics: dict | None,
    image: str | None,
) -> dict:
    from aobench.metrics import METRIC_COLUMNS

    meta = meta or {}
    row: dict[str, Any] = {
        "scene": job.view.scene.name,
        "camera": job.view.camera.name,
        "method": job.method,
        "params": json.dumps(job.params, sort_keys=True),
        "seed": job.params.get("seed"),
        "ao_radius": plan.definition.radius,
        "ao_falloff": plan.definition.falloff,
        "ao_weighting": plan.definition.weighting,
        "width": job.view.camera.width,
        "height": job.view.camera.height,
    }
    row.update({f"param_{k}": v for k, v in job.params.items()})
    for col in ("time_ms_median", "time_ms_iqr", "time_ms_min", "gbuffer_time_ms", "prepare_ms"):
        row[col] = meta.get(col, float("nan"))
    row["clock"] = meta.get("clock")
    row["renderer"] = meta.get("renderer")
    for m in METRIC_COLUMNS:
        if m in plan.metrics:
            row[m] = (metrics or {}).get(m, float("nan"))
    row.update({"status": status, "error": error, "cache_hit": cache_hit, "task_key": job.key, "image": image})
    return row


def make_executor(name: str, store_root: str, plugin_paths: list[str], address: str | None = None):
    from aobench.errors import UserError

    if name == "local":
        if address:
            raise UserError("--address is for the ray executor (use --executor ray)")
        from aobench.experiment.executor import LocalExecutor

        return LocalExecutor(store_root, plugin_paths)
    if name == "ray":
        from aobench.experiment.ray_executor import RayExecutor

        return RayExecutor(store_root, plugin_paths, address)
    raise UserError(f"unknown executor {name!r} (local or ray)")


def run(
    source: str | Path | dict,
    out: str | Path | None = None,
    *,
    force: bool = False,
    dry_run: bool = False,
    progress: bool = True,
    executor: str | None = None,
    address: str | None = None,
) -> RunResult:
    """Run an experiment (a YAML path or a dict in the same format); the results table and the run folder.

    Everything is validated before anything renders. Artifacts are keyed by the content of their
    inputs, so a rerun computes only what changed (``force`` recomputes everything).
    """
    import pandas as pd

    plan = make_plan(source, out)
    if dry_run:
        print_plan(plan)
        return RunResult(pd.DataFrame(), None)
    run_id = datetime.now(timezone.utc).strftime("%Y%m%d-%H%M%S") + f"-{os.getpid()}"
    run_dir = plan.output / plan.name / run_id
    (run_dir / "images").mkdir(parents=True, exist_ok=True)
    manifest = {
        "schema_version": SCHEMA_VERSION,
        "kind": "aobench.run",
        "experiment": plan.name,
        "run_id": run_id,
        "status": "running",
        "created": datetime.now(timezone.utc).isoformat(),
        "aobench_version": __version__,
        "git_commit": _git_commit(),
        **plan.environment,
        "experiment_file": str(plan.path) if plan.path else None,
        "experiment_spec": plan.spec.model_dump(),
        "counts": {k: list(v) for k, v in plan.counts().items()},
        "executor": executor or plan.spec.executor,
    }
    _write_json(run_dir / "manifest.json", manifest)
    rows_file = open(run_dir / "rows.jsonl", "a")
    rows: list[dict] = []
    store = plan.store

    def emit(row: dict) -> None:
        rows.append(row)
        rows_file.write(json.dumps(row, default=str) + "\n")
        rows_file.flush()

    pool = make_executor(executor or plan.spec.executor, str(store.root), [str(p) for p in plan.plugin_paths], address)
    limit = plan.spec.timing.time_limit_s
    pending_refs = [r for r in plan.references if force or not store.has("reference", r.key)]
    pending_runs = [j for j in plan.runs if force or not store.has("run", j.key)]
    failed_refs: dict[str, str] = {}
    t_start = time.perf_counter()
    task_seconds = 0.0
    bar = _Progress(len(plan.references) + len(plan.runs), enabled=progress)
    bar.advance(len(plan.references) - len(pending_refs) + len(plan.runs) - len(pending_runs))
    order = {job.key: i for i, job in enumerate(plan.runs)}
    try:
        bar.describe("references")
        for ref, status, result in pool.map([(r, _task(r, plan, force)) for r in pending_refs], limit):
            if status == "ok":
                task_seconds += result["task_time_s"]
            else:
                failed_refs[ref.key] = f"reference {status}: {result}"
            bar.advance()
        pending = {j.key for j in pending_runs}
        for job in plan.runs:
            if job.key not in pending:
                emit(_cached_row(job, plan, run_dir))
        bar.describe("method runs")
        for job, status, result in pool.map([(j, _task(j, plan, force)) for j in pending_runs], limit):
            bar.describe(f"{job.method} {job.view.label}")
            if status == "ok":
                task_seconds += result["task_time_s"]
                error = failed_refs.get(job.reference.key)
                emit(_row(job, plan, "ok", result, error, False, result.get("metrics"), _image(job, plan, run_dir)))
            else:
                emit(_row(job, plan, status, None, str(result), False, None, None))
            bar.advance()
    finally:
        pool.close()
        bar.close()
        rows_file.close()
    rows.sort(key=lambda row: order[row["task_key"]])  # plan order, whatever order tasks finished in
    for ref in plan.references:
        if store.has("reference", ref.key):
            folder = run_dir / "images" / _view_folder(ref.view)
            for suffix in (".npz", ".png"):
                _link(store.array_path("reference", ref.key).with_suffix(suffix), folder / f"reference{suffix}")
    pd.DataFrame(rows).to_parquet(run_dir / "results.parquet", index=False)
    table = pd.read_parquet(run_dir / "results.parquet")  # the caller gets exactly what is stored
    wall = time.perf_counter() - t_start
    manifest.update(
        {
            "status": "complete",
            "finished": datetime.now(timezone.utc).isoformat(),
            "wall_time_s": wall,
            "task_time_s": task_seconds,
            "rows": len(rows),
            "failures": int((table["status"] != "ok").sum()) if len(table) else 0,
        }
    )
    _write_json(run_dir / "manifest.json", manifest)
    return RunResult(table, run_dir)


def _view_folder(view) -> str:
    return f"{view.scene.name}__{view.camera.name}"


def _image(job: MethodJob, plan: Plan, run_dir: Path) -> str:
    rel = Path("images") / _view_folder(job.view) / f"{job.method}-{job.key[:12]}"
    for suffix in (".npz", ".png"):
        _link(plan.store.array_path("run", job.key).with_suffix(suffix), run_dir / rel.with_suffix(suffix))
    return str(rel.with_suffix(".npz"))


def _cached_row(job: MethodJob, plan: Plan, run_dir: Path) -> dict:
    store = plan.store
    meta = store.metadata("run", job.key)
    from aobench.experiment.worker import score_key

    if store.has("score", score_key(job.key, job.reference.key)):
        metrics = store.metadata("score", score_key(job.key, job.reference.key))["metrics"]
    else:
        acc = store.arrays("run", job.key)["accessibility"]
        g = store.arrays("gbuffer", job.gbuffer.key) if store.has("gbuffer", job.gbuffer.key) else {}
        mask = g.get("mask", np.isfinite(acc))
        metrics = compute_score(store, job.key, job.reference.key, acc, mask, g.get("view_depth"))
    return _row(job, plan, "ok", meta, None, True, metrics, _image(job, plan, run_dir))


def print_plan(plan: Plan, file=None) -> None:
    file = file or sys.stdout
    counts = plan.counts()
    print(
        f"experiment {plan.name}: {len(plan.views)} views (scene x camera), AO {plan.definition.as_dict()}", file=file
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
            from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeRemainingColumn

            self.bar = Progress(
                TextColumn("{task.description:<40}"),
                BarColumn(),
                MofNCompleteColumn(),
                TextColumn("ETA"),
                TimeRemainingColumn(),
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
