"""The simulator's engine: a labelled laser over a world of walls, fixtures and movers (the
kinematics of paths and the odometry with drift: :mod:`.kinematics`).

A :class:`World` is static geometry (wall segments, pillars, boxes); :class:`Mover` s are people
(two swinging legs) and cars (oriented boxes) that follow polylines, possibly stopping and
starting; the robot follows a polyline, or a :class:`~dynslam_jax.sim.trajectory.Trajectory`
(turns, turns in place). :func:`simulate` casts every beam of every scan, vectorised per shape
kind (large scenes in chunks of neighbouring beams, against the walls they can reach), and
labels it: 1 if the nearest surface it hits belongs to an object moving at that instant, 0 if
it is static (walls, or a mover standing still), -1 if nothing returns (beyond the range, or a
dropout). A second truth, the *map truth*, says whether that surface is a permanent part of the
world: 1 for every mover that moves at some time of the log (standing or not at that instant)
and for every *fixture* of the world that is there for only part of the log (furniture moved or
removed, a door that closes), 0 for the rest. The :class:`Sensor` may have any field of view and a sweep time (skewed scans); the
:class:`OdometryNoise` adds drift, errors that grow with the turn rate, and laser-odometry
timing faults (a time offset, jittered stamps). Everything random is drawn from generators
seeded by ``seed``, so a scene is the same every time.
"""

from __future__ import annotations

import contextlib
import contextvars
import dataclasses
import math

import numpy as np

from ..errors import ConfigError
from ..io.text import beam_angles
from ..log import LaserLog
from .demo import Scene
from .kinematics import FINE_DT_S, OdometryNoise, along, follow_path, odometry, travelled
from .raycast import cast_boxes, cast_circles, cast_segments
from .trajectory import Trajectory

__all__ = [
    "World", "Mover", "Sensor", "OdometryNoise", "Scene", "simulate", "follow_path",
    "travelled", "odometry", "cast_scene", "fixture_present", "sensor_angles", "along", "recording", "LEG_RADIUS_M", "FINE_DT_S",
]

LEG_RADIUS_M = 0.07  # a leg seen by a laser at knee height
HIP_HALF_WIDTH_M = 0.12  # legs are this far either side of the walking line
STRIDE_M = 1.3  # distance walked per full gait cycle
SWING_M = 0.15  # amplitude of a leg's swing along the walking direction


@dataclasses.dataclass(frozen=True)
class World:
    """Static geometry, metres: segments (S, 4) x0 y0 x1 y1; pillars (P, 3) x y radius;
    boxes (K, 5) x y heading_rad half_length half_width.

    ``fixtures`` (F, 5) are boxes like ``boxes`` that are there only from ``fixture_times[f, 0]``
    until ``fixture_times[f, 1]`` (seconds, scene time; +-inf for always): furniture removed,
    brought in or moved (two fixtures, one before and one after), a door leaf (a thin box across
    the opening) while the door is shut. A fixture there for the whole log is permanent in the
    map truth, any other is not."""

    segments: np.ndarray
    pillars: np.ndarray = dataclasses.field(default_factory=lambda: np.zeros((0, 3)))
    boxes: np.ndarray = dataclasses.field(default_factory=lambda: np.zeros((0, 5)))
    fixtures: np.ndarray = dataclasses.field(default_factory=lambda: np.zeros((0, 5)))
    fixture_times: np.ndarray = dataclasses.field(default_factory=lambda: np.zeros((0, 2)))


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
      schedule_s, schedule_m: a timetable instead of the walk/stop cycle: the arc length along
        the path (metres, from ``start_m``) at each of the increasing times (seconds), linear
        in between and held outside; a falling arc length drives backwards (a car reversing
        out of a parking space keeps its heading). Moving where the arc length changes.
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
    schedule_s: tuple[float, ...] = ()
    schedule_m: tuple[float, ...] = ()

    def arc_at(self, t: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Arc length moved since time 0 (N,) and whether moving (N,) at times t (N,): the
        timetable if there is one, else :func:`travelled`."""
        if not self.schedule_s:
            return travelled(t, self.speed_mps, self.walk_s, self.stop_s, self.phase_s)
        ts, ms = np.asarray(self.schedule_s, np.float64), np.asarray(self.schedule_m, np.float64)
        if ts.shape != ms.shape or len(ts) < 2 or np.any(np.diff(ts) <= 0):
            raise ConfigError("Mover schedule: expected increasing times and one arc length per time")
        s = np.interp(t, ts, ms) - np.interp(0.0, ts, ms)
        seg = np.clip(np.searchsorted(ts, t, side="right") - 1, 0, len(ts) - 2)
        rate = np.diff(ms) / np.diff(ts)
        inside = (t >= ts[0]) & (t < ts[-1])
        return s, inside & (np.abs(rate[seg]) > 1e-9)


@dataclasses.dataclass(frozen=True)
class Sensor:
    """The laser, metres and seconds.

    Beam i points at ``-fov_rad/2 + i*fov_rad/n_beams`` in the laser frame (:func:`sensor_angles`);
    the default ``fov_rad = pi`` is the text log's half circle (:func:`dynslam_jax.io.text.beam_angles`).
    With ``scan_time_s > 0`` the sweep takes that long: beam i of the scan acquired at t fires at
    ``t + (i/n_beams) scan_time_s`` from the true pose of that instant (a skewed scan), and sees
    the movers where they are then; the log still records one pose per scan.

    Mixed pixels (``mixed_pixel_p > 0``): a real beam has a footprint; where it straddles a depth
    jump (a neighbouring beam's true range differs by more than ``mixed_pixel_jump_m``) the
    return may lie anywhere between the two surfaces, a point in free space that changes from scan
    to scan (SICK LMS and Hokuyo scanners both do it at edges). Such a beam returns, with
    probability ``mixed_pixel_p``, a range drawn uniformly between its own and the other
    surface's; it is dynamic in the truth if either surface is a moving object.
    """

    n_beams: int = 180
    max_range_m: float = 30.0  # surfaces farther than this give no return
    range_noise_m: float = 0.01  # standard deviation of the range noise at zero range
    range_noise_per_m: float = 0.0005  # growth of that standard deviation per metre of range
    dropout: float = 0.005  # probability that a beam returns nothing
    dt_s: float = 0.2  # time between scans
    fov_rad: float = math.pi  # field of view
    scan_time_s: float = 0.0  # duration of one sweep (0: every beam at the scan's instant)
    mixed_pixel_p: float = 0.0  # chance that a beam at a depth jump returns a range between the two surfaces
    mixed_pixel_jump_m: float = 0.15  # least difference of neighbouring true ranges that is a depth jump


# ------------------------------------------------------------------------------ the laser


def _mover_states(movers: list[Mover], t: np.ndarray):
    """Leg circles (N, 2P, 2) with their person index, and car boxes (N, C, 2)/(N, C)."""
    legs, leg_owner, cars, car_heading, car_half, moving = [], [], [], [], [], []
    for idx, m in enumerate(movers):
        s, mov = m.arc_at(t)
        if m.schedule_s:  # a timetable drives backwards too: the heading is the path's, not the travel's
            xy, heading = along(m.path, m.start_m + s)
        else:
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
            raise ConfigError(f"mover kind {m.kind!r}: expected 'person' or 'car'")
    n = len(t)
    legs = np.stack(legs, axis=1) if legs else np.zeros((n, 0, 2))
    car_owner = [i for i, m in enumerate(movers) if m.kind == "car"]
    cars = np.stack(cars, axis=1) if cars else np.zeros((n, 0, 2))
    car_heading = np.stack(car_heading, axis=1) if car_heading else np.zeros((n, 0))
    moving = np.stack(moving, axis=1) if moving else np.zeros((n, 0), bool)
    return (legs, np.array(leg_owner, int), cars, car_heading,
            np.array(car_half, float).reshape(-1, 2), np.array(car_owner, int), moving)


def sensor_angles(sensor: Sensor) -> np.ndarray:
    """(n_beams,) beam directions in the laser frame, radians: ``-fov/2 + i fov/n_beams``
    (for ``fov_rad = pi`` exactly :func:`dynslam_jax.io.text.beam_angles`)."""
    if sensor.fov_rad == math.pi:
        return beam_angles(sensor.n_beams)
    return -sensor.fov_rad / 2 + np.arange(sensor.n_beams, dtype=np.float64) * (sensor.fov_rad / sensor.n_beams)


_DIRECT_PAIRS = 1 << 21  # up to this many ray x shape pairs: one call (the small scenes)
_CHUNK_PAIRS = 1 << 15  # beyond: chunks of about this many pairs (their temporaries stay in cache)
_CONES_PER_SCAN = 12  # wall culling groups a scan's neighbouring beams into this many cones


def _chunk_bounds(n: int, b: int, per: int) -> tuple[np.ndarray, np.ndarray]:
    """Start and stop (flat ray indices) of chunks of ``per`` neighbouring beams within each scan."""
    starts = (np.arange(n)[:, None] * b + np.arange(0, b, per)[None, :]).reshape(-1)
    return starts, np.minimum(starts + per, (starts // b + 1) * b)


def _walls_in_cones(segments: np.ndarray, origins: np.ndarray, dirs: np.ndarray, starts: np.ndarray,
                    max_range_m: float) -> np.ndarray:
    """(C, S) bool: which segments a ray of each chunk of rays (flat origins, dirs (R, 2);
    chunk c = rays starts[c]:starts[c+1]) might hit within ``max_range_m``.

    Conservative: the rays of a chunk start within rho of their mean origin and point within
    alpha of their mean direction m, so every such ray stays inside the cone of half-angle
    alpha about m whose apex lies rho / sin(alpha) behind the mean origin; a segment that
    misses that cone, or lies farther than max_range + rho, cannot be hit.
    """
    counts = np.diff(np.r_[starts, len(origins)])
    centre = np.add.reduceat(origins, starts, axis=0) / counts[:, None]
    owner = np.repeat(np.arange(len(starts)), counts)
    rho = np.maximum.reduceat(np.linalg.norm(origins - centre[owner], axis=1), starts) + 1e-6
    m = np.add.reduceat(dirs, starts, axis=0)
    norm = np.linalg.norm(m, axis=1)
    m = m / np.maximum(norm, 1e-12)[:, None]
    cos_a = np.minimum.reduceat(np.einsum("rk,rk->r", dirs, m[owner]), starts)
    alpha = np.arccos(np.clip(cos_a, -1.0, 1.0)) + 1e-6
    a, e = segments[None, :, :2], segments[None, :, 2:]
    w = a - centre[:, None, :]
    ab = e - a
    t = np.clip(np.einsum("csk,csk->cs", -w, ab) / np.maximum(np.einsum("csk,csk->cs", ab, ab), 1e-18), 0.0, 1.0)
    near = np.linalg.norm(w + t[..., None] * ab, axis=-1) <= max_range_m + rho[:, None]
    narrow = alpha < math.radians(80)
    sa = np.sin(np.where(narrow, alpha, 1.0))
    apex = centre - (rho / sa)[:, None] * m
    keep = np.ones(near.shape, bool)
    lo = np.zeros(near.shape)
    hi = np.ones(near.shape)
    for sign in (1.0, -1.0):  # the cone's two sides, as half-planes n . (q - apex) >= 0
        ca, sn = np.cos(sign * alpha), np.sin(sign * alpha)
        side = np.stack([ca * m[:, 0] - sn * m[:, 1], sn * m[:, 0] + ca * m[:, 1]], axis=1)  # boundary ray
        normal = sign * np.stack([side[:, 1], -side[:, 0]], axis=1)  # pointing into the cone
        fa = np.einsum("csk,ck->cs", a - apex[:, None, :], normal)
        fb = np.einsum("csk,ck->cs", e - apex[:, None, :], normal)
        keep &= (fa >= 0) | (fb >= 0)
        with np.errstate(divide="ignore", invalid="ignore"):
            cross = fa / (fa - fb)
        lo = np.where((fa < 0) & (fb >= 0), np.maximum(lo, cross), lo)
        hi = np.where((fa >= 0) & (fb < 0), np.minimum(hi, cross), hi)
    in_cone = keep & (lo <= hi + 1e-9)
    return near & (in_cone | ~narrow[:, None])


def _cast_walls(segments: np.ndarray, origins: np.ndarray, dirs: np.ndarray, max_range_m: float) -> np.ndarray:
    """Distance (N, B) along rays from origins (N, B, 2) in directions (N, B, 2) to the
    nearest segment: :func:`cast_segments`, in one call for small problems, else per chunk of
    neighbouring beams against the segments that chunk can reach (:func:`_walls_in_cones`);
    rays that return nothing within ``max_range_m`` may then read +inf instead of a farther hit."""
    n, b = origins.shape[:2]
    o, d = origins.reshape(-1, 2), dirs.reshape(-1, 2)
    if n * b * len(segments) <= _DIRECT_PAIRS or not math.isfinite(max_range_m):
        return cast_segments(o, d, segments).reshape(n, b)
    starts, stops = _chunk_bounds(n, b, max(1, -(-b // _CONES_PER_SCAN)))
    out = np.empty(n * b)
    batch = max(1, _CHUNK_PAIRS * 4 // (len(segments) * (stops[0] - starts[0])))  # chunks per culling call
    for c0 in range(0, len(starts), batch):
        sel = slice(c0, c0 + batch)
        first, last = starts[sel][0], stops[sel][-1]
        keep = _walls_in_cones(segments, o[first:last], d[first:last], starts[sel] - first, max_range_m)
        for k, (a, z) in enumerate(zip(starts[sel], stops[sel])):
            out[a:z] = cast_segments(o[a:z], d[a:z], segments[keep[k]])
    return out.reshape(n, b)


def _cast_static(fn, origins: np.ndarray, dirs: np.ndarray, *shape_args) -> np.ndarray:
    """Nearest distance (N, B) to static circles or boxes (``fn`` = cast_circles/cast_boxes),
    in chunks of rays for large problems."""
    n, b = origins.shape[:2]
    k = len(shape_args[0])
    if n * b * k <= _DIRECT_PAIRS:
        return fn(origins, dirs, *shape_args)[0]
    o, d = origins.reshape(-1, 2), dirs.reshape(-1, 2)
    step = max(1, _CHUNK_PAIRS // k)
    out = np.empty(n * b)
    for a in range(0, n * b, step):
        out[a:a + step] = fn(o[a:a + step], d[a:a + step], *shape_args)[0]
    return out.reshape(n, b)


def cast_scene(world: World, movers: list[Mover], poses: np.ndarray, t: np.ndarray, angles: np.ndarray,
               *, max_range_m: float = math.inf, log_span_s: tuple[float, float] | None = None):
    """True range (N, B) of every beam, whether the surface hit is an object moving at that
    instant (N, B) bool, and whether it is not a permanent part of the world (N, B) bool: a
    mover that moves at some time of ``log_span_s`` (default: the span of ``t``) or a fixture
    that is not there for all of it.

    Either every beam of a scan at once: true laser poses (N, 3) at times t (N,); or skewed
    scans, each beam from its own pose and instant: poses (N, B, 3), t (N, B). ``angles`` (B,)
    are the beams in the laser frame. Walls beyond ``max_range_m`` may be skipped (+inf).
    """
    t = np.asarray(t)
    span = (float(t.min()), float(t.max())) if log_span_s is None else log_span_s
    if poses.ndim == 3:
        return _cast(world, movers, poses[..., :2], poses[..., 2] + angles[None, :], t, max_range_m, span)
    n, b = len(poses), len(angles)
    return _cast(world, movers, np.broadcast_to(poses[:, None, :2], (n, b, 2)), poses[:, 2:3] + angles[None, :], t,
                 max_range_m, span)


def fixture_present(world: World, t: np.ndarray) -> np.ndarray:
    """(N, F) bool: which fixtures of ``world`` are there at times t (N,)."""
    on, off = world.fixture_times[:, 0], world.fixture_times[:, 1]
    return (t[:, None] >= on[None, :]) & (t[:, None] < off[None, :])


def _cast(world: World, movers: list[Mover], origins: np.ndarray, ang: np.ndarray, t: np.ndarray, max_range_m: float,
          span: tuple[float, float]):
    """Rays (N, B) from origins (N, B, 2) at absolute angles ang (N, B); movers and fixtures at
    times t (N,) (one instant per scan) or (N, B) (per beam)."""
    n, b = ang.shape
    dirs = np.stack([np.cos(ang), np.sin(ang)], axis=-1)  # (N, B, 2)
    d_static = _cast_walls(world.segments, origins, dirs, max_range_m)
    if len(world.pillars):
        d = _cast_static(cast_circles, origins, dirs, world.pillars[:, :2], world.pillars[:, 2])
        d_static = np.minimum(d_static, d)
    if len(world.boxes):
        d = _cast_static(cast_boxes, origins, dirs, world.boxes[:, :2], world.boxes[:, 2], world.boxes[:, 3:5])
        d_static = np.minimum(d_static, d)
    if t.ndim == 2:  # per-beam instants: every ray is its own "scan" of one beam for the movers
        o, dr, tt = origins.reshape(n * b, 1, 2), dirs.reshape(n * b, 1, 2), t.reshape(-1)
    else:
        o, dr, tt = origins, dirs, t
    d_fix, fix_transient = _cast_fixtures(world, o, dr, tt, span)
    d_fix, fix_transient = d_fix.reshape(n, b), fix_transient.reshape(n, b)
    d_move, moving_hit, mover_transient = _cast_movers(movers, o, dr, tt, span)
    d_move, moving_hit, mover_transient = (a.reshape(n, b) for a in (d_move, moving_hit, mover_transient))
    dist = np.minimum(np.minimum(d_static, d_fix), d_move)
    by_mover = d_move < np.minimum(d_static, d_fix)
    by_fixture = ~by_mover & (d_fix < d_static)
    dyn = moving_hit & by_mover
    transient = (by_mover & mover_transient) | (by_fixture & fix_transient)
    return dist, dyn, transient


def _cast_fixtures(world: World, origins: np.ndarray, dirs: np.ndarray, t: np.ndarray, span: tuple[float, float]):
    """Distance (N, B) to the nearest fixture there at times t (N,), and whether it is there for
    only part of ``span`` (not permanent)."""
    n, b = origins.shape[:2]
    if not len(world.fixtures):
        return np.full((n, b), np.inf), np.zeros((n, b), bool)
    there = fixture_present(world, t)  # (N, F)
    centres = np.where(there[..., None], world.fixtures[None, :, :2], 1e9)
    heads = np.broadcast_to(world.fixtures[None, :, 2], there.shape)
    d, which = cast_boxes(origins, dirs, centres, heads, world.fixtures[:, 3:5])
    on, off = world.fixture_times[:, 0], world.fixture_times[:, 1]
    partial = (on > span[0]) | (off <= span[1])
    return d, (which >= 0) & partial[np.maximum(which, 0)]


def _cast_movers(movers: list[Mover], origins: np.ndarray, dirs: np.ndarray, t: np.ndarray,
                 span: tuple[float, float] | None = None):
    """Distance (N, B) to the nearest mover surface from rays (N, B, 2) at times t (N,), whether
    that mover is moving then, and whether it moves at some time of ``span`` (not permanent)."""
    n, b = origins.shape[:2]
    legs, leg_owner, cars, car_heading, car_half, car_owner, moving = _mover_states(movers, t)
    span = (float(t.min()), float(t.max())) if span is None else span
    ever = np.array([bool(m.arc_at(np.arange(span[0], span[1] + 0.05, 0.05))[1].any()) for m in movers], bool)
    # A walker does not walk through the robot: a leg around the laser is not seen.
    inside = np.linalg.norm(legs - origins[:, :1, :], axis=-1) < LEG_RADIUS_M + 0.05
    legs = np.where(inside[..., None], 1e9, legs)
    d_leg, which_leg = cast_circles(origins, dirs, legs, np.full(legs.shape[1], LEG_RADIUS_M))
    d_car, which_car = cast_boxes(origins, dirs, cars, car_heading, car_half)
    rows = np.arange(n)[:, None]
    none = np.zeros((n, b), bool)
    leg_of = leg_owner[np.maximum(which_leg, 0)] if len(leg_owner) else None
    car_of = car_owner[np.maximum(which_car, 0)] if len(car_owner) else None
    leg_moving = moving[rows, leg_of] if leg_of is not None else none
    car_moving = moving[rows, car_of] if car_of is not None else none
    hit_leg = (d_leg <= d_car) & (which_leg >= 0)
    hit_car = (d_car < d_leg) & (which_car >= 0)
    leg_ever = ever[leg_of] if leg_of is not None else none
    car_ever = ever[car_of] if car_of is not None else none
    return (np.minimum(d_leg, d_car), (hit_leg & leg_moving) | (hit_car & car_moving),
            (hit_leg & leg_ever) | (hit_car & car_ever))


def mixed_pixels(dist: np.ndarray, dyn: np.ndarray, sensor: Sensor, rng: np.random.Generator,
                 transient: np.ndarray | None = None):
    """True ranges (N, B), moving flags and (given ``transient``) not-permanent flags with mixed
    pixels at depth jumps (see :class:`Sensor`): a mixed pixel carries the flags of either
    surface."""
    n, b = dist.shape
    fin = np.isfinite(dist) & (dist < sensor.max_range_m)
    flags = dyn if transient is None else np.stack([dyn, transient], axis=-1)
    side = []
    for shift in (-1, 1):  # the neighbour before and after each beam
        other = np.full_like(dist, np.nan)
        moving = np.zeros_like(flags)
        if shift < 0:
            other[:, 1:], moving[:, 1:] = np.where(fin[:, :-1], dist[:, :-1], np.nan), flags[:, :-1]
        else:
            other[:, :-1], moving[:, :-1] = np.where(fin[:, 1:], dist[:, 1:], np.nan), flags[:, 1:]
        jump = fin & np.isfinite(other) & (np.abs(np.nan_to_num(other) - dist) > sensor.mixed_pixel_jump_m)
        side.append((other, moving, jump))
    (o1, m1, j1), (o2, m2, j2) = side
    pick2 = j2 & (~j1 | (rng.random((n, b)) < 0.5))
    other = np.where(pick2, o2, o1)
    pick = pick2 if transient is None else pick2[..., None]
    moving = np.where(pick, m2, m1)
    mixed = (j1 | j2) & (rng.random((n, b)) < sensor.mixed_pixel_p)
    u = rng.random((n, b))
    own = np.where(fin, dist, 0.0)
    out = np.where(mixed, own + u * (np.nan_to_num(other) - own), dist)
    mix = mixed if transient is None else mixed[..., None]
    flags = np.where(mix, flags | moving, flags)
    if transient is None:
        return out, flags
    return out, flags[..., 0], flags[..., 1]


def _check(sensor: Sensor, odom: OdometryNoise) -> None:
    if not (0 < sensor.fov_rad <= 2 * math.pi):
        raise ConfigError(f"fov_rad={sensor.fov_rad}: expected 0 < fov_rad <= 2 pi")
    if not (0 <= sensor.mixed_pixel_p <= 1) or not sensor.mixed_pixel_jump_m > 0:
        raise ConfigError(f"mixed_pixel_p={sensor.mixed_pixel_p}, mixed_pixel_jump_m={sensor.mixed_pixel_jump_m}: "
                          "expected 0 <= mixed_pixel_p <= 1 and mixed_pixel_jump_m > 0")
    if not (0 <= sensor.scan_time_s <= sensor.dt_s):
        raise ConfigError(f"scan_time_s={sensor.scan_time_s}: expected 0 <= scan_time_s <= dt_s={sensor.dt_s}")
    if not (0 <= odom.stamp_jitter_s < sensor.dt_s / 2):
        raise ConfigError(f"stamp_jitter_s={odom.stamp_jitter_s}: expected 0 <= stamp_jitter_s < dt_s / 2 "
                          f"= {sensor.dt_s / 2:g} (stamps strictly increasing)")


def _pose_function(robot_path, robot_speed_mps, robot_start_m: float, robot_loop: bool):
    """times (M,) -> true laser poses (M, 3), heading unwrapped, for a Trajectory or a polyline."""
    if isinstance(robot_path, Trajectory):
        return robot_path.at
    if robot_speed_mps is None:
        raise ConfigError("simulate: a polyline robot_path needs robot_speed_mps")

    def at(times: np.ndarray) -> np.ndarray:
        xy, heading = follow_path(robot_path, robot_start_m + robot_speed_mps * times, loop=robot_loop)
        true = np.concatenate([xy, heading[:, None]], axis=1)
        true[:, 2] = np.unwrap(true[:, 2])
        return true

    return at


_RECORDING: contextvars.ContextVar[list | None] = contextvars.ContextVar("dynslam_sim_recording", default=None)


@contextlib.contextmanager
def recording():
    """Within the block, every :func:`simulate` call appends its ``(world, movers)`` to the
    yielded list: the true geometry a scene family built, for diagnostics that cast rays into
    it (``with recording() as built: scene = make_scene(...)``)."""
    built: list = []
    token = _RECORDING.set(built)
    try:
        yield built
    finally:
        _RECORDING.reset(token)


def simulate(
    world: World,
    movers: list[Mover],
    robot_path,
    *,
    robot_speed_mps: float | None = None,
    n_scans: int,
    seed: int,
    sensor: Sensor = Sensor(),
    odom: OdometryNoise = OdometryNoise(),
    robot_start_m: float = 0.0,
    robot_loop: bool = False,
    source: str = "<simulated>",
) -> Scene:
    """Drive the robot along ``robot_path`` and record a labelled laser log.

    ``robot_path`` is either a (P, 2) polyline driven at ``robot_speed_mps`` from arc length
    ``robot_start_m`` (headings from :func:`follow_path`), or a
    :class:`~dynslam_jax.sim.trajectory.Trajectory` (true poses in time: turns, turns in place,
    stops). Scans are acquired every ``sensor.dt_s`` from time 0 (later by
    ``stamp_jitter_s - time_offset_s`` if that is positive, so that stamps are not negative).

    Returns a :class:`Scene`: the log (odometry poses at the stamps, noisy ranges; no-return
    beams invalid; stamps as in :class:`OdometryNoise`), the truth (N, B) int8 (1 moving
    object, 0 static, -1 no return), the true laser poses at the acquisition times (the
    pose of beam 0 for a skewed scan) and the map truth (N, B) int8 (1 not a permanent part of
    the world: a mover that moves at some time of the log, standing or not, or a fixture there
    for only part of it; 0 permanent; -1 no return).
    """
    _check(sensor, odom)
    if (built := _RECORDING.get()) is not None:
        built.append((world, movers))
    rng = np.random.default_rng(np.random.SeedSequence([seed, 0x51]))
    t = np.arange(n_scans) * sensor.dt_s
    t0 = max(0.0, odom.stamp_jitter_s - odom.time_offset_s)
    if t0 > 0:
        t = t + t0
    pose_at = _pose_function(robot_path, robot_speed_mps, robot_start_m, robot_loop)
    true = pose_at(t)
    angles = sensor_angles(sensor)
    if sensor.scan_time_s > 0:
        t_beam = t[:, None] + (np.arange(sensor.n_beams) / sensor.n_beams * sensor.scan_time_s)[None, :]
        beam_poses = pose_at(t_beam.reshape(-1)).reshape(n_scans, sensor.n_beams, 3)
        span = (float(t_beam.min()), float(t_beam.max()))
        dist, dyn, transient = cast_scene(world, movers, beam_poses, t_beam, angles, max_range_m=sensor.max_range_m,
                                          log_span_s=span)
    else:
        dist, dyn, transient = cast_scene(world, movers, true, t, angles, max_range_m=sensor.max_range_m)
    if sensor.mixed_pixel_p > 0:  # its own generator: scenes without mixed pixels draw as before
        dist, dyn, transient = mixed_pixels(dist, dyn, sensor, np.random.default_rng(np.random.SeedSequence([seed, 0x53])),
                                            transient)
    hit = np.isfinite(dist) & (dist < sensor.max_range_m)
    hit &= rng.random(dist.shape) >= sensor.dropout
    sd = sensor.range_noise_m + sensor.range_noise_per_m * np.where(hit, dist, 0.0)
    noisy = np.where(hit, dist + sd * rng.standard_normal(dist.shape), 0.0)
    noisy = np.clip(noisy, 0.02, sensor.max_range_m - 1e-3)
    ranges = np.where(hit, noisy, sensor.max_range_m + 1.0).astype(np.float32)
    truth = np.where(hit, dyn.astype(np.int8), np.int8(-1)).astype(np.int8)
    map_truth = np.where(hit, (transient | dyn).astype(np.int8), np.int8(-1)).astype(np.int8)
    if odom.timing_faults or odom.turn_faults:
        stamps = t + odom.time_offset_s
        if odom.stamp_jitter_s > 0:
            jitter_rng = np.random.default_rng(np.random.SeedSequence([seed, 0x52]))
            stamps = stamps + jitter_rng.uniform(-odom.stamp_jitter_s, odom.stamp_jitter_s, n_scans)
        if isinstance(robot_path, Trajectory):
            grid, fine = robot_path.t, robot_path.poses
        else:
            grid = np.arange(int(math.ceil(stamps.max() / FINE_DT_S)) + 2) * FINE_DT_S
            fine = pose_at(grid)
        odo_fine = odometry(fine, odom, rng, times=grid)
        odo = np.stack([np.interp(stamps, grid, odo_fine[:, j]) for j in range(3)], axis=1)
    else:
        stamps = t.copy()
        odo = odometry(true, odom, rng)
    log = LaserLog(ranges_m=ranges, valid=hit, beam_angles_rad=angles, laser_poses=odo, stamps=stamps, source=source)
    return Scene(log, truth, true, map_truth)
