"""Reports of run folders: tables, plots, image grids, report.md and a self-contained report.html.

The report reads only what a run stored (``manifest.json``, ``results.parquet`` or ``rows.jsonl``,
``images/``); it never renders. ``report_run(run_dir)`` is what ``aobench run`` calls at the end;
``aobench report RUN_DIR [RUN_DIR_B]`` is the command (:mod:`aobench.report.cli`).
"""

from aobench.report.compare import write_comparison
from aobench.report.load import RunFolder, load_run
from aobench.report.run_report import report_run, write_report

__all__ = ["RunFolder", "load_run", "report_run", "write_comparison", "write_report"]
