"""Experiments: the YAML format, planning, the artifact store, execution and the results table.

The package imports its parts when they are first used (``Plan``, ``make_plan``, ``RunResult``), so
that :func:`run` can replay a cached rerun before anything heavy is imported (aobench/experiment/replay.py).
"""

from __future__ import annotations

import sys
from pathlib import Path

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
    report: bool = False,
):
    """Run an experiment (a YAML path or a dict in the same format); the results table and the run folder.

    A rerun whose every input is unchanged since a complete run is replayed from that run's record
    (README, "A cached rerun is replayed"); anything else is planned and executed by
    :func:`aobench.experiment.runner.run`, which documents the options. ``force`` and ``dry_run``
    always plan.
    """
    if not (force or dry_run):
        from aobench.experiment.replay import replay

        result = replay(source, out, executor, address)
        if result is not None:
            progress = sys.stderr.isatty() if progress is None else progress
            if progress:  # the bar a planned run shows, all done
                from aobench.experiment.progress import Progress

                bar = Progress(result.rows, enabled=True)
                bar.advance(result.rows)
                bar.close()
            if report:
                from aobench.experiment.runner import _write_report

                _write_report(result.run_dir, progress)
            return result
    from aobench.experiment.runner import run as plan_and_run

    return plan_and_run(source, out, force=force, dry_run=dry_run, progress=progress, executor=executor,
                        address=address, report=report)  # fmt: skip


def __getattr__(name: str):
    if name in ("Plan", "make_plan"):
        from aobench.experiment import plan

        return getattr(plan, name)
    if name == "RunResult":
        from aobench.experiment.result import RunResult

        return RunResult
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
