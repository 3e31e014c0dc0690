"""Writing one accessibility image: .npz with metadata, or an 8-bit PNG for looking at."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from aobench.fileio import atomic_write

PNG_LEVEL = 1  # zlib level of the PNGs (see accessibility_png)


def write_accessibility(path: Path, accessibility: np.ndarray, metadata: dict) -> Path:
    """``.npz``: ``accessibility`` (H x W float32, NaN on background) and ``metadata`` (JSON);
    ``.png``: grey levels of accessibility, alpha 0 on background. Written atomically."""
    if Path(path).suffix == ".npz":
        meta = np.array(json.dumps(metadata))
        return atomic_write(path, lambda fh: np.savez_compressed(fh, accessibility=accessibility, metadata=meta))
    data = accessibility_png(accessibility)
    return atomic_write(path, lambda fh: fh.write(data))


def accessibility_png(accessibility: np.ndarray) -> bytes:
    """The PNG of ``write_accessibility``: grey levels, alpha 0 on background (NaN). Pillow directly:
    imageio's plugin machinery cost three times the encoding itself, once per image of a run folder.
    zlib level 1 (Pillow's default is 6): a third of the time for about 10 % more bytes on aobench's
    images; the pixels are the same (docs/measurements.md)."""
    import io

    from PIL import Image

    hit = np.isfinite(accessibility)
    grey = np.round(np.clip(np.nan_to_num(accessibility), 0, 1) * 255).astype(np.uint8)
    rgba = np.stack([grey, grey, grey, np.where(hit, 255, 0).astype(np.uint8)], axis=-1)
    buffer = io.BytesIO()
    Image.fromarray(rgba, mode="RGBA").save(buffer, format="PNG", compress_level=PNG_LEVEL)
    return buffer.getvalue()
