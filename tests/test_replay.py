"""A cached rerun's replay (aobench/experiment/record/replay.py; docs/experiments.md, "A cached rerun is replayed").

The reference for every replayed run folder is the run folder a planned cached rerun of the same
command writes (aobench.experiment.runner.plan_and_run, which never replays): the replay must write the same
files byte for byte, and a manifest that differs only in the fields that name the run. Each change
to an input must make ``replay`` refuse, and undoing the change must make it replay again, so each
refusal is shown to come from that change alone.
"""

from __future__ import annotations

import json
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

from aobench.experiment import run
from aobench.experiment.record.replay import replay, status
from aobench.experiment.runner import plan_and_run as planned_run
from aobench.experiment.store import ArtifactStore

ROOT = Path(__file__).resolve().parent.parent
# the manifest's fields that name one run (aobench/experiment/record/output_folder.py, run_identity) or time it
PER_RUN = {"run_id", "created", "git_commit", "load_avg_before", "load_avg_after", "finished", "wall_time_s", "replayed"}


def _experiment(folder: Path) -> Path:
    """A small experiment file with a mesh scene (its mesh copied too) and a procedural scene."""
    (folder / "meshes").mkdir(parents=True)
    shutil.copy(ROOT / "scenes" / "meshes" / "bunny.off", folder / "meshes" / "bunny.off")
    shutil.copy(ROOT / "scenes" / "bunny.yaml", folder / "bunny.yaml")
    shutil.copy(ROOT / "scenes" / "groove.yaml", folder / "groove.yaml")
    path = folder / "exp.yaml"
    path.write_text(
        "name: replayed\n"
        "scenes:\n"
        "  - {path: bunny.yaml, resolution: [24, 18]}\n"
        "  - {path: groove.yaml, resolution: [24, 18]}\n"
        "reference: {target_stderr: 0.02, max_spp: 64}\n"
        "methods:\n"
        "  - {name: hbao, params: {directions: [2, 4]}}\n"
        "  - {name: ssao, params: {samples: 4}}\n"
        "timing: {warmup: 0, repeats: 1, time_limit_s: 120}\n"
        "output: out\n"
    )
    return path


@pytest.fixture(scope="module")
def cold(tmp_path_factory):
    """An experiment run once (cold, so it wrote a replay record); its file and output folder."""
    folder = tmp_path_factory.mktemp("replay")
    path = _experiment(folder)
    result = run(path)
    assert not result.replayed and result.failures == 0
    (record,) = (folder / "out" / ".store" / "replay").rglob("*.json")
    shutil.copy(record, folder / "cold-record.json")  # for the test that compares it with a rerun's
    return path, folder / "out"


def _files(run_dir: Path) -> dict[str, bytes]:
    return {p.relative_to(run_dir).as_posix(): p.read_bytes() for p in sorted(run_dir.rglob("*")) if p.is_file()}


def _manifest(run_dir: Path) -> dict:
    return json.loads((run_dir / "manifest.json").read_text())


def test_a_replay_writes_what_a_planned_cached_rerun_writes(cold):
    path, _ = cold
    planned = planned_run(path)  # the reference: every row read from the store, nothing replayed
    replayed = run(path)
    assert replayed.replayed and not planned.replayed
    assert (replayed.rows, replayed.failures) == (planned.rows, planned.failures)
    a, b = _files(planned.run_dir), _files(replayed.run_dir)
    assert sorted(a) == sorted(b)
    assert any(name.startswith("images/") for name in a) and "results.parquet" in a
    for name in a:
        if name != "manifest.json":
            assert a[name] == b[name], name
    ma, mb = _manifest(planned.run_dir), _manifest(replayed.run_dir)
    assert {k: v for k, v in ma.items() if k not in PER_RUN} == {k: v for k, v in mb.items() if k not in PER_RUN}
    assert (ma["replayed"], mb["replayed"]) == (False, True)
    assert mb["status"] == "complete" and mb["counts"]["method runs"] == [6, 6]  # 2 views x 3 settings
    assert replayed.table["cache_hit"].all() and len(replayed.table) == 6


def test_a_cold_runs_record_is_the_planned_reruns(cold):
    """The record a cold run writes (its cached rerun found over the store) and the one a planned
    cached rerun writes are the same record."""
    path, out = cold
    planned_run(path)
    (record,) = (out / ".store" / "replay").rglob("*.json")
    assert record.read_bytes() == (out.parent / "cold-record.json").read_bytes()


def _undo(path: Path):
    data = path.read_bytes()
    return lambda: path.write_bytes(data)


def _append(path: Path, text: bytes = b"\n# an edit\n"):
    undo = _undo(path)
    path.write_bytes(path.read_bytes() + text)
    return undo


def _store_file(out: Path, kind: str, suffix: str) -> Path:
    return sorted((out / ".store" / kind).rglob(f"*{suffix}"))[0]


def _rewrite_metric(out: Path):
    """A run's score entry recomputed with another value, checksum and all (as --force would)."""
    from aobench.experiment.store import _checksum

    path = _store_file(out, "score", ".json")
    undo = _undo(path)
    meta = json.loads(path.read_text())
    meta.pop("checksum")
    meta["metrics"]["rmse"] += 1e-6
    meta["checksum"] = _checksum(meta)
    path.write_text(json.dumps(meta, indent=1))
    return undo


def _flip(path: Path):
    undo = _undo(path)
    data = bytearray(path.read_bytes())
    data[len(data) // 2] ^= 0x10
    path.write_bytes(bytes(data))
    return undo


def _remove(path: Path):
    undo = _undo(path)
    path.unlink()
    return undo


def _edit_record(out: Path):
    path = next((out / ".store" / "replay").rglob("*.json"))
    undo = _undo(path)
    record = json.loads(path.read_text())
    record["rows"] += 1  # the checksum is left as it was
    path.write_text(json.dumps(record, indent=1))
    return undo


# each change, and the reason `aobench run --dry-run` gives (replay.status); None: a change only
# reading the store's entries shows, which a dry run does not do
CHANGES = {
    "the experiment file": (lambda path, out: _append(path), "exp.yaml changed since the record"),
    "a scene file": (lambda path, out: _append(path.parent / "groove.yaml"), "groove.yaml changed"),
    "a mesh": (lambda path, out: _append(path.parent / "meshes" / "bunny.off", b"\n"), "bunny.off changed"),
    "a mesh removed": (lambda path, out: _remove(path.parent / "meshes" / "bunny.off"), "bunny.off is missing"),
    "the record edited": (lambda path, out: _edit_record(out), "no replay record of this command"),
    "a run's score recomputed": (lambda path, out: _rewrite_metric(out), None),
    "a run's arrays flipped": (lambda path, out: _flip(_store_file(out, "run", ".npz")), None),
    "a reference's preview flipped": (lambda path, out: _flip(_store_file(out, "reference", ".png")), None),
    "a G-buffer removed (counted only)": (lambda path, out: _remove(_store_file(out, "gbuffer", ".json")), None),
    "the record's results flipped": (lambda path, out: _flip(_store_file(out, "replay", ".results.parquet")), None),
}
CURRENT = "replayed from its record"


@pytest.mark.parametrize("change", CHANGES)
def test_a_changed_input_is_not_replayed(cold, change):
    path, out = cold
    assert replay(path) is not None  # replayable before the change
    shutil.copytree(out / ".store", out.parent / "store-before", dirs_exist_ok=True)
    make, reason = CHANGES[change]
    undo = make(path, out)
    try:
        assert status(path).startswith("not replayed: ") if reason else status(path).startswith(CURRENT)
        assert reason is None or reason in status(path)
        assert replay(path) is None
    finally:
        undo()
        # a damaged entry is removed by the store when read (docs/experiments.md, "The cache heals"): put the store back
        shutil.rmtree(out / ".store")
        shutil.copytree(out.parent / "store-before", out / ".store")
        shutil.rmtree(out.parent / "store-before")
    assert status(path).startswith(CURRENT)
    assert replay(path) is not None  # and replayable again once it is undone


def test_other_commands_environments_and_versions_are_not_replayed(cold, monkeypatch, tmp_path):
    path, out = cold
    assert replay(path) is not None
    assert replay(path, out=out / "elsewhere") is None  # another output folder: no record there
    assert replay(path, executor="ray") is None and replay(path, address="auto") is None
    monkeypatch.chdir(path.parent.parent)  # the same file named by another path: another experiment_file
    assert replay(str(path.relative_to(path.parent.parent))) is None
    monkeypatch.chdir(ROOT)
    monkeypatch.setenv("AOBENCH_PLUGIN_PATH", str(tmp_path))
    assert replay(path) is None and "AOBENCH_PLUGIN_PATH is " in status(path)
    monkeypatch.delenv("AOBENCH_PLUGIN_PATH")
    from aobench import provenance

    real = provenance.versions()
    monkeypatch.setattr(provenance, "versions", lambda: {**real, "numpy": "0.0"})
    assert replay(path) is None and f"installed versions changed (numpy {real['numpy']} -> 0.0)" in status(path)
    monkeypatch.undo()
    assert replay(path) is not None
    assert not run(path, force=True).replayed  # --force always plans and recomputes


def test_a_new_file_beside_a_bare_scene_name_is_not_replayed(tmp_path):
    """A bare name resolves to a shipped scene only while no file of that name sits beside the
    experiment (docs/scenes.md, "Scene files"), so such a file appearing changes the plan."""
    path = tmp_path / "exp.yaml"
    path.write_text(
        "name: bare\nscenes: [groove]\nreference: {target_stderr: 0.02, max_spp: 32}\n"
        "methods: [{name: ssao, params: {samples: 4}}]\ntiming: {warmup: 0, repeats: 1}\noutput: out\n"
    )
    run(path)
    assert replay(path) is not None
    (tmp_path / "groove").write_text("name: other\n")
    assert replay(path) is None and "groove appeared (a bare scene name finds it now)" in status(path)


def test_the_command_line_replays_without_numpy_or_pydantic(cold):
    """`aobench run` of an unchanged experiment replays without importing numpy or pydantic (the
    reason a replay is fast; aobench/experiment/record/replay.py)."""
    path, _ = cold
    code = (
        "import sys\n"
        "from aobench.cli import main\n"
        f"assert main(['run', {str(path)!r}, '--no-report', '--quiet']) == 0\n"
        "print(sorted(m for m in ('numpy', 'pydantic', 'pandas', 'aobench.experiment.plan') if m in sys.modules))\n"
    )
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, cwd=path.parent, timeout=120)
    assert r.returncode == 0, r.stderr
    results, imported = r.stdout.splitlines()
    assert imported == "[]"
    shown = subprocess.run(
        [sys.executable, "-m", "aobench", "run", str(path), "--no-report"], capture_output=True, text=True, timeout=120
    )
    assert shown.returncode == 0 and "replayed: all 6 rows from the store" in shown.stdout
    run_dir = Path(results.removeprefix("results: ")).parent
    assert _manifest(run_dir)["replayed"] is True


def test_a_damaged_store_read_by_a_replay_is_healed_by_the_planned_run(cold):
    """A replay that meets a damaged entry falls back to planning, which recomputes the entry; the
    rerun after that replays again."""
    path, out = cold
    _flip(_store_file(out, "run", ".npz"))
    healed = run(path)
    assert not healed.replayed and healed.failures == 0
    table = healed.table
    assert (~table["cache_hit"]).sum() == 1  # the damaged run recomputed, the rest read from the store
    assert run(path).replayed


def test_the_store_records_what_it_read(tmp_path):
    store = ArtifactStore(tmp_path)
    store.put("score", "k" * 64, None, {"metrics": {"rmse": 0.5}})
    store.reads = {}
    entry = store.get("score", "k" * 64)
    assert store.has("run", "r" * 64) is False
    assert store.reads == {("score", "k" * 64): entry.digest, ("run", "r" * 64): False}
    import hashlib

    assert entry.digest == hashlib.sha256(store.path("score", "k" * 64, ".json").read_bytes()).hexdigest()


def test_a_tree_digest_sees_every_edit_but_byte_code(tmp_path):
    from aobench.experiment.record.replay import tree_digest

    (tmp_path / "pkg").mkdir()
    (tmp_path / "pkg" / "a.py").write_text("x = 1\n")
    (tmp_path / "pkg" / "shader.glsl").write_text("void main() {}\n")
    first = tree_digest(tmp_path)
    (tmp_path / "pkg" / "__pycache__").mkdir()
    (tmp_path / "pkg" / "__pycache__" / "a.cpython-311.pyc").write_bytes(b"\0")
    (tmp_path / "b.pyc").write_bytes(b"\0")
    assert tree_digest(tmp_path) == first
    edits = [
        lambda: (tmp_path / "pkg" / "a.py").write_text("x = 2\n"),
        lambda: (tmp_path / "pkg" / "new.py").write_text(""),
        lambda: (tmp_path / "pkg" / "shader.glsl").unlink(),
        lambda: (tmp_path / "pkg" / "a.py").rename(tmp_path / "pkg" / "c.py"),
    ]
    seen = {first}
    for edit in edits:
        edit()
        digest = tree_digest(tmp_path)
        assert digest not in seen
        seen.add(digest)


def test_the_record_checks_the_package_and_the_built_in_methods(cold):
    import aobench_methods

    import aobench

    _, out = cold
    record = json.loads(next((out / ".store" / "replay").rglob("*.json")).read_text())
    folders = [folder for folder, _ in record["trees"]]
    assert str(Path(aobench.__file__).parent.resolve()) in folders
    assert str(Path(aobench_methods.__file__).resolve().parent) in folders
    inputs = [path for path, _ in record["inputs"]]
    assert any(p.endswith("bunny.off") for p in inputs) and any(p.endswith("groove.yaml") for p in inputs)


def test_a_plugin_folder_edited_or_added_to_is_not_replayed(tmp_path):
    """The plugin path is checked whole: the plugin's shader edited, or another plugin folder added
    beside it (which the registry would load too), each makes the rerun plan again."""
    from aobench.methods.skeleton import new_method

    new_method("mine", tmp_path / "plugins")
    path = tmp_path / "exp.yaml"
    path.write_text(
        "name: plugged\nscenes: [{path: " + str(ROOT / "scenes" / "groove.yaml") + ", resolution: [24, 18]}]\n"
        "plugin_paths: [plugins]\nreference: {target_stderr: 0.02, max_spp: 32}\n"
        "methods: [{name: mine}]\ntiming: {warmup: 0, repeats: 1}\noutput: out\n"
    )
    assert run(path).failures == 0
    assert replay(path) is not None
    shader = tmp_path / "plugins" / "mine" / "mine.frag.glsl"
    undo = _append(shader, b"\n// an edit\n")
    assert replay(path) is None and f"a file under {tmp_path / 'plugins'} changed" in status(path)
    undo()
    assert replay(path) is not None
    (tmp_path / "plugins" / "other").mkdir()
    (tmp_path / "plugins" / "other" / "__init__.py").write_text("")
    assert replay(path) is None


def test_a_dry_run_says_whether_the_run_would_be_replayed(cold, capsys):
    from aobench.cli import main

    path, _ = cold
    assert main(["run", str(path), "--dry-run"]) == 0
    assert f"  replay: {CURRENT}" in capsys.readouterr().out
    undo = _append(path.parent / "groove.yaml")
    try:
        assert main(["run", str(path), "--dry-run"]) == 0
        assert f"  replay: not replayed: {path.parent / 'groove.yaml'} changed" in capsys.readouterr().out
    finally:
        undo()


def test_a_replay_stopped_midway_keeps_its_folder_marked_interrupted(cold, monkeypatch):
    """Ctrl-C while a replay copies (here: raised by its 5th file write) leaves the run folder with a
    manifest saying interrupted and exit code 130, as a planned run's (docs/experiments.md, "Interrupts")."""
    from aobench.experiment.record import replay as replay_module
    from aobench.experiment.record.output_folder import RunInterrupted

    path, _ = cold
    writes = []
    real = replay_module.atomic_write

    def interrupted(target, write):
        writes.append(target)
        if len(writes) == 5:
            raise KeyboardInterrupt
        return real(target, write)

    monkeypatch.setattr(replay_module, "atomic_write", interrupted)
    with pytest.raises(RunInterrupted) as stopped:
        replay(path)
    assert stopped.value.exit_code == 130
    run_dir = Path(writes[0]).parent.parent.parent  # images/<view>/<file>
    manifest = _manifest(run_dir)
    assert manifest["status"] == "interrupted" and manifest["replayed"] is True
    monkeypatch.undo()
    assert run(path).replayed  # the next rerun replays whole


def test_a_temporal_run_replays_its_paths_table(tmp_path):
    """A camera path through a temporal pass: the replay writes paths.parquet (the per-path summary)
    and every other file as the planned cached rerun does."""
    import yaml

    from tests.test_temporal import _experiment as temporal_experiment
    from tests.test_temporal import _path_scene

    methods = [{"name": "hbao", "params": {"directions": 2, "steps": 2, "jitter": "spatiotemporal"},
                "post": [{"name": "temporal", "params": {"alpha": 0.2}}]}]  # fmt: skip
    spec = temporal_experiment(_path_scene(tmp_path), tmp_path / "out", methods, cameras=("turn",))
    spec["reference"].update({"target_stderr": 0.02, "max_spp": 64})
    path = tmp_path / "exp.yaml"
    path.write_text(yaml.safe_dump(spec))
    assert run(path).failures == 0
    planned, replayed = planned_run(path), run(path)
    assert replayed.replayed and not planned.replayed
    a, b = _files(planned.run_dir), _files(replayed.run_dir)
    assert "paths.parquet" in a and sorted(a) == sorted(b)
    assert all(a[name] == b[name] for name in a if name != "manifest.json")


def test_a_forced_mitsuba_variant_keys_what_mitsuba_computes(cold, monkeypatch):
    """AOBENCH_MITSUBA_VARIANT chooses what computes the references and the path tracer's runs, so it
    is in their keys (and a replay checks it); GL methods' runs keep theirs, and with the variable
    unset no key changes."""
    from aobench.experiment import make_plan

    path, _ = cold
    spec = {
        "name": "variant",
        "scenes": [{"path": str(ROOT / "scenes" / "groove.yaml"), "resolution": [24, 18]}],
        "methods": [{"name": "hbao"}, {"name": "pathtraced", "params": {"spp": 4}}],
    }
    monkeypatch.delenv("AOBENCH_MITSUBA_VARIANT", raising=False)
    before = make_plan(spec, out=ROOT / "results" / "unused")
    monkeypatch.setenv("AOBENCH_MITSUBA_VARIANT", "llvm_ad_mono")  # a scalar variant is refused when planned
    after = make_plan(spec, out=ROOT / "results" / "unused")
    assert [r.key for r in before.references] != [r.key for r in after.references]
    keys = {job.method: job.key for job in before.runs}, {job.method: job.key for job in after.runs}
    assert keys[0]["hbao"] == keys[1]["hbao"] and keys[0]["pathtraced"] != keys[1]["pathtraced"]
    assert replay(path) is None and "AOBENCH_MITSUBA_VARIANT is 'llvm_ad_mono', was None" in status(path)
