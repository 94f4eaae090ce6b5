"""Labelled synthetic scenes: scene families (:data:`SCENES`, :func:`make_scene`), the
simulator they share (:func:`simulate`), robot trajectories (:func:`drive`), random buildings
(:mod:`.building`; routes, people and changes between visits: :mod:`.visits`; halls: :mod:`.hall`; the families where the two truths part: :mod:`.changing`), the ray caster, the demo scene, and the labelled 3D ring-lidar simulator
(:func:`ring_scene`, :data:`FAMILIES_3D`)."""

from .demo import Scene, demo_scene
from .io import log_suffix, write_scene
from .lidar3d import (FAMILIES_3D, SURFACES, RingWorld, RingScene, RingSensor, beam_directions, cast_cylinders,
                      cast_planes, cast_solid_boxes, drift_odometry, ring_scene, ring_sensor, write_ring_scene_mcap)
from .raycast import cast_boxes, cast_circles, cast_segments
from .scenes import SCENES, make_scene, scene_params
from . import changing as _changing  # noqa: F401,E402  (registers revisit, revisit_static, parking after the others)
from .scene3d import Scene3D, box_scene_3d
from .trajectory import Trajectory, drive
from .world import Mover, OdometryNoise, Sensor, World, odometry, recording, sensor_angles, simulate

__all__ = [
    "Scene", "demo_scene", "cast_circles", "cast_segments", "cast_boxes", "SCENES", "make_scene",
    "scene_params", "simulate", "recording", "World", "Mover", "Sensor", "OdometryNoise", "odometry", "write_scene",
    "Scene3D", "box_scene_3d", "Trajectory", "drive", "sensor_angles", "log_suffix",
    "RingSensor", "RingScene", "RingWorld", "SURFACES", "FAMILIES_3D", "ring_sensor", "ring_scene",
    "beam_directions", "cast_planes", "cast_solid_boxes", "cast_cylinders", "drift_odometry", "write_ring_scene_mcap",
]
