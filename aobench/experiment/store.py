"""A content-addressed artifact store that heals: every artifact is filed under a hash of its inputs.

Layout: ``<root>/<kind>/<key[:2]>/<key>.npz`` (arrays), ``<key>.png`` (the preview of an entry
with an ``accessibility`` array, the bytes a run folder's PNG copies) and ``<key>.json``
(metadata). Each file is written to a temporary name and renamed into place, and the JSON is
written last and records the SHA-256 of the .npz and the .png, so an entry exists only once it is
complete. Reading an entry checks
it: a JSON that does not parse, a missing or truncated .npz, or one whose bytes no longer match
their checksum (a bit flip, an edit in place) is reported on stderr, removed, and read as a miss,
so the caller recomputes it; a damaged entry never crashes a run and is never used (docs/experiments.md,
"The cache heals"). Two workers finishing the same task write identical content; the last rename wins.

``reads``, when a dict, records every entry read intact (the SHA-256 of its JSON, which holds the
checksums of its other files) and every presence check: what a cached rerun's replay record lists
(aobench/experiment/record/replay.py).
"""

from __future__ import annotations

import hashlib
import io
import json
import os
import sys
import time
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

from aobench.fileio import atomic_write

if TYPE_CHECKING:
    import numpy as np

KINDS = ("gbuffer", "reference", "run", "score")


def content_key(*parts: Any) -> str:
    """SHA-256 of a canonical JSON rendering of ``parts`` (dicts sorted by key)."""
    text = json.dumps(parts, sort_keys=True, separators=(",", ":"), default=str)
    return hashlib.sha256(text.encode()).hexdigest()


@dataclass(frozen=True)
class Entry:
    """A checked store entry: its metadata, its arrays, the exact bytes of its .npz and of its
    preview PNG (None for an entry stored before previews were), and the SHA-256 of its JSON file."""

    metadata: dict[str, Any]
    arrays: dict[str, np.ndarray]
    npz: bytes | None
    preview: bytes | None = None
    digest: str = ""


def _read(path: str) -> bytes:
    with open(path, "rb") as fh:
        return fh.read()


def _checksum(record: dict) -> str:
    """SHA-256 of the metadata's canonical JSON: a flipped digit in a stored metric is caught."""
    return hashlib.sha256(json.dumps(record, sort_keys=True, separators=(",", ":")).encode()).hexdigest()


class _Damaged(Exception):
    """An entry that fails its checks, and why: :meth:`ArtifactStore.get` reports and removes it."""


class ArtifactStore:
    def __init__(self, root: str | Path) -> None:
        self.root = Path(root)
        self.reads: dict[tuple[str, str], str | bool] | None = None  # see the module's docstring

    def _stem(self, kind: str, key: str) -> str:
        """An entry's files less their suffix, as a string (a cached rerun reads hundreds of entries,
        and pathlib's objects cost more than the reads): ``<root>/<kind>/<key[:2]>/<key>``."""
        return os.path.join(self.root, kind, key[:2], key)

    def _base(self, kind: str, key: str) -> Path:
        return Path(self._stem(kind, key))

    def has(self, kind: str, key: str) -> bool:
        """Whether an entry looks present (its JSON exists); cheap, unchecked: for plan counts."""
        present = os.path.isfile(self._stem(kind, key) + ".json")
        if self.reads is not None:
            self.reads.setdefault((kind, key), present)
        return present

    def put(self, kind: str, key: str, arrays: dict[str, np.ndarray] | None, metadata: dict) -> Path:
        import numpy as np

        base = self._base(kind, key)
        record = {**metadata, "key": key, "kind": kind, "created": time.time()}
        if arrays:
            buffer = io.BytesIO()
            # numpy's stub (>= 2.1) types **kwds as able to bind ``allow_pickle``; no entry array has that name
            np.savez_compressed(buffer, **arrays)  # type: ignore[arg-type]
            data = buffer.getvalue()
            atomic_write(base.with_suffix(".npz"), lambda fh: fh.write(data))
            record["npz_sha256"] = hashlib.sha256(data).hexdigest()
        if arrays and "accessibility" in arrays:
            # Encoded once here, so a cached rerun copies bytes instead of encoding every image again.
            from aobench.output import accessibility_png

            png = accessibility_png(arrays["accessibility"])
            atomic_write(base.with_suffix(".png"), lambda fh: fh.write(png))
            record["png_sha256"] = hashlib.sha256(png).hexdigest()
        record = json.loads(json.dumps(record, default=str))  # as it will read back
        record["checksum"] = _checksum(record)
        text = json.dumps(record, indent=1).encode()
        atomic_write(base.with_suffix(".json"), lambda fh: fh.write(text))
        return base

    def get(
        self, kind: str, key: str, fresh_after: float | None = None, decode: bool = True, known: str | None = None
    ) -> Entry | None:
        """The checked entry, or None: absent, damaged (reported and removed), or written before
        ``fresh_after`` (a ``--force`` run recomputes what earlier runs stored). ``decode=False``:
        the bytes checked against their checksums but the arrays left undecoded (``arrays`` empty),
        for a caller that only copies them. ``known``: the SHA-256 of this entry's JSON when it was last
        read intact (a replay record's); JSON of exactly those bytes is not checked again."""
        try:
            entry = self._get(kind, key, fresh_after, decode, known)
        except _Damaged as damaged:
            print(
                f"aobench: store: {kind} entry {key[:12]} is damaged ({damaged}); removed, recomputing", file=sys.stderr
            )
            self.remove(kind, key)
            return None
        if entry is not None and self.reads is not None:
            self.reads[(kind, key)] = entry.digest
        return entry

    def _get(self, kind: str, key: str, fresh_after: float | None, decode: bool, known: str | None) -> Entry | None:
        """The checked entry, None when absent or stale; a damaged one raises _Damaged."""
        base = self._stem(kind, key)
        try:
            text = _read(base + ".json")
        except FileNotFoundError:
            return None
        except OSError as exc:
            raise _Damaged(f"unreadable metadata ({exc.strerror or exc})") from None
        text_digest = hashlib.sha256(text).hexdigest()
        try:
            meta = json.loads(text)
            if not isinstance(meta, dict) or meta.get("key") != key or meta.get("kind") != kind:
                raise ValueError("metadata of another entry")
            stored = meta.pop("checksum", None)
            if text_digest != known and stored != _checksum(meta):
                raise ValueError("metadata does not match its checksum")
        except (ValueError, UnicodeDecodeError) as exc:
            raise _Damaged(f"bad metadata: {exc}") from None
        if fresh_after is not None and float(meta.get("created", 0)) < fresh_after:
            return None
        digest = meta.get("npz_sha256")
        if digest is None:
            return Entry(meta, {}, None, digest=text_digest)
        try:
            data = _read(base + ".npz")
        except OSError as exc:
            raise _Damaged(f"arrays unreadable ({exc.strerror or exc})") from None
        if hashlib.sha256(data).hexdigest() != digest:
            raise _Damaged("arrays do not match their checksum (truncated, flipped or edited)")
        arrays = {}
        try:
            if decode:
                import numpy as np

                with np.load(io.BytesIO(data), allow_pickle=False) as npz:
                    arrays = {name: npz[name] for name in npz.files}
        except Exception as exc:  # zipfile, zlib and numpy raise several types for a damaged archive
            raise _Damaged(f"arrays do not load ({type(exc).__name__}: {exc})") from None
        preview = None
        if meta.get("png_sha256") is not None:
            try:
                preview = _read(base + ".png")
            except OSError as exc:
                raise _Damaged(f"preview unreadable ({exc.strerror or exc})") from None
            if hashlib.sha256(preview).hexdigest() != meta["png_sha256"]:
                raise _Damaged("preview does not match its checksum (truncated, flipped or edited)")
        return Entry(meta, arrays, data, preview, text_digest)

    def remove(self, kind: str, key: str) -> None:
        base = self._base(kind, key)
        for suffix in (".json", ".npz", ".png"):  # the JSON first: without it the entry is absent
            try:
                base.with_suffix(suffix).unlink(missing_ok=True)
            except OSError:
                pass

    def path(self, kind: str, key: str, suffix: str) -> Path:
        return self._base(kind, key).with_suffix(suffix)

    def writable(self) -> None:
        """Raise OSError unless entries can be created here."""
        self.root.mkdir(parents=True, exist_ok=True)
        probe = self.root / f".probe-{os.getpid()}"
        probe.write_bytes(b"")
        probe.unlink()
