"""aobench tune: the search space, the train/test split, studies on a synthetic objective (a method
whose error is a known function of its parameter), the cache, infeasible trials, and presets."""

from __future__ import annotations

import json
from pathlib import Path
from types import SimpleNamespace
from typing import ClassVar

import numpy as np
import pytest
import yaml
from hypothesis import given, settings
from hypothesis import strategies as st

from aobench.cli import main
from aobench.definition import AODefinition
from aobench.errors import ConfigError, ParamError
from aobench.experiment import make_plan
from aobench.experiment.plan import SplitSpec, TuneSpec
from aobench.methods import GLScreenMethod, Param, discover
from aobench.methods.api import check_declaration
from aobench.methods.params import PRESETS, DeclarationError
from aobench.tune import tune
from aobench.tune.space import search_space
from aobench.tune.split import split_views

ROOT = Path(__file__).resolve().parent.parent

# A method whose output is the constant `level` on every hit pixel, so that its RMSE on a view is
# sqrt(mean((level - reference)^2)), computable in NumPy from the stored reference; `delay_ms` sleeps
# inside the timed pass, so a trial's time is at least its delay (time.sleep never returns early).
LEVEL = """
import time
from aobench.methods import GLScreenMethod, Param, register_method
from aobench.methods.screen_pass import ScreenPass


class SlowPass(ScreenPass):
    def __init__(self, method, frame, params):
        super().__init__(method, frame, params)
        self.delay_s = params["delay_ms"] / 1e3

    def execute(self):
        time.sleep(self.delay_s)
        super().execute()


class Level(GLScreenMethod):
    name = "level"
    description = "a constant accessibility, the synthetic objective of the tuner's tests"
    channels = ("view_depth",)
    shader = "level.frag.glsl"
    params = (
        Param("level", float, 1.0, "the accessibility written on every hit pixel", range=(0.0, 1.0)),
        Param("delay_ms", float, 0.0, "sleep inside the timed pass (ms)", range=(0.0, 50.0)),
    )

    def prepare(self, frame, params):
        return SlowPass(self, frame, params)


register_method(Level)
"""

LEVEL_SHADER = """#version 430
#include "screen_pass.glsl"
void main() { out_accessibility = float(LEVEL); }
"""

VIEWS = [("sphere_on_plane", "main"), ("groove", None), ("cornell", None)]


def _experiment(tmp_path: Path, tune_section: dict, fixed: dict | None = None, name: str = "exp.yaml") -> Path:
    """Three tiny views (two for training, cornell held out) and the `level` plugin; studies written
    beside one another share the store, so the references are traced once."""
    plugins = tmp_path / "plugins" / "level"
    plugins.mkdir(parents=True, exist_ok=True)
    (plugins / "__init__.py").write_text(LEVEL)
    (plugins / "level.frag.glsl").write_text(LEVEL_SHADER)
    spec = {
        "name": "tiny_tune",
        "scenes": [{"name": s, "resolution": [16, 12], **({"cameras": [c]} if c else {})} for s, c in VIEWS],
        "reference": {"target_stderr": 0.02, "max_spp": 64, "heightfield": {"enabled": False}},
        "methods": [{"name": "level", "params": fixed or {}}],
        "timing": {"warmup": 0, "repeats": 1, "max_repeats": 1, "time_limit_s": 60},
        "metrics": ["rmse", "mae"],
        "output": str(tmp_path / "out"),
        "plugin_paths": [str(tmp_path / "plugins")],
        "tune": {"train": ["sphere_on_plane", "groove"], "test": ["cornell"], **tune_section},
    }
    path = tmp_path / name
    path.write_text(yaml.safe_dump(spec, sort_keys=False))
    return path


def _oracle_rmse(path: Path, level: np.ndarray, views: list[str]) -> np.ndarray:
    """The mean over ``views`` of the RMSE of a constant ``level`` against each view's stored reference,
    over the pixels hit in both the G-buffer and the reference (docs/metrics.md, "Metrics"), in NumPy."""
    plan = make_plan(path)
    total = np.zeros_like(level)
    for ref in plan.references:
        if ref.view.scene.name not in views:
            continue
        g = plan.store.get("gbuffer", plan.gbuffers[plan.views.index(ref.view)].key).arrays
        r = plan.store.get("reference", ref.key).arrays
        values = r["accessibility"][g["mask"] & r["mask"]].astype(np.float64)
        total += np.sqrt(np.mean((level[:, None] - values[None, :]) ** 2, axis=1))
    return total / len(views)


@pytest.fixture(scope="module")
def level_study(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("tune")
    path = _experiment(tmp, {"params": ["level"], "trials": 20, "budgets_ms": [1000.0]}, fixed={"delay_ms": 0.0})
    return path, tune(path, "level", out=tmp / "study")


def test_the_tuner_finds_the_optimum_of_a_known_objective(level_study):
    path, result = level_study
    grid = np.linspace(0.0, 1.0, 10001)
    train = _oracle_rmse(path, grid, ["sphere_on_plane", "groove"])
    optimum = grid[np.argmin(train)]
    tuned = result.best[result.best["setting"] == "tuned"].iloc[0]
    level = json.loads(tuned["params"])["level"]
    # 20 trials of TPE on one parameter in [0, 1]: 10 random starts leave gaps of about 1/10, and the
    # 10 model-guided trials then refine near the best; 0.05 is half that start-up spacing
    assert abs(level - optimum) <= 0.05
    # the stored train error is the NumPy oracle's at that level (the shader writes LEVEL in float32)
    assert tuned["train_error"] == pytest.approx(
        _oracle_rmse(path, np.array([level]), ["sphere_on_plane", "groove"])[0], abs=1e-5
    )
    test = _oracle_rmse(path, np.array([level]), ["cornell"])[0]
    assert tuned["test_error"] == pytest.approx(test, abs=1e-5)
    assert tuned["gap"] == pytest.approx(tuned["test_error"] / tuned["train_error"])
    defaults = result.best[result.best["setting"] == "defaults"].iloc[0]
    assert defaults["train_error"] == pytest.approx(
        _oracle_rmse(path, np.array([1.0]), ["sphere_on_plane", "groove"])[0], abs=1e-5
    )
    assert tuned["train_error"] < defaults["train_error"]
    # trial 0 is the defaults (level 1.0), so the tuned setting never trails them on the training views
    assert result.trials.iloc[0]["param_level"] == 1.0
    assert len(result.trials) == 20 and (result.trials["status"] == "ok").all()
    out = result.out
    for name in ("trials.parquet", "trials.csv", "best.csv", "pareto.csv", "views.csv", "tune.json", "report.html"):
        assert (out / name).is_file(), name
    manifest = json.loads((out / "tune.json").read_text())
    assert [v.split("__")[0] for v in manifest["test_views"]] == ["cornell"]
    assert sorted(v.split("__")[0] for v in manifest["train_views"]) == ["groove", "sphere_on_plane"]


def test_a_rerun_of_a_study_reads_every_trial_from_the_store(level_study):
    path, first = level_study
    again = tune(path, "level", out=first.out.parent / "again", report=False)
    assert again.cache_hits == len(again.trials) == 20
    assert again.trials["cached"].all()
    # seeded: the same settings asked for in the same order, with the same stored errors and times
    cols = ["params", "train_error", "test_error", "time_ms"]
    assert again.trials[cols].equals(first.trials[cols])


def test_the_report_reads_only_the_output_folder(level_study):
    import subprocess
    import sys

    out = level_study[1].out
    (out / "report.html").unlink()
    script = (
        "import sys; from aobench.report.tuning import report_tuning; report_tuning(sys.argv[1]); "
        "print(sorted(m for m in sys.modules if m.startswith(('aobench.experiment', 'aobench.methods', "
        "'aobench.tune', 'aobench_methods', 'optuna'))))"
    )
    done = subprocess.run([sys.executable, "-c", script, str(out)], capture_output=True, text=True, check=True)
    assert done.stdout.strip().splitlines()[-1] == "[]", done.stdout
    page = (out / "report.html").read_text()
    assert "test / train" in page and page.count("<img") == 4  # train/test, history, front, importances
    best = json.loads(json.dumps(level_study[1].best.to_dict("records"), default=str))
    assert f"{best[0]['test_error']:.4g}" in page  # the tuned setting's held-out error, as best.csv holds it


def test_a_study_killed_with_sigkill_resumes_from_the_store(level_study):
    import os
    import signal
    import subprocess
    import sys

    tmp = level_study[0].parent
    path = _experiment(tmp, {"params": ["level"], "trials": 12, "seed": 1}, fixed={"delay_ms": 0.0}, name="killed.yaml")
    command = [sys.executable, "-m", "aobench", "tune", str(path), "--method", "level", "--out", str(tmp / "killed")]
    proc = subprocess.Popen(
        command, stderr=subprocess.PIPE, stdout=subprocess.DEVNULL, start_new_session=True, text=True
    )
    finished = 0
    for line in proc.stderr:
        if "aobench: tune: trial" in line:
            finished += 1
        if finished == 4:
            os.killpg(proc.pid, signal.SIGKILL)  # the study and its worker, mid-study
            break
    proc.wait()
    assert finished == 4 and proc.returncode == -signal.SIGKILL
    # started again, the study asks for the same first trials and reads each from the store
    again = tune(path, "level", trials=4, out=tmp / "resumed", report=False)
    assert again.cache_hits == 4 and (again.trials["status"] == "ok").all()


def test_trials_over_budget_are_recorded_as_infeasible(level_study, capsys):
    tmp = level_study[0].parent
    searched = {"params": {"level": None, "delay_ms": {"low": 0, "high": 12}}, "trials": 10}
    path = _experiment(tmp, searched, name="budgets.yaml")
    out = tmp / "budgets"
    assert main(["tune", str(path), "--method", "level", "--budget-ms", "3", "8", "--out", str(out), "-q"]) == 0
    assert capsys.readouterr().out.strip() == f"tune: {out}"
    import pandas as pd

    trials = pd.read_parquet(out / "trials.parquet")
    assert len(trials) == 10 and (trials["status"] == "ok").all()
    assert json.loads((out / "tune.json").read_text())["sampler"] == "nsga2"  # two budgets: the Pareto front
    # a trial sleeping longer than the largest budget inside its timed pass cannot meet it
    slow = trials[trials["param_delay_ms"] > 8]
    assert len(slow) > 0 and not slow["feasible"].any()
    assert slow["train_error"].notna().all()  # recorded with its errors, not dropped
    assert (trials["feasible"] == (trials["time_ms"] <= 8)).all()
    best = pd.read_csv(out / "best.csv")
    for budget in (3.0, 8.0):
        tuned = best[(best["setting"] == "tuned") & (best["budget_ms"] == budget)].iloc[0]
        within = trials[trials["time_ms"] <= budget]
        if within.empty:  # a busy machine may push every trial past the small budget: said, not hidden
            assert tuned["status"] == "no feasible trial" and budget == 3.0
            continue
        assert tuned["time_ms"] <= budget
        assert tuned["train_error"] == within["train_error"].min()
    pareto = pd.read_csv(out / "pareto.csv")
    for row in pareto.itertuples():  # no trial beats a front point in both test error and time
        assert not ((trials["time_ms"] < row.time_ms) & (trials["test_error"] < row.test_error)).any()


# ---------------------------------------------------------------- the split


def _views(cameras_per_scene: list[int]) -> list:
    views = []
    for i, n in enumerate(cameras_per_scene):
        scene = SimpleNamespace(name=f"s{i}", content_hash=f"hash{i}")
        for j in range(n):
            camera = SimpleNamespace(name=f"c{j}")
            views.append(SimpleNamespace(scene=scene, camera=camera, label=f"s{i}/c{j}", folder=f"s{i}__c{j}__8x8"))
    return views


@settings(max_examples=100, deadline=None)
@given(
    cameras=st.lists(st.integers(1, 4), min_size=2, max_size=9),
    fraction=st.floats(0.01, 0.99),
    seed=st.integers(0, 2**32 - 1),
    mix=st.booleans(),
)
def test_a_seeded_split_never_leaks_a_view(cameras, fraction, seed, mix):
    views = _views(cameras)
    spec = TuneSpec(split=SplitSpec(test_fraction=fraction, seed=seed), mix_cameras=mix)
    train, test = split_views(views, spec, "exp.yaml")
    assert train and test
    assert not set(map(id, train)) & set(map(id, test))
    assert sorted(v.folder for v in train + test) == sorted(v.folder for v in views)
    if not mix:  # no scene has cameras on both sides
        assert not {v.scene.name for v in train} & {v.scene.name for v in test}
    again = split_views(views, spec, "exp.yaml")
    assert [v.folder for v in again[1]] == [v.folder for v in test]


def test_explicit_splits_are_checked():
    views = _views([2, 1, 1])
    ok = TuneSpec(train=["s0/c0", "s1"], test=["s0/c1", "s2"], mix_cameras=True)
    train, test = split_views(views, ok, "exp.yaml")
    assert [v.label for v in train] == ["s0/c0", "s1/c0"] and [v.label for v in test] == ["s0/c1", "s2/c0"]
    bad = [
        (TuneSpec(train=["s0/c0"], test=["s0/c1"]), "cameras of one scene"),
        (TuneSpec(train=["s0"], test=["s0/c1"], mix_cameras=True), "also a training view"),
        (TuneSpec(train=["s9"], test=["s1"]), "tune.train[0]: no view 's9'"),
    ]
    for spec, message in bad:
        with pytest.raises(ConfigError, match=message.replace("[", r"\[").replace("]", r"\]")):
            split_views(views, spec, "exp.yaml")
    with pytest.raises(ConfigError, match="at least two scenes"):
        split_views(_views([3]), TuneSpec(), "exp.yaml")


# ---------------------------------------------------------------- the search space


def test_the_default_space_leaves_out_the_definition_and_the_seed():
    from optuna.distributions import CategoricalDistribution

    hbao = discover().get("hbao")
    space = search_space(hbao, None, {}, "exp.yaml: tune.params")
    assert "radius" not in space and "falloff" not in space and "seed" not in space
    assert {"directions", "steps", "max_radius_px", "tangent_bias", "jitter", "snap_texels"} <= set(space)
    assert space["max_radius_px"].log and not space["directions"].log  # 16384 spans decades; 64 does not
    assert isinstance(space["snap_texels"], CategoricalDistribution) and space["snap_texels"].choices == (False, True)
    fixed = search_space(hbao, None, {"jitter": "none"}, "x")
    assert "jitter" not in fixed
    narrowed = search_space(hbao, {"steps": {"low": 2, "high": 32, "log": True}, "jitter": ["none", "hash"]}, {}, "x")
    assert (narrowed["steps"].low, narrowed["steps"].high, narrowed["steps"].log) == (2, 32, True)
    for asked, message in [
        ({"nope": None}, "tune.params.nope: method 'hbao' has no parameter 'nope'"),
        ({"steps": {"low": 0}}, "tune.params.steps: method 'hbao': parameter 'steps' = 0 is outside"),
        ({"jitter": {"low": 1}}, "tune.params.jitter: 'jitter' is a choice"),
        ({"jitter": ["none", "blur"]}, "'blur' is not one of"),
    ]:
        with pytest.raises(ConfigError, match=message):
            search_space(hbao, asked, {}, "exp.yaml: tune.params")


def test_a_bad_tune_section_is_one_message_naming_the_key(tmp_path, capsys):
    path = _experiment(tmp_path, {"params": {"levels": None}})
    assert main(["tune", str(path), "--method", "level"]) == 1
    err = capsys.readouterr().err
    last = err.strip().splitlines()[-1]
    assert last.startswith("aobench: error: ") and "tune.params.levels" in last and "Traceback" not in err
    assert main(["tune", str(path), "--method", "nothing"]) == 1
    assert "--method: unknown method 'nothing'" in capsys.readouterr().err


# ---------------------------------------------------------------- presets


class _Preset(GLScreenMethod):
    name = "preset_probe"
    description = "declares presets"
    shader = "none.frag.glsl"
    params = (Param("steps", int, 8, "steps", range=(1, 64)), Param("mode", str, "a", "mode", choices=("a", "b")))
    presets: ClassVar[dict] = {"low": {"steps": 2}, "medium": {"steps": 4, "mode": "b"}, "high": {"steps": 16}}


def test_a_preset_stands_for_its_values_under_the_explicit_ones():
    check_declaration(_Preset)
    assert _Preset.resolve({"preset": "medium"}) == {"steps": 4, "mode": "b"}
    assert _Preset.resolve({"preset": "medium", "steps": 5}) == {"steps": 5, "mode": "b"}
    with pytest.raises(
        ParamError, match="method 'preset_probe' has no preset 'ultra'; its presets: low, medium, high"
    ):
        _Preset.resolve({"preset": "ultra"})


@pytest.mark.parametrize(
    ("presets", "message"),
    [
        ({"ultra": {"steps": 2}}, "preset 'ultra' is not one of"),
        ({"low": {"steps": 0}}, "preset 'low' is invalid .*outside its range"),
        ({"low": {"stride": 2}}, "preset 'low' is invalid .*no parameter 'stride'"),
    ],
)
def test_a_bad_preset_is_refused_at_registration(presets, message):
    bad = type("Bad", (_Preset,), {"presets": presets})
    with pytest.raises(DeclarationError, match=message):
        check_declaration(bad)


def test_experiments_name_presets_resolved_at_plan_time(tmp_path):
    hbao = discover().get("hbao")
    assert set(hbao.presets) == {"low", "medium", "high"}
    base = {
        "name": "p",
        "scenes": [{"name": "groove", "resolution": [16, 12]}],
        "output": str(tmp_path / "out"),
    }
    plan = make_plan({**base, "methods": [{"name": "hbao", "params": {"preset": ["low", "high"], "jitter": "none"}}]})
    for job, preset in zip(plan.runs, ["low", "high"], strict=True):
        assert job.params == hbao.canonical(hbao.resolve({**hbao.presets[preset], "jitter": "none"}))
    with pytest.raises(ConfigError, match=r"methods\[0\]\.params\.preset: method 'hbao' has no preset 'ultra'"):
        make_plan({**base, "methods": [{"name": "hbao", "params": {"preset": "ultra"}}]})


# The path tracer is the reference's own estimator (docs/definition.md, "The AO definition and the ground truth"):
# its settings are chosen by the error they reach, not tuned against its own output, so it has no presets.
UNTUNED = {"pathtraced"}


def test_every_built_in_method_declares_low_medium_high_presets_that_resolve():
    registry = discover()
    built_in = {
        name: cls
        for name, cls in registry.of_kind("method").items()
        if registry.origins[name].startswith("built-in") and name not in UNTUNED
    }
    # the methods docs/methods.md, "Built-in methods" documents, so the test cannot pass on an empty registry
    assert set(built_in) >= {"hbao", "gtao", "vbao", "ssao", "sao", "alchemy", "hbao_plus"}
    definition = AODefinition(radius=1.0, falloff="linear", weighting="uniform")
    for name, cls in built_in.items():
        assert set(cls.presets) == set(PRESETS), name
        chosen = []
        for preset in PRESETS:
            values = cls.presets[preset]
            resolved = cls.resolve({"preset": preset}, definition)  # validates every value against its Param
            assert {k: resolved[k] for k in values} == dict(values), (name, preset)
            assert resolved == cls.resolve(dict(values), definition), (name, preset)
            chosen.append(cls.canonical(resolved))
        assert len({json.dumps(s, sort_keys=True) for s in chosen}) == 3, f"{name}: two presets are one setting"
