"""The study: Optuna asks for settings, each is evaluated as a cached method run, and the output
folder gets the trials, the best setting per budget with its held-out error, the defaults' the same
way, the Pareto front of test error against time, and a report (docs/tuning.md, "Tuning").

One budget (or none): a single-objective study of the mean training error, TPE by default (Bergstra,
Bardenet, Bengio and Kegl, NeurIPS 2011), the budget a constraint (a trial over it is infeasible:
recorded, and steered away from). Several budgets: a two-objective study of training error and time,
NSGA-II by default (Deb, Pratap, Agarwal and Meyarivan, IEEE TEC 2002), whose front holds the best
setting under every budget at once; the largest budget is the constraint. Samplers are seeded and
trials are cached, so a rerun asks for the same settings and reads every one from the store: a study
stopped at any point (kill -9 included) resumes for free.
"""

from __future__ import annotations

import io
import json
import math
import sys
import time
import warnings
from dataclasses import dataclass
from datetime import datetime, timezone
from pathlib import Path
from typing import Any

from aobench.errors import ConfigError, UserError
from aobench.fileio import atomic_write, check_output_dir
from aobench.results import layout
from aobench.tune.space import contains, describe, search_space
from aobench.tune.split import split_views
from aobench.tune.trial import Evaluation, Evaluator

# PED-ANOVA compares the best 10% of the trials with all of them: below ten settings that top tenth
# is a single trial and says nothing of a parameter's spread
MIN_SETTINGS_FOR_IMPORTANCE = 10
# NSGA-II's generation size: Optuna's default of 50 would leave a study of tens of trials all random;
# fixed (not a share of the trials) so that a study run again with more trials replays the first ones
NSGA2_POPULATION = 10


@dataclass
class TuneResult:
    out: Path
    trials: Any  # pandas.DataFrame, one row per trial
    best: Any  # pandas.DataFrame, per budget the tuned setting and the defaults
    cache_hits: int  # trials read wholly from the store


def run_study(
    source: str | Path | dict,
    method: str,
    *,
    budgets_ms: list[float] | None = None,
    trials: int | None = None,
    out: str | Path | None = None,
    output: str | Path | None = None,
    progress: bool = False,
) -> TuneResult:
    """Tune ``method`` as the experiment's ``tune:`` section says; ``budgets_ms`` and ``trials``
    override it. ``output`` overrides the experiment's output folder (its store), as ``aobench run
    --out`` does. Writes the study's folder ``out`` (refused when it holds a study already), by default a
    new folder ``<output>/<experiment>/tune-<method>/<study-id>/`` that ``tune-<method>/latest`` then
    names (docs/tuning.md, "Output"), without its report: :func:`aobench.tune.tune` and ``aobench tune`` ask for that."""
    from aobench.experiment.execute.executor import make_executor
    from aobench.experiment.plan import SplitSpec, load_experiment, make_plan
    from aobench.experiment.record.output_folder import (
        RunInterrupted,
        Stop,
        new_folder,
        output_lock,
        point_latest,
        stop_on_sigterm,
    )
    from aobench.methods import discover
    from aobench.metrics import METRIC_COLUMNS

    spec, path = load_experiment(source)
    label = str(path) if path else "<experiment>"
    settings = spec.tune
    budgets = sorted(set(budgets_ms or settings.budgets_ms or []))
    if any(not (b > 0 and math.isfinite(b)) for b in budgets):
        raise ConfigError(f"--budget-ms: expected numbers > 0, got {budgets}")
    n_trials = trials if trials is not None else settings.trials
    if n_trials < 1:
        raise ConfigError(f"--trials: expected a number >= 1, got {n_trials}")
    plan = make_plan(source, output)  # the whole experiment validated, as `aobench run` does
    cls = _method(discover(plan.plugin_paths), method, label)
    fixed = _fixed(spec, method, label)
    space = search_space(cls, settings.params, fixed, f"{label}: tune.params")
    if settings.objective in METRIC_COLUMNS and (
        settings.objective not in plan.metrics or settings.objective in plan.skipped_metrics
    ):  # flip is computed only where metrics: names it (docs/metrics.md, "Metrics")
        raise ConfigError(f"{label}: tune.objective: {settings.objective!r} is not among the experiment's metrics")
    train, test = split_views(plan.views, settings, label)
    # each study a new folder, as each run is (docs/tuning.md, "Output"); a named --out is that folder,
    # refused when it holds a study already rather than overwritten
    studies = plan.output / plan.name / f"tune-{method}"
    check_output_dir(Path(out) if out is not None else studies, "--out")
    if out is not None and (Path(out) / layout.TUNE_MANIFEST).exists():
        raise UserError(
            f"--out: {out} holds a tuning study already ({layout.TUNE_MANIFEST}); give another folder, or leave "
            f"--out out to write a new study folder under {studies}"
        )
    started = datetime.now(timezone.utc)

    t0 = time.perf_counter()
    with output_lock(plan.output), stop_on_sigterm():
        pool = make_executor("local", str(plan.store.root), [str(p) for p in plan.plugin_paths])
        try:
            evaluator = Evaluator(
                source, output, method, fixed, {v.folder for v in train}, {v.folder for v in test},
                settings.objective, plan.renderer, pool,
            )  # fmt: skip
            defaults = evaluator.evaluate({})
            with warnings.catch_warnings():  # Optuna's notes on its own experimental features are not ours
                warnings.simplefilter("ignore", _experimental_warning())
                study, records = _optimise(evaluator, space, defaults, budgets, n_trials, settings, progress)
        except (KeyboardInterrupt, Stop):
            raise RunInterrupted(
                f"interrupted; the trials finished so far are in the store, so running the study again resumes "
                f"where it stopped ({plan.store.root})"
            ) from None
        finally:
            pool.close()
    wall = time.perf_counter() - t0
    manifest = {
        "schema_version": layout.TUNE_SCHEMA_VERSION,
        "kind": layout.TUNE_KIND,
        "experiment": plan.name,
        "experiment_file": str(path) if path else None,
        "method": method,
        "objective": settings.objective,
        "budgets_ms": budgets,
        "sampler": _sampler_name(settings.sampler, budgets),
        "seed": settings.seed,
        "trials": n_trials,
        "space": {name: describe(d) for name, d in space.items()},
        "fixed": fixed,
        "defaults": defaults.params,
        "train_views": [v.folder for v in train],
        "test_views": [v.folder for v in test],
        "split": "lists" if settings.train is not None else (settings.split or SplitSpec()).model_dump(),
        "mix_cameras": settings.mix_cameras,
        "timing": spec.timing.model_dump(),
        "renderer": plan.renderer,
        "machine": plan.environment["machine"],
        "wall_time_s": wall,
    }
    if out is not None:
        folder = Path(out)
    else:
        manifest["study_id"], folder = new_folder(plan.output, studies, started)
    result = _write(folder, manifest, space, records, defaults, study, budgets)
    if out is None:  # <output>/<experiment>/tune-<method>/latest names the study just written
        point_latest(folder)
    return result


def _method(registry, name: str, label: str) -> type:
    try:
        cls = registry.get(name)
    except UserError as exc:
        raise ConfigError(f"--method: {exc}") from None
    if cls.kind != "method":
        raise ConfigError(f"--method: {name!r} is a post pass; tune the method it runs after")
    return cls


def _fixed(spec, method: str, label: str) -> dict[str, Any]:
    """The parameters the experiment's entry of ``method`` fixes (none when it lists no entry)."""
    for i, entry in enumerate(spec.methods):
        if entry.name != method:
            continue
        where = f"{label}: methods[{i}]"
        if entry.post:
            raise ConfigError(f"{where}.post: a tuned method runs alone (its post passes are not tuned)")
        swept = [k for k, v in entry.params.items() if isinstance(v, list)]
        if swept:
            raise ConfigError(f"{where}.params.{swept[0]}: a tuned method's searched values go under tune.params")
        return dict(entry.params)
    return {}


def _experimental_warning() -> type[Warning]:
    from optuna.exceptions import ExperimentalWarning

    return ExperimentalWarning


def _sampler_name(asked: str, budgets: list[float]) -> str:
    return asked if asked != "auto" else ("nsga2" if len(budgets) > 1 else "tpe")


def _optimise(evaluator: Evaluator, space: dict, defaults: Evaluation, budgets, n_trials, settings, progress):
    import optuna
    from optuna.trial import TrialState

    optuna.logging.set_verbosity(optuna.logging.WARNING)
    multi = len(budgets) > 1
    limit = max(budgets) if budgets else None
    name = _sampler_name(settings.sampler, budgets)
    sampler: optuna.samplers.BaseSampler
    if name == "tpe":
        sampler = optuna.samplers.TPESampler(seed=settings.seed)
    elif name == "nsga2":
        sampler = optuna.samplers.NSGAIISampler(seed=settings.seed, population_size=NSGA2_POPULATION)
    else:
        sampler = optuna.samplers.RandomSampler(seed=settings.seed)
    study = optuna.create_study(directions=["minimize", "minimize"] if multi else ["minimize"], sampler=sampler)
    start = {k: defaults.params[k] for k in space}
    if all(contains(space[k], v) for k, v in start.items()):
        study.enqueue_trial(start)  # trial 0: the defaults (a cache hit), so the tuned never trails them on train
    records = []
    for i in range(n_trials):
        trial = study.ask(space)
        ev = evaluator.evaluate(dict(trial.params))
        feasible = ev.status == "ok" and (limit is None or ev.time_ms <= limit)
        records.append((trial.number, dict(trial.params), ev, feasible))
        if ev.status != "ok":
            study.tell(trial, state=TrialState.FAIL)
        else:
            if limit is not None:
                # feasible at <= 0; TPE and NSGA-II read it (Optuna's constrained optimisation)
                trial.set_constraint("time_over_budget_ms", ev.time_ms - limit)
            study.tell(trial, [ev.train_error, ev.time_ms] if multi else ev.train_error)
        if progress:
            print(
                f"aobench: tune: trial {i + 1}/{n_trials}: train {ev.train_error:.5f} test {ev.test_error:.5f} "
                f"{ev.time_ms:.3g} ms{' (cached)' if ev.cached else ''}{'' if feasible else ' infeasible'}",
                file=sys.stderr,
            )
    return study, records


def best_within(trials, budget: float | None):
    """The trial of least training error among the feasible ones within ``budget`` (None: any time)."""
    ok = trials[trials["status"] == "ok"]
    if budget is not None:
        ok = ok[ok["time_ms"] <= budget]
    return None if ok.empty else ok.loc[ok["train_error"].idxmin()]


def pareto(times, errors) -> list[int]:
    """Indices of the points no other point matches or beats in both time and error, by time."""
    order = sorted(range(len(times)), key=lambda i: (times[i], errors[i]))
    front, best = [], math.inf
    for i in order:
        if errors[i] < best:
            front.append(i)
            best = errors[i]
    return front


def _importances(study, multi: bool) -> dict[str, Any]:
    """The parameters' importances for the training error by PED-ANOVA (Watanabe, Bansal and Hutter,
    IJCAI 2023; Optuna's default evaluator, deterministic and closed-form), or why there are none."""
    import optuna
    from optuna.trial import TrialState

    done = study.get_trials(states=(TrialState.COMPLETE,))
    distinct = {json.dumps(t.params, sort_keys=True, default=str) for t in done}
    if len(distinct) < MIN_SETTINGS_FOR_IMPORTANCE:
        return {
            "importances": None,
            "why": f"{len(distinct)} distinct completed settings (needs {MIN_SETTINGS_FOR_IMPORTANCE})",
        }
    try:
        with warnings.catch_warnings():  # it notes that it explains low targets: low training error is the aim
            warnings.simplefilter("ignore", UserWarning)
            values = optuna.importance.get_param_importances(study, target=(lambda t: t.values[0]) if multi else None)
    except (RuntimeError, ValueError, ZeroDivisionError) as exc:
        return {"importances": None, "why": f"{type(exc).__name__}: {exc}"}
    return {"importances": {k: float(v) for k, v in values.items()}, "why": None}


def _write(folder: Path, manifest, space, records, defaults: Evaluation, study, budgets) -> TuneResult:
    import pandas as pd

    rows, view_rows = [], []
    for number, params, ev, feasible in records:
        row = {"trial": number, "status": ev.status, "error": ev.error, "params": json.dumps(params, sort_keys=True)}
        row.update({f"param_{k}": params[k] for k in space})
        row.update({"train_error": ev.train_error, "test_error": ev.test_error, "time_ms": ev.time_ms,
                    "test_time_ms": ev.test_time_ms, "feasible": feasible, "cached": ev.cached})  # fmt: skip
        rows.append(row)
        view_rows += [{"trial": number, **v} for v in ev.views]
    view_rows += [{"trial": -1, **v} for v in defaults.views]  # trial -1: the defaults
    trials = pd.DataFrame(rows)
    best_rows = []
    searched_defaults = json.dumps({k: defaults.params[k] for k in space}, sort_keys=True)
    for budget in budgets or [None]:
        tuned = best_within(trials, budget)
        if tuned is None:
            best_rows.append(_summary(budget, "tuned", None, "{}", math.nan, math.nan, math.nan, "no feasible trial"))
        else:
            best_rows.append(_summary(budget, "tuned", int(tuned["trial"]), tuned["params"], tuned["train_error"],
                                      tuned["test_error"], tuned["time_ms"], "ok"))  # fmt: skip
        status = defaults.status
        if status == "ok" and budget is not None and defaults.time_ms > budget:
            status = "over budget"
        best_rows.append(_summary(budget, "defaults", None, searched_defaults, defaults.train_error,
                                  defaults.test_error, defaults.time_ms, status))  # fmt: skip
    best = pd.DataFrame(best_rows)
    ok = trials[trials["status"] == "ok"].reset_index(drop=True)
    front = ok.iloc[pareto(list(ok["time_ms"]), list(ok["test_error"]))] if len(ok) else ok
    importances = _importances(study, len(budgets) > 1)
    cache_hits = int(trials["cached"].sum())
    manifest = {**manifest, "cache_hits": cache_hits, "defaults_cached": defaults.cached}
    folder.mkdir(parents=True, exist_ok=True)
    _text(folder / layout.TUNE_MANIFEST, json.dumps(manifest, indent=1, default=str))
    _text(folder / layout.TUNE_IMPORTANCES, json.dumps(importances, indent=1))
    _frame(trials, folder, "trials")
    _frame(best, folder, "best")
    _frame(front, folder, "pareto")
    _frame(pd.DataFrame(view_rows), folder, "views")
    return TuneResult(folder, trials, best, cache_hits)


def _summary(budget, setting, trial, params, train, test, time_ms, status) -> dict[str, Any]:
    """A row of best.csv: a setting's errors on both sides and their ratio, the generalisation gap."""
    train, test = float(train), float(test)
    gap = test / train if train > 0 else math.nan
    return {"budget_ms": budget, "setting": setting, "trial": trial, "status": status, "params": params,
            "train_error": train, "test_error": test, "gap": gap, "time_ms": float(time_ms)}  # fmt: skip


def _text(path: Path, text: str) -> None:
    atomic_write(path, lambda fh: fh.write(text.encode()))


def _frame(table, folder: Path, name: str) -> None:
    """The study's table ``name`` as ``name``.parquet (dtypes kept) and ``name``.csv (for a spreadsheet),
    the names aobench/results/layout.py declares."""
    buffer = io.BytesIO()
    table.to_parquet(buffer, index=False)
    atomic_write(folder / layout.tune_table(name, ".parquet"), lambda fh: fh.write(buffer.getvalue()))
    _text(folder / layout.tune_table(name, ".csv"), table.to_csv(index=False))
