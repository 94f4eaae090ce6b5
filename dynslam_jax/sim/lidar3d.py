"""A labelled 3D ring-lidar simulator: a spinning multi-ring lidar driving through a room, a
hall or a street while walkers, a standing person and cars move.

Every return carries three labels: ``truth`` (on an object moving at that instant),
``transient`` (on an object that is not a permanent part of the world) and ``surface`` (an index
into :data:`SURFACES`). Scene families (:data:`FAMILIES_3D`) draw their layout from one
``np.random.default_rng(seed)``, so a scene is a pure function of its family, seed and options.

Ray casting is vectorised numpy, all rays of a scan at once (no motion distortion within a
scan): horizontal planes, solid axis-aligned boxes (slab method), vertical finite cylinders
(side and top cap) and wedge-shaped ramps; the nearest hit wins and gives the labels.

Frames: world x, y horizontal, z up, the floor (or ground) at z = 0. The sensor frame is x
forward, z up; azimuth ``-pi + 2 pi j / azimuths`` of column j, counter-clockwise from x.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Callable, NamedTuple

import numpy as np

from ..errors import ConfigError
from .kinematics import drift_odometry, pose_matrix
from .raycast3d import cast_cylinders, cast_planes, cast_ramps, cast_solid_boxes

__all__ = [
    "SURFACES", "FAMILIES_3D", "RingSensor", "RingScene", "RingWorld", "ring_sensor", "ring_scene",
    "beam_directions", "cast_planes", "cast_solid_boxes", "cast_cylinders", "drift_odometry",
    "write_ring_scene_mcap",
]

SURFACES: tuple[str, ...] = ("floor", "ceiling", "wall", "object", "walker", "standing", "car")
FLOOR, CEILING, WALL, OBJECT, WALKER, STANDING, CAR = range(len(SURFACES))
MOVING_MPS = 0.05  # an object faster than this (m/s) counts as moving (truth 1)
_WALKER_TOP_M = 2.0  # obstacles reaching below this height block walkers
_CHUNK = 8192  # rays cast together: larger temporaries fall out of the caches (3x slower at 32 rings)


# ------------------------------------------------------------------------------ sensor


class RingSensor(NamedTuple):
    """A spinning multi-ring lidar."""

    elevations_rad: np.ndarray  # (rings,) beam elevations, ascending, rad
    azimuths: int  # columns per revolution
    range_noise_m: float = 0.02  # Gaussian range noise (sigma) along the ray, m
    max_range_m: float = 100.0  # beams without a hit this close return nothing, m
    mount_height_m: float = 0.7  # sensor height above the floor or ground, m


def ring_sensor(rings: int = 16) -> RingSensor:
    """A lidar like a common model with ``rings`` rings.

    16: Velodyne VLP-16 (-15..+15 deg, 2 deg apart, 900 azimuths = 0.4 deg); 32: Velodyne
    HDL-32E (-30.67..+10.67 deg, 32 evenly spaced, 1024 azimuths); 64: Ouster OS1-64 like
    (-22.5..+22.5 deg, 64 evenly spaced, 1024 azimuths).

    Raises:
      ConfigError: for another number of rings.
    """
    tables = {16: (-15.0, 15.0, 900), 32: (-30.67, 10.67, 1024), 64: (-22.5, 22.5, 1024)}
    if rings not in tables:
        raise ConfigError(f"ring_sensor: rings must be one of {sorted(tables)}, not {rings}")
    lo, hi, az = tables[rings]
    return RingSensor(np.deg2rad(np.linspace(lo, hi, rings)), az)


def beam_directions(sensor: RingSensor) -> np.ndarray:
    """(rings * azimuths, 3) unit beam directions in the sensor frame, ring-major (ring 0
    first, azimuth ascending from -pi within a ring)."""
    az = -math.pi + 2 * math.pi * np.arange(sensor.azimuths) / sensor.azimuths
    e, a = np.meshgrid(np.asarray(sensor.elevations_rad, np.float64), az, indexing="ij")
    return np.stack([np.cos(e) * np.cos(a), np.cos(e) * np.sin(a), np.sin(e)], axis=-1).reshape(-1, 3)


# ------------------------------------------------------------------------------ scenes


class RingScene(NamedTuple):
    """A labelled ring-lidar log (:func:`ring_scene`)."""

    clouds: list  # per scan (m_k, 3) float32 points in the sensor frame, m; beams that returned, ring-major
    rings: list  # per scan (m_k,) uint16 ring index of each point
    truth: list  # per scan (m_k,) int8: 1 on an object moving at that instant (> MOVING_MPS), else 0
    transient: list  # per scan (m_k,) int8: 1 on an object that is not a permanent part of the world
    surface: list  # per scan (m_k,) int8 index into SURFACES
    poses: np.ndarray  # (n_scans, 4, 4) true sensor poses, world frame
    odom: np.ndarray  # (n_scans, 4, 4) odometry poses with drift; odom[0] == poses[0]
    stamps: np.ndarray  # (n_scans,) s
    sensor: RingSensor


class RingWorld(NamedTuple):
    """A family builder's world: static geometry, movers sampled at the scan times, sensor poses.

    Static and moving cylinders stand on z = 0; moving boxes (cars) too. Every mover is
    transient; it is moving (truth 1) at scan k where its speed exceeds :data:`MOVING_MPS`.
    """

    poses: np.ndarray  # (n, 4, 4) true sensor poses
    plane_z: np.ndarray  # (P,) heights of infinite horizontal planes, m
    plane_code: np.ndarray  # (P,) their surface codes
    box_lo: np.ndarray  # (B, 3) static solid boxes, lower corners, m
    box_hi: np.ndarray  # (B, 3) upper corners, m
    box_code: np.ndarray  # (B,) surface codes
    cyl_xy: np.ndarray  # (C, 2) static vertical cylinders, axis positions, m
    cyl_r: np.ndarray  # (C,) radii, m
    cyl_h: np.ndarray  # (C,) heights, m
    cyl_code: np.ndarray  # (C,) surface codes
    ramps: np.ndarray  # (Q, 5) wedges (x_low, x_high, y0, y1, height_m): z = 0 at x_low rising to x_high
    walker_xy: np.ndarray  # (n, W, 2) moving cylinders (walkers, standing people) per scan, m
    walker_r: np.ndarray  # (W,) radii, m
    walker_h: np.ndarray  # (W,) heights, m
    walker_code: np.ndarray  # (W,) WALKER or STANDING
    walker_speed: np.ndarray  # (n, W) m/s
    car_xy: np.ndarray  # (n, V, 2) moving boxes (cars), footprint centres per scan, m
    car_size: np.ndarray  # (V, 3) lengths along x, y, z, m
    car_speed: np.ndarray  # (n, V) m/s


def _cast_scan(origin: np.ndarray, dirs: np.ndarray, lay: RingWorld, k: int, *,
               max_dist: float = np.inf) -> tuple[np.ndarray, ...]:
    """(R,) distance, surface code, truth and transient of rays ``dirs`` (world frame) from
    ``origin`` at scan ``k`` of ``lay`` (boxes farther than ``max_dist`` skipped)."""
    n = len(dirs)
    z0 = np.zeros(n, np.int8)
    results = []  # (dist, code, truth, transient)

    d, i = cast_planes(origin, dirs, lay.plane_z)
    results.append((d, lay.plane_code[np.maximum(i, 0)], z0, z0))

    car_xy, size = lay.car_xy[k], lay.car_size
    car_lo = np.c_[car_xy - size[:, :2] / 2, np.zeros(len(size))]
    lo = np.concatenate([lay.box_lo, car_lo])
    hi = np.concatenate([lay.box_hi, car_lo + size])
    n_static = len(lay.box_lo)
    code = np.concatenate([lay.box_code, np.full(len(size), CAR)]).astype(np.int8)
    truth = np.concatenate([np.zeros(n_static), lay.car_speed[k] > MOVING_MPS]).astype(np.int8)
    trans = np.concatenate([np.zeros(n_static), np.ones(len(size))]).astype(np.int8)
    d, i = cast_solid_boxes(origin, dirs, lo, hi, max_dist=max_dist)
    j = np.maximum(i, 0)
    results.append((d, code[j], truth[j], trans[j]))

    n_static = len(lay.cyl_xy)
    centres = np.concatenate([lay.cyl_xy, lay.walker_xy[k]])
    radii = np.concatenate([lay.cyl_r, lay.walker_r])
    heights = np.concatenate([lay.cyl_h, lay.walker_h])
    code = np.concatenate([lay.cyl_code, lay.walker_code]).astype(np.int8)
    truth = np.concatenate([np.zeros(n_static), lay.walker_speed[k] > MOVING_MPS]).astype(np.int8)
    trans = np.concatenate([np.zeros(n_static), np.ones(len(lay.walker_r))]).astype(np.int8)
    d, i = cast_cylinders(origin, dirs, centres, radii, heights)
    j = np.maximum(i, 0)
    results.append((d, code[j], truth[j], trans[j]))

    d, _, on_slope = cast_ramps(origin, dirs, lay.ramps)
    results.append((d, np.where(on_slope, FLOOR, OBJECT).astype(np.int8), z0, z0))

    dist = np.stack([r[0] for r in results])
    g = np.argmin(dist, axis=0)
    pick = lambda m: np.stack([r[m] for r in results])[g, np.arange(n)]  # noqa: E731
    return dist[g, np.arange(n)], pick(1), pick(2), pick(3)


# ------------------------------------------------------------------------------ layout helpers


def _closed_spline(points: np.ndarray, per_segment: int = 60) -> np.ndarray:
    """(m * per_segment, 2) samples of the closed centripetal Catmull-Rom spline through
    ``points`` (m, 2)."""
    p = np.asarray(points, np.float64)
    m = len(p)
    u = np.arange(per_segment) / per_segment
    out = []
    for i in range(m):
        p0, p1, p2, p3 = p[i - 1], p[i], p[(i + 1) % m], p[(i + 2) % m]
        t0 = 0.0
        t1 = t0 + np.linalg.norm(p1 - p0) ** 0.5
        t2 = t1 + np.linalg.norm(p2 - p1) ** 0.5
        t3 = t2 + np.linalg.norm(p3 - p2) ** 0.5
        t = (t1 + u * (t2 - t1))[:, None]
        a1 = ((t1 - t) * p0 + (t - t0) * p1) / (t1 - t0)
        a2 = ((t2 - t) * p1 + (t - t1) * p2) / (t2 - t1)
        a3 = ((t3 - t) * p2 + (t - t2) * p3) / (t3 - t2)
        b1 = ((t2 - t) * a1 + (t - t0) * a2) / (t2 - t0)
        b2 = ((t3 - t) * a2 + (t - t1) * a3) / (t3 - t1)
        out.append(((t2 - t) * b1 + (t - t1) * b2) / (t2 - t1))
    return np.concatenate(out)


def _follow_loop(curve: np.ndarray, s: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Positions (n, 2) and headings (n,) at arc lengths ``s`` (n,) along the closed ``curve``
    (N, 2), wrapping round."""
    closed = np.vstack([curve, curve[:1]])
    arc = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(closed, axis=0), axis=1))])
    s = np.mod(s, arc[-1])
    tangent = np.roll(curve, -1, axis=0) - np.roll(curve, 1, axis=0)
    yaw = np.unwrap(np.arctan2(tangent[:, 1], tangent[:, 0])[np.r_[np.arange(len(curve)), 0]])
    xy = np.c_[np.interp(s, arc, closed[:, 0]), np.interp(s, arc, closed[:, 1])]
    return xy, np.interp(s, arc, yaw)


class _Obstacles(NamedTuple):
    lo: np.ndarray  # (K, 2) footprints of boxes a walker would bump into
    hi: np.ndarray
    c: np.ndarray  # (C, 2) cylinders
    r: np.ndarray


def _clearance(p: np.ndarray, obs: _Obstacles) -> np.ndarray:
    """(P,) distance (m, 0 inside) from points p (P, 2) to the nearest obstacle footprint."""
    p = np.atleast_2d(p)
    out = np.full(len(p), np.inf)
    if len(obs.lo):
        gap = np.maximum(np.maximum(obs.lo[None] - p[:, None], p[:, None] - obs.hi[None]), 0.0)
        out = np.minimum(out, np.linalg.norm(gap, axis=2).min(axis=1))
    if len(obs.c):
        d = np.linalg.norm(p[:, None] - obs.c[None], axis=2) - obs.r[None]
        out = np.minimum(out, np.maximum(d, 0.0).min(axis=1))
    return out


def _path_distance(p: np.ndarray, path: np.ndarray) -> np.ndarray:
    """(P,) distance from points p (P, 2) to the nearest of the sensor positions path (N, 2)."""
    return np.linalg.norm(np.atleast_2d(p)[:, None] - path[None], axis=2).min(axis=1)


def _walk(rng: np.random.Generator, start: np.ndarray, stamps: np.ndarray, speed: float,
          pick_next: Callable[[np.ndarray, float, float], np.ndarray], *, wait_s: float = 0.0,
          pause_prob: float = 0.3) -> tuple[np.ndarray, np.ndarray]:
    """Positions (n, 2) and speeds (n,) at ``stamps`` of a walk from ``start``: still for
    ``wait_s``, then straight legs at ``speed`` to the points ``pick_next(point, time_s,
    speed)`` gives, each followed by a pause (0.5-2 s) with probability ``pause_prob``."""
    times, points = [0.0], [np.asarray(start, np.float64)]
    if wait_s > 0:
        times.append(wait_s), points.append(points[-1])
    end = float(stamps[-1]) + 1.0
    while times[-1] < end:
        nxt = pick_next(points[-1], times[-1], speed)
        length = float(np.linalg.norm(nxt - points[-1]))
        times.append(times[-1] + (length / speed if length > 1e-6 else 1.0)), points.append(nxt)  # stuck: wait
        if rng.random() < pause_prob:
            times.append(times[-1] + rng.uniform(0.5, 2.0)), points.append(nxt)
    times_a, pts = np.asarray(times), np.asarray(points)
    xy = np.c_[np.interp(stamps, times_a, pts[:, 0]), np.interp(stamps, times_a, pts[:, 1])]
    leg = np.clip(np.searchsorted(times_a, stamps, side="right") - 1, 0, len(times_a) - 2)
    v = np.linalg.norm(pts[leg + 1] - pts[leg], axis=1) / np.maximum(times_a[leg + 1] - times_a[leg], 1e-9)
    return xy, v


def _room_walls(lx: float, ly: float, h: float, thick: float = 0.5) -> tuple[np.ndarray, np.ndarray]:
    lo = np.array([[-thick, -thick, 0], [lx, -thick, 0], [-thick, -thick, 0], [-thick, ly, 0]], np.float64)
    hi = np.array([[0, ly + thick, h], [lx + thick, ly + thick, h], [lx + thick, 0, h], [lx + thick, ly + thick, h]], np.float64)
    return lo, hi


def _empty_movers(n: int) -> dict:
    return {"walker_xy": np.zeros((n, 0, 2)), "walker_r": np.zeros(0), "walker_h": np.zeros(0),
            "walker_code": np.zeros(0, np.int8), "walker_speed": np.zeros((n, 0)),
            "car_xy": np.zeros((n, 0, 2)), "car_size": np.zeros((0, 3)), "car_speed": np.zeros((n, 0))}


def _indoor(rng: np.random.Generator, stamps: np.ndarray, sensor: RingSensor, *, size: tuple[float, float, float],
            walls: tuple[np.ndarray, np.ndarray], waypoints: np.ndarray, speed_mps: float,
            n_furniture: int, n_pillars: int, n_walkers: int, ramp: bool = False) -> RingWorld:
    """A room of ``size`` (x, y, z) m over [0, x] x [0, y] with wall boxes ``walls``
    (lo, hi), the sensor looping along the closed spline through ``waypoints``; furniture,
    pillars (and a ramp) placed off the path, walkers and one standing person."""
    lx, ly, h = size
    n = len(stamps)
    curve = _closed_spline(waypoints)
    s0 = rng.uniform(0, 1) * 1e4
    direction = rng.choice([-1.0, 1.0])
    xy, yaw = _follow_loop(curve if direction > 0 else curve[::-1], s0 + speed_mps * stamps)
    poses = np.stack([pose_matrix(x, y, sensor.mount_height_m, a) for (x, y), a in zip(xy, yaw)])
    box_lo, box_hi = [walls[0]], [walls[1]]
    box_code = [np.full(len(walls[0]), WALL)]

    def obstacles(extra_lo=(), extra_hi=(), c=(), r=()):
        lo, hi = np.concatenate([*box_lo, *extra_lo]), np.concatenate([*box_hi, *extra_hi])
        low = lo[:, 2] < _WALKER_TOP_M
        return _Obstacles(lo[low, :2], hi[low, :2], np.asarray(c, np.float64).reshape(-1, 2), np.asarray(r, np.float64))

    obs = obstacles()
    furn_lo, furn_hi = [], []
    for _ in range(n_furniture):
        for _try in range(50):
            dims = rng.uniform([0.5, 0.5, 0.5], [2.0, 2.0, 2.0])
            corner = np.r_[rng.uniform([0.1, 0.1], [lx - dims[0] - 0.1, ly - dims[1] - 0.1]), 0.0]
            mid = corner[:2] + dims[:2] / 2
            fp = _Obstacles(corner[None, :2], corner[None, :2] + dims[None, :2], np.zeros((0, 2)), np.zeros(0))
            if (_clearance(curve, fp).min() > 1.0 and _clearance(mid, obs)[0] > dims[:2].max() / 2 + 0.3):
                furn_lo.append(corner), furn_hi.append(corner + dims)
                box_lo.append(corner[None]), box_hi.append((corner + dims)[None])
                obs = obstacles()
                break
    box_code.append(np.full(len(furn_lo), OBJECT))
    cyl_xy, cyl_r = [], []
    for _ in range(n_pillars):
        for _try in range(50):
            r = rng.uniform(0.2, 0.4)
            c = rng.uniform([r + 0.2, r + 0.2], [lx - r - 0.2, ly - r - 0.2])
            if _path_distance(c, curve)[0] > r + 1.0 and _clearance(c, obstacles(c=cyl_xy, r=cyl_r))[0] > r + 0.8:
                cyl_xy.append(c), cyl_r.append(r)
                break
    ramps = np.zeros((0, 5))
    if ramp:
        for _try in range(300):
            length, width, rise = rng.uniform(3.0, 6.0), rng.uniform(2.0, 3.0), rng.uniform(0.4, 0.8)
            corner = rng.uniform([0.5, 0.5], [lx - length - 0.5, ly - width - 0.5])
            fp = _Obstacles(corner[None], (corner + [length, width])[None], np.zeros((0, 2)), np.zeros(0))
            mid_gap = _clearance(corner + [length / 2, width / 2], obstacles(c=cyl_xy, r=cyl_r))[0]
            if _clearance(curve, fp).min() > 1.5 and mid_gap > max(length, width) / 2 + 0.5:
                x_low, x_high = (corner[0], corner[0] + length) if rng.random() < 0.5 else (corner[0] + length, corner[0])
                ramps = np.array([[x_low, x_high, corner[1], corner[1] + width, rise]])
                break
    ramp_lo = [np.c_[np.minimum(ramps[:, 0], ramps[:, 1]), ramps[:, 2], np.zeros(len(ramps))]]
    ramp_hi = [np.c_[np.maximum(ramps[:, 0], ramps[:, 1]), ramps[:, 3], ramps[:, 4]]]
    obs = obstacles(ramp_lo, ramp_hi, c=cyl_xy, r=cyl_r)

    def free_point(radius: float, near: np.ndarray | None = None) -> np.ndarray:
        for _try in range(200):
            if near is None:
                p = rng.uniform([0.5, 0.5], [lx - 0.5, ly - 0.5])
            else:
                ang, dist = rng.uniform(-np.pi, np.pi), rng.uniform(2.0, 5.0)
                p = near + dist * np.array([np.cos(ang), np.sin(ang)])
            if _clearance(p, obs)[0] > radius + 0.1 and _path_distance(p, curve)[0] > 1.5:
                return p
        return p

    def picker(radius: float):
        """Legs to free points, clear of obstacles and of the sensor while it passes."""
        def pick(p: np.ndarray, t0: float, speed: float) -> np.ndarray:
            best, best_gap = p, -np.inf
            for _try in range(60):
                q = free_point(radius)
                length = float(np.linalg.norm(q - p))
                u = np.linspace(0, 1, max(int(length / 0.25), 2))[:, None]
                if length < 2.0 or _clearance(p + u * (q - p), obs).min() <= radius + 0.05:
                    continue
                t = np.arange(t0, min(t0 + length / speed, float(stamps[-1])) + 1e-9, 0.05)
                gap = np.inf
                if len(t):
                    walker = p + np.clip((t - t0) * speed / length, 0, 1)[:, None] * (q - p)
                    sensor_xy = np.c_[np.interp(t, stamps, xy[:, 0]), np.interp(t, stamps, xy[:, 1])]
                    gap = float(np.linalg.norm(walker - sensor_xy, axis=1).min()) - radius
                if gap > 0.8:
                    return q
                if gap > best_gap:
                    best, best_gap = q, gap
            return best
        return pick

    movers = _empty_movers(n)
    duration = float(stamps[-1] + (stamps[1] - stamps[0] if n > 1 else 0.1))
    w_xy, w_v, w_r, w_h, w_code = [], [], [], [], []
    for i in range(n_walkers + 1):
        r, height = rng.uniform(0.2, 0.3), rng.uniform(1.6, 1.9)
        if i < n_walkers:
            xy_w, v_w = _walk(rng, free_point(r), stamps, rng.uniform(0.5, 1.5), picker(r))
        else:  # the standing person: still near the path for ~60 % of the log, then walks away
            xy_w, v_w = _walk(rng, free_point(r, near=xy[rng.integers(0, max(1, int(0.6 * n)))]), stamps,
                              rng.uniform(0.8, 1.3), picker(r), wait_s=rng.uniform(0.55, 0.65) * duration, pause_prob=0.0)
        w_xy.append(xy_w), w_v.append(v_w), w_r.append(r), w_h.append(height)
        w_code.append(WALKER if i < n_walkers else STANDING)
    movers.update(walker_xy=np.stack(w_xy, axis=1), walker_speed=np.stack(w_v, axis=1), walker_r=np.array(w_r),
                  walker_h=np.array(w_h), walker_code=np.array(w_code, np.int8))
    return RingWorld(
        poses=poses, plane_z=np.array([0.0, h]), plane_code=np.array([FLOOR, CEILING], np.int8),
        box_lo=np.concatenate(box_lo), box_hi=np.concatenate(box_hi), box_code=np.concatenate(box_code).astype(np.int8),
        cyl_xy=np.asarray(cyl_xy, np.float64).reshape(-1, 2), cyl_r=np.asarray(cyl_r, np.float64),
        cyl_h=np.full(len(cyl_r), h), cyl_code=np.full(len(cyl_r), OBJECT, np.int8), ramps=ramps, **movers,
    )


# ------------------------------------------------------------------------------ families


def lab_layout(rng: np.random.Generator, stamps: np.ndarray, sensor: RingSensor) -> RingWorld:
    """A (14-22) m x (10-16) m room, 3-4 m high, with 4-8 pieces of furniture, 2-6 pillars,
    3-5 walkers and a standing person; the sensor loops at 0.5-1.0 m/s along a gently curving
    closed path around the room's middle."""
    lx, ly, h = rng.uniform(14, 22), rng.uniform(10, 16), rng.uniform(3, 4)
    ang = np.linspace(0, 2 * np.pi, 7)[:-1] + rng.uniform(-0.2, 0.2, 6)
    rad = rng.uniform(0.8, 1.0, 6)
    way = np.c_[lx / 2 + (lx / 2 - 3) * rad * np.cos(ang), ly / 2 + (ly / 2 - 3) * rad * np.sin(ang)]
    return _indoor(rng, stamps, sensor, size=(lx, ly, h), walls=_room_walls(lx, ly, h), waypoints=way,
                   speed_mps=rng.uniform(0.5, 1.0), n_furniture=int(rng.integers(4, 9)),
                   n_pillars=int(rng.integers(2, 7)), n_walkers=int(rng.integers(3, 6)))


def hall_layout(rng: np.random.Generator, stamps: np.ndarray, sensor: RingSensor) -> RingWorld:
    """A (25-40) m x (15-25) m hall, 5-8 m high, either L-shaped (a solid block in one corner)
    or two rooms joined by a 2.5-3.5 m doorway in a partition wall; a ramp, furniture, pillars,
    3-5 walkers and a standing person. The sensor loops at 0.5-1.0 m/s around the L or
    through the doorway and round both rooms."""
    lx, ly, h = rng.uniform(25, 40), rng.uniform(15, 25), rng.uniform(5, 8)
    lo, hi = _room_walls(lx, ly, h)
    m = 2.5
    if rng.random() < 0.5:  # L: the corner x > xb, y > yb is solid
        xb, yb = lx * rng.uniform(0.45, 0.6), ly * rng.uniform(0.45, 0.6)
        lo, hi = np.vstack([lo, [xb, yb, 0]]), np.vstack([hi, [lx + 0.5, ly + 0.5, h]])
        way = np.array([[m, m], [lx / 2, m], [lx - m, m], [lx - m, yb - m], [(xb + lx) / 2, yb - m], [xb - m, yb - m],
                        [xb - m, (yb + ly) / 2], [xb - m, ly - m], [m, ly - m], [m, ly / 2]])
    else:  # two rooms: a partition at x = xp with a doorway around y = yc
        xp, yc = lx * rng.uniform(0.4, 0.6), ly * rng.uniform(0.35, 0.65)
        wd, hd, t = rng.uniform(2.5, 3.5), rng.uniform(2.2, 3.0), 0.3
        lo = np.vstack([lo, [xp, 0, 0], [xp, yc + wd / 2, 0], [xp, yc - wd / 2, hd]])
        hi = np.vstack([hi, [xp + t, yc - wd / 2, h], [xp + t, ly, h], [xp + t, yc + wd / 2, h]])
        xa, xb = xp / 2, (xp + t + lx) / 2
        way = np.array([[xp - 5, yc - 0.4], [xp - 1.5, yc - 0.4], [xp + t + 1.5, yc - 0.4], [xp + t + 5, yc - 0.4],
                        [xb, m], [lx - m, yc], [xb, ly - m], [xp + t + 5, yc + 0.4], [xp + t + 1.5, yc + 0.4],
                        [xp - 1.5, yc + 0.4], [xp - 5, yc + 0.4], [xa, ly - m], [m, yc], [xa, m]])
    return _indoor(rng, stamps, sensor, size=(lx, ly, h), walls=(lo, hi), waypoints=way,
                   speed_mps=rng.uniform(0.5, 1.0), n_furniture=int(rng.integers(4, 11)),
                   n_pillars=int(rng.integers(3, 9)), n_walkers=int(rng.integers(3, 6)), ramp=True)


def street_layout(rng: np.random.Generator, stamps: np.ndarray, sensor: RingSensor) -> RingWorld:
    """A street along x between two facades 12-20 m apart (segments of 6-20 m, some set back,
    some side streets), sidewalks with poles, parked cars, 2-4 cars driving at 5-15 m/s in
    both directions and 1-3 pedestrians; the sensor drives at 2-5 m/s in a +x lane."""
    n = len(stamps)
    width, walk = rng.uniform(12, 20), rng.uniform(1.5, 2.5)
    both = width - 2 * walk >= 14.5
    park = (True, True) if both else ((True, False) if rng.random() < 0.5 else (False, True))  # (-y side, +y side)
    road_lo, road_hi = -width / 2 + walk + 2.0 * park[0], width / 2 - walk - 2.0 * park[1]
    n_lanes = max(2, int((road_hi - road_lo) / 3.3))
    lane_w = (road_hi - road_lo) / n_lanes
    lane_y = road_lo + lane_w * (np.arange(n_lanes) + 0.5)
    lane_dir = np.where(np.arange(n_lanes) < n_lanes / 2, 1.0, -1.0)
    my_lane = int(rng.integers(0, int((lane_dir > 0).sum())))
    v = rng.uniform(2.0, 5.0)
    amp, omega, phase = rng.uniform(0.1, 0.3), 2 * np.pi / rng.uniform(8, 15), rng.uniform(0, 2 * np.pi)
    x_s = v * stamps
    y_s = lane_y[my_lane] + amp * np.sin(omega * stamps + phase)
    yaw = np.arctan2(amp * omega * np.cos(omega * stamps + phase), v)
    poses = np.stack([pose_matrix(x, y, sensor.mount_height_m, a) for x, y, a in zip(x_s, y_s, yaw)])
    x_min, x_max = -sensor.max_range_m - 30, x_s[-1] + sensor.max_range_m + 30

    box_lo, box_hi, box_code = [], [], []
    for side in (-1.0, 1.0):
        x = x_min
        while x < x_max:
            length, height = rng.uniform(6, 20), rng.uniform(6, 25)
            kind = rng.random()
            back = 0.0 if kind < 0.65 else (rng.uniform(0.5, 2.5) if kind < 0.9 else 25.0)
            y_in, y_out = width / 2 + back, width / 2 + back + 4.0
            ys = (y_in, y_out) if side > 0 else (-y_out, -y_in)
            box_lo.append([x, ys[0], 0.0]), box_hi.append([x + length, ys[1], height]), box_code.append(WALL)
            x += length
        y_kerb = side * (width / 2 - walk)
        for x in np.arange(x_min + rng.uniform(0, 20), x_max, rng.uniform(15, 30)):  # bins and benches
            if rng.random() < 0.3:
                dims = rng.uniform([0.5, 0.4, 0.5], [1.8, 0.6, 1.1])
                y0 = side * (width / 2 - 0.1) - (dims[1] if side > 0 else 0.0)
                box_lo.append([x, y0, 0.0]), box_hi.append([x + dims[0], y0 + dims[1], dims[2]]), box_code.append(OBJECT)
        if park[int(side > 0)]:
            y_mid = y_kerb - side * 1.0
            x = x_min
            while x < x_max:
                if rng.random() < 0.7:
                    box_lo.append([x, y_mid - 0.9, 0.0]), box_hi.append([x + 4.5, y_mid + 0.9, 1.5]), box_code.append(OBJECT)
                x += 4.5 + rng.uniform(0.8, 6.0)
    poles = [(x, s * (width / 2 - walk + 0.3)) for s in (-1.0, 1.0)
             for x in np.arange(x_min + rng.uniform(0, 25), x_max, rng.uniform(20, 35))]
    cyl_xy = np.asarray(poles, np.float64).reshape(-1, 2)
    cyl_r = rng.uniform(0.1, 0.15, len(cyl_xy))

    movers = _empty_movers(n)
    duration = float(stamps[-1]) if n > 1 else 1.0
    n_cars = int(rng.integers(2, 5))
    car_xy, car_v, car_size, lane_speed, lane_last = [], [], [], {}, {}
    for _ in range(n_cars):
        lane = int(rng.integers(0, n_lanes))
        d = lane_dir[lane]
        if lane in lane_speed:  # ahead of the lane's previous car, at its speed
            speed = lane_speed[lane]
            x0 = lane_last[lane] + d * rng.uniform(15, 40)
        else:
            speed = rng.uniform(5.0, 15.0)
            if lane == my_lane:
                speed = max(speed, v + 1.0)
                x0 = rng.uniform(12, 30)
            elif d > 0:
                x0 = rng.uniform(-20, 40)
            else:
                t_meet = rng.uniform(0.2, 0.8) * duration
                x0 = v * t_meet + speed * t_meet
        lane_speed[lane], lane_last[lane] = speed, x0
        car_xy.append(np.c_[x0 + d * speed * stamps, np.full(n, lane_y[lane])])
        car_v.append(np.full(n, speed))
        car_size.append(rng.uniform([4.0, 1.7, 1.4], [5.0, 1.9, 1.7]))
    movers.update(car_xy=np.stack(car_xy, axis=1), car_speed=np.stack(car_v, axis=1), car_size=np.array(car_size))
    w_xy, w_v, w_r, w_h = [], [], [], []
    for _ in range(int(rng.integers(1, 4))):
        side, heading = rng.choice([-1.0, 1.0]), rng.choice([-1.0, 1.0])
        y = side * (width / 2 - 0.4 * walk)
        start = np.array([rng.uniform(-10, x_s[-1] + 20), y])
        r = rng.uniform(0.2, 0.3)
        xy_w, v_w = _walk(rng, start, stamps, rng.uniform(0.5, 1.5),
                          lambda p, t, v: p + [heading * rng.uniform(5, 20), 0.0], pause_prob=0.2)
        w_xy.append(xy_w), w_v.append(v_w), w_r.append(r), w_h.append(rng.uniform(1.6, 1.9))
    movers.update(walker_xy=np.stack(w_xy, axis=1), walker_speed=np.stack(w_v, axis=1), walker_r=np.array(w_r),
                  walker_h=np.array(w_h), walker_code=np.full(len(w_r), WALKER, np.int8))
    return RingWorld(
        poses=poses, plane_z=np.array([0.0]), plane_code=np.array([FLOOR], np.int8),
        box_lo=np.array(box_lo, np.float64).reshape(-1, 3), box_hi=np.array(box_hi, np.float64).reshape(-1, 3),
        box_code=np.array(box_code, np.int8), cyl_xy=cyl_xy, cyl_r=cyl_r, cyl_h=rng.uniform(4, 7, len(cyl_xy)),
        cyl_code=np.full(len(cyl_xy), OBJECT, np.int8), ramps=np.zeros((0, 5)), **movers,
    )


FAMILIES_3D: dict[str, Callable[[np.random.Generator, np.ndarray, RingSensor], RingWorld]] = {
    "lab": lab_layout,
    "street": street_layout,
    "hall": hall_layout,  # an unseen layout, for held-back testing
}


# ------------------------------------------------------------------------------ the simulator


def ring_scene(family: str, seed: int, *, n_scans: int = 100, rings: int = 16, dt_s: float = 0.1,
               odom_scale_error: float = 0.02, odom_yaw_drift_rad_per_m: float = 0.01) -> RingScene:
    """A labelled ring-lidar log of ``n_scans`` scans ``dt_s`` apart in a scene of ``family``
    (:data:`FAMILIES_3D`) laid out by ``seed``, seen by :func:`ring_sensor` (``rings``).

    Each scan casts every beam at one instant from the true pose; beams hitting nothing
    within the sensor's range are dropped, the others get Gaussian range noise. The
    odometry is :func:`drift_odometry` of the true poses.

    Raises:
      ConfigError: for an unknown family or number of rings, or n_scans < 1 or dt_s <= 0.
    """
    if family not in FAMILIES_3D:
        raise ConfigError(f"ring_scene: unknown family {family!r}; expected one of {sorted(FAMILIES_3D)}")
    if n_scans < 1 or not dt_s > 0:
        raise ConfigError(f"ring_scene: need n_scans >= 1 and dt_s > 0, not {n_scans} and {dt_s}")
    sensor = ring_sensor(rings)
    rng = np.random.default_rng(seed)
    stamps = np.arange(n_scans) * float(dt_s)
    lay = FAMILIES_3D[family](rng, stamps, sensor)
    dirs_s = beam_directions(sensor)
    ring_of = np.repeat(np.arange(len(sensor.elevations_rad), dtype=np.uint16), sensor.azimuths)
    clouds, rings_out, truth, transient, surface = [], [], [], [], []
    for k in range(n_scans):
        pose = lay.poses[k]
        dirs_w = dirs_s @ np.ascontiguousarray(pose[:3, :3].T)  # (a transposed operand is 20x slower)
        parts = [_cast_scan(pose[:3, 3], dirs_w[i:i + _CHUNK], lay, k, max_dist=sensor.max_range_m)
                 for i in range(0, len(dirs_w), _CHUNK)]
        dist, code, tr, trans = (np.concatenate(x) for x in zip(*parts))
        ok = dist <= sensor.max_range_m
        noisy = dist[ok] + rng.normal(0.0, sensor.range_noise_m, int(ok.sum()))
        clouds.append((dirs_s[ok] * noisy[:, None]).astype(np.float32))
        rings_out.append(ring_of[ok])
        truth.append(tr[ok].astype(np.int8))
        transient.append(trans[ok].astype(np.int8))
        surface.append(code[ok].astype(np.int8))
    odom = drift_odometry(lay.poses, scale_error=odom_scale_error, yaw_drift_rad_per_m=odom_yaw_drift_rad_per_m)
    return RingScene(clouds, rings_out, truth, transient, surface, lay.poses, odom, stamps, sensor)


def write_ring_scene_mcap(scene: RingScene, path: str | Path, *, poses: str | None = "odom") -> None:
    """Write ``scene`` as a ROS 2 MCAP: its clouds as PointCloud2 (x, y, z) on /points and,
    with ``poses`` "odom" (the drifting odometry) or "true" (the true poses), Odometry on
    /odom; ``poses=None`` writes no odometry.

    Raises:
      ConfigError: for another value of ``poses``.
    """
    from ..io.mcap_write import write_mcap_clouds

    choice = {"odom": scene.odom, "true": scene.poses, None: None}
    if poses not in choice:
        raise ConfigError(f"write_ring_scene_mcap: poses must be 'odom', 'true' or None, not {poses!r}")
    write_mcap_clouds(scene.clouds, scene.stamps, path, poses=choice[poses])
