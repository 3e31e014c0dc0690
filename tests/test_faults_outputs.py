"""Faults of a run's outputs, grouped by the case the attacker's pass gave them: a run stopped by
Ctrl-C at any moment (only aobench's own message, exit 130, the folder marked interrupted;
docs/experiments.md, "Interrupts"), output paths that are no place for a run, and listing filters
that name nothing (docs/cli.md, "Errors in input")."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
import yaml

ROOT = Path(__file__).resolve().parent.parent
GROOVE = str(ROOT / "scenes" / "groove.yaml")
WORKER = "aobench.experiment.execute.worker"


# ---------------------------------------------------------------- SIGINT during a run


def _experiment(tmp_path: Path, target_stderr: float = 0.004, resolution=(24, 18)) -> Path:
    """Ten method rows after one reference, traced to ``target_stderr``: the default takes seconds, a
    tenth of it a hundred times as long (the error falls as one over the root of the samples)."""
    spec = {
        "name": "stop",
        "scenes": [{"path": GROOVE, "resolution": list(resolution)}],
        "reference": {"target_stderr": target_stderr, "max_spp": 2**20},
        "methods": [{"name": "hbao", "params": {"directions": list(range(1, 11))}}],
        "timing": {"warmup": 0, "repeats": 1, "time_limit_s": 120},
        "output": str(tmp_path / "out"),
    }
    path = tmp_path / "stop.yaml"
    path.write_text(yaml.safe_dump(spec, sort_keys=False))
    return path


def _start(path: Path) -> subprocess.Popen:
    """``aobench run`` in a process group of its own, as a shell runs a foreground job: Ctrl-C at a
    terminal is SIGINT to the whole group, the worker included (``_ctrl_c``)."""
    return subprocess.Popen(
        [sys.executable, "-m", "aobench", "run", str(path), "--no-progress", "--no-report"],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        cwd=ROOT,
        start_new_session=True,
    )


def _ctrl_c(proc: subprocess.Popen) -> None:
    os.killpg(proc.pid, signal.SIGINT)


def _started(pid: int) -> str | None:
    """When process ``pid`` started (in clock ticks since boot; a pid can be reused), or None when it
    is gone or a zombie."""
    try:
        fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    except OSError:
        return None
    return None if fields[0] == "Z" else fields[19]


def _workers(proc: subprocess.Popen) -> list[tuple[int, str | None]]:
    """The run's worker processes (children of ``proc`` running the worker program): pid and start."""
    pids = []
    for task in Path(f"/proc/{proc.pid}/task").glob("*"):
        try:
            pids += [int(p) for p in (task / "children").read_text().split()]
        except OSError:
            continue
    found = []
    for pid in pids:
        try:
            if WORKER in Path(f"/proc/{pid}/cmdline").read_bytes().decode(errors="replace"):
                found.append((pid, _started(pid)))
        except OSError:
            continue
    return found


def _wait(what, proc: subprocess.Popen, timeout_s: float = 240.0):
    deadline = time.time() + timeout_s
    while time.time() < deadline:
        got = what()
        if got:
            return got
        if proc.poll() is not None:
            raise AssertionError(f"the run ended (exit {proc.returncode}) first: {proc.communicate()[1]}")
        time.sleep(0.01)
    proc.kill()
    raise AssertionError(f"waited {timeout_s} s in vain: {proc.communicate()[1]}")


def _rows_file(out: Path):
    return lambda: next(out.glob("*/*/rows.jsonl"), None)


def _rows(out: Path, n: int):
    def enough():
        rows = next(out.glob("*/*/rows.jsonl"), None)
        return rows is not None and len(rows.read_text().splitlines()) >= n

    return enough


def _stopped_cleanly(proc: subprocess.Popen, out: Path, workers=()) -> dict:
    """The run's stderr holds aobench's message only, it exits 130, its folder's manifest says
    interrupted with every row it wrote, and no worker outlives it. The manifest, returned."""
    _out, err = proc.communicate(timeout=120)
    assert proc.returncode == 130, err
    assert "Traceback" not in err and "KeyboardInterrupt" not in err, err
    assert err.strip().splitlines()[-1].startswith("aobench: error: interrupted: "), err
    (run_dir,) = [p for p in (out / "stop").iterdir() if p.name != "latest"]
    manifest = json.loads((run_dir / "manifest.json").read_text())
    assert manifest["status"] == "interrupted", manifest["status"]
    assert f"interrupted: {manifest['rows']} of 10 rows finished" in err
    assert len((run_dir / "rows.jsonl").read_text().splitlines()) == manifest["rows"]
    assert (run_dir / "results.parquet").is_file()
    for pid, started in workers:
        assert _started(pid) != started, f"worker {pid} outlived the run"
    return manifest


def test_sigint_right_after_rows_jsonl_appears(tmp_path):
    """SIGINT during the references, right after `rows.jsonl` appears: no KeyboardInterrupt
    traceback before the message (`interrupted: 0 of 10 rows finished ...`)."""
    proc = _start(_experiment(tmp_path))
    _wait(_rows_file(tmp_path / "out"), proc)
    _ctrl_c(proc)
    assert _stopped_cleanly(proc, tmp_path / "out")["rows"] == 0


def test_sigint_while_the_worker_starts(tmp_path):
    """SIGINT during the references, as the worker process is still importing aobench: the
    process group's SIGINT reaches the worker too, which printed its own traceback."""
    proc = _start(_experiment(tmp_path))
    workers = _wait(lambda: _workers(proc), proc)
    time.sleep(0.3)  # past the interpreter's start, which SIGINT ends silently, into aobench's imports
    _ctrl_c(proc)
    assert _stopped_cleanly(proc, tmp_path / "out", workers)["rows"] == 0


def test_sigint_while_the_reference_is_traced(tmp_path):
    """SIGINT during the references, once the worker has started and traces the reference."""
    proc = _start(_experiment(tmp_path, target_stderr=0.0002, resolution=(96, 72)))
    workers = _wait(lambda: _workers(proc), proc)
    time.sleep(4.0)  # the worker's start (1 to 2 s here) and into the reference (64 times the pixels and 4 times
    # the samples of the default's few seconds: minutes even on a quiet machine)
    _ctrl_c(proc)
    assert _stopped_cleanly(proc, tmp_path / "out", workers)["rows"] == 0


def test_sigint_during_the_method_rows(tmp_path):
    """SIGINT during method rows (one row written)."""
    proc = _start(_experiment(tmp_path))
    _wait(_rows(tmp_path / "out", 1), proc)
    workers = _workers(proc)
    _ctrl_c(proc)
    assert 1 <= _stopped_cleanly(proc, tmp_path / "out", workers)["rows"] < 10


def test_a_second_sigint_while_the_run_folder_is_finished(tmp_path):
    """SIGINT twice (an impatient Ctrl-C Ctrl-C) during the references: the second lands while the
    runner stops its busy worker and writes the folder; it escaped as a bare KeyboardInterrupt
    (`aobench: interrupted`) and left the folder marked `running`."""
    proc = _start(_experiment(tmp_path, target_stderr=0.0002, resolution=(96, 72)))
    workers = _wait(lambda: _workers(proc), proc)
    time.sleep(4.0)
    _ctrl_c(proc)
    time.sleep(0.3)
    _ctrl_c(proc)
    _stopped_cleanly(proc, tmp_path / "out", workers)


def test_sigterm_while_the_worker_starts(tmp_path):
    """SIGTERM to the runner as its worker starts: the same clean stop as Ctrl-C."""
    proc = _start(_experiment(tmp_path))
    workers = _wait(lambda: _workers(proc), proc)
    proc.send_signal(signal.SIGTERM)
    assert _stopped_cleanly(proc, tmp_path / "out", workers)["rows"] == 0


@pytest.mark.parametrize("first", ["SIGINT", "SIGTERM"])
def test_a_signal_while_the_run_folder_is_made_is_kept_for_the_run(first, monkeypatch, tmp_path):
    """A signal before the run's tasks start (while its folder and manifest are written) stops the run
    as soon as they are written, with the folder marked interrupted, not left `running`."""
    from aobench.experiment import runner
    from aobench.experiment.record.output_folder import RunInterrupted

    real = runner.RowLog

    def row_log_then_signal(run_dir):
        log = real(run_dir)
        os.kill(os.getpid(), getattr(signal, first))
        return log

    monkeypatch.setattr(runner, "RowLog", row_log_then_signal)
    try:
        runner.plan_and_run(_experiment(tmp_path), progress=False)
    except RunInterrupted as exc:
        assert "interrupted: 0 of 10 rows finished" in str(exc)
    except BaseException as exc:  # KeyboardInterrupt or Stop escaping would end the test session
        pytest.fail(f"{type(exc).__name__} escaped the run")
    else:
        pytest.fail("the run was not interrupted")
    (run_dir,) = [p for p in (tmp_path / "out" / "stop").iterdir() if p.name != "latest"]
    assert json.loads((run_dir / "manifest.json").read_text())["status"] == "interrupted"


# ---------------------------------------------------------------- output paths


def _no_work(monkeypatch) -> None:
    """Any work before the output path is checked fails the test: loading a scene is the first step of
    every rendering verb, and a run's or a study's plan loads its scenes."""

    def no_work(*_a, **_k):
        raise AssertionError("work was done before the output path was checked")

    monkeypatch.setattr("aobench.scene.loader.parse_yaml", no_work)
    monkeypatch.setattr("aobench.stress.runner.run_stress", no_work)
    monkeypatch.setattr("aobench.methods.skeleton.new_method", no_work)
    monkeypatch.setattr("aobench.report.run_report.write_report", no_work)


def _output_verbs(experiment: Path, run_dir: Path, out: str) -> dict[str, list[str]]:
    """Every verb that writes, with ``out`` as its output path."""
    return {
        "run": ["run", str(experiment), "--out", out, "--no-progress"],
        "tune": ["tune", str(experiment), "--method", "hbao", "--out", out],
        "render": ["render", GROOVE, "--method", "hbao", "--out", out],
        "reference": ["reference", GROOVE, "--max-spp", "8", "--out", out],
        "preview": ["preview", GROOVE, "--out", out],
        "new-method": ["new-method", "my_ao", "--dir", out],
        "stress": ["stress", "--quick", "--methods", "ssao", "--stressors", "radius", "--out", out],
        "report": ["report", str(run_dir), "--out", out],
    }


VERBS = ["run", "tune", "render", "reference", "preview", "new-method", "stress", "report"]


def _refused(capsys, argv: list[str], *expected: str) -> str:
    from aobench.cli import main

    assert main(argv) == 1
    err = capsys.readouterr().err
    assert err.startswith("aobench: error: ") and "Traceback" not in err and err.count("\n") == 1, err
    for text in expected:
        assert text in err, err
    return err


@pytest.mark.parametrize("verb", VERBS)
@pytest.mark.parametrize("blank", ["", " "], ids=["empty", "blank"])
def test_an_empty_output_path_is_refused_by_every_verb(tmp_path, capsys, monkeypatch, verb, blank):
    """`aobench run --out ''`: writes into the current folder (`Path('')` is `.`); every verb that
    writes refuses an empty or blank output path, naming the option, before any work."""
    monkeypatch.chdir(tmp_path)
    experiment = _experiment(tmp_path)
    _no_work(monkeypatch)
    before = sorted(tmp_path.iterdir())
    option = "--dir" if verb == "new-method" else "--out"
    _refused(capsys, _output_verbs(experiment, tmp_path, blank)[verb], f"{option} {blank!r} is an empty path")
    assert sorted(tmp_path.iterdir()) == before  # nothing written into the current folder


@pytest.mark.parametrize("verb", VERBS)
@pytest.mark.parametrize("where", ["the store", "inside the store"])
def test_an_output_path_in_another_outputs_store_is_refused_by_every_verb(tmp_path, capsys, monkeypatch, verb, where):
    """`aobench run --out` inside another output's `.store/`: made a run folder and a store inside that
    store; every verb refuses an output path that is a store or lies inside one."""
    experiment = _experiment(tmp_path)
    store = tmp_path / "results" / ".store"
    store.mkdir(parents=True)
    _no_work(monkeypatch)
    out = store if where == "the store" else store / "run" / ("a.npz" if verb in ("render", "reference") else "x")
    option = "--dir" if verb == "new-method" else "--out"
    _refused(
        capsys,
        _output_verbs(experiment, tmp_path, str(out))[verb],
        f"{option} {out} ",
        f"{store}, an output folder's store",
    )
    assert sorted(store.iterdir()) == []


def test_an_output_path_through_a_link_into_a_store_is_refused(tmp_path, capsys, monkeypatch):
    """`aobench run --out` inside another output's `.store/`, reached through a symbolic link."""
    store = tmp_path / "results" / ".store"
    store.mkdir(parents=True)
    (tmp_path / "link").symlink_to(store)
    _no_work(monkeypatch)
    _refused(
        capsys, ["run", str(_experiment(tmp_path)), "--out", str(tmp_path / "link" / "x")], "an output folder's store"
    )


def test_run_refuses_an_output_that_is_a_file(tmp_path, capsys, monkeypatch):
    """Beside `aobench run --out ''`: an existing file where the output folder should be, named as the option."""
    (tmp_path / "file").write_text("x")
    _no_work(monkeypatch)
    _refused(
        capsys,
        ["run", str(_experiment(tmp_path)), "--out", str(tmp_path / "file")],
        f"--out {tmp_path / 'file'} exists and is not a folder",
    )


@pytest.mark.parametrize("output", ["", "results/.store/x"], ids=["empty", "inside a store"])
def test_an_experiments_output_key_is_checked_as_out_is(tmp_path, capsys, output):
    """`aobench run --out ''` and `--out` inside a `.store/`, given as the experiment file's `output:` key
    (relative to the file): refused naming the file and the key."""
    (tmp_path / "results" / ".store").mkdir(parents=True)
    path = _experiment(tmp_path)
    spec = yaml.safe_load(path.read_text())
    spec["output"] = output
    path.write_text(yaml.safe_dump(spec))
    from aobench.cli import main

    assert main(["run", str(path), "--no-progress", "--dry-run"]) == 1
    err = capsys.readouterr().err
    assert err.startswith(f"aobench: error: {path}: output ") and "Traceback" not in err, err
    assert sorted(p.name for p in tmp_path.iterdir()) == ["results", "stop.yaml"]
    assert sorted((tmp_path / "results" / ".store").iterdir()) == []


@pytest.mark.parametrize("verb", ["list", "render", "check-method", "stress"])
def test_an_empty_plugin_path_is_refused(tmp_path, capsys, monkeypatch, verb):
    """Beside `aobench list --scenes nope`: `--plugin-path ''` is the current folder, whose every package
    was loaded as a plugin; every verb that takes it refuses it."""
    monkeypatch.chdir(tmp_path)
    _no_work(monkeypatch)
    argv = {
        "list": ["list"],
        "render": ["render", GROOVE, "--method", "hbao", "--out", str(tmp_path / "a.npz")],
        "check-method": ["check-method", "hbao"],
        "stress": ["stress", "--quick", "--out", str(tmp_path / "stress")],
    }[verb]
    _refused(capsys, [*argv, "--plugin-path", ""], "--plugin-path '' is an empty path")


# ---------------------------------------------------------------- listing filters


@pytest.mark.parametrize(
    ("value", "expected"),
    [
        ("nope", "--scenes nope: no such folder"),
        ("groove", "--scenes groove: no such folder; groove is a shipped scene"),
        ("file", "is a file, not a folder of scene files"),
        ("scene.yaml", "is a file, not a folder of scene files (`aobench scene "),
        ("empty", "the folder holds no scene files (*.yaml)"),
        ("", "--scenes '' is an empty path"),
    ],
    ids=["unknown", "a shipped name", "a file", "a scene file", "an empty folder", "empty"],
)
@pytest.mark.parametrize("json_output", [False, True], ids=["table", "json"])
def test_list_scenes_naming_no_folder_of_scenes_is_an_error(
    tmp_path, capsys, monkeypatch, value, expected, json_output
):
    """`aobench list --scenes nope` and `--scenes` naming a file: listed nothing and exited 0; an unknown
    name or a path that is not a folder of scenes is an error naming the value, stdout empty."""
    monkeypatch.chdir(tmp_path)
    (tmp_path / "file").write_text("x")
    (tmp_path / "scene.yaml").write_text(Path(GROOVE).read_text())
    (tmp_path / "empty").mkdir()
    from aobench.cli import main

    assert main(["list", "--scenes", value, *(["--json"] if json_output else [])]) == 1
    captured = capsys.readouterr()
    assert captured.out == "" and captured.err.startswith("aobench: error: ") and expected in captured.err, captured.err


def test_list_scenes_lists_a_folder_of_scenes(tmp_path, capsys):
    """The fix leaves a real folder of scenes listed (`aobench list --scenes DIR`)."""
    (tmp_path / "groove.yaml").write_text(Path(GROOVE).read_text().replace("../", f"{ROOT}/"))
    from aobench.cli import main

    assert main(["list", "--scenes", str(tmp_path), "--json"]) == 0
    listed = json.loads(capsys.readouterr().out)
    assert [s["name"] for s in listed["scenes"]] == ["groove"] and listed["scene_dir"] == str(tmp_path)
