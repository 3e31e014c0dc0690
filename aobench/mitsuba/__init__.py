"""The scene in Mitsuba 3: view-space meshes, a sensor matched to the rasterizer, primary hits."""

from aobench.mitsuba.scene import mitsuba_scene, primary_hits, sensor_dict

__all__ = ["mitsuba_scene", "primary_hits", "sensor_dict"]
