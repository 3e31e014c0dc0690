"""Scenes: the YAML format, procedural shapes, mesh files and cameras."""

from aobench.scene.camera import Camera, look_at
from aobench.scene.loader import Mesh, Scene, load_scene, parse_yaml, scene_from_dict

__all__ = ["Camera", "Mesh", "Scene", "load_scene", "look_at", "parse_yaml", "scene_from_dict"]
