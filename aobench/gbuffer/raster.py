"""Rasterize the G-buffer with moderngl.

Every array handed out is rows top-first (row 0 is the top of the image as viewed); GL's
own framebuffer is bottom-first, so reads are flipped here and nowhere else. The camera
transform is applied on the CPU in float64 relative to the eye (see Camera.to_view), so
the float32 vertex data stays precise however far the scene lies from the origin.
"""

from __future__ import annotations

import sys
import time
from collections.abc import Iterable
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from aobench.geometry import clip_triangles, frustum_half_spaces
from aobench.glsl import load_shader
from aobench.runtime.gl import release_gl
from aobench.scene import Camera, Scene

CHANNELS = ("view_depth", "view_normal", "view_normal_geo")
"""Channels a method can ask for; the hit mask is always present."""

VECTOR_CHANNELS = ("view_normal", "view_normal_geo")
"""The channels that hold a unit vector per pixel (H x W x 3); the others one value (H x W)."""

_HERE = Path(__file__).parent

LOG_DEPTH_ABOVE = 1e4
"""Above this far / near ratio the depth test uses a logarithmic depth (gbuffer.frag.glsl). OpenGL's
projective depth in a 24-bit buffer resolves a relative step of (z / near) 2^-24, at worst
(far / near) 2^-24 = 6e-4 at this ratio; beyond it surfaces in contact start to swap (the floor
won 2 of 2752 pixels from the sphere resting on it at far / near = 1e7, 120 at 1e8, and every pixel
was lost at 1e16: the stress suite's near/far cases). Writing gl_FragDepth turns off the early depth
test, which costs about 20% of the G-buffer's draw time at 1024 x 768 on llvmpipe, so ordinary
ratios (the shipped scenes have at most 1.2e3) keep the projective depth."""


def read_only(a: np.ndarray) -> np.ndarray:
    """A read-only view of ``a``: a write through it raises numpy's ValueError, while ``a`` itself
    stays writable for whoever owns it (the store's decoded arrays, a test's copy)."""
    view = np.asarray(a).view()
    view.setflags(write=False)
    return view


@dataclass(frozen=True, eq=False)
class GBuffer:
    """Per-pixel surface data of one scene seen by one camera, rows top-first.

    ``view_depth`` is H x W float32, ``view_normal`` H x W x 3 float32 (unit, facing the
    camera: the shading normal, interpolated vertex normals where the object has them) and
    ``view_normal_geo`` H x W x 3 float32 (unit, facing the camera: the geometric normal of the
    rasterized triangle, the plane the surface really has at the pixel centre; for face-normal
    objects bit for bit ``view_normal``). Each is NaN on background pixels and None when not asked
    for. The arrays are read-only views: every method of a view reads the same G-buffer, so one that
    wrote into it would change what the others and the scoring see (docs/plugins.md, "Inputs are
    read-only").
    """

    camera: Camera
    mask: np.ndarray
    view_depth: np.ndarray | None = None
    view_normal: np.ndarray | None = None
    view_normal_geo: np.ndarray | None = None
    time_ms: float = float("nan")

    def __post_init__(self) -> None:
        for name in ("mask", *CHANNELS):
            a = getattr(self, name)
            if a is not None:
                object.__setattr__(self, name, read_only(a))

    @property
    def channels(self) -> tuple[str, ...]:
        return tuple(c for c in CHANNELS if getattr(self, c) is not None)

    @property
    def shape(self) -> tuple[int, int]:
        return self.mask.shape


def _check_channels(channels: Iterable[str]) -> tuple[str, ...]:
    wanted = tuple(c for c in CHANNELS if c in set(channels))
    unknown = set(channels) - set(CHANNELS)
    if unknown:
        raise ValueError(f"unknown G-buffer channels {sorted(unknown)}; known: {list(CHANNELS)}")
    return wanted


# ---------------------------------------------------------------- clipping huge triangles in float64
#
# GL clips and sets up triangles in float32. A triangle whose corners lie far outside the view
# (a floor of 2e6 units seen from 5 units away) loses its interpolated attributes to cancellation
# (view depth off by 3.5e-3 at 1e6, normals by more than 0.1 degree) or is dropped by llvmpipe
# altogether (nothing drawn from 2e6 on): found by the stress suite's huge-triangle cases
# (aobench/stress; tests/test_stress.py::test_huge_triangles_are_drawn_with_exact_depth). Such triangles are cut here, in float64 view
# space, to the view frustum widened by CLIP_GUARD_BAND, between half the near and twice the far
# plane, so GL only ever sees corners of moderate size and does the exact near and far clip itself.
# The cut (aobench.geometry.clip_triangles) interpolates attributes linearly in view space, so a
# clipped triangle renders exactly the pixels and values of the original.

CLIP_GUARD_BAND = 2.0
"""The frustum a huge triangle is cut to, as a multiple of the view's half-width and half-height."""

CLIP_FRUSTUM_TRIGGER = 64.0
"""A triangle is cut only when a corner lies outside the frustum widened by this factor (or outside
[near / 2, 2 far] in depth); ordinary triangles that cross the screen's edge are left to GL."""


def clip_huge_triangles(
    corners: np.ndarray, normals: np.ndarray, camera: Camera
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Triangles (M, 3, 3) float64 view space with their corner normals, the huge ones cut to the
    guard band (fan-triangulated), those wholly outside one side of it dropped. Returns the new
    corners, corner normals and, per output triangle, the index of the input triangle it came from."""
    trigger = frustum_half_spaces(camera, CLIP_FRUSTUM_TRIGGER, 0.5, 2.0)
    dist = corners @ trigger[:, :3].T + trigger[:, 3]  # (M, 3 corners, 6 planes)
    huge = ~(dist >= 0.0).all(axis=(1, 2))
    return clip_triangles(corners, normals, huge, frustum_half_spaces(camera, CLIP_GUARD_BAND, 0.5, 2.0))


def triangle_soup(scene: Scene, camera: Camera) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """View-space corners (3M, 3), their normals (3M, 3) and their triangle's plane (3M, 4), float32.

    Face-normal objects carry zero corner normals and take their triangle's geometric normal from
    the plane; vertex-normal objects carry their vertex normals (interpolated and renormalised per
    pixel, as Mitsuba does). The plane (unit geometric normal n and offset c, n . p = c) is computed
    in float64 from the original triangle: the fragment shader intersects the pixel's ray with it
    for the view depth, and writes its n as the view_normal_geo channel. Huge triangles are cut to
    the view first (clip_huge_triangles).
    """
    positions, normals, planes = [], [], []
    for obj in scene.objects:
        corners = camera.to_view(obj.vertices)[obj.faces]  # (M, 3, 3) float64
        geo = np.cross(corners[:, 1] - corners[:, 0], corners[:, 2] - corners[:, 0])
        with np.errstate(invalid="ignore", divide="ignore"):
            geo /= np.linalg.norm(geo, axis=1, keepdims=True)
        if obj.vertex_normals is None:
            # no corner normals: the fragment shader takes the exact flat normal of the plane, where
            # interpolating three equal normals over a clipped triangle rounds (8e-6 seen)
            n = np.zeros_like(corners)
        else:
            n = camera.directions_to_view(obj.vertex_normals)[obj.faces]
        plane = np.concatenate([geo, np.sum(geo * corners[:, 0], axis=1, keepdims=True)], axis=1)
        corners, n, origin = clip_huge_triangles(corners, n, camera)
        positions.append(corners.reshape(-1, 3))
        normals.append(n.reshape(-1, 3))
        planes.append(np.repeat(plane[origin], 3, axis=0))
    return (
        np.concatenate(positions).astype(np.float32),
        np.concatenate(normals).astype(np.float32),
        np.concatenate(planes).astype(np.float32),
    )


class GBufferRenderer:
    """Renders G-buffers on one GL context, keeping one compiled program per channel set."""

    def __init__(self, ctx) -> None:
        self.ctx = ctx
        self._programs: dict[tuple[tuple[str, ...], bool], object] = {}  # (channels, log depth)

    def _program(self, channels: tuple[str, ...], log_depth: bool):
        key = (channels, log_depth)
        if key not in self._programs:
            defines: dict[str, object] = {}
            for location, c in enumerate(channels):
                defines[f"WITH_{c.upper()}"] = None
                defines[f"{c.upper()}_LOCATION"] = location
            if log_depth:
                defines["LOG_DEPTH"] = None
            self._programs[key] = self.ctx.program(
                vertex_shader=load_shader(_HERE / "gbuffer.vert.glsl"),
                fragment_shader=load_shader(_HERE / "gbuffer.frag.glsl", defines),
            )
        return self._programs[key]

    def render(self, scene: Scene, camera: Camera, channels: Iterable[str] = CHANNELS) -> GBuffer:
        ctx = self.ctx
        import moderngl

        channels = _check_channels(channels)
        w, h = camera.resolution
        positions, normals, planes = triangle_soup(scene, camera)
        if len(positions) == 0:
            # every triangle lies wholly outside the view (clip_huge_triangles dropped them all): nothing
            # to draw, and GL refuses an empty vertex buffer. The result is all background, as the
            # reference's is for such a camera (docs/cli.md, "Conventions").
            empty = {c: np.full((h, w, 3) if c in VECTOR_CHANNELS else (h, w), np.nan, np.float32) for c in channels}
            return GBuffer(camera=camera, mask=np.zeros((h, w), bool), time_ms=0.0, **empty)
        prog = self._program(channels, camera.far / camera.near > LOG_DEPTH_ABOVE)
        prog["u_projection"].write(camera.projection_matrix().T.astype("f4").tobytes())
        uniforms = {
            "u_resolution": (float(w), float(h)),
            "u_tan_half_fov": (camera.tan_half_fov_y * camera.aspect, camera.tan_half_fov_y),
            "u_near": camera.near,
            "u_inv_log2_far_over_near": 1.0 / np.log2(camera.far / camera.near),
        }
        for name, value in uniforms.items():
            if name in prog:  # unused uniforms are optimised away by the compiler
                prog[name].value = value
        vbo_p = ctx.buffer(positions.tobytes())
        vbo_n = ctx.buffer(normals.tobytes())
        vbo_plane = ctx.buffer(planes.tobytes())
        content = [(vbo_p, "3f", "in_position")]
        # inputs the compiler optimised away: the normal without view_normal, the plane when the
        # fragment shader needs neither depth nor a normal from it (a mask-only G-buffer with the
        # projective depth test)
        for vbo, layout, name in ((vbo_n, "3f", "in_normal"), (vbo_plane, "4f", "in_plane")):
            if name in prog:
                content.append((vbo, layout, name))
        vao = ctx.vertex_array(prog, content)
        targets = {c: ctx.texture((w, h), 4 if c in VECTOR_CHANNELS else 1, dtype="f4") for c in channels}
        depth = ctx.depth_texture((w, h))
        fbo = ctx.framebuffer(color_attachments=[targets[c] for c in channels], depth_attachment=depth)
        try:
            fbo.use()
            ctx.viewport = (0, 0, w, h)
            ctx.disable(moderngl.CULL_FACE | moderngl.BLEND)
            ctx.enable(moderngl.DEPTH_TEST)
            ctx.depth_func = "<"
            fbo.clear(0.0, 0.0, 0.0, 0.0, depth=1.0)
            t0 = time.perf_counter()
            vao.render(moderngl.TRIANGLES)
            ctx.finish()
            time_ms = (time.perf_counter() - t0) * 1e3
            window_depth = np.frombuffer(depth.read(alignment=1), dtype="f4").reshape(h, w)[::-1]
            mask = window_depth < 1.0
            out: dict[str, np.ndarray] = {}
            for c in channels:
                comps = 4 if c in VECTOR_CHANNELS else 1
                a = np.frombuffer(targets[c].read(alignment=1), dtype="f4").reshape(h, w, comps)[::-1]
                a = a[..., :3].copy() if c in VECTOR_CHANNELS else a[..., 0].copy()
                a[~mask] = np.nan
                out[c] = a
        finally:
            release_gl(ctx, fbo, depth, *targets.values(), vao, vbo_p, vbo_n, vbo_plane)
        return GBuffer(camera=camera, mask=mask, time_ms=time_ms, **out)


def warn_if_empty(g: GBuffer, scene: Scene) -> None:
    """A warning on stderr when a view has no hit pixel (render and preview still write their files)."""
    if not g.mask.any():
        print(
            f"aobench: warning: camera {g.camera.name!r} of scene {scene.name!r} sees no geometry: "
            "every pixel is background",
            file=sys.stderr,
        )


def render_gbuffer(ctx, scene: Scene, camera: Camera, channels: Iterable[str] = CHANNELS) -> GBuffer:
    """One-off G-buffer render (compiles its program; use GBufferRenderer to render many)."""
    return GBufferRenderer(ctx).render(scene, camera, channels)
