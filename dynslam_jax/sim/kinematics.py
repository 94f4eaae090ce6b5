"""Kinematics of the simulator: following polylines (with stops), and wheel odometry with drift,
turn-rate errors and timing faults (:class:`OdometryNoise`, :func:`odometry`); the 3D
simulator's drifting odometry (:func:`drift_odometry`)."""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from ..errors import ConfigError

__all__ = ["OdometryNoise", "follow_path", "along", "travelled", "increments", "odometry", "FINE_DT_S", "LOOKAHEAD_M",
           "OMEGA_REF_RAD_S", "drift_odometry", "rot_z", "pose_matrix"]

LOOKAHEAD_M = 0.3  # headings point at the path this far ahead (smooth turns at corners)
FINE_DT_S = 0.01  # time step of the true trajectory the odometry is integrated on (timing faults)
OMEGA_REF_RAD_S = 1.0  # turn rate at which the slip terms of OdometryNoise have their nominal size


@dataclasses.dataclass(frozen=True)
class OdometryNoise:
    """How the logged laser poses differ from the truth: odometry error per step (a random
    walk plus biases), errors that grow with the turn rate, and laser-odometry timing.

    A step of true length ds (metres) and turn dtheta (radians) over dt seconds, in the robot's
    frame, at turn rate omega = dtheta/dt and r = |omega| / (1 rad/s), is read as

    - ``dx (1 + scale_bias) + N(0, trans_sigma^2 ds)``,
    - ``dy + N(0, trans_sigma^2 ds) + N(0, (lateral_slip r)^2 |dtheta|)``,
    - ``dtheta (1 + turn_scale_bias) + rot_bias ds + N(0, rot_sigma^2 ds + turn_sigma^2 |dtheta|
      + (slip_per_rad r)^2 |dtheta|)``:

    errors grow like the square root of the distance or angle (random) plus linearly (biases);
    a turn of 1 rad at 1 rad/s adds ``slip_per_rad`` of heading noise (std), at 2 rad/s twice that.

    Timing: scans are acquired every ``Sensor.dt_s``; scan k's stamp is its acquisition time
    plus ``time_offset_s`` plus U(-stamp_jitter_s, stamp_jitter_s) (``stamp_jitter_s <
    dt_s / 2`` keeps stamps strictly increasing), and its logged pose is the odometry at that
    stamp: while turning at omega, the logged heading leads the truth by about omega
    time_offset_s. The log's stamps are these stamps.

    With every timing and turn term 0 (the defaults) the odometry is integrated on the scan
    times; otherwise on a fine grid of :data:`FINE_DT_S` and read at the stamps.
    """

    trans_sigma_m_per_sqrt_m: float = 0.01
    rot_sigma_rad_per_sqrt_m: float = 0.005
    turn_sigma_rad_per_sqrt_rad: float = 0.02
    rot_bias_rad_per_m: float = 0.002
    scale_bias: float = 0.0
    turn_scale_bias: float = 0.0  # rotation read as (1 + turn_scale_bias) times the truth
    slip_per_rad: float = 0.0  # heading noise std per sqrt(rad) turned, at 1 rad/s (grows with |omega|)
    lateral_slip_m_per_rad: float = 0.0  # sideways position noise std per sqrt(rad), at 1 rad/s
    time_offset_s: float = 0.0  # a scan is acquired this long before its stamp
    stamp_jitter_s: float = 0.0  # half-width of the uniform error of each stamp

    @property
    def turn_faults(self) -> bool:
        return bool(self.turn_scale_bias or self.slip_per_rad or self.lateral_slip_m_per_rad)

    @property
    def timing_faults(self) -> bool:
        return bool(self.time_offset_s or self.stamp_jitter_s)




def _polyline(path: np.ndarray, loop: bool) -> tuple[np.ndarray, np.ndarray]:
    pts = np.asarray(path, np.float64)
    if loop:
        pts = np.concatenate([pts, pts[:1]])
    seg = np.linalg.norm(np.diff(pts, axis=0), axis=1)
    return pts, np.concatenate([[0.0], np.cumsum(seg)])


def _point_at(pts: np.ndarray, cum: np.ndarray, s: np.ndarray, loop: bool) -> np.ndarray:
    total = cum[-1]
    if loop:
        s = np.mod(s, total)
    else:  # back and forth
        s = np.mod(s, 2 * total)
        s = np.where(s > total, 2 * total - s, s)
    x = np.interp(s, cum, pts[:, 0])
    y = np.interp(s, cum, pts[:, 1])
    return np.stack([x, y], axis=-1)


def follow_path(path: np.ndarray, s: np.ndarray, *, loop: bool) -> tuple[np.ndarray, np.ndarray]:
    """Position (N, 2) and heading (N,) radians at arc lengths ``s`` (N,) along a polyline.

    The heading points at the path ``LOOKAHEAD_M`` further on (so corners turn smoothly);
    on a back-and-forth path it follows the direction of travel.
    """
    pts, cum = _polyline(path, loop)
    here = _point_at(pts, cum, s, loop)
    ahead = _point_at(pts, cum, s + LOOKAHEAD_M, loop)
    if not loop:  # returning legs of a back-and-forth path look the other way
        total = cum[-1]
        back = np.mod(s, 2 * total) > total
        behind = _point_at(pts, cum, s - LOOKAHEAD_M, loop)
        ahead = np.where(back[:, None], behind, ahead)
    step = ahead - here
    return here, np.arctan2(step[:, 1], step[:, 0])


def along(path: np.ndarray, s: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Position (N, 2) and heading (N,) at arc lengths s (N,) of an open polyline, clamped to its
    ends; the heading is the path's own direction (a timetable may run the path backwards)."""
    pts, cum = _polyline(path, False)
    s = np.clip(s, 0.0, cum[-1])
    ahead = _point_at(pts, cum, np.minimum(s + LOOKAHEAD_M, cum[-1]), False)
    behind = _point_at(pts, cum, np.maximum(s - LOOKAHEAD_M, 0.0), False)
    step = ahead - behind
    return _point_at(pts, cum, s, False), np.arctan2(step[:, 1], step[:, 0])


def travelled(t: np.ndarray, speed_mps: float, walk_s: float, stop_s: float, phase_s: float) -> tuple[np.ndarray, np.ndarray]:
    """Arc length moved since time 0 and whether moving, at times t (N,), for a walk/stop cycle."""
    if stop_s <= 0 or not math.isfinite(walk_s):
        return speed_mps * t, np.full(t.shape, speed_mps > 0)
    period = walk_s + stop_s

    def moving_time(tt):
        tt = tt + phase_s
        return np.floor(tt / period) * walk_s + np.minimum(np.mod(tt, period), walk_s)

    s = speed_mps * (moving_time(t) - moving_time(np.zeros_like(t)))
    moving = (np.mod(t + phase_s, period) < walk_s) & (speed_mps > 0)
    return s, moving


def _compose(pose: np.ndarray, inc: np.ndarray) -> np.ndarray:
    c, s = math.cos(pose[2]), math.sin(pose[2])
    return np.array([pose[0] + c * inc[0] - s * inc[1], pose[1] + s * inc[0] + c * inc[1], pose[2] + inc[2]])


def increments(poses: np.ndarray) -> np.ndarray:
    """(N-1, 3) steps (dx, dy, dtheta) between consecutive poses (N, 3), in the earlier frame."""
    d = np.diff(poses[:, :2], axis=0)
    c, s = np.cos(poses[:-1, 2]), np.sin(poses[:-1, 2])
    dth = np.angle(np.exp(1j * np.diff(poses[:, 2])))
    return np.stack([c * d[:, 0] + s * d[:, 1], -s * d[:, 0] + c * d[:, 1], dth], axis=1)


def odometry(true_poses: np.ndarray, noise: OdometryNoise, rng: np.random.Generator,
             times: np.ndarray | None = None) -> np.ndarray:
    """(N, 3) odometry: the true steps read with :class:`OdometryNoise`, integrated from the
    true first pose (so it drifts).

    ``times`` (N,) seconds of the poses are needed for the terms that grow with the turn rate
    (``noise.turn_faults``); the timing terms are applied by :func:`simulate`, not here.
    """
    inc = increments(true_poses)
    ds = np.hypot(inc[:, 0], inc[:, 1])
    z = rng.standard_normal((len(inc), 3))
    read = np.empty_like(inc)
    read[:, 0] = inc[:, 0] * (1 + noise.scale_bias) + noise.trans_sigma_m_per_sqrt_m * np.sqrt(ds) * z[:, 0]
    read[:, 1] = inc[:, 1] + noise.trans_sigma_m_per_sqrt_m * np.sqrt(ds) * z[:, 1]
    rot_sd = np.sqrt(noise.rot_sigma_rad_per_sqrt_m**2 * ds + noise.turn_sigma_rad_per_sqrt_rad**2 * np.abs(inc[:, 2]))
    read[:, 2] = inc[:, 2] + noise.rot_bias_rad_per_m * ds + rot_sd * z[:, 2]
    if noise.turn_faults:
        if times is None or len(times) != len(true_poses):
            raise ConfigError("odometry: turn-rate terms need the times (N,) of the poses")
        turn = np.abs(inc[:, 2])
        rate = turn / np.maximum(np.diff(times), 1e-9) / OMEGA_REF_RAD_S
        z2 = rng.standard_normal((len(inc), 2))
        read[:, 2] += noise.turn_scale_bias * inc[:, 2] + noise.slip_per_rad * rate * np.sqrt(turn) * z2[:, 0]
        read[:, 1] += noise.lateral_slip_m_per_rad * rate * np.sqrt(turn) * z2[:, 1]
    out = np.empty_like(true_poses)
    out[0] = true_poses[0]
    for k in range(len(inc)):
        out[k + 1] = _compose(out[k], read[k])
    return out


# ------------------------------------------------------------------------------ 3D poses


def rot_z(yaw: float) -> np.ndarray:
    """(3, 3) rotation by ``yaw`` radians about z."""
    c, s = math.cos(yaw), math.sin(yaw)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def drift_odometry(poses: np.ndarray, *, scale_error: float = 0.02, yaw_drift_rad_per_m: float = 0.01) -> np.ndarray:
    """(n, 4, 4) odometry: the true relative motions of ``poses`` (n, 4, 4) integrated with
    their horizontal translation (sensor frame x, y) scaled by ``1 + scale_error`` and a yaw
    error of ``yaw_drift_rad_per_m`` per metre travelled (about the sensor's z, after the
    step); z, roll and pitch of each step are true. The first pose is kept."""
    poses = np.asarray(poses, np.float64)
    odom = poses.copy()
    for k in range(1, len(poses)):
        rel = np.linalg.solve(poses[k - 1], poses[k])
        step = float(np.linalg.norm(rel[:3, 3]))
        rel[:2, 3] *= 1.0 + scale_error
        rel[:3, :3] = rot_z(yaw_drift_rad_per_m * step) @ rel[:3, :3]
        odom[k] = odom[k - 1] @ rel
    return odom


def pose_matrix(x: float, y: float, z: float, yaw: float) -> np.ndarray:
    """(4, 4) pose at (x, y, z) metres turned by ``yaw`` radians about z."""
    p = np.eye(4)
    p[:3, :3], p[:3, 3] = rot_z(yaw), (x, y, z)
    return p
