"""The scene in Mitsuba 3: view-space meshes, a sensor matched to the rasterizer (scene.py), and the
primary rays and hits through pixel centres that everything traced in Mitsuba starts from (hits.py)."""

from aobench.mitsuba.hits import facing_normals, pixel_centre_hits, primary_hits
from aobench.mitsuba.scene import mitsuba_scene, sensor_dict

__all__ = ["facing_normals", "mitsuba_scene", "pixel_centre_hits", "primary_hits", "sensor_dict"]
