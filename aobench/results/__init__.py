"""The run folder: the one contract between running an experiment and reading its results.

The runner writes a run folder only through this package and the report and the stress suite
read it only through this package (docs/experiments.md, "The run folder"): the schema version, the row
columns and their dtypes (contract.py), every file's name (layout.py: the run folder's, a tuning
study's folder's and the stress suite's), the manifest, and the functions that write and read them.
"""

from aobench.results.contract import (
    HEADLINE_METRICS,
    MANIFEST_KIND,
    SCHEMA_VERSION,
    STATUSES,
    check_name,
    contained,
    row_status,
    tidy_table,
    view_folder,
)
from aobench.results.folder import (
    RowLog,
    read_manifest,
    read_paths,
    write_json,
    write_manifest,
    write_paths,
    write_results,
)
from aobench.results.layout import flip_map_file

__all__ = [
    "HEADLINE_METRICS",
    "MANIFEST_KIND",
    "SCHEMA_VERSION",
    "STATUSES",
    "RowLog",
    "check_name",
    "contained",
    "flip_map_file",
    "read_manifest",
    "read_paths",
    "row_status",
    "tidy_table",
    "view_folder",
    "write_json",
    "write_manifest",
    "write_paths",
    "write_results",
]
