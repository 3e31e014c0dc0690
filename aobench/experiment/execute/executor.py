"""Executors hand tasks to worker processes and yield their outcomes, behind one protocol (:class:`Executor`).

``local``: one worker process on this machine, one task at a time, restarted after a crash or a
timeout. ``ray``: one worker actor per host of a Ray cluster (aobench/experiment/execute/ray_executor.py).
Both run the same :class:`aobench.experiment.execute.worker.Worker`, so they give the same results.

The local worker is its own program (``python -m aobench.experiment.execute.worker``) talking over a
socket pair, not a multiprocessing child: nothing re-imports the caller's script, so
``aobench.run`` needs no ``if __name__ == "__main__"`` guard. Its stderr passes through to ours,
and the last lines are kept to explain a worker that dies.
"""

from __future__ import annotations

import collections
import json
import os
import subprocess
import sys
import threading
from collections.abc import Iterable, Iterator
from pathlib import Path
from typing import TYPE_CHECKING, Any, Protocol, TypeVar

from aobench.errors import UserError
from aobench.timelimit import WORKER_START_TIMEOUT_S as START_TIMEOUT_S

if TYPE_CHECKING:
    from multiprocessing.connection import Connection

    from aobench.experiment.execute.task import ReferenceTask, RunTask

Job = TypeVar("Job")

STDERR_LINES_KEPT = 20


class WorkerStartError(UserError):
    """The worker process could not start (no GL, no LLVM, a broken install): nothing can run."""


class Executor(Protocol):
    """What the orchestrator runs tasks through (aobench/experiment/runner.py ``execute``, and a tuning
    study's trials): ``map`` takes ``(job, task)`` pairs, the job being the caller's own handle, and
    yields ``(job, status, result)`` as each task finishes, in any order: status ``ok`` with the task's
    outcome (a RunOutcome or ReferenceOutcome), else ``failed`` or ``timeout`` with the error's text.
    ``cluster``: what the run's manifest records of the machines (the Ray executor's nodes), or None."""

    name: str

    @property
    def cluster(self) -> dict[str, Any] | None: ...

    def map(self, items: Iterable[tuple[Job, RunTask | ReferenceTask]]) -> Iterator[tuple[Job, str, Any]]: ...

    def close(self) -> None: ...


def make_executor(
    name: str,
    store_root: str,
    plugin_paths: list[str],
    address: str | None = None,
    shared_host: str = "refuse",
    quiet: bool = False,
) -> Executor:
    """The executor called ``name`` (local or ray) over the store at ``store_root``; ``quiet``: Ray's
    own log lines below ERROR stay off stderr (docs/ray.md, "Which cluster")."""
    if name == "local":
        if address:
            raise UserError("--address is for the ray executor (use --executor ray)")
        return LocalExecutor(store_root, plugin_paths)
    if name == "ray":
        from aobench.experiment.execute.ray_executor import RayExecutor

        return RayExecutor(store_root, plugin_paths, address, shared_host=shared_host, quiet=quiet)
    raise UserError(f"unknown executor {name!r} (local or ray)")


class LocalExecutor:
    name = "local"
    cluster: dict[str, Any] | None = None  # one machine: the manifest's own

    def __init__(self, store_root: str, plugin_paths: list[str]) -> None:
        self.store_root = store_root
        self.plugin_paths = plugin_paths
        self.proc: subprocess.Popen | None = None
        self.conn: Connection | None = None
        self.stderr_tail: collections.deque[str] = collections.deque(maxlen=STDERR_LINES_KEPT)
        self.relay: threading.Thread | None = None

    def _start(self) -> None:
        # imported here: a cached rerun starts no worker (multiprocessing took 40 ms to import)
        import socket
        from multiprocessing.connection import Connection

        from aobench.experiment.record.output_folder import children_without_ctrl_c

        parent, child = socket.socketpair()
        package_root = str(Path(__file__).resolve().parents[3])  # the folder holding aobench/
        env = dict(os.environ)
        env["PYTHONPATH"] = os.pathsep.join(p for p in (package_root, env.get("PYTHONPATH")) if p)
        command = [
            sys.executable,
            "-m",
            "aobench.experiment.execute.worker",
            str(child.fileno()),
            self.store_root,
            json.dumps(self.plugin_paths),
        ]
        self.stderr_tail.clear()
        # Ctrl-C is the runner's, which stops the worker (docs/experiments.md, "Interrupts")
        with children_without_ctrl_c():
            self.proc = subprocess.Popen(
                command, pass_fds=[child.fileno()], stdin=subprocess.DEVNULL, stderr=subprocess.PIPE, env=env
            )
        child.close()
        self.relay = threading.Thread(target=self._relay, args=(self.proc.stderr,), daemon=True)
        self.relay.start()
        self.conn = Connection(parent.detach())
        ready, answered = None, False
        try:
            if self.conn.poll(START_TIMEOUT_S):
                answered = True
                ready = self.conn.recv()
        except (EOFError, OSError):
            ready = None
        if ready is None:
            try:  # the socket closes a moment before the exit status can be read
                code = self.proc.wait(5) if answered else None
            except subprocess.TimeoutExpired:
                code = None
            self.close()
            how = f"exit code {code}" if code is not None else f"no answer within {START_TIMEOUT_S:.0f} s"
            raise WorkerStartError(f"the worker process failed to start ({how}){self._stderr_text()}")
        status, info = ready
        if status != "ready":
            self.close()
            raise WorkerStartError(str(info) + self._stderr_text())

    def _relay(self, stream) -> None:
        for raw in iter(stream.readline, b""):
            line = raw.decode(errors="replace")
            self.stderr_tail.append(line.rstrip("\n"))
            sys.stderr.write(line)
        stream.close()

    def _stderr_text(self) -> str:
        if self.relay is not None:
            self.relay.join(2)  # the process has ended: let the relay read its last lines
        lines = [line for line in self.stderr_tail if line.strip()]
        return (": its stderr ended with:\n  " + "\n  ".join(lines)) if lines else ""

    def map(self, items):
        """Run ``(job, task)`` pairs one at a time; yield ``(job, status, result)`` as each finishes."""
        for job, task in items:
            status, result = self.submit(task)
            yield job, status, result

    def submit(self, task) -> tuple[str, Any]:
        """("ok", outcome), ("failed", error text) or ("timeout", error text)."""
        if self.proc is None or self.proc.poll() is not None:
            self._start()
        proc, conn = self.proc, self.conn
        if proc is None or conn is None:  # _start leaves both set, or raises WorkerStartError
            raise RuntimeError("the local worker process is not running after its start")
        conn.send(task)
        limit = task.time_limit_s
        if not conn.poll(limit):
            self.close()
            return "timeout", f"exceeded the task time limit of {limit:g} s; the worker was stopped"
        try:
            status, result = conn.recv()
        except (EOFError, OSError):
            code = proc.wait(5)
            self.close()
            how = f"signal {-code}" if code is not None and code < 0 else f"exit code {code}"
            return "failed", f"the worker process died during the task ({how}){self._stderr_text()}"
        return ("ok", result) if status == "ok" else ("failed", result)

    def close(self) -> None:
        if self.proc is not None:
            if self.proc.poll() is None and self.conn is not None:
                try:
                    self.conn.send(None)  # asks the worker to exit
                    self.proc.wait(2)
                except (OSError, ValueError, subprocess.TimeoutExpired):
                    pass
            if self.proc.poll() is None:
                self.proc.kill()
                try:
                    self.proc.wait(30)
                except subprocess.TimeoutExpired:
                    pass  # killed: on a machine this busy its exit can lag; closing must not raise over the run
        if self.conn is not None:
            self.conn.close()
        self.proc = self.conn = None
