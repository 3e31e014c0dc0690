"""Experiments: the orchestrator over planning (:mod:`aobench.experiment.plan`), execution
(:mod:`aobench.experiment.execute`) and recording (:mod:`aobench.experiment.record`), with the
content-addressed store (:mod:`aobench.experiment.store`) below all three.

:func:`run` is the one entry point: it replays a cached rerun when it can, else plans and executes
(:func:`aobench.experiment.runner.plan_and_run`). It writes no report: reporting sits above a run, so
the command line and :func:`aobench.run` ask for it (docs/architecture.md, "Package layout and layers").
The package imports its parts when they are first used (``Plan``, ``make_plan``, ``RunResult``), so
that a cached rerun replays before anything heavy is imported (aobench/experiment/record/replay.py).
"""

from __future__ import annotations

import sys
from pathlib import Path
from typing import TYPE_CHECKING

if TYPE_CHECKING:
    from aobench.experiment.record.result import RunResult

__all__ = ["Plan", "RunResult", "make_plan", "run"]


def run(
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
    """Run an experiment (a YAML path or a dict in the same format); the results table and the run folder.

    A rerun whose every input is unchanged since a complete run is replayed from that run's record
    (docs/experiments.md, "A cached rerun is replayed"); anything else is planned and executed.
    Everything is validated before anything renders. Artifacts are keyed by the content of their
    inputs, so a rerun computes only what changed; ``force`` recomputes everything the run needs
    (G-buffers, references, method runs and scores) and, like ``dry_run`` (print the plan, render
    nothing), always plans. Raises RunInterrupted on SIGINT/SIGTERM. ``progress``: a progress bar on
    stderr; None (the default) shows it only when stderr is a terminal, so a script's or a pipe's log
    holds no bar. ``executor`` (local or ray) overrides the file's; ``address``: a Ray cluster to join;
    ``quiet``: Ray's own log lines below ERROR stay off stderr (docs/ray.md, "Which cluster").
    """
    if progress is None:
        progress = sys.stderr.isatty()
    if not (force or dry_run):
        from aobench.experiment.record.replay import replay

        result = replay(source, out, executor, address)
        if result is not None:
            if progress:  # the bar a planned run shows, all done
                from aobench.experiment.progress import Progress

                bar = Progress(result.rows, enabled=True)
                bar.advance(result.rows)
                bar.close()
            return result
    from aobench.experiment.runner import plan_and_run

    return plan_and_run(source, out, force=force, dry_run=dry_run, progress=progress, executor=executor,
                        address=address, quiet=quiet)  # fmt: skip


def __getattr__(name: str):
    if name in ("Plan", "make_plan"):
        from aobench.experiment import plan

        return getattr(plan, name)
    if name == "RunResult":
        from aobench.experiment.record.result import RunResult

        return RunResult
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
