"""Executors hand tasks to worker processes and yield their outcomes.

``local``: one worker process on this machine, one task at a time, restarted after a crash or a
timeout. ``ray``: one worker actor per node of a Ray cluster (aobench/experiment/ray_executor.py).
Both run the same :class:`aobench.experiment.worker.Worker`, so they give the same results.
"""

from __future__ import annotations

import multiprocessing as mp
from typing import Any

from aobench.errors import UserError

START_TIMEOUT_S = 300.0


class LocalExecutor:
    name = "local"

    def __init__(self, store_root: str, plugin_paths: list[str]) -> None:
        self.store_root = store_root
        self.plugin_paths = plugin_paths
        self.proc = None
        self.conn = None

    def _start(self) -> None:
        ctx = mp.get_context("spawn")  # a fresh interpreter: no GL or drjit state inherited
        parent, child = ctx.Pipe()
        self.proc = ctx.Process(target=_entry, args=(child, self.store_root, self.plugin_paths), daemon=True)
        self.proc.start()
        child.close()
        self.conn = parent
        if not parent.poll(START_TIMEOUT_S):
            self.close()
            raise UserError(f"the worker process did not start within {START_TIMEOUT_S:.0f} s")
        status, info = parent.recv()
        if status != "ready":
            self.close()
            raise UserError(str(info))

    def map(self, items, time_limit_s: float):
        """Run ``(job, task)`` pairs one at a time; yield ``(job, status, result)`` as each finishes."""
        for job, task in items:
            status, result = self.submit(task, time_limit_s)
            yield job, status, result

    def submit(self, task: dict, time_limit_s: float) -> tuple[str, Any]:
        """("ok", result), ("failed", error text) or ("timeout", error text)."""
        if self.proc is None or not self.proc.is_alive():
            self._start()
        self.conn.send(task)
        if not self.conn.poll(time_limit_s):
            self.close()
            return "timeout", f"exceeded the task time limit of {time_limit_s:g} s; the worker was stopped"
        try:
            status, result = self.conn.recv()
        except (EOFError, ConnectionError):
            self.proc.join(5)
            code = self.proc.exitcode
            self.close()
            how = f"signal {-code}" if code is not None and code < 0 else f"exit code {code}"
            return "failed", f"the worker process died during the task ({how})"
        return ("ok", result) if status == "ok" else ("failed", result)

    def close(self) -> None:
        if self.proc is not None:
            if self.proc.is_alive():
                try:
                    self.conn.send(None)
                    self.proc.join(2)
                except (OSError, ValueError):
                    pass
            if self.proc.is_alive():
                self.proc.kill()
                self.proc.join(5)
        self.proc = self.conn = None


def _entry(conn, store_root: str, plugin_paths: list[str]) -> None:
    from aobench.experiment.worker import worker_main

    worker_main(conn, store_root, plugin_paths)
