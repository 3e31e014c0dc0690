"""The pixel-aligned G-buffer rasterized with moderngl: view depth, view normals, hit mask."""

from aobench.gbuffer.raster import CHANNELS, GBuffer, GBufferRenderer, read_only, render_gbuffer

__all__ = ["CHANNELS", "GBuffer", "GBufferRenderer", "read_only", "render_gbuffer"]
