"""The store's level-1 archives and its per-process decode of the same bytes, and the metrics' per-view
reuse: each gives what decoding or computing again would give, and a damaged entry is still caught."""

from __future__ import annotations

import io
import json

import numpy as np

from aobench.experiment.store import ArtifactStore, _checksum
from aobench.metrics import _Calibration, calibrated_metrics, compute_metrics, region_masks

KEY = "ab" + "0" * 62


def _arrays():
    rng = np.random.default_rng(1)
    a = rng.uniform(0, 1, (12, 16)).astype(np.float32)
    a[0, :3] = np.nan
    return {"accessibility": a, "spp": rng.integers(0, 9, (12, 16)).astype(np.int32), "mask": a > 0.5}


def test_arrays_read_back_as_stored_and_each_read_is_a_copy(tmp_path):
    store = ArtifactStore(tmp_path)
    arrays = _arrays()
    store.put("reference", KEY, arrays, {})
    # the archive is an ordinary .npz: numpy reads it as it reads np.savez_compressed's
    with np.load(store.path("reference", KEY, ".npz")) as npz:
        assert sorted(npz.files) == sorted(arrays)
    first = store.get("reference", KEY)
    assert first is not None
    for name, a in arrays.items():
        assert first.arrays[name].dtype == a.dtype
        np.testing.assert_array_equal(first.arrays[name], a)
    first.arrays["accessibility"][:] = 7.0  # a caller writing to its arrays
    second = store.get("reference", KEY)
    assert second is not None
    np.testing.assert_array_equal(second.arrays["accessibility"], arrays["accessibility"])


def test_an_entry_damaged_after_it_was_decoded_is_still_caught(tmp_path, capsys):
    store = ArtifactStore(tmp_path)
    store.put("run", KEY, _arrays(), {})
    assert store.get("run", KEY) is not None  # decoded and kept
    npz = store.path("run", KEY, ".npz")
    data = bytearray(npz.read_bytes())
    data[len(data) // 2] ^= 0x01
    npz.write_bytes(bytes(data))
    assert store.get("run", KEY) is None
    assert "damaged" in capsys.readouterr().err
    assert not store.path("run", KEY, ".json").exists()


def test_an_older_stores_level_6_archive_reads_back(tmp_path):
    """An entry written by np.savez_compressed (aobench before level 1) reads as it did."""
    import hashlib

    store = ArtifactStore(tmp_path)
    arrays = _arrays()
    store.put("run", KEY, arrays, {})
    buffer = io.BytesIO()
    np.savez_compressed(buffer, **arrays)
    store.path("run", KEY, ".npz").write_bytes(buffer.getvalue())
    meta_path = store.path("run", KEY, ".json")
    meta = json.loads(meta_path.read_text())
    meta.pop("checksum")
    meta["npz_sha256"] = hashlib.sha256(buffer.getvalue()).hexdigest()
    meta["checksum"] = _checksum(meta)
    meta_path.write_text(json.dumps(meta))
    entry = store.get("run", KEY)
    assert entry is not None
    np.testing.assert_array_equal(entry.arrays["accessibility"], arrays["accessibility"])


def test_calibration_on_distinct_values_is_the_definition_bit_for_bit():
    """mse(log p) = mean((clip(A)^p - r)^2) (the metric's definition, numpy's own mean), whether the
    powers are taken of A's few distinct values or of A itself."""
    rng = np.random.default_rng(2)
    reference = rng.uniform(0, 1, (24, 32))
    mask = np.ones((24, 32), bool)
    few = np.round(rng.uniform(0, 1.2, (24, 32)) * 8) / 8  # nine distinct values, some clipped
    many = rng.uniform(0, 1, (24, 32))
    for estimate in (few, many):
        c = _Calibration(estimate, reference, mask)
        a = np.clip(estimate[mask], 0.0, 1.0)
        for log_p in (-6.0, -1.0, -0.3, 0.0, 0.5, 1.0, 2.75):
            assert c.mse(log_p) == float(np.mean((a ** (2.0**log_p) - reference[mask]) ** 2))
    assert calibrated_metrics(few, reference, mask) == calibrated_metrics(few.copy(), reference.copy(), mask.copy())


def test_per_view_regions_and_fill_are_copies_of_what_is_computed_again():
    rng = np.random.default_rng(3)
    mask = rng.uniform(0, 1, (24, 32)) > 0.2
    depth = rng.uniform(1, 5, (24, 32))
    first = region_masks(mask, depth)
    first["border"][:] = True  # a caller writing to its masks
    second = region_masks(mask, depth)
    assert not np.array_equal(second["border"], first["border"])
    np.testing.assert_array_equal(second["border"], region_masks(mask.copy(), depth.copy())["border"])
    reference = np.where(mask, rng.uniform(0, 1, (24, 32)), np.nan)
    stderr = np.where(mask, 0.01, np.nan)
    estimate = rng.uniform(0, 1, (24, 32))
    scores = [compute_metrics(estimate, reference, stderr, mask, depth, without=("flip",)) for _ in range(2)]
    assert json.dumps(scores[0]) == json.dumps(scores[1])
