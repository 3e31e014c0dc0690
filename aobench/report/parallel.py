"""The report's figures on every core: drawing and encoding them is most of a report's time, and
each is independent of the others.

The report queues each figure as a job (a function that draws and saves it) while it writes the
tables, then runs the queue in this process and in forked children, each taking the next job until
none is left. A forked child shares the parent's memory as it was, so nothing is pickled; it writes
its figures' files and exits. Where forking is unsafe (no fork, a single core, or other threads
running in this process, as in a notebook or a caller with its own threads) the jobs run here, one
after the other.
"""

from __future__ import annotations

import os
import sys
import threading
import traceback
from collections.abc import Callable, Sequence

MAX_PROCESSES = 2  # the report's target machine: 2 cores (docs/reports.md, "Speed")


def processes() -> int:
    """How many processes run the figures: the cores this process may use, at most MAX_PROCESSES;
    1 where forking is unsafe."""
    if not hasattr(os, "fork") or threading.active_count() > 1:
        return 1
    try:
        cores = len(os.sched_getaffinity(0))
    except (AttributeError, OSError):
        cores = os.cpu_count() or 1
    return max(1, min(MAX_PROCESSES, cores))


def run_jobs(
    jobs: list[Callable[[], None]],
    pinned: Sequence[Callable[[], None]] = (),
    workers: int | None = None,
    first_here: bool = False,
) -> None:
    """Run every job once, in this process and ``workers - 1`` forked children (default
    :func:`processes`); ``pinned`` jobs run in this process only, first: those that call into a
    native thread pool, which does not survive a fork (FLIP's OpenMP threads: a forked child that
    calls it again waits for them forever, unless they are held to one, aobench/report/flip.py).
    ``first_here``: ``jobs[0]`` is taken by this process before any child is forked (the queue's
    costliest job, put first, starts at once; a report of one image grid computes its maps in the
    process that asked for it). The first failure is raised here, with a child's traceback in its
    message."""
    workers = processes() if workers is None else workers
    if workers <= 1 or len(jobs) <= 1:
        for job in [*pinned, *jobs]:
            job()
        return
    import multiprocessing

    ctx = multiprocessing.get_context("fork")
    taken = ctx.Value("i", 1 if first_here else 0)  # the next job's index, shared by every process
    errors = ctx.SimpleQueue()

    def take_jobs(in_child: bool) -> None:
        while True:
            with taken.get_lock():
                i = taken.value
                taken.value += 1
            if i >= len(jobs):
                return
            try:
                jobs[i]()
            except BaseException:
                if not in_child:
                    raise
                errors.put(traceback.format_exc())
                return

    children = []
    for _ in range(workers - 1):
        pid = os.fork()
        if pid == 0:  # the child: its jobs, then out, without running the parent's exit handlers
            code = 0
            try:
                take_jobs(in_child=True)
                sys.stdout.flush()
            except BaseException:
                code = 1
            os._exit(code)
        children.append(pid)
    try:
        for job in pinned:
            job()
        if first_here:
            jobs[0]()
        take_jobs(in_child=False)
    finally:
        failed = [pid for pid in children if os.waitpid(pid, 0)[1] != 0]
    if not errors.empty():
        raise RuntimeError("a report figure failed in a helper process:\n" + errors.get())
    if failed:
        raise RuntimeError(f"report helper process(es) {failed} ended abnormally")
