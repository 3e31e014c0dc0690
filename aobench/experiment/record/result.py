"""What a run returns: its run folder, its row counts and, read when first asked for, its table."""

from __future__ import annotations

import functools
from pathlib import Path


class RunResult:
    """A finished run: its run folder, how many rows it has and how many failed, and its results
    table (pandas, one row per method run); unpacks as ``(table, run_dir)``. The table is read from
    the run folder's results.parquet when first asked for, so a caller that needs only the folder and
    the counts (``aobench run --quiet``) never imports pandas (docs/measurements.md, "The default experiment: a cold run and its cached reruns")."""

    def __init__(self, run_dir: Path | None, rows: int = 0, failures: int = 0, replayed: bool = False) -> None:
        self.run_dir = run_dir
        self.rows = rows
        self.failures = failures
        self.replayed = replayed  # written from a replay record (aobench/experiment/record/replay.py), nothing planned

    @functools.cached_property
    def table(self):
        if self.run_dir is None:  # a dry run renders nothing
            import pandas as pd

            return pd.DataFrame()
        from aobench.results.folder import read_manifest, read_results

        return read_results(self.run_dir, tuple(read_manifest(self.run_dir)["metrics"]))[0]

    def __iter__(self):
        return iter((self.table, self.run_dir))
