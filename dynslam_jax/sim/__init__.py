"""Labelled synthetic scenes."""

from .demo import Scene, demo_scene
from .raycast import cast_circles, cast_segments
from .scene3d import Scene3D, box_scene_3d, cast_boxes

__all__ = ["Scene", "demo_scene", "cast_circles", "cast_segments", "Scene3D", "box_scene_3d", "cast_boxes"]
