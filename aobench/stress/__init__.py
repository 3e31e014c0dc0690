"""The numerical stability stress suite (issue 7): stressors, invariance checks, the runner, outputs.

    doc = aobench.stress.run_stress(quick=True)          # the JSON document of the run
    aobench.stress.write_outputs(doc, "results/stress")  # stress.json, stress.csv, stress.md
    aobench.stress.stability_summary(doc)                # which stressors each method survives

The CLI verb is ``aobench stress`` (:mod:`aobench.stress.cli`).
"""

from aobench.stress.output import load_stress, stability_summary, write_outputs
from aobench.stress.runner import KIND, SCHEMA_VERSION, run_stress
from aobench.stress.stressors import STRESSOR_NAMES, THRESHOLDS

__all__ = [
    "KIND",
    "SCHEMA_VERSION",
    "STRESSOR_NAMES",
    "THRESHOLDS",
    "load_stress",
    "run_stress",
    "stability_summary",
    "write_outputs",
]
