"""Running a method's work under a time limit (`--time-limit`, docs/cli.md, "Command line").

A method may hang in Python (a sleep, a loop) or inside a GL call that never returns (a shader that
loops forever on llvmpipe). A signal handler (SIGALRM) runs only between Python bytecodes, so it
cannot stop the second; the work therefore runs in a child interpreter, which is killed when it runs
past the limit. The child is spawned, not forked, so it inherits no GL or drjit state (the same choice
as the experiment's worker, aobench/experiment/execute/executor.py).
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

from aobench.errors import UserError

DEFAULT_TIME_LIMIT_S = 300.0
"""The default of --time-limit: the experiment file's default ``timing.time_limit_s``."""

CHILD_START_TIMEOUT_S = 120.0
"""How long the child of :func:`run_with_time_limit` may take to start and import aobench; not
charged to the method."""

WORKER_START_TIMEOUT_S = 300.0
"""How long an experiment's worker may take to start (its GL context, Mitsuba and the plugins), the
local executor's and a Ray actor alike; not charged to any task."""


class TimeLimitError(UserError):
    """The work ran past its time limit and was stopped."""


def check_time_limit(seconds: float) -> float:
    if not (seconds > 0 and seconds != float("inf")):  # also refuses NaN
        raise UserError(f"--time-limit must be a finite number of seconds > 0, got {seconds}")
    return seconds


def run_with_time_limit(fn: Callable[..., Any], args: tuple, seconds: float, what: str) -> Any:
    """``fn(*args)`` in a spawned child; its result, or its exception raised here. TimeLimitError
    naming ``what`` when it runs past ``seconds`` (counted once the child has started); UserError when
    the child dies. ``fn``, its arguments and its result must pickle."""
    import multiprocessing as mp  # here, not at import: the command line imports this module for its default

    ctx = mp.get_context("spawn")
    parent, child = ctx.Pipe(duplex=False)
    proc = ctx.Process(target=_child, args=(child, fn, args), daemon=True)
    proc.start()
    child.close()
    try:
        if not parent.poll(CHILD_START_TIMEOUT_S):
            raise UserError(f"the child process for {what} did not start within {CHILD_START_TIMEOUT_S:g} s")
        parent.recv()  # ready: fn's module is imported
        if not parent.poll(seconds):
            raise TimeLimitError(f"{what} exceeded the time limit of {seconds:g} s (--time-limit) and was stopped")
        try:
            status, value = parent.recv()
        except (EOFError, ConnectionError):
            proc.join(5)
            code = proc.exitcode
            how = f"signal {-code}" if code is not None and code < 0 else f"exit code {code}"
            raise UserError(f"the child process running {what} died ({how})") from None
    finally:
        if proc.is_alive():
            proc.kill()
        proc.join(5)
        parent.close()
    if status == "error":
        raise value
    return value


def _child(conn, fn, args) -> None:
    conn.send("ready")
    try:
        result = ("ok", fn(*args))
    except BaseException as exc:  # sent back whole when it pickles, else as a message
        result = ("error", exc)
    try:
        conn.send(result)
    except Exception:
        failed = result[1]
        conn.send(("error", UserError(f"{type(failed).__name__}: {failed}")))
    conn.close()
