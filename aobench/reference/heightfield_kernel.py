"""The height-field traversal (heightfield.py's module docstring, "The traversal" and "Hierarchical
skipping") compiled with numba, one ray at a time in float64.

Each ray leaves the loop at its own first hit (a SIMD packet waits for its slowest lane), and
float64 keeps it on the oracle's pieces: the float32 drjit tracer this replaced ran as fast but
missed the oracle on 5 of 1.4 M rays at 512 x 384 and 1 of 12800 on terrain (docs/definition.md,
"Speed of the height-field tracer"). Its own module so that numba is imported only when a
height-field reference is traced; ``cache=True`` keeps the compiled kernel beside this file (or in
numba's user cache), so only a machine's first run compiles it (about 10 s).
"""

from __future__ import annotations

import math

import numba
import numpy as np

# GNU OpenMP, numba's default threading layer on Linux, does not survive a fork, and the report forks
# (aobench/report/parallel.py) in processes that may have traced a height-field reference before
numba.config.THREADING_LAYER = "forksafe"  # type: ignore[attr-defined]  # set from the environment at import

_INF = math.inf


@numba.njit(cache=True, inline="always")
def _ahead(s_cross, s, moving):
    # a crossing behind s is none
    if moving and s_cross >= s:
        return s_cross
    return _INF


@numba.njit(cache=True, inline="always")
def _inner(s_cross, s, s_next):
    # a crossing at s is the one this piece starts from (the same solve)
    if s_cross > s and s_cross < s_next:
        return s_cross
    return s_next


@numba.njit(cache=True, error_model="numpy", inline="always")
def trace_ray(k, dx, dy, dz, position, facet, planes, joined, bounds, chain, level_start, levels, frame, tolerances):
    """(hit distance, hit) of the ray from the centre of row-major pixel ``k`` along unit d.

    The ray q(t) = o + t d is walked in s = t / (depth - t d_z), the screen's own parameter: the
    projection u(t) = W/2 + f q_x / -q_z is u0 + s du (a ratio of linear functions of t is linear
    in s), so each crossing of a line u = U is one multiplication, s = (U - u0) / du, and over a
    piece a linear function of t, g = G + S t, has the sign of G + s (G d_z + S depth) (g times
    1 + s d_z = depth / (depth - t d_z) > 0): the pieces, the planes under them and the signs
    that decide a hit are those of the traversal in t, without its divisions; t = s depth /
    (1 + s d_z) is formed only for a hit. The arrays are DepthSurface's and HeightfieldTracer's;
    ``frame`` is (W, H, focal length in pixels, near, R, 1 for border open), ``tolerances``
    (BEHIND_TOLERANCE, GRAZING_TOLERANCE) of heightfield.py."""
    width, height, f, near, radius, open_border = frame[0], frame[1], frame[2], frame[3], frame[4], frame[5]
    behind_tolerance, grazing_tolerance = tolerances[0], tolerances[1]
    w, h = int(width), int(height)
    wq, hq = w - 1, h - 1
    ox, oy, oz = position[k, 0], position[k, 1], position[k, 2]
    depth = -oz
    # under the surface's own plane at the pixel the ray enters the solid at once (facet_normals)
    if facet[k, 0] * dx + facet[k, 1] * dy + facet[k, 2] * dz < -grazing_tolerance:
        return 0.0, True
    # nearer than the near plane no stored surface lies: the ray ends there
    t_end = min(radius, (depth - near) / dz) if dz > 0 else radius
    s_end = t_end / (depth - t_end * dz)
    kx, ky = k % w, k // w
    # the ray starts on its pixel's centre exactly; du/ds and dv/ds are constant (a projected line is straight)
    u0, v0 = kx + 0.5, ky + 0.5
    du = f * (dx * depth + ox * dz) / depth
    dv = -f * (dy * depth + oy * dz) / depth
    su = 0 if du == 0 else (1 if du > 0 else -1)
    sv = 0 if dv == 0 else (1 if dv > 0 else -1)
    iu = 1.0 / du if su != 0 else _INF
    iv = 1.0 / dv if sv != 0 else _INF
    idiag = 1.0 / (du - dv) if du != dv else _INF  # along u - v
    e0 = u0 - v0
    if open_border > 0:  # open from where the ray leaves the screen
        s_end = min(s_end, _ahead(((w if su > 0 else 0) - u0) * iu, 0.0, su != 0))
        s_end = min(s_end, _ahead(((h if sv > 0 else 0) - v0) * iv, 0.0, sv != 0))
    if not s_end > 0:
        return _INF, False
    tolerance = depth * behind_tolerance
    margin = 4 * tolerance  # a skip needs the ray clearly in front: rounding of n . q
    # n . q(t) - margin = a + b t for the four bounding directions
    a0 = bounds[0, 0] * ox + bounds[0, 1] * oy + bounds[0, 2] * oz - margin
    a1 = bounds[1, 0] * ox + bounds[1, 1] * oy + bounds[1, 2] * oz - margin
    a2 = bounds[2, 0] * ox + bounds[2, 1] * oy + bounds[2, 2] * oz - margin
    a3 = bounds[3, 0] * ox + bounds[3, 1] * oy + bounds[3, 2] * oz - margin
    b0 = (bounds[0, 0] * dx + bounds[0, 1] * dy + bounds[0, 2] * dz) * depth
    b1 = (bounds[1, 0] * dx + bounds[1, 1] * dy + bounds[1, 2] * dz) * depth
    b2 = (bounds[2, 0] * dx + bounds[2, 1] * dy + bounds[2, 2] * dz) * depth
    b3 = (bounds[3, 0] * dx + bounds[3, 1] * dy + bounds[3, 2] * dz) * depth
    triangles = 2 * wq * hq
    qx = kx - 1 if su < 0 else kx
    qy = ky - 1 if sv < 0 else ky
    level = 1
    s = 0.0
    while True:
        # -- a whole block of the chain, when the ray passes in front of all of it (never at s = 0:
        # the ray's own point is on the block's surface there, below every bound of it)
        if levels > 0 and s > 0 and 0 <= qx < wq and 0 <= qy < hq:
            lv = min(level, levels)
            bx, by = qx >> lv, qy >> lv
            lo_x, lo_y = bx << lv, by << lv
            hi_x, hi_y = min((bx + 1) << lv, wq), min((by + 1) << lv, hq)
            # the block's edges: the columns u = x + 1/2 and rows v = y + 1/2 through centres
            sbx = _ahead(((hi_x if su > 0 else lo_x) + 0.5 - u0) * iu, s, su != 0)
            sby = _ahead(((hi_y if sv > 0 else lo_y) + 0.5 - v0) * iv, s, sv != 0)
            s_out = min(sbx, sby, s_end)
            index = level_start[lv - 1] + by * ((wq + (1 << lv) - 1) >> lv) + bx
            # in front of one bounding plane of the block at both ends: a - c + b t > 0, times
            # 1 + s d_z, is (a - c) (1 + s d_z) + b' s > 0 (b' = b depth)
            g0, g1, g2, g3 = a0 - chain[index, 0], a1 - chain[index, 1], a2 - chain[index, 2], a3 - chain[index, 3]
            r0, r1, r2, r3 = g0 * dz + b0, g1 * dz + b1, g2 * dz + b2, g3 * dz + b3
            skip = ((g0 + r0 * s > 0) & (g0 + r0 * s_out > 0)) | ((g1 + r1 * s > 0) & (g1 + r1 * s_out > 0))
            skip |= ((g2 + r2 * s > 0) & (g2 + r2 * s_out > 0)) | ((g3 + r3 * s > 0) & (g3 + r3 * s_out > 0))
            if skip and s_out > s:
                cross_x = sbx <= sby
                nx = min(max(math.floor(u0 + s_out * du - 0.5), lo_x), hi_x - 1)
                ny = min(max(math.floor(v0 + s_out * dv - 0.5), lo_y), hi_y - 1)
                qx = (hi_x if su > 0 else lo_x - 1) if cross_x else nx
                qy = ny if cross_x else (hi_y if sv > 0 else lo_y - 1)
                s = s_out
                level = min(level + 1, levels)
                if s >= s_end:
                    return _INF, False
                continue
        # -- otherwise the next piece of the quad: up to the quad's diagonal (between its two
        # triangles) or a pixel edge through it (between its corners' quarters), else to its exit
        sx = _ahead(((qx + 1 if su > 0 else qx) + 0.5 - u0) * iu, s, su != 0)
        sy = _ahead(((qy + 1 if sv > 0 else qy) + 0.5 - v0) * iv, s, sv != 0)
        s_next = min(sx, sy, s_end)
        cx, cy = min(max(qx, 0), wq - 1), min(max(qy, 0), hq - 1)
        quad = cy * wq + cx
        is_joined = joined[quad]
        if is_joined:  # split by its diagonal u - v = qx - qy only
            s_piece = _inner((qx - qy - e0) * idiag, s, s_next)
        else:  # by the pixel edges u = qx + 1 and v = qy + 1 only
            s_piece = min(_inner((qx + 1 - u0) * iu, s, s_next), _inner((qy + 1 - v0) * iv, s, s_next))
        if s_piece > s:
            # the plane under the middle of the piece, clamped to the quad
            sm = 0.5 * (s + s_piece)
            a = min(max(u0 + sm * du - 0.5 - cx, 0.0), 1.0)
            b = min(max(v0 + sm * dv - 0.5 - cy, 0.0), 1.0)
            if is_joined:
                second = not a > b
                p = 2 * quad + (1 if second else 0)
                # the ray starts on the planes through its own pixel: offset exactly 0 there
                rx, ry = kx - cx, ky - cy
                own = (rx == ry and (rx == 0 or rx == 1)) or (rx == 0 and ry == 1 and second)
                own = own or (rx == 1 and ry == 0 and not second)
            else:
                px, py = cx + (1 if a >= 0.5 else 0), cy + (1 if b >= 0.5 else 0)
                p = triangles + py * w + px
                own = px == kx and py == ky
            n0, n1, n2 = planes[p, 0], planes[p, 1], planes[p, 2]
            slope = n0 * dx + n1 * dy + n2 * dz  # dg/dt
            back = planes[p, 4]
            if own:
                g = 0.0
                if slope >= -grazing_tolerance:
                    slope = 0.0
            else:
                g = n0 * ox + n1 * oy + n2 * oz - planes[p, 3] + tolerance
                back += tolerance
            # g = G + S t in front of the plane (>= 0) and behind the back plane (< back), by sign in s
            gs = g * dz + slope * depth
            g0, g1 = g + gs * s, g + gs * s_piece
            r0 = r1 = _INF  # r = g - back: an infinite thickness has no back plane
            if back > -_INF:
                r = g - back
                rs = r * dz + slope * depth
                r0, r1 = r + rs * s, r + rs * s_piece
            if g0 < 0 and r0 >= 0:  # inside the slab at the piece's start
                return s * depth / (1 + s * dz), True
            if g0 >= 0 and g1 < 0:  # enters through the front plane: g = 0
                t0, t1 = s * depth / (1 + s * dz), s_piece * depth / (1 + s_piece * dz)
                return min(max(-g / slope, t0), t1), True
            if r0 < 0 and r1 >= 0:  # enters through the back plane: g = back
                t0, t1 = s * depth / (1 + s * dz), s_piece * depth / (1 + s_piece * dz)
                return min(max((back - g) / slope, t0), t1), True
        if s_piece >= s_next:
            if sx <= sy:
                qx += su
            else:
                qy += sv
        s = s_piece
        level = max(level - 1, 1)
        if s >= s_end:
            return _INF, False


# trace_rays' ``falloff`` is an index into FALLOFFS (aobench/definition.py): 0 none, 1 linear, 2 quadratic


@numba.njit(parallel=True, cache=True, error_model="numpy")
def trace_rays(
    pixel,
    d,
    spp,
    falloff,
    position,
    facet,
    planes,
    joined,
    bounds,
    chain,
    level_start,
    levels,
    frame,
    tolerances,
    t_out,
    hit_out,
    mean_out,
):
    """trace_ray for every ray (``pixel`` (N,), ``d`` (3, N) directions) into t_out and hit_out, and
    into mean_out the mean of 1 - V W(t) over each run of ``spp`` consecutive rays (one pixel's
    samples): 1 where nothing is hit, W the falloff FALLOFFS[falloff] of t / R. One kernel for
    both, so that numba compiles the traversal once."""
    inv_radius = 1.0 / frame[4]
    for j in numba.prange(len(mean_out)):
        total = 0.0
        for r in range(j * spp, (j + 1) * spp):
            t, hit = trace_ray(
                pixel[r],
                np.float64(d[0, r]),
                np.float64(d[1, r]),
                np.float64(d[2, r]),
                position,
                facet,
                planes,
                joined,
                bounds,
                chain,
                level_start,
                levels,
                frame,
                tolerances,
            )
            t_out[r], hit_out[r] = t, hit
            if hit:
                ratio = t * inv_radius
                if falloff == 0:
                    weight = 1.0 if ratio < 1.0 else 0.0
                elif falloff == 1:
                    weight = max(1.0 - ratio, 0.0)
                else:
                    weight = max(1.0 - ratio * ratio, 0.0)
                total += 1.0 - weight
            else:
                total += 1.0
        mean_out[j] = total / spp
