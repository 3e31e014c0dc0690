"""Faults in the report's input: every file of a run folder damaged in each way, reported through the
real command line (docs/reports.md, "Damaged run folders").

One small real run (aobench.run: one scene on a two-frame camera path at 32x24, HBAO and SSAO, the
path-traced and height-field references, FLIP maps, paths.parquet) is written once; each case copies
it, damages one file (cut to half its length, one bit flipped in its middle, emptied to zero bytes,
replaced by a folder, deleted) and runs ``aobench report`` on it. Expected: no traceback; exit code 0
with the damaged file named on stderr and in report.md's "Left out" list (a deleted one in its
"Missing" list) and the rest of the report present, or exit code 1 with one message naming the file
when nothing can be reported (the manifest, every row). A file the report does not read (the PNG
previews; rows.jsonl beside a readable results.parquet), and a flipped bit the reader cannot see (no
checksum covers it), leave the report's tables as they are.
"""

from __future__ import annotations

import csv
import io
import re
import shutil
from pathlib import Path

import pytest
import yaml

from aobench.cli import main
from aobench.experiment import run

ROOT = Path(__file__).resolve().parent.parent
DAMAGES = ("truncated", "bit-flipped", "zero-byte", "a-folder", "missing")
TEXT_DAMAGES = (*DAMAGES, "bit-flipped-brace")  # for the JSON files: also a flipped bit that breaks the JSON
LEFT_OUT = "Left out: these files of the run folder are damaged"


@pytest.fixture(scope="module")
def run_dir(tmp_path_factory) -> Path:
    """The undamaged run folder, written once for the module."""
    tmp = tmp_path_factory.mktemp("faults_report")
    scene = yaml.safe_load((ROOT / "scenes" / "sphere_on_plane.yaml").read_text())
    scene["objects"][1]["subdivisions"] = 3
    scene["cameras"] = [
        {"name": "still", "path": {"keys": [{"eye": [0, 3.5, 6], "target": [0, 0.6, 0]}], "frames": 2},
         "resolution": [32, 24]},
    ]  # fmt: skip
    (tmp / "scene.yaml").write_text(yaml.safe_dump(scene))
    spec = {
        "name": "faults",
        "scenes": [{"path": str(tmp / "scene.yaml")}],
        "reference": {"target_stderr": 0.05, "max_spp": 16},
        "methods": [
            {"name": "hbao", "params": {"directions": 4, "steps": 4}},
            {"name": "ssao", "params": {"samples": 8}},
        ],
        "timing": {"warmup": 0, "repeats": 1, "max_repeats": 1},
        "metrics": "all",  # the worker's FLIP maps beside the images: one kind of file to damage
        "output": str(tmp / "out"),
    }
    table, folder = run(spec, progress=False)
    assert (table["status"] == "ok").all() and not list(folder.glob("report*"))
    return folder


VIEW = "images/sphere_on_plane__still-f000__32x24"  # the path's first frame: the view with a section


def _image(folder: Path, suffix: str) -> str:
    (found,) = (folder / VIEW).glob(f"hbao-*{suffix}")
    return found.relative_to(folder).as_posix()


# What each kind of file is, as the run folder names it (aobench/results/layout.py).
FILES = {
    "reference": lambda f: f"{VIEW}/reference.npz",
    "heightfield": lambda f: f"{VIEW}/heightfield.npz",
    "method-image": lambda f: _image(f, "[0-9a-f].npz"),
    "flip-map": lambda f: _image(f, ".flip.npz"),
    "method-preview": lambda f: _image(f, ".png"),
    "reference-preview": lambda f: f"{VIEW}/reference.png",
    "paths": lambda f: "paths.parquet",
    "results": lambda f: "results.parquet",
    "rows": lambda f: "rows.jsonl",
}


def damage(path: Path, how: str) -> None:
    if how == "missing":
        path.unlink()
        return
    data = path.read_bytes()
    if how == "a-folder":
        path.unlink()
        path.mkdir()
        (path / "x").write_text("")
    elif how == "truncated":
        # cut inside a line: a cut that falls on a line's end (rows of equal length put it there)
        # leaves whole lines, which is a shorter file, not a cut-off one
        cut = len(data) // 2
        while cut < len(data) - 1 and b"\n" in data[cut - 1 : cut + 1]:
            cut += 1
        path.write_bytes(data[:cut])
    elif how == "bit-flipped":
        flipped = bytearray(data)
        flipped[len(data) // 2] ^= 0x10
        path.write_bytes(bytes(flipped))
    elif how == "zero-byte":
        path.write_bytes(b"")
    elif how == "bit-flipped-brace":  # the first "{" from the middle line on: "k", so no longer JSON
        flipped = bytearray(data)
        lines = data.splitlines(keepends=True)
        flipped[data.index(b"{", sum(len(line) for line in lines[: len(lines) // 2]))] ^= 0x10
        path.write_bytes(bytes(flipped))


def _copy(src: Path, dst: Path) -> Path:
    shutil.copytree(src, dst, ignore=shutil.ignore_patterns("report*", "compare-*"))
    return dst


def _report(folder: Path, capsys, *more: Path) -> tuple[int, str, str]:
    """(exit code, stderr, report.md with the folder's own path taken out) of ``aobench report``."""
    code = main(["report", str(folder), *map(str, more)])
    err = capsys.readouterr().err
    md_file = folder / "report.md" if not more else next(folder.glob("compare-*/report.md"), None)
    md = md_file.read_text() if md_file is not None and md_file.is_file() else ""
    return code, err, md.replace(str(folder), "RUN")


def _tables(folder: Path) -> dict[str, str]:
    return {p.name: p.read_text() for p in sorted((folder / "report" / "tables").iterdir())}


@pytest.fixture(scope="module")
def baseline(run_dir, tmp_path_factory):
    """The report of an undamaged copy: its tables and report.md."""
    folder = _copy(run_dir, tmp_path_factory.mktemp("baseline") / "run")
    assert main(["report", str(folder)]) == 0
    md = (folder / "report.md").read_text().replace(str(folder), "RUN")
    return md, _tables(folder)


def _left_out(md: str) -> str:
    """The "Left out" list of report.md (empty when it has none)."""
    if LEFT_OUT not in md:
        return ""
    return md.split(LEFT_OUT, 1)[1].split("\n\n", 1)[0]


def _assert_clean(code: int, err: str) -> None:
    """No traceback (main runs in this process: an exception would fail the test by itself), and
    every line on stderr one of aobench's own."""
    assert "Traceback" not in err and all(line.startswith("aobench: ") for line in err.splitlines()), err


def _assert_named(rel: str, err: str, md: str) -> None:
    """The damaged file is named on stderr, each line an aobench warning, and in the Left out list."""
    lines = [line for line in err.splitlines() if rel in line]
    assert lines and all(line.startswith("aobench: warning: damaged file") for line in lines), err
    assert rel in _left_out(md), md[:3000]


def _assert_the_rest(md: str, baseline_md: str, removed: tuple[str, ...] = ()) -> None:
    """The report's other parts are there: every second-level section of the undamaged report but
    those ``removed``."""
    for heading in re.findall(r"^## .*$", baseline_md, flags=re.M):
        assert heading in md or heading in removed, heading


# What the report leaves out for each kind of damaged file (besides naming it).
LOST = {
    "reference": "the error maps of the image grid",
    "heightfield": "the representation image",
    "method-image": "its cell in the image grid",
    "flip-map": "nothing: the FLIP map in the image grid of sphere_on_plane / still-f000 (32x24) recomputed",
    "paths": "the temporal stability section",
    "results": "nothing: its 4 rows read from rows.jsonl instead",
}


PARTLY = "only (the rest of it is reported)"


def _column(tables: dict[str, str], table: str, column: str) -> list[str]:
    return [row[column] for row in csv.DictReader(io.StringIO(tables[table], newline=""))]


@pytest.mark.parametrize("how", DAMAGES)
@pytest.mark.parametrize("kind", sorted(set(FILES) - {"rows"}))
def test_a_damaged_file_is_named_and_the_rest_reported(run_dir, baseline, tmp_path, capsys, kind, how):
    """The report on a run folder whose reference.npz (or height-field reference, method image, FLIP
    map, preview, paths.parquet, results.parquet) is truncated, bit-flipped, zero bytes, a folder or
    missing: no traceback, exit code 0, the damaged file and what it removed named on stderr and in
    report.md, every other section present."""
    baseline_md, baseline_tables = baseline
    folder = _copy(run_dir, tmp_path / "run")
    rel = FILES[kind](folder)
    damage(folder / rel, how)
    code, err, md = _report(folder, capsys)
    _assert_clean(code, err)
    assert code == 0, err
    _assert_the_rest(md, baseline_md, ("## Temporal stability",) if kind == "paths" else ())
    if kind.endswith("preview"):  # the report reads no preview: nothing changes
        assert _tables(folder) == baseline_tables and rel not in md and rel not in err
        return
    if how == "missing":
        if kind == "flip-map":  # absent for a score cached before the maps were stored: recomputed, not said
            assert _tables(folder) == baseline_tables
        else:
            assert rel in md.split("This run finished, but some of what it should hold is missing:", 1)[1][:2000]
            assert rel in err and LEFT_OUT not in md
        return
    if how == "bit-flipped" and rel not in err:
        # No checksum covers that byte (Parquet pages carry none as written; a zip member's header
        # fields outside its name and sizes): the report must then be what it was.
        assert kind in ("paths", "results") and _tables(folder) == baseline_tables and LEFT_OUT not in md
        return
    _assert_named(rel, err, md)
    assert "(INCOMPLETE)" in md
    if how == "bit-flipped" and kind in ("reference", "heightfield") and PARTLY in _left_out(md):
        # the flipped bit is in one array the scores need not (spp, stderr): the rest is drawn
        tables = _tables(folder)
        if kind == "reference":
            assert _column(tables, "reference.csv", "hit_pixels") == _column(
                baseline_tables, "reference.csv", "hit_pixels"
            )
            assert (
                tables["summary__sphere_on_plane__still-f000__32x24.csv"]
                == baseline_tables["summary__sphere_on_plane__still-f000__32x24.csv"]
            )
        else:
            assert tables == baseline_tables
        return
    assert LOST[kind] in _left_out(md)
    if kind == "results":  # every row read from rows.jsonl: the same tables
        assert _tables(folder) == baseline_tables


@pytest.mark.parametrize("how", DAMAGES)
def test_damaged_rows_jsonl_beside_a_readable_results_table_changes_nothing(run_dir, baseline, tmp_path, capsys, how):
    """rows.jsonl damaged while results.parquet is intact: the report reads results.parquet only."""
    folder = _copy(run_dir, tmp_path / "run")
    damage(folder / "rows.jsonl", how)
    code, err, _md = _report(folder, capsys)
    _assert_clean(code, err)
    assert code == 0 and "rows.jsonl" not in err and _tables(folder) == baseline[1]


@pytest.mark.parametrize("how", TEXT_DAMAGES)
def test_damaged_rows_jsonl_without_results_table(run_dir, baseline, tmp_path, capsys, how):
    """results.parquet missing and rows.jsonl damaged (as aobench.load falls back to it): a cut-off
    line, or one a flipped bit made no JSON, is named with the row it lost and the rest reported; no
    row left at all (zero bytes, a folder, missing) is one message, exit code 1. A bit flipped inside
    a string stays JSON: nothing can tell it, and every row is reported."""
    folder = _copy(run_dir, tmp_path / "run")
    (folder / "results.parquet").unlink()
    damage(folder / "rows.jsonl", how)
    code, err, md = _report(folder, capsys)
    _assert_clean(code, err)
    if how in ("zero-byte", "a-folder", "missing"):
        assert code == 1 and err.count("aobench: error:") == 1 and len(err.strip().splitlines()) == 1, err
        assert "nothing to report" in err and "rows.jsonl" in err
        return
    assert code == 0, err
    _assert_the_rest(md, baseline[0])
    if how == "bit-flipped" and "rows.jsonl" not in err:
        assert "Rows read from rows.jsonl: 4." in md
        return
    _assert_named("rows.jsonl", err, md)
    assert "is not whole JSON" in _left_out(md) and "left out: the row of" in _left_out(md)


@pytest.mark.parametrize("how", TEXT_DAMAGES)
def test_a_damaged_manifest_is_one_clear_message(run_dir, baseline, tmp_path, capsys, how):
    """manifest.json truncated, bit-flipped, zero bytes, a folder or missing: one message naming it,
    exit code 1 (it says what the run is: without it nothing can be reported). A bit flipped inside a
    string stays JSON: nothing can tell it, and the report is written."""
    folder = _copy(run_dir, tmp_path / "run")
    damage(folder / "manifest.json", how)
    code, err, md = _report(folder, capsys)
    _assert_clean(code, err)
    if how == "bit-flipped" and code == 0:
        _assert_the_rest(md, baseline[0])
        return
    assert code == 1 and len(err.strip().splitlines()) == 1 and err.startswith("aobench: error: "), err
    assert "manifest.json" in err


def test_a_manifest_whose_views_are_broken_is_one_clear_message(run_dir, tmp_path, capsys):
    """A manifest that is still JSON but whose record of the views lost a key (a flipped bit in a key's
    name): one message naming manifest.json and 'views', not a KeyError."""
    folder = _copy(run_dir, tmp_path / "run")
    text = (folder / "manifest.json").read_text()
    (folder / "manifest.json").write_text(text.replace('"width"', '"widtH"', 1))
    code, err, _md = _report(folder, capsys)
    _assert_clean(code, err)
    assert code == 1 and "manifest.json" in err and "'views'" in err


def test_several_damaged_files_are_each_named(run_dir, baseline, tmp_path, capsys):
    """The reference, a method image and paths.parquet damaged at once: each named, in the order read."""
    folder = _copy(run_dir, tmp_path / "run")
    damaged = [FILES["reference"](folder), FILES["method-image"](folder), "paths.parquet"]
    for rel in damaged:
        damage(folder / rel, "truncated")
    code, err, md = _report(folder, capsys)
    _assert_clean(code, err)
    assert code == 0
    for rel in damaged:
        _assert_named(rel, err, md)
    _assert_the_rest(md, baseline[0], ("## Temporal stability",))


@pytest.mark.parametrize(
    ("side", "kind", "how", "code"),
    [
        ("B", "results", "truncated", 0),
        ("B", "results", "a-folder", 0),
        ("A", "results", "zero-byte", 0),
        ("B", "reference", "truncated", 0),  # the comparison reads no image
        ("B", "manifest", "truncated", 1),
        ("A", "manifest", "a-folder", 1),
    ],
)
def test_a_comparison_with_a_damaged_side(run_dir, tmp_path, capsys, side, kind, how, code):
    """``aobench report A B`` with one side damaged: a damaged table is named with its side and the
    rows read from rows.jsonl; a damaged manifest is one message; an image it does not read changes nothing."""
    a, b = _copy(run_dir, tmp_path / "a"), _copy(run_dir, tmp_path / "b")
    folder = a if side == "A" else b
    rel = "manifest.json" if kind == "manifest" else FILES[kind](folder)
    damage(folder / rel, how)
    got, err, md = _report(a, capsys, b)
    _assert_clean(got, err)
    assert got == code, err
    if code == 1:
        assert len(err.strip().splitlines()) == 1 and str(folder / rel) in err
    elif kind == "results":
        assert f"{side}: {rel}" in err and f"Run {side}: {LEFT_OUT}" in md and "rows.jsonl instead" in md
    else:
        assert rel not in err and LEFT_OUT not in md


@pytest.mark.parametrize("source", ["results.parquet", "rows.jsonl"])
def test_a_row_whose_params_are_no_longer_json_is_left_out(run_dir, baseline, tmp_path, capsys, source):
    """A flipped bit inside a row's params string ("{" to "k"): the file is still a table (or JSON
    lines), but the row's params are not JSON. That row is left out and named; the rest is reported."""
    import json

    import pandas as pd

    folder = _copy(run_dir, tmp_path / "run")
    if source == "rows.jsonl":
        (folder / "results.parquet").unlink()
        lines = (folder / "rows.jsonl").read_text().splitlines()
        row = json.loads(lines[1])
        row["params"] = "k" + row["params"][1:]
        lines[1] = json.dumps(row)
        (folder / "rows.jsonl").write_text("\n".join(lines) + "\n")
    else:
        table = pd.read_parquet(folder / "results.parquet")
        row = table.iloc[1].to_dict()
        table.loc[1, "params"] = "k" + table.loc[1, "params"][1:]
        table.to_parquet(folder / "results.parquet", index=False)
    code, err, md = _report(folder, capsys)
    _assert_clean(code, err)
    assert code == 0
    _assert_named(source, err, md)
    assert f"left out: row 2 ({row['view']} {row['method']})" in _left_out(md)
    assert "1 of 4 planned method runs have no row" in md
    _assert_the_rest(md, baseline[0])
