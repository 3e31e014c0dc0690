"""The report of a study (``aobench tune``'s output folder; docs/tuning.md, "Tuning"): the best setting per
budget beside the defaults with train and test errors and their ratio, and three plots: train
against test error per trial (points above the diagonal generalise worse than they fit),
the optimisation history, and the parameters' importances. It reads only the output folder.
"""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np

from aobench.errors import UserError
from aobench.report import chart
from aobench.report import document as doc
from aobench.report.build import Files
from aobench.report.plots import DPI, PALETTE
from aobench.report.tables import Column, Table
from aobench.results import layout
from aobench.results.folder import read_tune_manifest, resolve_run_folder


def report_tuning(folder: str | Path) -> Files:
    """Write report.md and report.html into the study's output folder (``tune-<method>/`` or its
    ``latest``: the latest study in it, docs/tuning.md, "Output")."""
    import pandas as pd

    folder = resolve_run_folder(folder, layout.TUNE_MANIFEST)
    try:
        manifest = read_tune_manifest(folder)
        importances = json.loads((folder / layout.TUNE_IMPORTANCES).read_text())
        trials = pd.read_parquet(folder / layout.tune_table("trials"))
        best = pd.read_parquet(folder / layout.tune_table("best"))
        front = pd.read_parquet(folder / layout.tune_table("pareto"))
    except (OSError, ValueError) as exc:
        raise UserError(f"{folder}: not a complete tune output folder ({exc})") from None
    files = Files(folder)
    objective = manifest["objective"]
    blocks: list = [
        doc.Heading(1, f"Tuning {manifest['method']} on {manifest['experiment']}"),
        doc.Text(
            f"{len(trials)} trials ({manifest['sampler']}, seed {manifest['seed']}, {manifest['cache_hits']} read "
            f"from the store), objective: mean {objective} over {len(manifest['train_views'])} training views; "
            f"held out: {', '.join(manifest['test_views'])}. Time: the mean over the training views of each "
            f"run's median. Wall time {manifest['wall_time_s']:.1f} s."
        ),
        doc.Items([f"{name}: {text}" for name, text in manifest["space"].items()]),
        files.table(_best_table(best, objective)),
    ]
    ok = trials[trials["status"] == "ok"]
    if len(ok):
        blocks.append(files.figure(_train_test(ok, objective), "tune-train-test", "train against test error per trial",
                                   "scatter of each trial's test error against its training error"))  # fmt: skip
        blocks.append(files.figure(_history(trials, objective, manifest["budgets_ms"]), "tune-history",
                                   "optimisation history", "training error by trial, with the best so far"))  # fmt: skip
        blocks.append(files.figure(_front(ok, front, objective, manifest["budgets_ms"]), "tune-pareto",
                                   "test error against time", "every trial and the Pareto front of test error and time"))  # fmt: skip
    values = importances.get("importances")
    if values:
        blocks.append(files.figure(_importances(values), "tune-importances", "parameter importances (fANOVA)",
                                   "bar chart of each searched parameter's importance for the training error"))  # fmt: skip
    else:
        blocks.append(doc.Text(f"No parameter importances: {importances.get('why')}."))
    failed = trials[trials["status"] != "ok"]
    if len(failed):
        blocks.append(doc.Warning_(f"{len(failed)} trials failed", [f"trial {t}: {e}" for t, e in
                                                                     zip(failed["trial"], failed["error"], strict=True)]))  # fmt: skip
    files.write_documents(blocks, f"aobench tune: {manifest['method']}")
    return files


def _best_table(best, objective: str) -> Table:
    table = Table(
        "tune-best",
        "best setting per budget and the defaults",
        [
            Column("budget_ms", "budget (ms)", numeric=True),
            Column("setting", "setting"),
            Column("trial", "trial", numeric=True),
            Column("status", "status"),
            Column("train_error", f"train {objective}", numeric=True),
            Column("test_error", f"test {objective}", numeric=True),
            Column("gap", "test / train", numeric=True, ratio=True),
            Column("time_ms", "time (ms)", numeric=True),
            Column("params", "parameters"),
        ],
        caption="The tuned setting is the trial of least training error within the budget; test errors are on "
        "views the study never saw.",
    )
    for row in best.to_dict("records"):
        raw = {k: (None if isinstance(v, float) and math.isnan(v) else v) for k, v in row.items()}
        trial = raw.get("trial")
        raw["trial"] = None if trial is None else int(trial)
        shown = {"budget_ms": "none" if raw["budget_ms"] is None else f"{raw['budget_ms']:g}"}
        table.add(raw, shown)
    return table


def _train_test(ok, objective: str):
    fig, (ax,) = chart.panels(4.6 * DPI, 4.0 * DPI)
    ax.auto_log()  # errors spanning a decade on log axes (docs/reports.md, "Figures")
    feasible = ok[ok["feasible"].astype(bool)]
    over = ok[~ok["feasible"].astype(bool)]
    ax.scatter(feasible["train_error"], feasible["test_error"], PALETTE[0], "o", 3.0, label="within budget")
    if len(over):
        ax.scatter(over["train_error"], over["test_error"], PALETTE[1], "X", 3.5, label="over budget")
    lo = float(min(ok["train_error"].min(), ok["test_error"].min()))
    hi = float(max(ok["train_error"].max(), ok["test_error"].max()))
    ax.line([lo, hi], [lo, hi], "#808080", width=1.0, label="test = train")
    ax.xlabel, ax.ylabel = f"train {objective}", f"test {objective}"
    fig.legend_below()
    return fig


def _history(trials, objective: str, budgets):
    fig, (ax,) = chart.panels(5.6 * DPI, 3.4 * DPI)
    ax.auto_log(x=False, y=True)
    ok = trials[trials["status"] == "ok"]
    ax.scatter(ok["trial"], ok["train_error"], PALETTE[0], "o", 2.5, label="trial")
    best, xs, ys = math.inf, [], []
    for t in trials.itertuples():
        if t.status == "ok" and t.feasible and t.train_error < best:
            if math.isfinite(best):  # a step: the best so far holds until this trial improves on it
                xs.append(t.trial)
                ys.append(best)
            best = t.train_error
        xs.append(t.trial)
        ys.append(best)
    what = f"best within {max(budgets):g} ms" if budgets else "best so far"
    ax.line(xs, ys, PALETTE[1], label=what)
    ax.xlabel, ax.ylabel = "trial", f"train {objective}"
    fig.legend_below()
    return fig


def _front(ok, front, objective: str, budgets):
    fig, (ax,) = chart.panels(5.6 * DPI, 3.6 * DPI)
    ax.auto_log()  # time and error on log axes where they span a decade, as the run report's time against error
    ax.scatter(ok["time_ms"], ok["test_error"], "#b3b3b3", "o", 2.5, label="trial")
    ax.line(front["time_ms"], front["test_error"], PALETTE[0], marker="o", radius=3.0, label="Pareto front")
    for b in budgets:
        ax.vline(b, PALETTE[3])
    ax.xlabel, ax.ylabel = "time (ms, mean over training views)", f"test {objective}"
    fig.legend_below()
    return fig


def _importances(values: dict[str, float]):
    names = sorted(values, key=values.__getitem__, reverse=True)
    fig, (ax,) = chart.panels(max(4.8 * DPI, 90 + 60 * len(names)), 3.4 * DPI)
    ax.categories(names)
    ax.rotate_xticks = True
    ax.bars(np.arange(len(names)), [values[n] for n in names], 0.6, PALETTE[0])
    ax.ylabel = "importance (share of the training error's variance)"
    depth = ax.xtick_depth()
    fig.height = math.ceil(fig.height + depth)
    return fig
