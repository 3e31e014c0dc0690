"""Every file name of the folders aobench writes for a reader: a run folder, a tuning study's folder
and the stress suite's outputs. The writers (aobench/experiment/runner.py, aobench/experiment/record,
aobench/tune, aobench/stress) and the readers (aobench/report, aobench.load, aobench/stress) both
build their paths here, so no name is spelled twice (docs/experiments.md, "The run folder").

Plain strings only, nothing imported: a cached rerun's replay writes a run folder without numpy or
pydantic (aobench/experiment/record/replay.py).
"""

from __future__ import annotations

# ---------------------------------------------------------------- the run folder

MANIFEST = "manifest.json"  # the run's identity, environment, plan and outcome (results/folder.py)
ROWS = "rows.jsonl"  # one row per line, appended as each task ends (a killed run keeps them)
RESULTS = "results.parquet"  # every row, in plan order, with the contract's dtypes (results/contract.py)
PATHS = "paths.parquet"  # a row per camera path, pipeline setting and AO definition
IMAGES = "images"  # images/<view>/: the copies of store entries the run folder owns
REPORT_MARKDOWN = "report.md"  # the report's files (aobench/report), written into the run folder
REPORT_HTML = "report.html"
REPORT_FILES = "report"  # the report's figures and tables

PREVIEW_SUFFIX = ".png"  # beside every image's .npz: its 8-bit preview
FLIP_SUFFIX = ".flip.npz"
REFERENCE = "reference"  # the path-traced reference's stem (the definition's, below)
HEIGHTFIELD = "heightfield"  # the height-field reference's stem (docs/definition.md, "The height-field reference")


def view_images(view: str) -> str:
    """``images/<view>``: the folder of one view's images (``view`` is contract.view_folder's name)."""
    return f"{IMAGES}/{view}"


def run_image_stem(view: str, method: str, key: str) -> str:
    """``images/<view>/<method>-<key[:12]>``: a method run's output, without its suffix (.npz, .png);
    the row's ``image`` is this with ``.npz``."""
    return f"{view_images(view)}/{method}-{key[:12]}"


def npz(stem: str) -> str:
    """``stem``.npz; appended, not PurePath.with_suffix: a radius such as 0.5 puts a dot in a stem."""
    return f"{stem}.npz"


def preview(stem: str) -> str:
    """``stem``.png, the preview beside ``stem``.npz."""
    return f"{stem}{PREVIEW_SUFFIX}"


def flip_map_file(image: str) -> str:
    """The run folder's FLIP map of a row whose ``image`` is ``images/<view>/<method>-<key>.npz``:
    ``<method>-<key>.flip.npz`` beside it, array ``flip`` (H x W float32, NaN off the scored pixels),
    the map whose mean is the row's ``flip`` (docs/experiments.md, "The run folder"). Absent for a row
    scored without flip-evaluator or cached from a store written before the maps were stored."""
    return (image[: -len(".npz")] if image.endswith(".npz") else image) + FLIP_SUFFIX


def definition_name(kind: str, radius: float, falloff: str, weighting: str, primary: bool) -> str:
    """The stem of a view's reference of one AO definition: ``<kind>`` (reference, heightfield) for the
    experiment's primary definition, ``<kind>-r<radius>-<falloff>-<weighting>`` for another one
    (swept, or one a method estimates)."""
    return kind if primary else f"{kind}-r{radius:g}-{falloff}-{weighting}"


def reference_stem(kind: str, view: str, radius: float, falloff: str, weighting: str, primary: bool) -> str:
    """``images/<view>/<definition_name>``: a reference's (or height-field reference's) file, no suffix."""
    return f"{view_images(view)}/{definition_name(kind, radius, falloff, weighting, primary)}"


# ---------------------------------------------------------------- a tuning study's folder

TUNE_KIND = "aobench.tune"  # tune.json's kind (aobench/tune/study.py)
TUNE_SCHEMA_VERSION = 1
TUNE_MANIFEST = "tune.json"  # the study's settings, space, split, machine and outcome
TUNE_IMPORTANCES = "importances.json"  # PED-ANOVA importances per parameter
TUNE_TABLES = ("trials", "best", "pareto", "views")  # each written as <name>.parquet and <name>.csv
TUNE_TABLE_SUFFIXES = (".parquet", ".csv")


def tune_table(name: str, suffix: str = ".parquet") -> str:
    """One of a study's tables (TUNE_TABLES) as a file name: ``trials.parquet``, ``best.csv``, ..."""
    if name not in TUNE_TABLES or suffix not in TUNE_TABLE_SUFFIXES:
        raise ValueError(f"no tuning table {name}{suffix}")
    return f"{name}{suffix}"


# ---------------------------------------------------------------- the stress suite's outputs

STRESS_KIND = "aobench.stress"  # stress.json's kind (aobench/stress/runner.py)
STRESS_SCHEMA_VERSION = 1
STRESS_JSON = "stress.json"  # the self-describing document
STRESS_CSV = "stress.csv"  # one line per row
STRESS_MARKDOWN = "stress.md"  # the stability summary
