"""The output folder: its default, its lock (one run at a time, docs/experiments.md, "Execution"), the names of
the run folders made in it, and how a run in it is stopped (docs/experiments.md, "Interrupts")."""

from __future__ import annotations

import fcntl
import os
from contextlib import contextmanager
from datetime import datetime, timezone
from pathlib import Path
from typing import Any

from aobench.errors import UserError
from aobench.fileio import writing

EXIT_INTERRUPTED = 130
DEFAULT_OUTPUT = "results"  # an experiment file's output: key when it has none (docs/experiments.md, "Experiment files")


def new_run_folder(output: Path, experiment: str) -> tuple[str, Path]:
    """A new run folder ``<output>/<experiment>/<run-id>/`` with its images/ folder, and its id: the UTC
    time it started and the process, then ``-2``, ``-3`` ... when that folder exists already (two runs
    of one process in one second, as a replay after a run can be)."""
    from aobench.results import layout

    run_id, run_dir = new_folder(output, output / experiment)
    (run_dir / layout.IMAGES).mkdir()
    return run_id, run_dir


def new_folder(root: Path, parent: Path, started: datetime | None = None) -> tuple[str, Path]:
    """A new folder in ``parent`` (inside ``root``) named as a run folder is (:func:`new_run_folder`), by
    ``started`` (default now): a run's, or a tuning study's (docs/tuning.md, "Output")."""
    from aobench.results.contract import contained

    base = (started or datetime.now(timezone.utc)).strftime("%Y%m%d-%H%M%S") + f"-{os.getpid()}"
    n = 1
    while True:
        folder_id = base if n == 1 else f"{base}-{n}"
        folder = contained(root, parent / folder_id)
        try:
            folder.mkdir(parents=True)
        except FileExistsError:
            n += 1
            continue
        return folder_id, folder


def point_latest(run_dir: Path) -> None:
    """Point ``<output>/<experiment>/latest`` at ``run_dir``, a run folder (or a tuning study's folder)
    just finished, whatever its status: what ``aobench report results/<experiment>`` and
    ``aobench.load`` then read (docs/experiments.md, "The latest run"). The run is finished and kept
    either way, so a pointer that cannot be written is a warning."""
    import sys

    from aobench.results.folder import write_latest

    try:
        write_latest(run_dir.parent, run_dir.name)
    except UserError as exc:
        print(f"aobench: warning: {exc}", file=sys.stderr)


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
    share one store. A second run is refused (docs/experiments.md, "Execution"); the lock dies with its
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
        with writing(path):  # a full disk: the message names the lock file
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


class RunSignals:
    """How SIGINT and SIGTERM stop a run (docs/experiments.md, "Interrupts"). While the run's tasks
    execute, the first signal raises (KeyboardInterrupt, or Stop for SIGTERM) wherever the run is;
    while the run folder is made and while it is finished (rows, results table, manifest), and after
    that first signal, a signal is only noted, so the folder is always made and finished whole: a
    second Ctrl-C, which an impatient user gives, would otherwise escape as a bare KeyboardInterrupt
    and leave the folder marked ``running``. Held when installed; :meth:`release` raises a signal
    noted while held. Outside the main thread (``aobench.run`` from a thread) no signal reaches this
    code and nothing is installed."""

    def __init__(self) -> None:
        self.held = True
        self.noted: list[int] = []

    def hold(self) -> None:
        self.held = True

    def release(self) -> None:
        """Let the next signal raise; raise now the first one noted while held."""
        noted, self.noted = self.noted, []
        if noted:
            self._raise(noted[0])
        self.held = False

    def _handle(self, signum, frame) -> None:
        if self.held:
            self.noted.append(signum)
            return
        self._raise(signum)

    def _raise(self, signum: int) -> None:
        import signal

        self.held = True  # before raising: a signal right after this one is noted
        raise KeyboardInterrupt if signum == signal.SIGINT else Stop()

    @contextmanager
    def installed(self):
        import signal
        import threading

        if threading.current_thread() is not threading.main_thread():
            yield self
            return
        previous = {s: signal.signal(s, self._handle) for s in (signal.SIGINT, signal.SIGTERM)}
        try:
            yield self
        finally:
            for s, handler in previous.items():  # None: a handler not set from Python, which cannot be put back
                signal.signal(s, handler if handler is not None else signal.SIG_DFL)


@contextmanager
def children_without_ctrl_c():
    """Child processes started inside do not take the terminal's Ctrl-C. The terminal sends SIGINT to
    its whole foreground process group, so a worker still importing aobench (before it can ignore the
    signal) would print its own KeyboardInterrupt traceback beside the runner's message; the runner
    stops its workers itself (docs/experiments.md, "Interrupts"). SIGINT is blocked in this thread
    while the child is made, and a blocked signal stays blocked in the child across fork and exec
    (POSIX: sigprocmask(2), execve(2)), so the child never takes it. In the main thread a SIGINT or
    SIGTERM that arrives meanwhile is kept from raising inside the start, which would leave the child
    running with no handle on it to stop it, and raised once the start is done, not lost."""
    import signal
    import threading

    noted: list[int] = []
    held = (signal.SIGINT, signal.SIGTERM)
    main = threading.current_thread() is threading.main_thread()
    previous = {s: signal.signal(s, lambda signum, frame: noted.append(signum)) for s in held} if main else {}
    old = signal.pthread_sigmask(signal.SIG_BLOCK, {signal.SIGINT})
    try:
        yield
    finally:
        signal.pthread_sigmask(signal.SIG_SETMASK, old)  # runs the handler of a SIGINT held meanwhile
        for s, handler in previous.items():
            signal.signal(s, handler if handler is not None else signal.SIG_DFL)
        for s in dict.fromkeys(noted):  # each signal once, in the order they came
            signal.raise_signal(s)
