"""The one log object every stage uses, whatever the file format it came from."""

from __future__ import annotations

import dataclasses

import numpy as np

__all__ = ["LaserLog"]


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
            raise ValueError(f"valid has shape {self.valid.shape}, ranges {self.ranges_m.shape}")
        if self.beam_angles_rad.shape != (n_beams,):
            raise ValueError(f"beam_angles_rad has shape {self.beam_angles_rad.shape}, expected ({n_beams},)")
        if self.laser_poses.shape != (n_scans, 3):
            raise ValueError(f"laser_poses has shape {self.laser_poses.shape}, expected ({n_scans}, 3)")
        if self.stamps.shape != (n_scans,):
            raise ValueError(f"stamps has shape {self.stamps.shape}, expected ({n_scans},)")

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
