"""Mapping with the static beams: ICP odometry (numpy or KISS-ICP), occupancy grid, writers.

Pure array functions except :mod:`.writers`, the one module that writes files.
"""

from .. import se2  # noqa: F401  (mapping's SE(2) functions: dynslam_jax.se2)
from .grid import OccupancyGrid, beam_use, cell_states, map_quality, occupancy_grid, probabilities
from .icp import IcpResult, icp_2d, scan_normals
from .mapper import MapResult, build_map, registration_mask
from .metrics import TrajectoryErrors, align_rigid_2d, associate, error_stats, trajectory_errors
from .odometry import BACKENDS, OdometryResult, kiss_icp_odometry, numpy_icp_odometry

__all__ = [
    "se2", "BACKENDS", "IcpResult", "MapResult", "OccupancyGrid", "OdometryResult", "TrajectoryErrors",
    "align_rigid_2d", "associate", "beam_use", "build_map", "cell_states", "error_stats", "icp_2d",
    "kiss_icp_odometry", "map_quality", "numpy_icp_odometry", "occupancy_grid", "probabilities",
    "registration_mask", "scan_normals", "trajectory_errors",
]
