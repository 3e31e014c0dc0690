"""Writing one accessibility image: .npz with metadata, or an 8-bit PNG for looking at."""

from __future__ import annotations

import json
import os
from pathlib import Path

import numpy as np


def write_accessibility(path: Path, accessibility: np.ndarray, metadata: dict) -> Path:
    """``.npz``: ``accessibility`` (H x W float32, NaN on background) and ``metadata`` (JSON);
    ``.png``: grey levels of accessibility, alpha 0 on background. Written atomically."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
    if path.suffix == ".npz":
        with open(tmp, "wb") as fh:
            np.savez_compressed(fh, accessibility=accessibility, metadata=np.array(json.dumps(metadata)))
    else:
        import imageio.v3 as iio

        hit = np.isfinite(accessibility)
        grey = np.round(np.clip(np.nan_to_num(accessibility), 0, 1) * 255).astype(np.uint8)
        rgba = np.stack([grey, grey, grey, np.where(hit, 255, 0).astype(np.uint8)], axis=-1)
        iio.imwrite(tmp, rgba, extension=".png")
    os.replace(tmp, path)
    return path
