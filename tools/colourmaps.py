"""Writes aobench/report/colourmaps.npz: the 256-entry, 8-bit RGB tables of the colour maps the
report draws with (matplotlib's gray, RdBu and magma; magma by van der Walt and Smith, RdBu from
ColorBrewer), so that a report need not import matplotlib to colour an image.
tests/test_report_charts.py checks the file against matplotlib. Run: .venv/bin/python tools/colourmaps.py
"""

from pathlib import Path

import numpy as np
from matplotlib import colormaps

NAMES = ("gray", "RdBu", "magma")


def tables() -> dict[str, np.ndarray]:
    return {n: np.round(colormaps[n](np.linspace(0.0, 1.0, 256))[:, :3] * 255).astype(np.uint8) for n in NAMES}


if __name__ == "__main__":
    out = Path(__file__).resolve().parent.parent / "aobench" / "report" / "colourmaps.npz"
    np.savez_compressed(out, **tables())
    print(f"wrote {out}")
