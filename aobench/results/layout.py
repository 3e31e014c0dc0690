"""Every file name of the folders aobench writes for a reader: a run folder, a tuning study's folder
and the stress suite's outputs. The writers (aobench/experiment/runner.py, aobench/experiment/record,
aobench/tune, aobench/stress) and the readers (aobench/report, aobench.load, aobench/stress) both
build their paths here, so no name is spelled twice (docs/experiments.md, "The run folder").

Plain strings only, nothing imported: a cached rerun's replay writes a run folder without numpy or
pydantic (aobench/experiment/record/replay.py).
"""

from __future__ import annotations

# ---------------------------------------------------------------- the run folder

# <output>/<experiment>/latest (and a study folder's parent's): the folder that finished last, a relative
# symbolic link or, where links cannot be made, a file holding its name (results/folder.py write_latest)
LATEST = "latest"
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
FLIP_CACHE = "flip-cache"  # the report's FLIP maps of the rows it shows, by the images' content
REFERENCE = "reference"  # the path-traced reference's stem (the definition's, below)
HEIGHTFIELD = "heightfield"  # the height-field reference's stem (docs/definition.md, "The height-field reference")


def view_images(view: str) -> str:
    """``images/<view>``: the folder of one view's images (``view`` is contract.view_folder's name)."""
    return f"{IMAGES}/{view}"


# A run image's settings part is cut to this many characters (at a "-"): the key that ends the name keeps
# it unique, and the whole name stays far below the 255 bytes most file systems allow.
IMAGE_SETTINGS_MAX = 48
IMAGE_VALUE_MAX = 16  # characters of one value (a long string parameter)
_SAFE = frozenset("ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz0123456789_.+")


def _safe(text: str) -> str:
    """``text`` with every character outside letters, digits and ``_ . +`` as ``_``: no separator of a
    path on any system, no character a shell or a URL reads (``-`` is the name's own separator)."""
    return "".join(c if c in _SAFE else "_" for c in text)


def image_value(value) -> str:
    """One value of a run image's name: on/off for a switch, a number as ``:g`` writes it with ``m`` for
    its minus sign (``-0.5`` -> ``m0.5``), a string made safe (:func:`_safe`), cut to IMAGE_VALUE_MAX."""
    if isinstance(value, bool):
        text = "on" if value else "off"
    elif isinstance(value, int):
        text = str(value)
    elif isinstance(value, float):
        text = f"{value:g}"
    elif value is None:
        text = "none"
    else:
        text = str(value)
    return _safe(text.replace("-", "m") if isinstance(value, int | float) else text)[:IMAGE_VALUE_MAX]


def short_names(names: list[str]) -> dict[str, str]:
    """Each parameter's short name in a run image's name: the shortest prefix of its last dotted part (a
    post pass's ``bilateral.radius``: ``radius``) that begins no other parameter's last part (directions,
    steps, jitter: ``d``, ``s``, ``j``; slices, steps: ``sl``, ``st``); the whole part when it begins
    another, the whole name when two last parts are equal."""
    last = {n: n.rpartition(".")[2] for n in names}
    out = {}
    for n, part in last.items():
        others = [o for m, o in last.items() if m != n]
        if part in others:
            out[n] = n
            continue
        out[n] = next((part[:k] for k in range(1, len(part)) if not any(o.startswith(part[:k]) for o in others)), part)
    return out


def varying_params(settings: list[dict]) -> list[str]:
    """The parameters whose value differs among ``settings`` (every setting a run planned of one
    pipeline), in the first setting's order (the parameters' declared order)."""
    import json

    names = list(dict.fromkeys(k for setting in settings for k in setting))
    return [k for k in names if len({json.dumps(s.get(k), sort_keys=True, default=str) for s in settings}) > 1]


def image_settings(params: dict, settings: list[dict], varying: list[str] | None = None) -> str:
    """The settings part of a run image's name: ``<short name><value>`` of every parameter whose value
    differs among ``settings`` (every setting the run planned of this method, a post pass's parameters
    included; ``varying``: those parameters, found already by :func:`varying_params`), in the parameters'
    order, joined by ``-`` and cut to IMAGE_SETTINGS_MAX at a ``-``; empty when the method has one
    setting (docs/experiments.md, "Image names")."""
    varying = [k for k in (varying_params(settings) if varying is None else varying) if k in params]
    short = short_names(varying)
    parts = [_safe(short[k]) + image_value(params[k]) for k in varying]
    text = "-".join(parts)
    while len(text) > IMAGE_SETTINGS_MAX and parts:
        parts.pop()
        text = "-".join(parts)
    return text


def run_image_stem(view: str, method: str, key: str, settings: str = "") -> str:
    """``images/<view>/<method>-<settings>-<key[:12]>``: a method run's output, without its suffix (.npz,
    .png); the row's ``image`` is this with ``.npz``. ``settings``: :func:`image_settings`' part (none:
    ``<method>-<key[:12]>``, the name every run folder had before the settings part; readers take the
    row's ``image``, so both read alike)."""
    middle = f"-{settings}" if settings else ""
    return f"{view_images(view)}/{_safe(method)}{middle}-{key[:12]}"


def npz(stem: str) -> str:
    """``stem``.npz; appended, not PurePath.with_suffix: a radius such as 0.5 puts a dot in a stem."""
    return f"{stem}.npz"


def preview(stem: str) -> str:
    """``stem``.png, the preview beside ``stem``.npz."""
    return f"{stem}{PREVIEW_SUFFIX}"


def flip_map_file(image: str) -> str:
    """The run folder's FLIP map of a row whose ``image`` is ``images/<view>/<name>.npz`` (a run image's
    name: run_image_stem): ``<name>.flip.npz`` beside it, array ``flip`` (H x W float32, NaN off the scored pixels),
    the map whose mean is the row's ``flip`` (docs/experiments.md, "The run folder"). Absent for a row
    scored without flip-evaluator or cached from a store written before the maps were stored."""
    return (image[: -len(".npz")] if image.endswith(".npz") else image) + FLIP_SUFFIX


def flip_cache_file(key: str) -> str:
    """``flip-cache/<key>.npz``: a FLIP map the report computed for a row it shows whose score has none
    (aobench/report/flip.py), array ``flip`` (H x W float32, NaN off the scored pixels); ``key`` hashes
    the two images' content (docs/experiments.md, "The run folder")."""
    return f"{FLIP_CACHE}/{key}.npz"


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
