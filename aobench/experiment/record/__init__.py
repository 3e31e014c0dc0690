"""Recording: the output folder and its lock, replay of a cached rerun, per-path summaries and what a
run returns. A run folder is written only through :mod:`aobench.results`, which owns its layout.

The package imports nothing on its own: replay must run without numpy or pydantic
(aobench/experiment/record/replay.py).
"""
