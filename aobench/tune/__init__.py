"""``aobench tune``: a method's parameters searched on training views and scored on held-out views,
under time budgets (docs/tuning.md, "Tuning"). Every trial is a planned, cached method run."""

from __future__ import annotations

from pathlib import Path

from aobench.tune.study import TuneResult, run_study

__all__ = ["TuneResult", "run_study", "tune"]


def tune(
    source: str | Path | dict,
    method: str,
    *,
    budgets_ms: list[float] | None = None,
    trials: int | None = None,
    out: str | Path | None = None,
    output: str | Path | None = None,
    progress: bool = False,
    report: bool = True,
) -> TuneResult:
    """:func:`aobench.tune.study.run_study` (which documents the options), then the study's report
    unless ``report`` is false (a script that wants only the tables). The report is asked for here, the
    package's facade, so that the study itself never imports the report (docs/architecture.md,
    "Package layout and layers")."""
    result = run_study(source, method, budgets_ms=budgets_ms, trials=trials, out=out, output=output, progress=progress)
    if report:
        from aobench.report.tuning import report_tuning

        report_tuning(result.out)
    return result
