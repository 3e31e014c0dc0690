"""Run folders written by hand for the report's tests: a view's reference image and one results row per
setting, through aobench/results (write_manifest, write_results) in the tests themselves; no rendering.

Shared by tests/test_report_paper.py and tests/test_report_verdicts.py, whose numbers (times, errors,
intervals) are their own; what is the same is how a row and its images are laid out in the folder.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np

PT_RENDERER = "mitsuba llvm_ad_rgb"


def view_id(scene: str, size: int) -> str:
    return f"{scene}__main__{size}x{size}"


def write_reference(folder: Path, view: str, size: int, noise_floor: float) -> np.ndarray:
    """images/<view>/reference.npz: accessibility 0.5 everywhere, stderr ``noise_floor``; the image."""
    images = folder / "images" / view
    images.mkdir(parents=True, exist_ok=True)
    reference = np.full((size, size), 0.5, np.float32)
    np.savez(
        images / "reference.npz",
        accessibility=reference,
        stderr=np.full((size, size), noise_floor, np.float32),
        spp=np.full((size, size), 64, np.int32),
        mask=np.ones((size, size), bool),
    )
    return reference


def setting_row(
    folder: Path,
    scene: str,
    size: int,
    index: int,
    method: str,
    params: dict[str, Any],
    time_ms: float,
    width: float,
    rmse: float,
    *,
    image: np.ndarray,
    gl_renderer: str,
    load_avg: float,
    **columns: Any,
) -> dict[str, Any]:
    """One results row of ``method`` with ``params`` on the view of ``scene``: its image saved as
    images/<view>/<method>-<index>.npz; a time of ``time_ms`` with a 95% interval of +-``width`` (a
    fraction); ``rmse`` with mae = rmse / 2 and bias = -rmse / 4; ``columns`` added as they are."""
    view = view_id(scene, size)
    path = f"images/{view}/{method}-{index}.npz"
    np.savez(folder / path, accessibility=image.astype(np.float64))
    return {
        "scene": scene,
        "camera": "main",
        "view": view,
        "width": size,
        "height": size,
        "method": method,
        "base_method": method,
        "params": json.dumps(params, sort_keys=True),
        "seed": params.get("seed"),
        "ao_radius": 1.0,
        "ao_falloff": "linear",
        "ao_weighting": "uniform",
        "time_ms_median": time_ms,
        "time_ms_ci_low": time_ms * (1 - width),
        "time_ms_ci_high": time_ms * (1 + width),
        "time_ms_iqr": 0.1 * time_ms,
        "times_ms": [time_ms] * 5,
        "repeats": 5,
        "calibration_ms": 4.0,
        "load_avg": load_avg,
        "rmse": rmse,
        "mae": rmse / 2,
        "bias": -rmse / 4,
        **columns,
        "renderer": PT_RENDERER if method == "pathtraced" else gl_renderer,
        "clock": "wall" if method == "pathtraced" else "wall_finish",
        "status": "ok",
        "cache_hit": False,
        "task_key": f"{scene}-{index}",
        "image": path,
        **{f"param_{k}": v for k, v in params.items() if k != "seed"},
    }
