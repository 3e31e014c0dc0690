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
"""

from __future__ import annotations

import hashlib
import inspect
import io
import sys
from functools import cache
from pathlib import Path

import numpy as np

from aobench.results.layout import flip_cache_file

_UNWRITABLE: set[Path] = set()  # run folders whose cache could not be written, said on stderr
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
            if self.run_path not in _UNWRITABLE:  # said once per run folder: the maps are still shown
                _UNWRITABLE.add(self.run_path)
                print(
                    f"aobench: warning: FLIP maps not cached: {why} (the report shows them all the same)",
                    file=sys.stderr,
                )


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
