"""The store's preview PNG of an accessibility entry: written once with the entry, checked like its
arrays, and copied byte for byte into a run folder (a cached rerun encodes no image again).

Expected pixels come from NumPy on the same array (grey = round(clip(A, 0, 1) x 255), alpha 0
exactly where A is NaN: docs/experiments.md, "The run folder": the preview), decoded from the PNG by Pillow."""

from __future__ import annotations

import io
import json
from pathlib import Path
from types import SimpleNamespace

import numpy as np
from PIL import Image

from aobench.experiment.record.images import RunImages as _Images
from aobench.experiment.store import ArtifactStore

KEY = "ab" + "0" * 62


def _accessibility() -> np.ndarray:
    a = np.random.default_rng(3).random((18, 24)).astype(np.float32)
    a[0, :5] = np.nan  # background
    a[1, 0], a[1, 1] = -0.2, 1.3  # out of range: clipped
    return a


def _expected_rgba(a: np.ndarray) -> np.ndarray:
    grey = np.round(np.clip(np.nan_to_num(a), 0, 1) * 255).astype(np.uint8)
    alpha = np.where(np.isfinite(a), 255, 0).astype(np.uint8)
    return np.stack([grey, grey, grey, alpha], axis=-1)


def _decoded(data: bytes) -> np.ndarray:
    return np.asarray(Image.open(io.BytesIO(data)).convert("RGBA"))


def test_an_accessibility_entry_stores_a_checked_preview_of_its_pixels(tmp_path):
    store = ArtifactStore(tmp_path / "store")
    a = _accessibility()
    store.put("run", KEY, {"accessibility": a}, {"method": "x"})
    entry = store.get("run", KEY)
    assert entry.preview == store.path("run", KEY, ".png").read_bytes()
    np.testing.assert_array_equal(_decoded(entry.preview), _expected_rgba(a))
    meta = json.loads(store.path("run", KEY, ".json").read_text())
    assert len(meta["png_sha256"]) == 64


def test_an_entry_without_accessibility_has_no_preview(tmp_path):
    store = ArtifactStore(tmp_path / "store")
    store.put("gbuffer", KEY, {"depth": np.ones((4, 5), np.float32)}, {})
    assert store.get("gbuffer", KEY).preview is None
    assert not store.path("gbuffer", KEY, ".png").exists()


def test_a_flipped_byte_in_the_preview_removes_the_entry(tmp_path, capsys):
    store = ArtifactStore(tmp_path / "store")
    store.put("run", KEY, {"accessibility": _accessibility()}, {})
    png = store.path("run", KEY, ".png")
    data = bytearray(png.read_bytes())
    data[len(data) // 2] ^= 0x01
    png.write_bytes(bytes(data))
    assert store.get("run", KEY) is None
    assert "preview does not match its checksum" in capsys.readouterr().err
    assert not any(store.path("run", KEY, s).exists() for s in (".json", ".npz", ".png"))


def test_a_run_folder_copies_the_stored_preview_bytes(tmp_path):
    store = ArtifactStore(tmp_path / "store")
    store.put("run", KEY, {"accessibility": _accessibility()}, {})
    run_dir = tmp_path / "run"
    name = _Images(SimpleNamespace(store=store), run_dir).copy("run", KEY, Path("images") / "v" / "m-0")
    assert name == "images/v/m-0.npz"
    assert (run_dir / "images" / "v" / "m-0.png").read_bytes() == store.get("run", KEY).preview
    assert (run_dir / name).read_bytes() == store.path("run", KEY, ".npz").read_bytes()


def test_an_entry_stored_before_previews_gets_its_png_encoded(tmp_path):
    """An older store's entry (no .png, no png_sha256 in its checksummed JSON) still reads back
    and its run folder PNG is encoded from the arrays."""
    store = ArtifactStore(tmp_path / "store")
    a = _accessibility()
    store.put("run", KEY, {"accessibility": a}, {})
    meta_file = store.path("run", KEY, ".json")
    meta = json.loads(meta_file.read_text())
    meta.pop("png_sha256")
    meta.pop("checksum")
    from aobench.experiment.store import _checksum

    meta["checksum"] = _checksum(meta)
    meta_file.write_text(json.dumps(meta))
    store.path("run", KEY, ".png").unlink()
    entry = store.get("run", KEY)
    assert entry is not None and entry.preview is None
    run_dir = tmp_path / "run"
    _Images(SimpleNamespace(store=store), run_dir).copy("run", KEY, Path("images") / "v" / "m-0")
    np.testing.assert_array_equal(_decoded((run_dir / "images" / "v" / "m-0.png").read_bytes()), _expected_rgba(a))


def test_an_undecoded_read_still_checks_the_bytes(tmp_path, capsys):
    """get(decode=False), the run folder's copy: the exact stored bytes, no arrays, and a flipped
    byte of the .npz is still caught by its checksum."""
    store = ArtifactStore(tmp_path / "store")
    store.put("run", KEY, {"accessibility": _accessibility()}, {})
    npz = store.path("run", KEY, ".npz")
    entry = store.get("run", KEY, decode=False)
    assert entry.arrays == {} and entry.npz == npz.read_bytes() and entry.preview is not None
    data = bytearray(npz.read_bytes())
    data[len(data) // 2] ^= 0x01
    npz.write_bytes(bytes(data))
    assert store.get("run", KEY, decode=False) is None
    assert "arrays do not match their checksum" in capsys.readouterr().err


def test_a_run_folder_copy_never_writes_outside_the_run_folder(tmp_path):
    """Each folder of the run folder is checked once (aobench/experiment/record/images.py, RunImages): a view
    folder that is a link to a folder outside is refused, and nothing is written there; a file that
    is a link is replaced by the copy, not written through."""
    import pytest

    from aobench.errors import UserError

    store = ArtifactStore(tmp_path / "store")
    store.put("run", KEY, {"accessibility": _accessibility()}, {})
    outside = tmp_path / "outside"
    outside.mkdir()
    run_dir = tmp_path / "run"
    (run_dir / "images").mkdir(parents=True)
    (run_dir / "images" / "v").symlink_to(outside)
    with pytest.raises(UserError, match="outside the output folder"):
        _Images(SimpleNamespace(store=store), run_dir).copy("run", KEY, Path("images") / "v" / "m-0")
    assert list(outside.iterdir()) == []
    (run_dir / "images" / "w").mkdir()
    victim = outside / "victim"
    victim.write_bytes(b"keep")
    (run_dir / "images" / "w" / "m-0.npz").symlink_to(victim)
    _Images(SimpleNamespace(store=store), run_dir).copy("run", KEY, Path("images") / "w" / "m-0")
    assert victim.read_bytes() == b"keep"
    assert (run_dir / "images" / "w" / "m-0.npz").read_bytes() == store.path("run", KEY, ".npz").read_bytes()
