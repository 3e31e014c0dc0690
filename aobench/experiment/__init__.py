"""Experiments: the YAML format, planning, the artifact store, execution and the results table."""

from aobench.experiment.plan import Plan, make_plan
from aobench.experiment.runner import RunResult, run

__all__ = ["Plan", "RunResult", "make_plan", "run"]
