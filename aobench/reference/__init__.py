"""The path-traced ground truth: per-pixel accessibility of the AO definition, with its standard error."""

from aobench.reference.integrator import ReferenceResult, trace_reference
from aobench.reference.store import load_reference, save_reference

__all__ = ["ReferenceResult", "load_reference", "save_reference", "trace_reference"]
