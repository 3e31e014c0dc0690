"""What a stress run leaves on disk, and the stability summary the report reads from it.

``<out>/stress.json``: the run's self-describing document (see :mod:`aobench.stress.runner`);
``<out>/stress.csv``: one line per row; ``<out>/stress.md``: the stability summary (which stressors
each method survives) and the table. :func:`stability_summary` and :func:`load_stress` are what a
report calls; both refuse a document of another kind or schema version with one message.
"""

from __future__ import annotations

import csv
import io
import json
from operator import methodcaller
from pathlib import Path
from typing import Any

from aobench.errors import UserError
from aobench.fileio import atomic_write
from aobench.results.folder import check_kind
from aobench.results.layout import STRESS_CSV, STRESS_JSON, STRESS_MARKDOWN
from aobench.stress.runner import KIND, ROW_COLUMNS, SCHEMA_VERSION

# the output files' names: part of the results contract (aobench/results/layout.py)
JSON_NAME, CSV_NAME, MARKDOWN_NAME = STRESS_JSON, STRESS_CSV, STRESS_MARKDOWN

TABLE_COLUMNS = (
    "stressor",
    "setting",
    "method",
    "nan_count",
    "inf_count",
    "out_of_range_count",
    "error",
    "threshold",
    "passed",
)
"""The columns of the table (the issue's): the CSV has every column of ROW_COLUMNS."""


def check_document(doc: Any, where: str = "stress results") -> dict:
    """``doc`` if it is a stress document this code can read; UserError otherwise."""
    doc = check_kind(doc, where, KIND, "an aobench stress document")
    version = doc.get("schema_version")
    if version != SCHEMA_VERSION:
        raise UserError(
            f"{where}: stress schema version {version!r}; this aobench reads version {SCHEMA_VERSION} "
            "(rerun `aobench stress` to write a current one)"
        )
    if not isinstance(doc.get("rows"), list):
        raise UserError(f"{where}: the document has no list of rows")
    return doc


def load_stress(path: str | Path) -> dict:
    """Read and check a ``stress.json`` (or the folder holding one)."""
    path = Path(path)
    if path.is_dir():
        path = path / JSON_NAME
    try:
        doc = json.loads(path.read_text())
    except OSError as exc:
        raise UserError(f"{path}: cannot read ({exc.strerror})") from None
    except json.JSONDecodeError as exc:
        raise UserError(f"{path}: not valid JSON ({exc.msg} at line {exc.lineno})") from None
    return check_document(doc, str(path))


def stability_summary(stress_json: dict | str | Path) -> dict:
    """Which stressors each method survives.

    ``stress_json``: the document (a dict) or the path of a ``stress.json``. A method survives a
    stressor when every one of its rows for that stressor passed; a stressor with no row for it
    (GL-only stressors for a Mitsuba method) is not applicable. Returns::

        {"schema_version": 1, "quick": bool, "renderer": str, "stressors": [names in order],
         "methods": {name: {"survives": [...], "fails": [...], "not_applicable": [...],
                            "insane_rows": int,
                            "stressors": {stressor: {"survived": bool, "rows": int, "failed": int,
                                                     "worst": {"setting", "error", "threshold",
                                                               "message"} | None}}}}}

    ``worst`` is the failed row with the largest error above its threshold (or the first failed one).
    """
    doc = load_stress(stress_json) if isinstance(stress_json, str | Path) else check_document(stress_json)
    names = [s["name"] for s in doc.get("stressors", [])]
    for row in doc["rows"]:
        if row["stressor"] not in names:
            names.append(row["stressor"])
    methods = [m["name"] for m in doc.get("methods", [])]
    for row in doc["rows"]:
        if row["method"] not in methods:
            methods.append(row["method"])
    out: dict[str, Any] = {}
    for method in methods:
        rows = [r for r in doc["rows"] if r["method"] == method]
        per: dict[str, Any] = {}
        for stressor in names:
            mine = [r for r in rows if r["stressor"] == stressor]
            if not mine:
                continue
            failed = [r for r in mine if not r["passed"]]

            def excess(r):
                if r.get("error") is None or r.get("threshold") is None:
                    return float("inf")  # not sane, or no error: worst of all
                return r["error"] - r["threshold"]

            worst = max(failed, key=excess) if failed else None
            per[stressor] = {
                "survived": not failed,
                "rows": len(mine),
                "failed": len(failed),
                "worst": None
                if worst is None
                else {k: worst.get(k) for k in ("setting", "error", "threshold", "message")},
            }
        out[method] = {
            "survives": [s for s in names if s in per and per[s]["survived"]],
            "fails": [s for s in names if s in per and not per[s]["survived"]],
            "not_applicable": [s for s in names if s not in per],
            "insane_rows": sum(not r["sane"] for r in rows),
            "stressors": per,
        }
    return {
        "schema_version": doc["schema_version"],
        "quick": doc.get("quick"),
        "renderer": doc.get("renderer"),
        "stressors": names,
        "methods": out,
    }


# ---------------------------------------------------------------- tables


def _cell(value: Any) -> str:
    if value is None:
        return "-"
    if isinstance(value, bool):
        return "pass" if value else "FAIL"
    if isinstance(value, float):
        return f"{value:.4g}"
    return str(value).replace("|", "\\|")


def markdown_table(rows: list[dict], columns=TABLE_COLUMNS) -> str:
    lines = ["| " + " | ".join(columns) + " |", "|" + "---|" * len(columns)]
    lines += ["| " + " | ".join(_cell(r.get(c)) for c in columns) + " |" for r in rows]
    return "\n".join(lines)


def summary_table(summary: dict) -> str:
    """Methods down, stressors across: survives (yes), fails (FAIL) or not applicable (n/a)."""
    names = summary["stressors"]
    lines = ["| method | " + " | ".join(names) + " |", "|" + "---|" * (len(names) + 1)]
    for method, m in summary["methods"].items():
        cells = []
        for s in names:
            if s in m["not_applicable"]:
                cells.append("n/a")
            else:
                cells.append("yes" if m["stressors"][s]["survived"] else "FAIL")
        lines.append(f"| {method} | " + " | ".join(cells) + " |")
    return "\n".join(lines)


def markdown(doc: dict) -> str:
    summary = stability_summary(doc)
    parts = [
        "# Stability (aobench stress)",
        "",
        f"{'quick subset' if doc.get('quick') else 'full suite'}; renderer {doc.get('renderer')}; "
        f"Mitsuba {doc.get('mitsuba_variant') or '-'}; {doc['machine'].get('cpu')} "
        f"({doc['machine'].get('cores')} cores); {doc.get('created')}",
        "",
        "## Which stressors each method survives",
        "",
        summary_table(summary),
        "",
        "A method survives a stressor when every row of it passes: no NaN, inf or out-of-[0, 1] value on a hit "
        "pixel, and the error within the threshold (thresholds: "
        + ", ".join(f"{k} {v}" for k, v in doc.get("thresholds", {}).items())
        + "). Rows without a threshold check sanity only.",
        "",
        "## Stressors",
        "",
        *[f"- `{s['name']}`: {s['description']}" for s in doc.get("stressors", [])],
        "",
        "## Rows",
        "",
        markdown_table(doc["rows"]),
        "",
    ]
    return "\n".join(parts)


def csv_text(rows: list[dict], columns=ROW_COLUMNS) -> str:
    buf = io.StringIO()
    writer = csv.DictWriter(buf, fieldnames=list(columns), extrasaction="ignore", lineterminator="\n")
    writer.writeheader()
    for r in rows:
        writer.writerow({c: "" if r.get(c) is None else r.get(c) for c in columns})
    return buf.getvalue()


def write_outputs(doc: dict, out_dir: str | Path) -> dict[str, Path]:
    """Write stress.json, stress.csv and stress.md into ``out_dir``; their paths."""
    out_dir = Path(out_dir)
    if out_dir.exists() and not out_dir.is_dir():
        raise UserError(f"--out {out_dir} exists and is not a folder")
    texts = {
        JSON_NAME: json.dumps(doc, indent=1, allow_nan=False) + "\n",
        CSV_NAME: csv_text(doc["rows"]),
        MARKDOWN_NAME: markdown(doc),
    }
    written = {}
    for name, text in texts.items():
        written[name] = atomic_write(out_dir / name, methodcaller("write", text.encode()))
    return written
