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

Arrays are stored as a ZIP of .npy members deflated at zlib level 1 (``np.load`` reads it as any
.npz): float images barely compress past level 1, which writes them in about half the time of
numpy's level 6. An entry's arrays are decoded once per process: a later read of the same bytes
(the view's reference, read by every row of the view) still reads and checks them against their
checksum, then copies the arrays decoded the first time instead of inflating them again.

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

# zlib level of the arrays' deflate (docs/architecture.md, "The store"): 1 costs 10 to 25 % more bytes
# than numpy's 6 on aobench's images and half the time (docs/measurements.md)
NPZ_LEVEL = 1

# Decoded arrays kept per process, by the SHA-256 of their .npz bytes, up to this many bytes of arrays
# (a default run's distinct references, G-buffers and limits fit many times over).
DECODED_BYTES = 64 << 20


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


def npz_bytes(arrays: dict[str, Any]) -> bytes:
    """``arrays`` as .npz bytes, deflated at NPZ_LEVEL: ``np.savez_compressed``'s archive (one
    ``<name>.npy`` member per array) at another zlib level."""
    import zipfile

    import numpy as np

    buffer = io.BytesIO()
    with zipfile.ZipFile(buffer, "w", compression=zipfile.ZIP_DEFLATED, compresslevel=NPZ_LEVEL) as archive:
        for name, value in arrays.items():
            with archive.open(name + ".npy", "w", force_zip64=True) as member:
                np.lib.format.write_array(member, np.asanyarray(value), allow_pickle=False)
    return buffer.getvalue()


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
        # npz SHA-256 -> the arrays decoded from those bytes, oldest first (see the module's docstring)
        self._decoded: dict[str, dict[str, np.ndarray]] = {}
        self._decoded_bytes = 0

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
        base = self._base(kind, key)
        record = {**metadata, "key": key, "kind": kind, "created": time.time()}
        if arrays:
            data = npz_bytes(arrays)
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
        arrays = self._decode(data, digest) if decode else {}
        preview = None
        if meta.get("png_sha256") is not None:
            try:
                preview = _read(base + ".png")
            except OSError as exc:
                raise _Damaged(f"preview unreadable ({exc.strerror or exc})") from None
            if hashlib.sha256(preview).hexdigest() != meta["png_sha256"]:
                raise _Damaged("preview does not match its checksum (truncated, flipped or edited)")
        return Entry(meta, arrays, data, preview, text_digest)

    def _decode(self, data: bytes, digest: str) -> dict[str, np.ndarray]:
        """The arrays of ``data`` (checked against ``digest`` already): copies of those decoded from
        the same bytes before, or decoded now and kept. A copy each time: a caller may write to its
        arrays, and the next reader gets what the bytes hold."""
        import numpy as np

        decoded = self._decoded.get(digest)
        if decoded is None:
            try:
                with np.load(io.BytesIO(data), allow_pickle=False) as npz:
                    decoded = {name: npz[name] for name in npz.files}
            except Exception as exc:  # zipfile, zlib and numpy raise several types for a damaged archive
                raise _Damaged(f"arrays do not load ({type(exc).__name__}: {exc})") from None
            size = sum(a.nbytes for a in decoded.values())
            if size <= DECODED_BYTES:
                while self._decoded and self._decoded_bytes + size > DECODED_BYTES:
                    oldest = next(iter(self._decoded))
                    self._decoded_bytes -= sum(a.nbytes for a in self._decoded.pop(oldest).values())
                self._decoded[digest] = decoded
                self._decoded_bytes += size
        return {name: a.copy(order="K") for name, a in decoded.items()}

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
