"""The one log object every stage uses, whatever the file format it came from."""

from __future__ import annotations

import dataclasses
from typing import NamedTuple

import numpy as np
from .errors import InputError

__all__ = ["LaserLog", "CloudLog", "RangeImages"]


@dataclasses.dataclass(frozen=True)
class LaserLog:
    """A 2D laser log in SI units.

    Attributes:
      ranges_m: (n_scans, n_beams) float32 ranges in metres; entries where ``valid`` is False
        hold the raw reading (no return) and must not be used.
      valid: (n_scans, n_beams) bool, True where the beam returned.
      beam_angles_rad: (n_beams,) float64 beam directions in the laser frame, radians.
      laser_poses: (n_scans, 3) float64 laser pose (x_m, y_m, theta_rad) in the odometry frame.
      stamps: (n_scans,) float64 strictly increasing time stamps (seconds, or sequence numbers
        for logs that have no clock).
      source: where the log came from (a path or a description), for messages.
    """

    ranges_m: np.ndarray
    valid: np.ndarray
    beam_angles_rad: np.ndarray
    laser_poses: np.ndarray
    stamps: np.ndarray
    source: str = "<memory>"

    def __post_init__(self) -> None:
        n_scans, n_beams = self.ranges_m.shape
        if self.valid.shape != (n_scans, n_beams):
            raise InputError(f"valid has shape {self.valid.shape}, ranges {self.ranges_m.shape}")
        if self.beam_angles_rad.shape != (n_beams,):
            raise InputError(f"beam_angles_rad has shape {self.beam_angles_rad.shape}, expected ({n_beams},)")
        if self.laser_poses.shape != (n_scans, 3):
            raise InputError(f"laser_poses has shape {self.laser_poses.shape}, expected ({n_scans}, 3)")
        if self.stamps.shape != (n_scans,):
            raise InputError(f"stamps has shape {self.stamps.shape}, expected ({n_scans},)")

    @property
    def n_scans(self) -> int:
        return self.ranges_m.shape[0]

    @property
    def n_beams(self) -> int:
        return self.ranges_m.shape[1]

    def endpoints_world(self) -> np.ndarray:
        """(n_scans, n_beams, 2) float64 beam endpoints in the odometry frame, metres.

        Invalid beams give NaN so that they cannot be used by accident.
        """
        x, y, th = (self.laser_poses[:, i : i + 1] for i in range(3))
        ang = th + self.beam_angles_rad[None, :]
        r = np.where(self.valid, self.ranges_m.astype(np.float64), np.nan)
        return np.stack([x + r * np.cos(ang), y + r * np.sin(ang)], axis=-1)

    def slice(self, start: int, stop: int) -> "LaserLog":
        """Scans ``start:stop`` as a new log (views where possible)."""
        s = slice(start, stop)
        return dataclasses.replace(
            self,
            ranges_m=self.ranges_m[s],
            valid=self.valid[s],
            laser_poses=self.laser_poses[s],
            stamps=self.stamps[s],
        )


class RangeImages(NamedTuple):
    """Every scan of a cloud log as a ring x azimuth image of its returns, with local surfaces.

    ``cells[k, i, j]`` holds the nearest return of scan k in ring i, azimuth column j
    (column j at azimuth -pi + 2 pi j / W): x, y, z in the sensor frame (metres); the unit
    normal of the surface through its 3 x 3 image neighbourhood (0 where it has none); the
    reach, the distance to its farthest neighbour in that patch (metres: how far the plane
    stands for the surface); and its kind, 0 no return, 1 a point, 2 a point on a plane.
    """

    cells: np.ndarray  # (n_scans, H, W, 8) float32
    elevations_rad: np.ndarray  # (H,) float64 ring elevations, ascending

    @property
    def shape(self) -> tuple[int, int]:
        return self.cells.shape[1], self.cells.shape[2]


@dataclasses.dataclass(frozen=True)
class CloudLog:
    """A 3D point-cloud log in SI units, downsampled to a fixed number of points per scan.

    Attributes:
      points_m: (n_scans, n_points, 3) float32 points in the sensor frame, metres. The first
        ``n_players`` of each scan are its players (the points that get labels); all of them
        are association candidates when the scan is a companion of another.
      valid: (n_scans, n_points) bool, False for padding (a scan with fewer points).
      poses: (n_scans, 4, 4) float64 sensor poses in the odometry frame.
      stamps: (n_scans,) float64 strictly increasing time stamps, seconds.
      n_players: players per scan (<= n_points).
      pose_source: where the poses came from ('odometry', 'tf', 'kiss-icp', ...).
      source: where the log came from, for messages.
      images: the full clouds as :class:`RangeImages` (what the projective association
        measures the players against), or None (only the nearest-point association).
    """

    points_m: np.ndarray
    valid: np.ndarray
    poses: np.ndarray
    stamps: np.ndarray
    n_players: int
    pose_source: str = "given"
    source: str = "<memory>"
    images: RangeImages | None = None

    def __post_init__(self) -> None:
        n_scans, n_points, dim = self.points_m.shape
        if dim != 3:
            raise InputError(f"points_m has shape {self.points_m.shape}, expected (n_scans, n_points, 3)")
        if self.valid.shape != (n_scans, n_points):
            raise InputError(f"valid has shape {self.valid.shape}, expected ({n_scans}, {n_points})")
        if self.poses.shape != (n_scans, 4, 4):
            raise InputError(f"poses has shape {self.poses.shape}, expected ({n_scans}, 4, 4)")
        if self.stamps.shape != (n_scans,):
            raise InputError(f"stamps has shape {self.stamps.shape}, expected ({n_scans},)")
        if not 1 <= self.n_players <= n_points:
            raise InputError(f"n_players={self.n_players} must lie in [1, {n_points}]")
        if self.images is not None and (self.images.cells.ndim != 4 or self.images.cells.shape[0] != n_scans
                                        or self.images.cells.shape[3] != 8
                                        or self.images.elevations_rad.shape != self.images.cells.shape[1:2]):
            raise InputError(f"images: cells {self.images.cells.shape}, elevations {self.images.elevations_rad.shape}; "
                             f"expected ({n_scans}, H, W, 8) and (H,)")

    @property
    def n_scans(self) -> int:
        return self.points_m.shape[0]

    def players(self) -> tuple[np.ndarray, np.ndarray]:
        """(n_scans, n_players, 3) player points (sensor frame) and their (n_scans, n_players) validity."""
        return self.points_m[:, : self.n_players], self.valid[:, : self.n_players]
