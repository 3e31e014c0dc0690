"""FLIP for the rows a report shows, cached in the run folder by the images' content.

FLIP is computed only where an experiment's ``metrics:`` names it (aobench.metrics.ON_REQUEST;
docs/metrics.md, "Metrics"): it costs more per row than every other metric together. The image
grids show it for each method's best and default rows, so the report computes those maps itself,
from the same inputs as the worker's (``aobench.metrics.flip_map``: the method's image, the reference,
the pixels hit in both), and keeps each as ``flip-cache/<key>.npz`` in the run folder
(``aobench.results.layout.flip_cache_file``). ``key`` hashes the two images and the mask, the FLIP
code of aobench/metrics.py and flip-evaluator's version, so a second report of the folder reads the
maps and computes none, and a changed image or a changed FLIP never reads a stale one. A cache file
that cannot be read is computed again and rewritten; a run folder that cannot be written is reported
once on stderr, and its maps are computed and shown all the same (docs/reports.md, "Speed").

While the figures are drawn on every core (aobench/report/parallel.py), :func:`one_thread` runs
flip-evaluator's OpenMP runtime on one thread: each process then computes its own grids' maps, a
forked helper included (a runtime that has started its thread pool hangs in a forked child that
asks for more than one thread), and two processes on two cores do not contend with OpenMP's
spinning threads. The maps are the same bit for bit on one thread as on two and four
(docs/measurements.md, "FLIP only where it is read" and "The report's FLIP on both cores").
"""

from __future__ import annotations

import contextlib
import hashlib
import inspect
import io
import sys
from collections.abc import Iterator
from functools import cache
from pathlib import Path

import numpy as np

from aobench.results.layout import flip_cache_file

_UNWRITABLE: set[Path] = set()  # run folders whose cache could not be written, said on stderr
_SHARED_SAID = None  # within one_thread: (lock, shared memory) naming the run folders said by any process
FORMAT = 1  # of a cache file: one array, flip (H x W float32, NaN off the scored pixels)


@cache
def _code_identity() -> str:
    """What the maps depend on besides the images: the FLIP code of aobench/metrics.py (the filled
    images and the error map) and the installed flip-evaluator."""
    from importlib.metadata import PackageNotFoundError, version

    from aobench import metrics

    sources = "".join(inspect.getsource(f) for f in (metrics.flip_map, metrics._filled_images, metrics._flip_error_map))
    try:
        flip_version = version("flip-evaluator")
    except PackageNotFoundError:
        flip_version = "unknown"
    return f"{FORMAT}\n{flip_version}\n{sources}"


def flip_key(estimate: np.ndarray, reference: np.ndarray, mask: np.ndarray) -> str:
    """SHA-256 of the two images (as float64), the mask and the code identity: a cache file's name."""
    h = hashlib.sha256(_code_identity().encode())
    for array, dtype in ((estimate, np.float64), (reference, np.float64), (mask, np.bool_)):
        a = np.ascontiguousarray(array, dtype=dtype)
        h.update(repr(a.shape).encode())
        h.update(a.tobytes())
    return h.hexdigest()


class FlipCache:
    """The report's FLIP maps of one run folder: read from ``flip-cache/`` or computed and written there.
    ``computed`` and ``reused`` count the maps of this report."""

    def __init__(self, run_path: str | Path) -> None:
        self.run_path = Path(run_path)
        self.computed = 0
        self.reused = 0
        self.unwritable: str | None = None  # why the cache could not be written

    def map(self, estimate: np.ndarray, reference: np.ndarray, mask: np.ndarray) -> np.ndarray | None:
        """``aobench.metrics.flip_map`` of the images (float32 precision, as the worker stores its maps),
        from the cache when it holds it; None without flip-evaluator."""
        from aobench import metrics

        if not metrics.flip_available():
            return None
        key = flip_key(estimate, reference, mask)
        path = self.run_path / flip_cache_file(key)
        cached = _read(path, np.shape(estimate))
        if cached is not None:
            self.reused += 1
            return cached
        computed = metrics.flip_map(estimate, reference, mask)  # the module's, so a test can count the calls
        if computed is None:
            return None
        flip = computed.astype(np.float32)
        self.computed += 1
        self._write(path, flip)
        return flip.astype(np.float64)

    def _write(self, path: Path, flip: np.ndarray) -> None:
        from aobench.fileio import WriteError, atomic_write

        buffer = io.BytesIO()
        np.savez_compressed(buffer, flip=flip)
        try:
            atomic_write(path, lambda fh: fh.write(buffer.getvalue()))
        except (WriteError, OSError) as exc:
            why = str(exc) if isinstance(exc, WriteError) else f"cannot write {path}: {exc.strerror or exc}"
            self.unwritable = why
            if _first_to_say(self.run_path):  # said once per run folder: the maps are still shown
                print(
                    f"aobench: warning: FLIP maps not cached: {why} (the report shows them all the same)",
                    file=sys.stderr,
                )


def _first_to_say(run_path: Path) -> bool:
    """Whether no process of this report has said yet that ``run_path`` cannot hold the cache: this
    process's set, and within :func:`one_thread` the memory its forked helpers share with it."""
    if run_path in _UNWRITABLE:
        return False
    _UNWRITABLE.add(run_path)
    if _SHARED_SAID is None:
        return True
    lock, memory = _SHARED_SAID  # a byte count, then the folders' paths, each ended by a NUL
    name = str(run_path).encode()
    with lock:
        used = int.from_bytes(memory[:4], "little")
        if name in memory[4 : 4 + used].split(b"\0"):
            return False
        if 4 + used + len(name) + 1 <= len(memory):  # past a full page a path is said again, never lost
            memory[4 + used : 4 + used + len(name) + 1] = name + b"\0"
            memory[:4] = (used + len(name) + 1).to_bytes(4, "little")
    return True


def _openmp_runtime():
    """flip-evaluator's OpenMP runtime (the libgomp its wheel bundles, already loaded with it), as a
    ctypes library; None without flip-evaluator or where it bundles none."""
    import ctypes
    from importlib.util import find_spec

    from aobench.metrics import flip_available

    spec = find_spec("flip_evaluator") if flip_available() else None
    if spec is None or spec.origin is None:
        return None
    libs = Path(spec.origin).parent.parent / "flip_evaluator.libs"  # auditwheel's folder beside the package
    found = sorted(libs.glob("libgomp*.so*")) if libs.is_dir() else []
    if len(found) != 1:
        return None
    try:
        runtime = ctypes.CDLL(str(found[0]))  # the loaded copy: dlopen finds it by its path
        runtime.omp_get_max_threads.restype = ctypes.c_int
        runtime.omp_set_num_threads.argtypes = [ctypes.c_int]
    except (OSError, AttributeError):
        return None
    return runtime


@contextlib.contextmanager
def one_thread() -> Iterator[bool]:
    """flip-evaluator's OpenMP on one thread within the block, the thread count before restored after
    it; yields whether it is (False without flip-evaluator's bundled runtime: its maps are then
    computed in this process only, aobench/report/build.py). Within it, the warning that a run
    folder cannot hold the cache is said once over this process and the helpers it forks."""
    global _SHARED_SAID
    runtime = _openmp_runtime()
    if runtime is None:
        yield False
        return
    import mmap
    import multiprocessing

    import scipy.ndimage  # noqa: F401  FLIP's filled images (aobench.metrics), loaded once before the helpers fork

    before = runtime.omp_get_max_threads()
    runtime.omp_set_num_threads(1)
    # anonymous shared memory: a forked helper writes the same page this process reads
    _SHARED_SAID = (multiprocessing.get_context("fork").Lock(), mmap.mmap(-1, mmap.PAGESIZE))
    try:
        yield True
    finally:
        _SHARED_SAID[1].close()
        _SHARED_SAID = None
        runtime.omp_set_num_threads(before)


def _read(path: Path, shape: tuple[int, ...]) -> np.ndarray | None:
    """A cache file's map as float64, or None when it is missing, unreadable or of another shape."""
    if not path.is_file():
        return None
    try:
        with np.load(path, allow_pickle=False) as data:
            flip = np.asarray(data["flip"])
    except Exception:  # a cut-off or edited cache file is computed again, never an error
        return None
    if flip.shape != tuple(shape) or flip.dtype != np.float32:
        return None
    return flip.astype(np.float64)


def flip_caption(columns: list) -> str:
    """The grid caption's sentence on which of the rows shown (``columns``: the grid's cells after the
    reference, each with its stored map or None) have FLIP, and where it comes from."""
    from aobench.metrics import flip_available

    available = flip_available()
    shown = [c for c in columns if c.accessibility is not None]
    if not shown:
        return ""
    stored = sum(c.flip is not None for c in shown)
    n = len(shown)
    if not available and stored < n:
        return (
            f" FLIP: {stored} of the {n} rows shown have the worker's map; the others none (flip-evaluator is "
            "not installed)."
        )
    if stored == n:
        return f" FLIP of the {n} rows shown: the workers' maps, stored with their scores (metrics: names flip)."
    computed = n - stored
    return (
        f" FLIP computed by this report for {computed} of the {n} rows shown"
        + (f" ({stored} have the worker's map)" if stored else "")
        + ", from their images and the reference (cached by content in the run folder's flip-cache/). A row's "
        "stored flip is NaN where the experiment's metrics: leaves it out, the default (docs/metrics.md, "
        '"Metrics").'
    )
