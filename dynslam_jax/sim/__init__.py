"""Labelled synthetic scenes."""

from .demo import Scene, demo_scene
from .raycast import cast_circles, cast_segments

__all__ = ["Scene", "demo_scene", "cast_circles", "cast_segments"]
