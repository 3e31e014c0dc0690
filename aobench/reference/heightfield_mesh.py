"""The G-buffer's surface as triangles, for the one AO integrator (aobench/reference/heightfield.py).

Pixel k of the buffer holds a view position P_k (its depth along its pixel-centre ray) and a unit
normal n_k facing the camera. The surface is described over the screen, in half-pixel squares
("pieces"): the nodes are the rays through u = a / 2, v = b / 2 (pixel centres, pixel edges and
pixel corners), and every piece between four nodes lies in exactly one pixel and in exactly one
quad of four neighbouring pixel centres (or in the half-pixel ring outside the outermost centres).

- **Joined quads.** Where the four centres of a quad are one surface (joined_quads: all four hit,
  no depth jump across its edges or its diagonal, no crease), the quad is its two triangles
  (i, j), (i+1, j), (i+1, j+1) and (i, j), (i, j+1), (i+1, j+1) with the stored points as corners:
  a height field rendered from a mesh is traced as that mesh, to within the pixel spacing, and a
  plane exactly. Its points on the other nodes (edge midpoints, the quad's centre on the
  diagonal) are perspective-correct points of those edges: along a 3D segment the inverse depth is
  affine in screen space, so at the screen midpoint the depth is the harmonic mean of the ends'.
- **Other pieces.** Where a quad is not joined (a silhouette, a depth jump, a crease), each of its quarters
  is its own pixel's tangent plane (through P_k, normal n_k) over that quarter, as before; the half-
  pixel ring at the border reads the nearest quad's plane (its triangle's when that quad is joined,
  else the pixel's tangent plane), and with ``border: clamp`` so does a strip beyond the screen.
- **Walls.** Where two pieces meet on a pair of nodes at different depths, the gap between them is
  closed by a wall in the plane of those two view rays: for infinite thickness between the two
  front edges (the solid behind the nearer piece; if the edges cross, or the other side is
  background, from each front edge back to beyond every depth an AO ray can reach), for a finite
  thickness from each piece's front edge to its back edge. A finite thickness adds each piece's
  back face, its front scaled about the camera by 1 + thickness / depth per vertex (the same
  depth + thickness along every ray as the back plane of docs/definition.md, "The height-field
  reference"). A ray that ends inside the solid has therefore crossed the surface or a wall: the
  first hit is the first point behind the surface, as for the planes-per-piece traversal this
  replaces. No wall closes the screen's edge: a ray leaving the screen is open from there
  (``border: open``), or meets the strip beyond it (``clamp``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from aobench.gbuffer import GBuffer
from aobench.scene import Camera

# Depth jumps: an edge between two hit pixels is one surface when the tangent plane of one of them
# predicts the other's depth to within JUMP_FOOTPRINTS of the pixel's footprint (depth / focal
# length): a plane is predicted exactly at any slope, a crease of 90 degrees seen from above to
# within 2 footprints of the pixels next to it (each face's plane errs by twice the other pixel's
# distance from the crease), and a silhouette over a background a unit behind it misses by
# hundreds.
JUMP_FOOTPRINTS = 3.0
# A tangent-plane piece spans half a pixel: where its plane turns edge-on to a node ray its depth
# there is held within this factor of the pixel's own (the plane's own point would run off to
# infinity or behind the camera).
TANGENT_DEPTH_RANGE = 1.5
# Two pieces meet without a wall when their depths on a shared node agree to this fraction of the
# depth (the float32 depths make a plane's pieces disagree by a few ulps: a gap of 1e-6 depth is
# far below what any AO ray resolves, a wall there only costs triangles).
SAME_DEPTH = 2.0**-20
# Neighbouring G-buffer normals further apart than this mark a crease inside the quad (joined_quads)
CREASE_DEG = 20.0
# Planar blocks of quads (planar_blocks): up to 2^MAX_MERGE_LEVEL quads a side, points within
# PLANAR_DEPTH of the depth off the block's plane (float32 depths of a plane scatter by about 2^-23)
MAX_MERGE_LEVEL = 8
PLANAR_DEPTH = 2.0**-20


@dataclass(eq=False)
class DepthMesh:
    """The triangles of the module docstring (view space, float32 soup), and the hit pixels."""

    vertices: np.ndarray  # (3 T, 3) float32
    triangles: int
    walls: int  # of them, wall triangles
    pixel: np.ndarray  # uint32 row-major indices of the hit pixels
    points: np.ndarray  # (N, 3) float32 P_k
    normals_geo: np.ndarray  # (N, 3) float32 the surface's own plane at P_k (the G-buffer's view_normal_geo)
    normals_shading: np.ndarray  # (N, 3) float32 the G-buffer's normal
    edge: np.ndarray  # (N,) float64 the longest edge of the pieces at P_k (for the ray offset)
    mask: np.ndarray  # (H, W) bool
    joined: np.ndarray  # (H-1, W-1) bool
    planes: list = field(default_factory=list)  # (normal, offset, quads) of the planar blocks of 4 x 4 quads or more


def node_rays(camera: Camera, u: np.ndarray, v: np.ndarray) -> np.ndarray:
    """View-space directions (len(v), len(u), 3), z = -1, through screen points u, v (pixels from the
    top-left corner): camera.pixel_rays' formula at any point, so at pixel centres the same values."""
    w, h = camera.resolution
    x = (u / w * 2.0 - 1.0) * camera.tan_half_fov_y * camera.aspect
    y = (1.0 - v / h * 2.0) * camera.tan_half_fov_y
    d = np.empty((len(v), len(u), 3))
    d[..., 0] = x[None, :]
    d[..., 1] = y[:, None]
    d[..., 2] = -1.0
    return d


def _dot(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    return np.einsum("...i,...i->...", a, b)


def joined_quads(pos: np.ndarray, depth: np.ndarray, normal: np.ndarray, mask: np.ndarray, focal_px: float):
    """(H-1, W-1): whether the quad's four centres hit and no edge of it (nor its diagonal) is a
    depth jump (JUMP_FOOTPRINTS)."""

    def continuous(a, b):  # a, b: (slice rows, slice cols) of two pixels
        pa, pb, za, zb, na, nb = pos[a], pos[b], depth[a], depth[b], normal[a], normal[b]
        ok = mask[a] & mask[b]
        with np.errstate(divide="ignore", invalid="ignore"):
            ra, rb = pa / np.where(za > 0, za, 1.0)[..., None], pb / np.where(zb > 0, zb, 1.0)[..., None]
            za_from_b = _dot(nb, pb) / _dot(nb, ra)  # b's tangent plane on a's ray
            zb_from_a = _dot(na, pa) / _dot(na, rb)
            err = np.minimum(
                np.where(np.isfinite(za_from_b) & (za_from_b > 0), np.abs(za_from_b - za) / za, np.inf),
                np.where(np.isfinite(zb_from_a) & (zb_from_a > 0), np.abs(zb_from_a - zb) / zb, np.inf),
            )
        return ok & (err <= JUMP_FOOTPRINTS / focal_px)

    h, w = depth.shape
    s = {0: slice(0, h - 1), 1: slice(1, h)}, {0: slice(0, w - 1), 1: slice(1, w)}
    corner = {(di, dj): (s[0][dj], s[1][di]) for di in (0, 1) for dj in (0, 1)}
    joined = continuous(corner[0, 0], corner[1, 0]) & continuous(corner[0, 1], corner[1, 1])
    joined &= continuous(corner[0, 0], corner[0, 1]) & continuous(corner[1, 0], corner[1, 1])
    joined &= continuous(corner[0, 0], corner[1, 1])
    # a crease (a V-groove's bottom): two triangles would be a chord over it, filling a concave one
    # in; each corner's tangent plane over its quarter meets the other face's at the pixel edge
    cos_crease = math.cos(math.radians(CREASE_DEG))
    keys = list(corner)
    for x in range(4):
        for y in range(x + 1, 4):
            joined &= _dot(normal[corner[keys[x]]], normal[corner[keys[y]]]) >= cos_crease
    return joined


def planar_blocks(pos: np.ndarray, depth: np.ndarray, joined: np.ndarray) -> list[np.ndarray]:
    """Per level l = 0 .. MAX_MERGE_LEVEL, whether each aligned block of 2^l x 2^l quads is joined
    and planar: its corners' points (and, level by level, its children's corners) within
    PLANAR_DEPTH of the depth of the plane through three of its corners. Such a block is traced as
    two triangles instead of 2 4^l (a floor seen whole is a few dozen triangles, not a few hundred
    thousand, which Embree's hierarchy traverses faster and builds at once); the surface moves by at
    most MAX_MERGE_LEVEL PLANAR_DEPTH of the depth, far below what an AO ray resolves."""

    def off_plane(c00, c10, c11, points):  # |distance| of points from the plane over depth
        n = np.cross(c10 - c00, c11 - c00)
        n /= np.maximum(np.linalg.norm(n, axis=-1, keepdims=True), 1e-300)
        return [np.abs(_dot(n, q - c00)) / np.maximum(-q[..., 2], 1e-300) for q in points]

    hq, wq = joined.shape
    p = pos
    out = [joined & (off_plane(p[:-1, :-1], p[:-1, 1:], p[1:, 1:], [p[1:, :-1]])[0] <= PLANAR_DEPTH)]
    for level in range(1, MAX_MERGE_LEVEL + 1):
        s = 1 << level
        by, bx = hq // s, wq // s
        if by == 0 or bx == 0:
            break
        child = out[-1]
        c = child[: 2 * by, : 2 * bx].reshape(by, 2, bx, 2).all(axis=(1, 3))
        grid = p[: by * s + 1 : s // 2, : bx * s + 1 : s // 2]  # the children's corners, every s / 2
        c00, c10 = grid[0:-1:2, 0:-1:2], grid[0:-1:2, 2::2]
        c11 = grid[2::2, 2::2]
        pts = [grid[dy : dy + 2 * by - 1 : 2, dx : dx + 2 * bx - 1 : 2] for dy in range(3) for dx in range(3)]
        dev = np.max(off_plane(c00, c10, c11, pts), axis=0)
        out.append(c & (dev <= PLANAR_DEPTH))
    return out


def depth_mesh(gbuffer: GBuffer, camera: Camera, thickness: float, border: str, radius: float) -> DepthMesh:
    """The surface of the module docstring for ``gbuffer`` seen by ``camera``."""
    if gbuffer.view_depth is None or gbuffer.view_normal is None or gbuffer.view_normal_geo is None:
        raise ValueError("the height-field reference needs the G-buffer's view_depth, view_normal and view_normal_geo")
    h, w = gbuffer.mask.shape
    if (w, h) != tuple(camera.resolution):
        raise ValueError(f"G-buffer is {w}x{h} but camera {camera.name!r} is {camera.width}x{camera.height}")
    if w < 2 or h < 2:
        raise ValueError(f"the height-field reference joins neighbouring pixels: needs at least 2x2, got {w}x{h}")
    f = camera.focal_px
    mask = gbuffer.mask & np.isfinite(gbuffer.view_depth) & (gbuffer.view_depth > 0)
    mask &= np.all(np.isfinite(gbuffer.view_normal), axis=2) & np.all(np.isfinite(gbuffer.view_normal_geo), axis=2)
    depth = np.where(mask, gbuffer.view_depth, 0.0).astype(np.float64)
    normal = np.where(mask[..., None], gbuffer.view_normal, 0.0).astype(np.float64)
    # the geometric normal at P_k: the rasterized triangle's plane, written by the G-buffer from the
    # same triangle as the depth (the depths alone do not tell a pixel next to a facet edge which
    # facet it lies on: reconstructed, one pixel in ten on terrain from above took the other's)
    normal_geo = np.where(mask[..., None], gbuffer.view_normal_geo, 0.0).astype(np.float32)

    # nodes: half-pixel steps over the screen, and with clamp one strip beyond each edge
    clamp = border == "clamp"
    reach = 0.0
    if clamp and mask.any():  # a ray of length R from the nearest hit spans at most this many pixels
        zmin = float(depth[mask].min())
        reach = math.ceil(min(4.0 * max(w, h), f * radius / max(zmin - radius, zmin / 8)) + 1)
    u = np.arange(2 * w + 1) / 2.0
    v = np.arange(2 * h + 1) / 2.0
    if clamp:
        u = np.concatenate([[-reach], u, [w + reach]])
        v = np.concatenate([[-reach], v, [h + reach]])
    rays = node_rays(camera, u, v)
    o = 1 if clamp else 0  # index of node u = 0
    centre_rays = rays[o + 1 : o + 2 * h : 2, o + 1 : o + 2 * w : 2]
    pos = centre_rays * depth[..., None]
    joined = joined_quads(pos, depth, normal, mask, f)

    # each piece: its owner pixel, its quad (clamped) and where in it
    su, sv = 0.5 * (u[:-1] + u[1:]), 0.5 * (v[:-1] + v[1:])  # piece centres
    pi = np.clip(np.floor(su), 0, w - 1).astype(int)[None, :]
    pj = np.clip(np.floor(sv), 0, h - 1).astype(int)[:, None]
    qi_raw, qj_raw = np.floor(su - 0.5).astype(int), np.floor(sv - 0.5).astype(int)
    qi, qj = np.clip(qi_raw, 0, w - 2), np.clip(qj_raw, 0, h - 2)
    inner = ((qi_raw >= 0) & (qi_raw <= w - 2))[None, :] & ((qj_raw >= 0) & (qj_raw <= h - 2))[:, None]
    qjoined = joined[qj[:, None], qi[None, :]]
    ns, nu = len(v) - 1, len(u) - 1
    owner_hit = mask[pj, pi]

    # corner depths of every piece: corners (a, b), (a+1, b), (a, b+1), (a+1, b+1). Joined quads
    # inside the screen take their triangles' points; the other pieces a plane, computed only for
    # those that can hold a surface (their owner hit, or the ring beside a joined quad): on a
    # typical view most pieces are joined or background
    ring_tri = ~inner & qjoined
    use_joined = inner & qjoined
    tj, ti = np.nonzero(~use_joined & (owner_hit | ring_tri))
    corner_rays = np.stack([rays[tj, ti], rays[tj, ti + 1], rays[tj + 1, ti], rays[tj + 1, ti + 1]], axis=1)  # (n, 4, 3)
    # -- planes: the owner's tangent plane, or in the ring the clamped quad's triangle when joined
    oj, oi = pj[tj, 0], pi[0, ti]
    plane_n = normal[oj, oi]
    plane_c = _dot(plane_n, pos[oj, oi])
    ring = ring_tri[tj, ti]
    if ring.any():
        rj, ri = tj[ring], ti[ring]
        first = np.clip(su - 0.5 - qi, 0.0, 1.0)[ri] > np.clip(sv - 0.5 - qj, 0.0, 1.0)[rj]
        p00 = pos[qj[rj], qi[ri]]
        p11 = pos[qj[rj] + 1, qi[ri] + 1]
        pfar = np.where(first[..., None], pos[qj[rj], qi[ri] + 1], pos[qj[rj] + 1, qi[ri]])
        tn = np.cross(pfar - p00, p11 - p00)
        tn /= np.maximum(np.linalg.norm(tn, axis=-1, keepdims=True), 1e-300)
        plane_n[ring] = tn
        plane_c[ring] = _dot(tn, p00)
    with np.errstate(divide="ignore", invalid="ignore"):
        zc = plane_c[..., None] / _dot(plane_n[:, None, :], corner_rays)
    z_own = depth[oj, oi][..., None]
    bad = ~(np.isfinite(zc) & (zc > 0))
    beyond = np.zeros(len(tj), bool)
    if clamp:
        beyond = (tj == 0) | (tj == ns - 1) | (ti == 0) | (ti == nu - 1)
    held = (~beyond & ~ring)[..., None]  # tangent pieces on the screen are held near P_k
    zt = np.where(bad, TANGENT_DEPTH_RANGE * z_own, zc)
    zt = np.where(held, np.clip(zt, z_own / TANGENT_DEPTH_RANGE, z_own * TANGENT_DEPTH_RANGE), zt)
    # the strips beyond the screen: only where their plane lies in front of the camera there
    valid_t = ~((beyond | ring) & bad.any(axis=1))
    # the node nearest a piece's owner centre is P_k itself, exactly
    a_idx = ti - o
    b_idx = tj - o
    for k, (da, db) in enumerate(((0, 0), (1, 0), (0, 1), (1, 1))):
        at_centre = ((a_idx + da) % 2 == 1) & ((a_idx + da) // 2 == oi) & ((b_idx + db) % 2 == 1) & ((b_idx + db) // 2 == oj)
        zt[:, k] = np.where(at_centre & ~ring, z_own[:, 0], zt[:, k])
    # -- joined quads inside the screen: exact points of their triangles on every node
    zz = np.where(mask, depth, 1.0)
    z00, z10, z01, z11 = zz[:-1, :-1], zz[:-1, 1:], zz[1:, :-1], zz[1:, 1:]
    grid = np.empty((h - 1, w - 1, 3, 3))  # [quad row, quad col, node row, node col]
    grid[:, :, 0, 0], grid[:, :, 0, 2], grid[:, :, 2, 0], grid[:, :, 2, 2] = z00, z10, z01, z11

    def harmonic(x, y):
        return 2.0 * x * y / (x + y)

    grid[:, :, 0, 1], grid[:, :, 2, 1] = harmonic(z00, z10), harmonic(z01, z11)
    grid[:, :, 1, 0], grid[:, :, 1, 2] = harmonic(z00, z01), harmonic(z10, z11)
    grid[:, :, 1, 1] = harmonic(z00, z11)
    sa = (np.arange(nu) - o - 1) % 2  # position in the quad: 0 near corner qi, 1 near qi + 1
    sb = (np.arange(ns) - o - 1) % 2
    uj, ui = np.nonzero(use_joined)
    z = np.full((ns, nu, 4), np.nan)
    at = (qj[uj] * (w - 1) + qi[ui]) * 9 + sb[uj] * 3 + sa[ui]  # grid's flat index of corner (0, 0)
    z[uj, ui] = grid.reshape(-1)[at[:, None] + np.array([0, 1, 3, 4])]  # corners (0, 0), (1, 0), (0, 1), (1, 1)
    z[tj[valid_t], ti[valid_t]] = zt[valid_t]

    tris: list[np.ndarray] = []  # (n, 3, 3) float64 each
    finite = math.isfinite(thickness)

    def back(points: np.ndarray, depths: np.ndarray) -> np.ndarray:
        return points * (1.0 + thickness / depths)[..., None]

    # front faces: planar blocks of joined quads and joined quads whole, other pieces as two triangles each
    blocks = planar_blocks(pos, depth, joined)
    front, quad_edge = [], np.zeros((h - 1, w - 1))
    planes: list[tuple[np.ndarray, float, int]] = []  # (unit normal, offset, quads) of each large planar block
    for level, planar in enumerate(blocks):
        s_ = 1 << level
        emit = planar.copy() if level else joined.copy()
        if level + 1 < len(blocks):  # not inside a larger planar block
            parent = np.repeat(np.repeat(blocks[level + 1], 2, axis=0), 2, axis=1)
            emit[: parent.shape[0], : parent.shape[1]] &= ~parent
        by, bx = np.nonzero(emit)
        c00, c10 = pos[by * s_, bx * s_], pos[by * s_, (bx + 1) * s_]
        c01, c11 = pos[(by + 1) * s_, bx * s_], pos[(by + 1) * s_, (bx + 1) * s_]
        front += [np.stack([c00, c10, c11], 1), np.stack([c00, c11, c01], 1)]
        if level >= 2 and len(by):  # the planes of large blocks: where pixels may be certified
            pn = np.cross(c10 - c00, c11 - c00)
            pn /= np.maximum(np.linalg.norm(pn, axis=-1, keepdims=True), 1e-300)
            pn = np.where((_dot(pn, c00) > 0)[:, None], -pn, pn)  # towards the camera
            planes += [(pn[k], float(pn[k] @ c00[k]), s_ * s_) for k in range(len(by))]
        longest = np.max(
            [
                np.linalg.norm(b_ - a_, axis=-1)
                for a_, b_ in ((c00, c10), (c00, c01), (c10, c11), (c01, c11), (c00, c11))
            ],
            axis=0,
        )
        block_edge = np.zeros(emit.shape)
        block_edge[by, bx] = longest
        block_edge = np.repeat(np.repeat(block_edge, s_, axis=0), s_, axis=1)
        ey, ex = min(block_edge.shape[0], h - 1), min(block_edge.shape[1], w - 1)
        quad_edge[:ey, :ex] = np.maximum(quad_edge[:ey, :ex], block_edge[:ey, :ex])
    jq = joined
    p00, p10, p01, p11 = pos[:-1, :-1][jq], pos[:-1, 1:][jq], pos[1:, :-1][jq], pos[1:, 1:][jq]
    cp = corner_rays[valid_t] * zt[valid_t][..., None]  # (n, 4, 3) the other pieces' corners
    front += [cp[:, [0, 1, 3]], cp[:, [0, 3, 2]]]
    tris += front
    if finite:  # back faces quad by quad: the back of a plane is not a plane
        zq = [depth[:-1, :-1][jq], depth[:-1, 1:][jq], depth[1:, :-1][jq], depth[1:, 1:][jq]]
        b00, b10, b01, b11 = (back(p, d) for p, d in zip((p00, p10, p01, p11), zq, strict=True))
        bp = back(cp, zt[valid_t])
        tris += [np.stack([b00, b11, b10], 1), np.stack([b00, b01, b11], 1), bp[:, [0, 3, 1]], bp[:, [0, 2, 3]]]
    faces = sum(len(t) for t in tris)

    # walls between neighbouring pieces, in the plane of their two shared node rays
    reach_depth = _reach_depth(depth, mask, f, radius)
    walls: list[np.ndarray] = []
    for axis in (0, 1):
        if axis == 1:  # left piece corners 1, 3 against right piece corners 0, 2; shared rays
            za, zb = z[:, :-1][..., [1, 3]], z[:, 1:][..., [0, 2]]
        else:  # upper piece corners 2, 3 against lower piece corners 0, 1
            za, zb = z[:-1][..., [2, 3]], z[1:][..., [0, 1]]
        fa, fb = np.isfinite(za), np.isfinite(zb)  # the pairs of two written out: a reduction over
        va, vb = fa[..., 0] & fa[..., 1], fb[..., 0] & fb[..., 1]  # an axis of 2 costs a loop per pair
        with np.errstate(invalid="ignore"):
            close = np.abs(za - zb) <= SAME_DEPTH * np.fmax(za, zb)
        same = va & vb & close[..., 0] & close[..., 1]
        need = (va | vb) & ~same
        za, zb, va, vb = za[need], zb[need], va[need], vb[need]
        ej, ei = np.nonzero(need)  # the shared node rays and the edge's screen point, where needed
        if axis == 1:
            r = np.stack([rays[ej, ei + 1], rays[ej + 1, ei + 1]], axis=1)
            eu, ev = u[ei + 1], sv[ej]
        else:
            r = np.stack([rays[ej + 1, ei], rays[ej + 1, ei + 1]], axis=1)
            eu, ev = su[ei], v[ej + 1]

        def quad(r, z1, z2):  # the wall between depths z1 and z2 (per ray) over the two rays
            p1, p2 = r * z1[..., None], r * z2[..., None]
            return [np.stack([p1[:, 0], p1[:, 1], p2[:, 1]], 1), np.stack([p1[:, 0], p2[:, 1], p2[:, 0]], 1)]

        if finite:
            for vx, zx in ((va, za), (vb, zb)):
                walls += quad(r[vx], zx[vx], zx[vx] + thickness)
            continue
        d = za - zb
        both = va & vb
        between = both & (d[:, 0] * d[:, 1] >= 0)
        walls += quad(r[between], za[between], zb[between])
        # the two edges cross: the wall is two triangles meeting where they do (inverse depth is
        # affine along each edge in screen space)
        x = both & ~between
        ia, ib = 1.0 / za[x], 1.0 / zb[x]
        lam = (ia[:, 0] - ib[:, 0]) / ((ia[:, 0] - ib[:, 0]) - (ia[:, 1] - ib[:, 1]))
        rx = r[x][:, 0] + lam[:, None] * (r[x][:, 1] - r[x][:, 0])
        px = rx / ((1.0 - lam) * ia[:, 0] + lam * ia[:, 1])[:, None]
        pa, pb = r[x] * za[x][..., None], r[x] * zb[x][..., None]
        walls += [np.stack([pa[:, 0], pb[:, 0], px], 1), np.stack([pa[:, 1], pb[:, 1], px], 1)]
        # against the background: from the front edge back as far as an AO ray from any pixel
        # near it can reach (_reach_depth)
        for vx, zx in ((va & ~vb, za), (vb & ~va, zb)):
            zfront = zx[vx]
            deep = np.maximum(reach_depth(eu[vx], ev[vx], zfront.min(axis=1)), zfront.max(axis=1) * (1 + 2.0**-10))
            walls += quad(r[vx], zfront, np.repeat(deep[:, None], 2, axis=1))
    tris += walls
    soup = np.concatenate([t for t in tris if len(t)]) if any(len(t) for t in tris) else np.zeros((0, 3, 3))

    # the pixels: their points, normals and the longest edge of the pieces around them
    edge = np.zeros((h, w))
    for dj in (0, 1):
        for di in (0, 1):
            sl = edge[dj : h - 1 + dj, di : w - 1 + di]
            sl[...] = np.maximum(sl, quad_edge)
    edge = np.maximum(edge, depth / f * TANGENT_DEPTH_RANGE)  # a tangent piece's own size
    flat = mask.reshape(-1)
    pixel = np.flatnonzero(flat).astype(np.uint32)
    return DepthMesh(
        vertices=soup.reshape(-1, 3).astype(np.float32),
        triangles=len(soup),
        walls=len(soup) - faces,
        pixel=pixel,
        points=pos.reshape(-1, 3)[pixel].astype(np.float32),
        normals_geo=normal_geo.reshape(-1, 3)[pixel],
        normals_shading=normal.reshape(-1, 3)[pixel].astype(np.float32),
        edge=edge.reshape(-1)[pixel],
        mask=mask,
        joined=joined,
        planes=planes,
    )


def _reach_depth(depth: np.ndarray, mask: np.ndarray, focal_px: float, radius: float):
    """A function (u, v, z) -> a depth no AO ray reaches along the view ray through screen point
    (u, v) beyond its point at depth z: a ray starts on a hit pixel P and ends within R of it, and
    points within R of a view ray beyond depth z are seen within f R / (z - R) pixels of (u, v), so the
    depth is R beyond the deepest hit pixel in that window (read from a max pyramid of the depths:
    the 3 x 3 blocks around (u, v) of the level whose blocks are at least that wide)."""
    h, w = depth.shape
    levels = [np.where(mask, depth, 0.0)]
    while max(levels[-1].shape) > 1:
        a = levels[-1]
        a = np.pad(a, ((0, a.shape[0] % 2), (0, a.shape[1] % 2)))
        levels.append(a.reshape(a.shape[0] // 2, 2, a.shape[1] // 2, 2).max(axis=(1, 3)))
    around = []
    for a in levels:
        p = np.pad(a, 1)
        around.append(
            np.max([p[dy : dy + a.shape[0], dx : dx + a.shape[1]] for dy in range(3) for dx in range(3)], axis=0)
        )

    def reach(u: np.ndarray, v: np.ndarray, z: np.ndarray) -> np.ndarray:
        span = focal_px * radius / np.maximum(z - radius, z / 16)  # a pixel within R is at depth >= z - R
        level = np.clip(np.ceil(np.log2(np.maximum(span, 1.0))), 0, len(levels) - 1).astype(int)
        out = np.empty(len(u))
        for lv in np.unique(level):
            m = level == lv
            a = around[lv]
            x = np.clip(np.floor(np.clip(u[m], 0, w - 1e-9)).astype(int) >> lv, 0, a.shape[1] - 1)
            y = np.clip(np.floor(np.clip(v[m], 0, h - 1e-9)).astype(int) >> lv, 0, a.shape[0] - 1)
            out[m] = a[y, x]
        return (out + radius) * (1 + 2.0**-10)

    return reach


def mitsuba_mesh_scene(mesh: DepthMesh):
    """A Mitsuba scene holding only ``mesh``'s triangles (the integrator traces nothing else)."""
    import mitsuba as mi

    from aobench.runtime import select_mitsuba_variant

    select_mitsuba_variant()
    d: dict = {"type": "scene"}
    if mesh.triangles:
        m = mi.Mesh(
            "heightfield",
            vertex_count=3 * mesh.triangles,
            face_count=mesh.triangles,
            has_vertex_normals=False,
            has_vertex_texcoords=False,
        )
        params = mi.traverse(m)
        params["vertex_positions"] = mi.Float(mesh.vertices.ravel())
        params["faces"] = mi.UInt32(np.arange(3 * mesh.triangles, dtype=np.uint32))
        params.update()
        d["heightfield"] = m
    return mi.load_dict(d)
