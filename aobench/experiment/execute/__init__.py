"""Execution: the task a worker runs, the worker, and the local and Ray executors behind one protocol.

Nothing here imports the report or the planner's schema: a task arrives fully resolved
(docs/architecture.md, "Package layout and layers"). The package imports nothing on its own, so that
``python -m aobench.experiment.execute.worker`` starts no heavier than the worker needs.
"""
