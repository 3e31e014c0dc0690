"""Reports of run folders: tables, plots, image grids, report.md and a self-contained report.html.

The report reads only what a run stored (``manifest.json``, ``results.parquet`` or ``rows.jsonl``,
``images/``); it never renders. ``report_run(run_dir)`` is what ``aobench run`` calls at the end;
``aobench report RUN_DIR [RUN_DIR_B]`` is the command (:mod:`aobench.report.cli`).
"""


# Loaded on first use (PEP 562): ``aobench`` imports aobench.report.cli to build its parser on every
# call, and that must not load pandas or numpy for ``--help`` or ``aobench run``.
_EXPORTS = {
    "RunFolder": "aobench.report.load",
    "load_run": "aobench.report.load",
    "report_run": "aobench.report.run_report",
    "write_report": "aobench.report.run_report",
    "write_comparison": "aobench.report.compare",
}

__all__ = sorted(_EXPORTS)


def __getattr__(name: str):
    if name not in _EXPORTS:
        raise AttributeError(f"module 'aobench.report' has no attribute {name!r}")
    import importlib

    return getattr(importlib.import_module(_EXPORTS[name]), name)
