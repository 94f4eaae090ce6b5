"""The simulator's engine: kinematics of paths, odometry with drift, and a labelled laser.

A :class:`World` is static geometry (wall segments, pillars, boxes); :class:`Mover` s are people
(two swinging legs) and cars (oriented boxes) that follow polylines, possibly stopping and
starting; the robot follows a polyline too. :func:`simulate` casts every beam of every scan
in one vectorised call per shape kind and labels it: 1 if the nearest surface it hits belongs
to an object moving at that instant, 0 if it is static (walls, or a mover standing still), -1
if nothing returns (beyond the range, or a dropout). Everything random is drawn from
generators seeded by ``seed``, so a scene is the same every time.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from ..io.text import beam_angles
from ..log import LaserLog
from .demo import Scene
from .raycast import cast_boxes, cast_circles, cast_segments

__all__ = [
    "World", "Mover", "Sensor", "OdometryNoise", "Scene", "simulate", "follow_path",
    "travelled", "odometry", "LEG_RADIUS_M",
]

LEG_RADIUS_M = 0.07  # a leg seen by a laser at knee height
HIP_HALF_WIDTH_M = 0.12  # legs are this far either side of the walking line
STRIDE_M = 1.3  # distance walked per full gait cycle
SWING_M = 0.15  # amplitude of a leg's swing along the walking direction
LOOKAHEAD_M = 0.3  # headings point at the path this far ahead (smooth turns at corners)


@dataclasses.dataclass(frozen=True)
class World:
    """Static geometry, metres: segments (S, 4) x0 y0 x1 y1; pillars (P, 3) x y radius;
    boxes (K, 5) x y heading_rad half_length half_width."""

    segments: np.ndarray
    pillars: np.ndarray = dataclasses.field(default_factory=lambda: np.zeros((0, 3)))
    boxes: np.ndarray = dataclasses.field(default_factory=lambda: np.zeros((0, 5)))


@dataclasses.dataclass(frozen=True)
class Mover:
    """A person or a car following a polyline.

    Attributes:
      kind: 'person' (two legs) or 'car' (a box).
      path: (P, 2) waypoints, metres.
      speed_mps: walking/driving speed while moving.
      start_m: arc length along the path at time 0.
      loop: True: the path is closed (last waypoint joins the first); False: back and forth.
      walk_s, stop_s, phase_s: moves for walk_s, stands for stop_s, repeatedly (stop_s = 0:
        always moving), the cycle shifted by phase_s.
      half_size_m: (half length, half width) of a car.
    """

    kind: str
    path: np.ndarray
    speed_mps: float
    start_m: float = 0.0
    loop: bool = False
    walk_s: float = math.inf
    stop_s: float = 0.0
    phase_s: float = 0.0
    half_size_m: tuple[float, float] = (2.25, 0.9)


@dataclasses.dataclass(frozen=True)
class Sensor:
    """The laser: ``n_beams`` over a half circle (the text log's convention), metres."""

    n_beams: int = 180
    max_range_m: float = 30.0  # surfaces farther than this give no return
    range_noise_m: float = 0.01  # standard deviation of the range noise at zero range
    range_noise_per_m: float = 0.0005  # growth of that standard deviation per metre of range
    dropout: float = 0.005  # probability that a beam returns nothing
    dt_s: float = 0.2  # time between scans


@dataclasses.dataclass(frozen=True)
class OdometryNoise:
    """Odometry error per step, as a random walk plus biases.

    A step of true length ds (metres) and turn dtheta (radians), in the robot's frame, is read
    as ``dx (1 + scale_bias) + N(0, trans_sigma^2 ds)``, ``dy + N(0, trans_sigma^2 ds)``,
    ``dtheta + rot_bias ds + N(0, rot_sigma^2 ds + turn_sigma^2 |dtheta|)``: errors grow like
    the square root of the distance (random) plus linearly (biases).
    """

    trans_sigma_m_per_sqrt_m: float = 0.01
    rot_sigma_rad_per_sqrt_m: float = 0.005
    turn_sigma_rad_per_sqrt_rad: float = 0.02
    rot_bias_rad_per_m: float = 0.002
    scale_bias: float = 0.0


# ------------------------------------------------------------------------------ kinematics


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


def odometry(true_poses: np.ndarray, noise: OdometryNoise, rng: np.random.Generator) -> np.ndarray:
    """(N, 3) odometry: the true steps read with :class:`OdometryNoise`, integrated from the
    true first pose (so it drifts)."""
    inc = increments(true_poses)
    ds = np.hypot(inc[:, 0], inc[:, 1])
    z = rng.standard_normal((len(inc), 3))
    read = np.empty_like(inc)
    read[:, 0] = inc[:, 0] * (1 + noise.scale_bias) + noise.trans_sigma_m_per_sqrt_m * np.sqrt(ds) * z[:, 0]
    read[:, 1] = inc[:, 1] + noise.trans_sigma_m_per_sqrt_m * np.sqrt(ds) * z[:, 1]
    rot_sd = np.sqrt(noise.rot_sigma_rad_per_sqrt_m**2 * ds + noise.turn_sigma_rad_per_sqrt_rad**2 * np.abs(inc[:, 2]))
    read[:, 2] = inc[:, 2] + noise.rot_bias_rad_per_m * ds + rot_sd * z[:, 2]
    out = np.empty_like(true_poses)
    out[0] = true_poses[0]
    for k in range(len(inc)):
        out[k + 1] = _compose(out[k], read[k])
    return out


# ------------------------------------------------------------------------------ the laser


def _mover_states(movers: list[Mover], t: np.ndarray):
    """Leg circles (N, 2P, 2) with their person index, and car boxes (N, C, 2)/(N, C)."""
    legs, leg_owner, cars, car_heading, car_half, moving = [], [], [], [], [], []
    for idx, m in enumerate(movers):
        s, mov = travelled(t, m.speed_mps, m.walk_s, m.stop_s, m.phase_s)
        xy, heading = follow_path(m.path, m.start_m + s, loop=m.loop)
        moving.append(mov)
        if m.kind == "person":
            fwd = np.stack([np.cos(heading), np.sin(heading)], axis=1)
            side = np.stack([-fwd[:, 1], fwd[:, 0]], axis=1)
            swing = SWING_M * np.sin(2 * math.pi * (m.start_m + s) / STRIDE_M)[:, None]
            legs += [xy + HIP_HALF_WIDTH_M * side + swing * fwd, xy - HIP_HALF_WIDTH_M * side - swing * fwd]
            leg_owner += [idx, idx]
        elif m.kind == "car":
            cars.append(xy)
            car_heading.append(heading)
            car_half.append(m.half_size_m)
        else:
            raise ValueError(f"mover kind {m.kind!r}: expected 'person' or 'car'")
    n = len(t)
    legs = np.stack(legs, axis=1) if legs else np.zeros((n, 0, 2))
    car_owner = [i for i, m in enumerate(movers) if m.kind == "car"]
    cars = np.stack(cars, axis=1) if cars else np.zeros((n, 0, 2))
    car_heading = np.stack(car_heading, axis=1) if car_heading else np.zeros((n, 0))
    moving = np.stack(moving, axis=1) if moving else np.zeros((n, 0), bool)
    return (legs, np.array(leg_owner, int), cars, car_heading,
            np.array(car_half, float).reshape(-1, 2), np.array(car_owner, int), moving)


def cast_scene(world: World, movers: list[Mover], poses: np.ndarray, t: np.ndarray, angles: np.ndarray):
    """True range (N, B) of every beam from the true laser poses (N, 3) at times t (N,), and
    whether the surface hit is an object moving at that instant (N, B) bool."""
    n, b = len(poses), len(angles)
    ang = poses[:, 2:3] + angles[None, :]
    dirs = np.stack([np.cos(ang), np.sin(ang)], axis=-1)  # (N, B, 2)
    origins = np.broadcast_to(poses[:, None, :2], (n, b, 2))
    d_static = cast_segments(origins.reshape(-1, 2), dirs.reshape(-1, 2), world.segments).reshape(n, b)
    if len(world.pillars):
        d, _ = cast_circles(origins, dirs, world.pillars[:, :2], world.pillars[:, 2])
        d_static = np.minimum(d_static, d)
    if len(world.boxes):
        d, _ = cast_boxes(origins, dirs, world.boxes[:, :2], world.boxes[:, 2], world.boxes[:, 3:5])
        d_static = np.minimum(d_static, d)
    legs, leg_owner, cars, car_heading, car_half, car_owner, moving = _mover_states(movers, t)
    # A walker does not walk through the robot: a leg around the laser is not seen.
    inside = np.linalg.norm(legs - poses[:, None, :2], axis=-1) < LEG_RADIUS_M + 0.05
    legs = np.where(inside[..., None], 1e9, legs)
    d_leg, which_leg = cast_circles(origins, dirs, legs, np.full(legs.shape[1], LEG_RADIUS_M))
    d_car, which_car = cast_boxes(origins, dirs, cars, car_heading, car_half)
    rows = np.arange(n)[:, None]
    leg_moving = moving[rows, leg_owner[np.maximum(which_leg, 0)]] if len(leg_owner) else np.zeros((n, b), bool)
    car_moving = moving[rows, car_owner[np.maximum(which_car, 0)]] if len(car_owner) else np.zeros((n, b), bool)
    dist = np.minimum(d_static, np.minimum(d_leg, d_car))
    hit_leg = (d_leg <= d_car) & (d_leg < d_static)
    hit_car = (d_car < d_leg) & (d_car < d_static)
    dyn = (hit_leg & leg_moving & (which_leg >= 0)) | (hit_car & car_moving & (which_car >= 0))
    return dist, dyn


def simulate(
    world: World,
    movers: list[Mover],
    robot_path: np.ndarray,
    *,
    robot_speed_mps: float,
    n_scans: int,
    seed: int,
    sensor: Sensor = Sensor(),
    odom: OdometryNoise = OdometryNoise(),
    robot_start_m: float = 0.0,
    robot_loop: bool = False,
    source: str = "<simulated>",
) -> Scene:
    """Drive the robot along ``robot_path`` and record a labelled laser log.

    Returns a :class:`Scene`: the log (odometry poses, noisy ranges; no-return beams invalid),
    the truth (N, B) int8 (1 moving object, 0 static, -1 no return) and the true laser poses.
    """
    rng = np.random.default_rng(np.random.SeedSequence([seed, 0x51]))
    t = np.arange(n_scans) * sensor.dt_s
    xy, heading = follow_path(robot_path, robot_start_m + robot_speed_mps * t, loop=robot_loop)
    true = np.concatenate([xy, heading[:, None]], axis=1)
    true[:, 2] = np.unwrap(true[:, 2])
    angles = beam_angles(sensor.n_beams)
    dist, dyn = cast_scene(world, movers, true, t, angles)
    hit = np.isfinite(dist) & (dist < sensor.max_range_m)
    hit &= rng.random(dist.shape) >= sensor.dropout
    sd = sensor.range_noise_m + sensor.range_noise_per_m * np.where(hit, dist, 0.0)
    noisy = np.where(hit, dist + sd * rng.standard_normal(dist.shape), 0.0)
    noisy = np.clip(noisy, 0.02, sensor.max_range_m - 1e-3)
    ranges = np.where(hit, noisy, sensor.max_range_m + 1.0).astype(np.float32)
    truth = np.where(hit, dyn.astype(np.int8), np.int8(-1)).astype(np.int8)
    odo = odometry(true, odom, rng)
    log = LaserLog(ranges_m=ranges, valid=hit, beam_angles_rad=angles, laser_poses=odo, stamps=t.copy(), source=source)
    return Scene(log, truth, true)
