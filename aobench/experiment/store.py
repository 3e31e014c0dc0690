"""A content-addressed artifact store: every artifact is filed under a hash of all its inputs.

Layout: ``<root>/<kind>/<key[:2]>/<key>.npz`` (arrays) and ``<key>.json`` (metadata). Each file
is written to a temporary name and renamed into place, and the JSON is written last, so an
entry exists only once it is complete: a process killed mid-write (kill -9) leaves at most a
stray temporary file, never a corrupt entry, and the next run recomputes just that entry. Two
workers finishing the same task write identical content; the last rename wins, harmlessly.
"""

from __future__ import annotations

import hashlib
import json
import os
from pathlib import Path
from typing import Any

import numpy as np

from aobench.fileio import atomic_write


def content_key(*parts: Any) -> str:
    """SHA-256 of a canonical JSON rendering of ``parts`` (dicts sorted by key)."""
    text = json.dumps(parts, sort_keys=True, separators=(",", ":"), default=str)
    return hashlib.sha256(text.encode()).hexdigest()


class ArtifactStore:
    def __init__(self, root: str | Path) -> None:
        self.root = Path(root)

    def _base(self, kind: str, key: str) -> Path:
        return self.root / kind / key[:2] / key

    def has(self, kind: str, key: str) -> bool:
        return self._base(kind, key).with_suffix(".json").is_file()

    def put(self, kind: str, key: str, arrays: dict[str, np.ndarray] | None, metadata: dict) -> Path:
        base = self._base(kind, key)
        if arrays:
            atomic_write(base.with_suffix(".npz"), lambda fh: np.savez_compressed(fh, **arrays))
        data = json.dumps({**metadata, "key": key, "kind": kind}, indent=1, default=str).encode()
        atomic_write(base.with_suffix(".json"), lambda fh: fh.write(data))
        return base

    def metadata(self, kind: str, key: str) -> dict:
        return json.loads(self._base(kind, key).with_suffix(".json").read_text())

    def arrays(self, kind: str, key: str) -> dict[str, np.ndarray]:
        with np.load(self._base(kind, key).with_suffix(".npz"), allow_pickle=False) as data:
            return {name: data[name] for name in data.files}

    def array_path(self, kind: str, key: str) -> Path:
        return self._base(kind, key).with_suffix(".npz")

    def writable(self) -> None:
        """Raise OSError unless entries can be created here."""
        self.root.mkdir(parents=True, exist_ok=True)
        probe = self.root / f".probe-{os.getpid()}"
        probe.write_bytes(b"")
        probe.unlink()
