"""Time on a camera path: reprojection between two frames and the per-path stability metrics.

Reprojection (what the ``temporal`` post pass does in GLSL, methods/temporal/temporal.frag.glsl):
a pixel of frame k with view depth z is the view-space point z * ray (the ray through the pixel
centre with z = -1), taken to frame k-1's view space by V(k-1) V(k)^-1 and projected there. It is
*visible in both frames* when it lands inside frame k-1's image, in front of its camera, and the four
texels around it (bilinear taps) are all hit with a view depth within ``DEPTH_TOLERANCE`` (relative)
of the point's own depth in frame k-1: a point hidden in frame k-1, or one whose taps straddle a
depth edge, is a disocclusion.

The metrics (docs/metrics.md, "Per-path metrics"), over the frames of one path in order:

- ``flicker``: the mean over consecutive frame pairs of the mean absolute change of the error image
  (method - reference) after reprojection, over pixels visible in both frames and scored in both;
- ``temporal_std``: on a static path (every frame the same camera), the per-pixel standard deviation
  of the output over the frames (population, ddof 0), averaged over pixels hit in every frame;
- the per-frame RMSE, its mean and its worst frame.
"""

from __future__ import annotations

import numpy as np

from aobench.scene import Camera

DEPTH_TOLERANCE = 0.05  # relative view-depth difference above which a reprojected point is disoccluded


def reproject(view_depth: np.ndarray, camera: Camera, previous: Camera) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Where each pixel of ``camera``'s image lies in ``previous``'s: (x, y, depth), H x W float64 each.

    x and y are continuous image coordinates of ``previous`` from its top-left corner (pixel (i, j)
    spans [j, j + 1] x [i, i + 1], its centre at (j + 0.5, i + 0.5)); depth is the point's view depth in
    ``previous``. Background pixels (depth not > 0 or not finite) give NaN.
    """
    z = np.where(np.isfinite(view_depth) & (view_depth > 0), view_depth, np.nan).astype(np.float64)
    points = camera.pixel_rays() * z[..., None]  # view space of ``camera``: z * ray with ray.z = -1
    # both cameras' view spaces are related by one rigid motion; in float64, relative to the eyes
    to_previous = previous.view_matrix @ np.linalg.inv(camera.view_matrix)
    q = points @ to_previous[:3, :3].T + to_previous[:3, 3]
    depth = -q[..., 2]
    w, h = previous.resolution
    with np.errstate(invalid="ignore", divide="ignore"):
        ndc_x = q[..., 0] / (depth * previous.tan_half_fov_y * previous.aspect)
        ndc_y = q[..., 1] / (depth * previous.tan_half_fov_y)
    depth = np.where(depth > 0, depth, np.nan)
    return (ndc_x + 1.0) * 0.5 * w, (1.0 - ndc_y) * 0.5 * h, depth


def bilinear_taps(x: np.ndarray, y: np.ndarray, shape: tuple[int, int]):
    """The four texels around continuous coordinates (x, y) of an H x W image and their bilinear weights:
    (rows, cols, weights, inside), each with a leading axis of 4; ``inside`` is False off the image."""
    h, w = shape
    fx, fy = x - 0.5, y - 0.5
    x0, y0 = np.floor(fx), np.floor(fy)
    tx, ty = fx - x0, fy - y0
    taps: tuple[list[np.ndarray], list[np.ndarray], list[np.ndarray]] = ([], [], [])
    for dy, dx in ((0, 0), (0, 1), (1, 0), (1, 1)):
        taps[0].append(y0 + dy)
        taps[1].append(x0 + dx)
        taps[2].append((tx if dx else 1 - tx) * (ty if dy else 1 - ty))
    rows, cols, weights = (np.array(t) for t in taps)
    inside = np.isfinite(rows) & np.isfinite(cols) & (rows >= 0) & (rows < h) & (cols >= 0) & (cols < w)
    return np.where(inside, rows, 0).astype(np.int64), np.where(inside, cols, 0).astype(np.int64), weights, inside


def reprojected(
    previous_image: np.ndarray,
    view_depth: np.ndarray,
    camera: Camera,
    previous_depth: np.ndarray,
    previous: Camera,
    tolerance: float = DEPTH_TOLERANCE,
) -> tuple[np.ndarray, np.ndarray]:
    """``previous_image`` (frame k-1, H x W) seen from frame k: (values, visible), H x W each.

    ``values`` is the bilinear interpolation of ``previous_image`` at each pixel's reprojected position,
    NaN where the pixel is not visible in both frames (module docstring).
    """
    x, y, depth = reproject(view_depth, camera, previous)
    rows, cols, weights, inside = bilinear_taps(x, y, previous_depth.shape)
    tap_depth = np.where(inside, previous_depth[rows, cols], np.nan)
    with np.errstate(invalid="ignore"):
        agree = inside & (tap_depth > 0) & (np.abs(tap_depth - depth) <= tolerance * depth)
    used = weights > 1e-6  # a tap of no weight (a pixel centre hit to rounding) need not be visible
    visible = np.isfinite(depth) & (agree | ~used).all(axis=0)
    taps = np.where(inside & used, previous_image[rows, cols], 0.0)
    values = (np.where(used, weights, 0.0) * taps).sum(axis=0)
    return np.where(visible, values, np.nan), visible


def interpolated_depth(x: np.ndarray, y: np.ndarray, view_depth: np.ndarray) -> np.ndarray:
    """View depth of an H x W depth image at continuous coordinates (x, y): bilinear in 1/z, which is
    affine in screen space on a plane (so exact there), NaN where a tap of weight > 0 is not hit."""
    rows, cols, weights, inside = bilinear_taps(x, y, view_depth.shape)
    used = weights > 1e-6
    tap = np.where(inside, view_depth[rows, cols], np.nan)
    with np.errstate(invalid="ignore", divide="ignore"):
        ok = (~used | (inside & (tap > 0))).all(axis=0)
        inverse = (np.where(used, weights / np.where(used, tap, 1.0), 0.0)).sum(axis=0)
        return np.where(ok, 1.0 / inverse, np.nan)


def flicker(errors: list[np.ndarray], depths: list[np.ndarray], cameras: list[Camera]) -> list[float]:
    """Per consecutive pair of frames (k-1, k): the mean |e_k - e_(k-1) reprojected| over pixels visible
    in both and scored in both (errors are method - reference, NaN where not scored)."""
    out = []
    for k in range(1, len(errors)):
        before, _ = reprojected(errors[k - 1], depths[k], cameras[k], depths[k - 1], cameras[k - 1])
        change = np.abs(errors[k] - before)
        change = change[np.isfinite(change)]
        out.append(float(change.mean()) if change.size else float("nan"))
    return out


def temporal_std(outputs: list[np.ndarray]) -> float:
    """The per-pixel standard deviation over the frames of a static path, averaged over the pixels hit
    in every frame (NaN with fewer than two frames)."""
    if len(outputs) < 2:
        return float("nan")
    stack = np.stack([np.asarray(a, dtype=np.float64) for a in outputs])
    hit = np.isfinite(stack).all(axis=0)
    return float(stack[:, hit].std(axis=0).mean()) if hit.any() else float("nan")


def is_static(cameras: list[Camera]) -> bool:
    """Every frame the same camera (a one-key path): what ``temporal_std`` is defined on."""
    first = cameras[0]
    return all(
        (c.eye, c.target, c.up, c.fov_y, c.resolution)
        == (first.eye, first.target, first.up, first.fov_y, first.resolution)
        for c in cameras
    )
