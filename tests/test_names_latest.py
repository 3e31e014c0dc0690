"""Run image names that say what they hold (method, the settings that vary, the key) and the ``latest``
pointer of an experiment's output (aobench/results/layout.py, aobench/results/folder.py;
docs/experiments.md, "The run folder" and "The latest run"); each tuning study in a folder of its own
(docs/tuning.md, "Output")."""

from __future__ import annotations

import json
import os
import re
import shutil
from pathlib import Path

import pandas as pd
import pytest
import yaml

import aobench
from aobench.cli import main
from aobench.errors import UserError
from aobench.report.load import load_run
from aobench.results import layout
from aobench.results.folder import read_latest, resolve_run_folder, run_folders, write_latest

ROOT = Path(__file__).resolve().parent.parent
KEY = "edb63c571b9c" + "0" * 52  # a run key's shape: 64 hex digits, of which the name keeps 12

# ---------------------------------------------------------------- the naming rule (by hand: the rule's text)


def test_a_sweep_names_each_image_by_the_settings_that_vary():
    # default.yaml's HBAO entry: directions and steps zipped, times three jitter modes
    settings = [{"directions": d, "steps": d, "jitter": j, "seed": 0} for d in (4, 8, 16) for j in ("none", "hash")]
    part = layout.image_settings({"directions": 16, "steps": 16, "jitter": "hash", "seed": 0}, settings)
    assert part == "d16-s16-jhash"  # seed is the same in every setting: left out
    stem = layout.run_image_stem("bunny__main__128x96", "hbao", KEY, part)
    assert stem == "images/bunny__main__128x96/hbao-d16-s16-jhash-edb63c571b9c"


def test_one_setting_keeps_the_old_name():
    assert layout.image_settings({"samples": 8}, [{"samples": 8}]) == ""
    assert layout.run_image_stem("v", "ssao", KEY) == "images/v/ssao-edb63c571b9c"


def test_short_names_are_the_shortest_prefixes_no_other_parameter_shares():
    assert layout.short_names(["slices", "steps", "jitter"]) == {"slices": "sl", "steps": "st", "jitter": "j"}
    assert layout.short_names(["seed", "steps"]) == {"seed": "se", "steps": "st"}
    # a post pass's parameter by its own name; one that begins another stays whole
    assert layout.short_names(["bilateral.radius", "jitter"]) == {"bilateral.radius": "r", "jitter": "j"}
    assert layout.short_names(["r", "radius"]) == {"r": "r", "radius": "ra"}
    # the same name in the method and a pass: both whole
    assert layout.short_names(["radius", "bilateral.radius"]) == {
        "radius": "radius",
        "bilateral.radius": "bilateral.radius",
    }


def test_values_are_written_safely():
    assert layout.image_value(True) == "on" and layout.image_value(False) == "off"
    assert layout.image_value(-0.5) == "m0.5" and layout.image_value(1e-5) == "1em05"
    assert layout.image_value(0.25) == "0.25" and layout.image_value(16) == "16"
    assert layout.image_value("a/b c:d") == "a_b_c_d"  # no path separator, no space, no colon
    assert len(layout.image_value("x" * 40)) == layout.IMAGE_VALUE_MAX
    many = [{f"p{i:02d}": v for i in range(20)} for v in (1000000, 2000000)]
    part = layout.image_settings(many[0], many)
    assert len(part) <= layout.IMAGE_SETTINGS_MAX and not part.endswith("-")
    assert re.fullmatch(r"[A-Za-z0-9_.+-]+", part)


# ---------------------------------------------------------------- a real run


def _experiment(folder: Path, name: str = "named") -> Path:
    path = folder / f"{name}.yaml"
    spec = {
        "name": name,
        "scenes": [{"path": str(ROOT / "scenes" / "groove.yaml"), "resolution": [16, 12]}],
        "reference": {"target_stderr": 0.05, "max_spp": 16, "heightfield": {"enabled": False}},
        "methods": [
            {"name": "hbao", "params": {"directions": [2, 4], "steps": 2}},
            {"name": "ssao", "params": {"samples": 4}},
        ],
        "timing": {"warmup": 0, "repeats": 1, "max_repeats": 1, "time_limit_s": 60},
        "output": str(folder / "out"),
    }
    path.write_text(yaml.safe_dump(spec, sort_keys=False))
    return path


@pytest.fixture(scope="module")
def two_runs(tmp_path_factory):
    """One experiment run twice (the second replayed from the first's record): both run folders."""
    folder = tmp_path_factory.mktemp("names")
    path = _experiment(folder)
    first = aobench.run(path).run_dir
    second = aobench.run(path).run_dir
    return folder / "out" / "named", first, second


def test_a_run_names_its_images_by_method_settings_and_key(two_runs):
    _, first, _ = two_runs
    table = aobench.load(first)
    names = {
        (r.method, json.loads(r.params)["directions"] if r.method == "hbao" else None): r.image
        for r in table.itertuples()
    }
    for (method, directions), image in names.items():
        key = table[table["image"] == image]["task_key"].iloc[0][:12]
        expected = f"{method}-d{directions}-{key}.npz" if method == "hbao" else f"ssao-{key}.npz"
        assert Path(image).name == expected
        assert (first / image).is_file() and (first / layout.preview(image[: -len(".npz")])).is_file()
    assert not load_run(first).missing  # the report's reader finds every image by the row's name


def test_latest_names_the_run_that_finished_last(two_runs):
    experiment, first, second = two_runs
    assert (experiment / "latest").is_symlink() and os.readlink(experiment / "latest") == second.name
    assert resolve_run_folder(experiment) == second == resolve_run_folder(experiment / "latest")
    assert run_folders(experiment) == [first, second]  # the pointer is no run folder
    latest = aobench.load(experiment)
    assert latest.equals(aobench.load(second)) and latest.equals(aobench.load(experiment / "latest"))
    assert load_run(experiment / "latest").path == second  # the report names the run, not the pointer


def test_aobench_report_takes_the_experiment_folder(two_runs, capsys):
    experiment, _, second = two_runs
    assert main(["report", str(experiment)]) == 0
    assert str(second) in capsys.readouterr().out and (second / "report.html").is_file()


def test_without_symbolic_links_the_pointer_is_a_file(tmp_path, monkeypatch):
    for name in ("20261224-100000-1", "20261224-110000-1"):
        (tmp_path / name).mkdir()
        (tmp_path / name / layout.MANIFEST).write_text("{}")

    def refused(*args, **kwargs):
        raise PermissionError("symbolic links need a privilege here")  # Windows without developer mode

    monkeypatch.setattr(os, "symlink", refused)
    write_latest(tmp_path, "20261224-100000-1")
    pointer = tmp_path / "latest"
    assert pointer.is_file() and not pointer.is_symlink() and pointer.read_text() == "20261224-100000-1\n"
    assert read_latest(tmp_path) == tmp_path / "20261224-100000-1"  # the pointer, not the newest name
    assert resolve_run_folder(pointer) == tmp_path / "20261224-100000-1"
    monkeypatch.undo()
    write_latest(tmp_path, "20261224-110000-1")  # a link replaces the file
    assert pointer.is_symlink() and read_latest(tmp_path) == tmp_path / "20261224-110000-1"


def test_a_lost_or_stale_pointer_falls_back_to_the_newest_run(tmp_path):
    for name in ("20261224-100000-7", "20261224-090000-7"):
        (tmp_path / name).mkdir()
        (tmp_path / name / layout.MANIFEST).write_text("{}")
    assert read_latest(tmp_path) == tmp_path / "20261224-100000-7"  # no pointer (a folder from before them)
    (tmp_path / "latest").write_text("20261224-000000-1\n")  # a run folder removed since
    assert read_latest(tmp_path) == tmp_path / "20261224-100000-7"
    (tmp_path / "latest").write_text("../elsewhere\n")  # never outside the experiment's folder
    assert read_latest(tmp_path) == tmp_path / "20261224-100000-7"
    assert read_latest(tmp_path / "20261224-100000-7") is None


def test_an_empty_folder_is_refused_in_words(tmp_path):
    with pytest.raises(UserError, match=r"not an aobench run folder \(no manifest.json\).*for its latest run"):
        aobench.load(tmp_path)


def test_a_folder_in_the_pointers_place_is_refused(tmp_path):
    (tmp_path / "latest").mkdir()
    with pytest.raises(UserError, match="a folder, not aobench's pointer"):
        write_latest(tmp_path, "x")


def test_an_old_run_folder_with_hash_names_still_reads(two_runs, tmp_path):
    """A run folder written before the settings part (images named <method>-<key12>) reads as before:
    the readers take each row's ``image``."""
    _, first, _ = two_runs
    old = tmp_path / "old"
    shutil.copytree(first, old)
    table = pd.read_parquet(old / layout.RESULTS)
    renamed = []
    for image, key in zip(table["image"], table["task_key"], strict=True):
        stem = image[: -len(".npz")]
        old_stem = f"{Path(stem).parent.as_posix()}/{Path(stem).name.split('-')[0]}-{key[:12]}"
        for suffix in (".npz", ".png", ".flip.npz"):
            if (old / f"{stem}{suffix}").is_file():
                (old / f"{stem}{suffix}").rename(old / f"{old_stem}{suffix}")
        renamed.append(f"{old_stem}.npz")
    assert renamed != list(table["image"])  # the hbao names changed
    table["image"] = renamed
    table.to_parquet(old / layout.RESULTS, index=False)
    run = load_run(old)
    assert not run.missing and not run.damaged
    assert main(["report", str(old)]) == 0 and (old / "report.html").is_file()


# ---------------------------------------------------------------- tuning studies


def test_each_study_gets_a_folder_and_latest_names_the_newest(tmp_path):
    from aobench.tune import tune

    path = tmp_path / "study.yaml"
    spec = {
        "name": "studied",
        "scenes": [{"path": str(ROOT / "scenes" / s), "resolution": [16, 12]} for s in ("groove.yaml", "cornell.yaml")],
        "reference": {"target_stderr": 0.05, "max_spp": 16, "heightfield": {"enabled": False}},
        "methods": ["hbao"],
        "timing": {"warmup": 0, "repeats": 1, "max_repeats": 1, "time_limit_s": 60},
        "output": str(tmp_path / "out"),
        "tune": {"train": ["groove"], "test": ["cornell"], "params": ["directions"], "trials": 2},
    }
    path.write_text(yaml.safe_dump(spec, sort_keys=False))
    first = tune(path, "hbao", report=False).out
    second = tune(path, "hbao", report=False).out
    studies = tmp_path / "out" / "studied" / "tune-hbao"
    assert first != second and first.parent == second.parent == studies
    assert (first / layout.TUNE_MANIFEST).is_file() and (second / layout.TUNE_MANIFEST).is_file()  # none overwritten
    assert json.loads((second / layout.TUNE_MANIFEST).read_text())["study_id"] == second.name
    assert resolve_run_folder(studies, layout.TUNE_MANIFEST) == second
    from aobench.report.tuning import report_tuning

    assert report_tuning(studies / "latest").out == second  # the tuning report takes the pointer
    # a named --out is that folder; a second study there is refused, not written over the first
    named = tmp_path / "named"
    tune(path, "hbao", out=named, report=False)
    before = (named / layout.TUNE_MANIFEST).read_bytes()
    with pytest.raises(UserError, match="holds a tuning study already"):
        tune(path, "hbao", out=named, report=False)
    assert (named / layout.TUNE_MANIFEST).read_bytes() == before
