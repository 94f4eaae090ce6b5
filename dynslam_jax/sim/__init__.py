"""Labelled synthetic scenes: scene families (:data:`SCENES`, :func:`make_scene`), the
simulator they share (:func:`simulate`), robot trajectories (:func:`drive`), random buildings
(:mod:`.building`), the ray caster, and the demo scene."""

from .demo import Scene, demo_scene
from .io import log_suffix, write_scene
from .raycast import cast_boxes, cast_circles, cast_segments
from .scenes import SCENES, make_scene, scene_params
from .scene3d import Scene3D, box_scene_3d
from .trajectory import Trajectory, drive
from .world import Mover, OdometryNoise, Sensor, World, odometry, sensor_angles, simulate

__all__ = [
    "Scene", "demo_scene", "cast_circles", "cast_segments", "cast_boxes", "SCENES", "make_scene",
    "scene_params", "simulate", "World", "Mover", "Sensor", "OdometryNoise", "odometry", "write_scene",
    "Scene3D", "box_scene_3d", "Trajectory", "drive", "sensor_angles", "log_suffix",
]
