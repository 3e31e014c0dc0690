"""The output folder: its default, its lock (one run at a time, README "Execution"), the names of
the run folders made in it, and how a run in it is stopped (README "Interrupts")."""

from __future__ import annotations

import fcntl
import os
from contextlib import contextmanager
from datetime import datetime, timezone
from pathlib import Path
from typing import Any

from aobench.errors import UserError

EXIT_INTERRUPTED = 130
DEFAULT_OUTPUT = "results"  # an experiment file's output: key when it has none (README, "Experiment files")


def new_run_folder(output: Path, experiment: str) -> tuple[str, Path]:
    """A new run folder ``<output>/<experiment>/<run-id>/`` with its images/ folder, and its id: the UTC
    time it started and the process, then ``-2``, ``-3`` ... when that folder exists already (two runs
    of one process in one second, as a replay after a run can be)."""
    from aobench.results import layout
    from aobench.results.contract import contained

    base = datetime.now(timezone.utc).strftime("%Y%m%d-%H%M%S") + f"-{os.getpid()}"
    n = 1
    while True:
        run_id = base if n == 1 else f"{base}-{n}"
        run_dir = contained(output, output / experiment / run_id)
        try:
            run_dir.mkdir(parents=True)
        except FileExistsError:
            n += 1
            continue
        (run_dir / layout.IMAGES).mkdir()
        return run_id, run_dir


def run_identity(run_id: str) -> dict[str, Any]:
    """The manifest's fields that differ between two runs of one plan, found as the run starts."""
    from aobench.provenance import git_commit, load_average

    return {
        "run_id": run_id,
        "created": datetime.now(timezone.utc).isoformat(),
        "git_commit": git_commit(),
        "load_avg_before": load_average(),
    }


@contextmanager
def output_lock(output: Path):
    """One run at a time per output folder: two runs sharing a machine time each other, and
    share one store. A second run is refused (README, "Execution"); the lock dies with its
    process (kill -9 included), so a killed run never blocks the next."""
    output.mkdir(parents=True, exist_ok=True)
    path = output / ".lock"
    fh = open(path, "a+")
    try:
        try:
            fcntl.flock(fh, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            fh.seek(0)
            holder = fh.read().strip() or "unknown"
            raise UserError(
                f"{output} is in use by another aobench run ({holder}); wait for it to finish or give "
                "another --out (two runs on one machine would time each other)"
            ) from None
        fh.seek(0)
        fh.truncate()
        fh.write(f"pid {os.getpid()} since {datetime.now(timezone.utc).isoformat(timespec='seconds')}")
        fh.flush()
        yield
    finally:
        fh.close()


class RunInterrupted(UserError):
    """SIGINT or SIGTERM stopped the run; what finished is in the run folder."""

    exit_code = EXIT_INTERRUPTED


class Stop(BaseException):
    """Raised by the SIGTERM handler (BaseException, like KeyboardInterrupt, so no ``except
    Exception`` on the way swallows it)."""


@contextmanager
def stop_on_sigterm():
    """SIGTERM ends a run as Ctrl-C does: cleanly, with the manifest saying so."""
    import signal
    import threading

    def stop(signum, frame):
        raise Stop()

    if threading.current_thread() is not threading.main_thread():  # signals reach the main thread only
        yield
        return
    previous = signal.signal(signal.SIGTERM, stop)
    try:
        yield
    finally:
        signal.signal(signal.SIGTERM, previous)
