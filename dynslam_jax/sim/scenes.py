"""Parameterised scene families, by name in :data:`SCENES`; :func:`make_scene` builds one.

Every family is a function ``fn(seed, **params) -> Scene`` whose keyword parameters (with
their defaults, listed by :func:`scene_params`) set the density and speed of the movers, the
sensor range and the noise. The same name, seed and parameters give the same scene.

The first six families (corridor, crowd, street, stop_and_go, follow, office) have fixed
rooms: the seed moves the people and the noise. In rooms, hall and turning (and their
``_static`` variants, which share world, route and sensor with them per seed) the geometry
itself is drawn from the seed (:mod:`.building`); the robot turns, some turns in place; rooms
draws its sensor per seed too; turning adds the laser-odometry timing and turn faults of
:class:`OdometryNoise` by default.
"""

from __future__ import annotations

import dataclasses
import inspect
import math
from typing import Callable, NamedTuple

import numpy as np

from ..errors import ConfigError
from .building import Layout, random_building
from .hall import random_hall
from .visits import RouteKnobs, rearrange, robot_route, route_view, standers, walkers
from .demo import Scene
from .raycast import box_segments
from .trajectory import drive
from .world import Mover, OdometryNoise, Sensor, World, simulate

__all__ = ["SCENES", "SceneFamily", "make_scene", "scene_params"]


class SceneFamily(NamedTuple):
    name: str
    fn: Callable[..., Scene]
    doc: str


SCENES: dict[str, SceneFamily] = {}


def _family(name: str, doc: str):
    def deco(fn):
        SCENES[name] = SceneFamily(name, fn, doc)
        return fn

    return deco


def scene_params(name: str) -> dict[str, object]:
    """The keyword parameters of family ``name`` and their defaults."""
    fam = _get(name)
    return {
        p.name: p.default
        for p in inspect.signature(fam.fn).parameters.values()
        if p.kind is inspect.Parameter.KEYWORD_ONLY
    }


def _get(name: str) -> SceneFamily:
    if name not in SCENES:
        raise ConfigError(f"unknown scene {name!r}; expected one of {', '.join(SCENES)}")
    return SCENES[name]


def make_scene(name: str, seed: int = 0, **params) -> Scene:
    """Build scene family ``name`` with ``seed`` and parameter overrides (see :func:`scene_params`).

    Raises:
      ConfigError: for an unknown family or parameter, or a value of the wrong type.
    """
    fam = _get(name)
    defaults = scene_params(name)
    unknown = set(params) - set(defaults)
    if unknown:
        raise ConfigError(
            f"scene {name!r}: unknown parameter(s) {', '.join(sorted(unknown))}; "
            f"expected some of {', '.join(defaults)}"
        )
    typed = {}
    for key, value in params.items():
        kind = type(defaults[key])
        try:
            typed[key] = kind(value)
        except (TypeError, ValueError):
            raise ConfigError(f"scene {name!r}: parameter {key}={value!r}: expected {kind.__name__}") from None
    return fam.fn(seed, **typed)


def _sensor(n_beams: int, max_range_m: float, range_noise_m: float, dropout: float, dt_s: float) -> Sensor:
    if not (0 < max_range_m < 80):
        raise ConfigError(f"max_range_m={max_range_m}: expected 0 < max_range_m < 80 (the log's no-return reading)")
    if not (0 <= dropout < 1) or range_noise_m < 0 or n_beams < 1 or dt_s <= 0:
        raise ConfigError("expected 0 <= dropout < 1, range_noise_m >= 0, n_beams >= 1, dt_s > 0")
    return Sensor(n_beams=n_beams, max_range_m=max_range_m, range_noise_m=range_noise_m, dropout=dropout, dt_s=dt_s)


_DRIFT_FIELDS = ("trans_sigma_m_per_sqrt_m", "rot_sigma_rad_per_sqrt_m", "turn_sigma_rad_per_sqrt_rad", "rot_bias_rad_per_m")


def _odom(drift: float, **faults: float) -> OdometryNoise:
    """Odometry noise: the random walk and heading bias of :class:`OdometryNoise` scaled by
    ``drift`` (1 = its defaults), plus turn and timing ``faults`` (its other fields)."""
    base = OdometryNoise()
    return dataclasses.replace(base, **{name: getattr(base, name) * drift for name in _DRIFT_FIELDS}, **faults)


# ------------------------------------------------------------------------------ families


def _corridor_walls(length: float, width: float, rng: np.random.Generator) -> list:
    """A corridor along x from 0 to ``length`` with door recesses every few metres."""
    segs = [(-2.0, -width / 2, -2.0, width / 2), (length, -width / 2, length, width / 2)]
    for side in (-1, 1):
        y = side * width / 2
        x = -2.0
        while x < length:
            gap_at = x + rng.uniform(3.0, 6.0)
            stop = min(gap_at, length)
            segs.append((x, y, stop, y))
            if gap_at < length - 1.5:  # a door recess 1 m wide, 0.3 m deep
                segs += [(stop, y, stop, y + side * 0.3), (stop, y + side * 0.3, stop + 1.0, y + side * 0.3),
                         (stop + 1.0, y + side * 0.3, stop + 1.0, y)]
            x = stop + 1.0
    return segs


@_family("corridor", "a corridor with door recesses and pillars, no movers")
def corridor(seed: int, *, n_scans: int = 120, length_m: float = 30.0, width_m: float = 2.6,
             robot_speed_mps: float = 0.5, n_beams: int = 180, max_range_m: float = 30.0,
             range_noise_m: float = 0.01, dropout: float = 0.005, drift: float = 1.0, dt_s: float = 0.2) -> Scene:
    rng = np.random.default_rng(np.random.SeedSequence([seed, 1]))
    segs = _corridor_walls(length_m, width_m, rng)
    pillars = np.array([[x, rng.choice([-1, 1]) * (width_m / 2 - 0.25), 0.15] for x in np.arange(4.0, length_m, 7.0)])
    world = World(np.array(segs, float), pillars=pillars)
    return simulate(world, [], np.array([[0.0, 0.0], [length_m, 0.0]]), robot_speed_mps=robot_speed_mps,
                    n_scans=n_scans, seed=seed, sensor=_sensor(n_beams, max_range_m, range_noise_m, dropout, dt_s),
                    odom=_odom(drift), source=f"<scene corridor seed={seed}>")


@_family("crowd", "a hall full of walking people, some passing close: movers are most beams of some scans")
def crowd(seed: int, *, n_scans: int = 120, n_people: int = 24, n_close: int = 6, speed_mps: float = 1.2,
          robot_speed_mps: float = 0.2, n_beams: int = 180, max_range_m: float = 30.0,
          range_noise_m: float = 0.01, dropout: float = 0.005, drift: float = 1.0, dt_s: float = 0.2) -> Scene:
    rng = np.random.default_rng(np.random.SeedSequence([seed, 2]))
    w, h = 24.0, 16.0
    segs = box_segments(-4.0, -h / 2, w - 4.0, h / 2)
    pillars = np.array([[x, y, 0.3] for x in (2.0, 10.0, 16.0) for y in (-4.0, 4.0)])
    movers = []
    for _ in range(n_people):  # wander between random points of the hall
        pts = rng.uniform([-3.0, -h / 2 + 1], [w - 5.0, h / 2 - 1], size=(4, 2))
        movers.append(Mover("person", pts, speed_mps * rng.uniform(0.7, 1.3), start_m=rng.uniform(0, 20), loop=True))
    # A group walking side by side across the robot's path, 1-3 m in front of it, back and forth.
    robot_end = robot_speed_mps * n_scans * dt_s
    for j in range(n_close):
        x = rng.uniform(1.0, 3.0 + robot_end)
        lane = (j - n_close / 2) * 0.5
        pts = np.array([[x + lane, -5.0], [x + lane, 5.0]])
        movers.append(Mover("person", pts, speed_mps, start_m=rng.uniform(0, 10), loop=False))
    return simulate(World(np.array(segs, float), pillars=pillars), movers, np.array([[0.0, 0.0], [w, 0.0]]),
                    robot_speed_mps=robot_speed_mps, n_scans=n_scans, seed=seed,
                    sensor=_sensor(n_beams, max_range_m, range_noise_m, dropout, dt_s), odom=_odom(drift),
                    source=f"<scene crowd seed={seed}>")


@_family("street", "a street with fast cars at long range, parked cars and pedestrians; the robot on the pavement")
def street(seed: int, *, n_scans: int = 120, n_cars: int = 8, car_speed_mps: float = 12.0, n_people: int = 4,
           robot_speed_mps: float = 1.0, n_beams: int = 180, max_range_m: float = 60.0,
           range_noise_m: float = 0.02, dropout: float = 0.01, drift: float = 1.0, dt_s: float = 0.2) -> Scene:
    rng = np.random.default_rng(np.random.SeedSequence([seed, 3]))
    segs = []
    for side in (-1, 1):  # facades with side streets
        x = -80.0
        while x < 160.0:
            length = rng.uniform(15.0, 40.0)
            y = side * (12.0 + rng.uniform(0.0, 1.5))
            segs.append((x, y, x + length, y))
            x += length + rng.uniform(6.0, 12.0)
    parked = [[x, -6.5, 0.0, 2.2, 0.9] for x in np.arange(-20.0, 120.0, 11.0) if rng.random() < 0.5]
    movers = []
    for j in range(n_cars):
        lane = [-4.5, -1.5, 1.5, 4.5][j % 4]
        # One way along the street, back on a road far out of range: a loop without jumps.
        far = lane + 400.0
        pts = np.array([[-250.0, lane], [250.0, lane], [250.0, far], [-250.0, far]])
        if lane > 0:
            pts = np.array([[250.0, lane], [-250.0, lane], [-250.0, far], [250.0, far]])
        movers.append(Mover("car", pts, car_speed_mps * rng.uniform(0.8, 1.2), start_m=rng.uniform(0, 500),
                            loop=True, half_size_m=(2.25, 0.9)))
    for _ in range(n_people):  # the far pavement
        x0 = rng.uniform(-10.0, 60.0)
        movers.append(Mover("person", np.array([[x0, 9.0], [x0 + 30.0, 9.0]]), rng.uniform(1.0, 1.5),
                            start_m=rng.uniform(0, 30), loop=False))
    return simulate(World(np.array(segs, float), boxes=np.array(parked, float).reshape(-1, 5)), movers,
                    np.array([[0.0, -9.0], [200.0, -9.0]]), robot_speed_mps=robot_speed_mps, n_scans=n_scans,
                    seed=seed, sensor=_sensor(n_beams, max_range_m, range_noise_m, dropout, dt_s),
                    odom=_odom(drift), source=f"<scene street seed={seed}>")


@_family("stop_and_go", "a room where people walk a few seconds, stand a few seconds, and walk on")
def stop_and_go(seed: int, *, n_scans: int = 120, n_people: int = 6, speed_mps: float = 1.0, walk_s: float = 3.0,
                stop_s: float = 3.0, robot_speed_mps: float = 0.3, n_beams: int = 180, max_range_m: float = 30.0,
                range_noise_m: float = 0.01, dropout: float = 0.005, drift: float = 1.0, dt_s: float = 0.2) -> Scene:
    rng = np.random.default_rng(np.random.SeedSequence([seed, 4]))
    segs = box_segments(-2.0, -5.0, 14.0, 5.0)
    boxes = np.array([[4.0, 3.5, 0.0, 1.0, 0.5], [9.0, -3.8, 0.3, 0.8, 0.4], [11.5, 2.5, 0.0, 0.5, 0.5]])
    movers = []
    for _ in range(n_people):
        pts = rng.uniform([0.5, -4.0], [12.5, 4.0], size=(3, 2))
        movers.append(Mover("person", pts, speed_mps * rng.uniform(0.8, 1.2), start_m=rng.uniform(0, 10), loop=True,
                            walk_s=walk_s * rng.uniform(0.7, 1.3), stop_s=stop_s * rng.uniform(0.7, 1.3),
                            phase_s=rng.uniform(0, walk_s + stop_s)))
    return simulate(World(np.array(segs, float), boxes=boxes), movers, np.array([[0.0, 0.0], [12.0, 0.5]]),
                    robot_speed_mps=robot_speed_mps, n_scans=n_scans, seed=seed,
                    sensor=_sensor(n_beams, max_range_m, range_noise_m, dropout, dt_s), odom=_odom(drift),
                    source=f"<scene stop_and_go seed={seed}>")


@_family("follow", "a person walking just ahead of the robot at its speed (still relative to it, moving in the world)")
def follow(seed: int, *, n_scans: int = 120, gap_m: float = 1.5, offset_m: float = 0.3, speed_mps: float = 0.6,
           n_beams: int = 180, max_range_m: float = 30.0, range_noise_m: float = 0.01, dropout: float = 0.005,
           drift: float = 1.0, dt_s: float = 0.2) -> Scene:
    rng = np.random.default_rng(np.random.SeedSequence([seed, 5]))
    length = speed_mps * n_scans * dt_s + gap_m + 8.0
    segs = _corridor_walls(length, 3.0, rng)
    path = np.array([[0.0, 0.0], [length, 0.0]])
    person = Mover("person", path + [0.0, offset_m], speed_mps, start_m=gap_m)
    return simulate(World(np.array(segs, float)), [person], path, robot_speed_mps=speed_mps, n_scans=n_scans,
                    seed=seed, sensor=_sensor(n_beams, max_range_m, range_noise_m, dropout, dt_s),
                    odom=_odom(drift), source=f"<scene follow seed={seed}>")


@_family("office", "rooms off a corridor; a few people walk in and out of the rooms")
def office(seed: int, *, n_scans: int = 120, n_people: int = 3, speed_mps: float = 1.0,
           robot_speed_mps: float = 0.4, n_beams: int = 180, max_range_m: float = 30.0,
           range_noise_m: float = 0.01, dropout: float = 0.005, drift: float = 1.0, dt_s: float = 0.2) -> Scene:
    rng = np.random.default_rng(np.random.SeedSequence([seed, 6]))
    length, half = 30.0, 1.25
    segs = [(-2.0, -6.0, -2.0, 6.0), (length, -6.0, length, 6.0), (-2.0, -6.0, length, -6.0), (-2.0, 6.0, length, 6.0)]
    doors = []
    for side in (-1, 1):
        x = -2.0
        for k in range(int((length + 2.0) // 5.0)):
            door = x + 5.0 * k + 2.0
            doors.append((door + 0.5, side))
            segs += [(x + 5.0 * k, side * half, door, side * half), (door + 1.0, side * half, x + 5.0 * (k + 1), side * half)]
            segs.append((x + 5.0 * (k + 1), side * half, x + 5.0 * (k + 1), side * 6.0))  # room partitions
    movers = []
    for _ in range(n_people):
        door_x, side = doors[rng.integers(len(doors))]
        inside = side * rng.uniform(3.0, 4.5)
        pts = np.array([[door_x + rng.uniform(-1.5, 1.5), inside], [door_x, side * 2.0], [door_x, 0.0],
                        [door_x + rng.uniform(-4.0, 4.0), side * -0.5]])
        movers.append(Mover("person", pts, speed_mps * rng.uniform(0.8, 1.2), start_m=rng.uniform(0, 10)))
    return simulate(World(np.array(segs, float)), movers, np.array([[0.0, 0.2], [length - 1.0, 0.2]]),
                    robot_speed_mps=robot_speed_mps, n_scans=n_scans, seed=seed,
                    sensor=_sensor(n_beams, max_range_m, range_noise_m, dropout, dt_s), odom=_odom(drift),
                    source=f"<scene office seed={seed}>")


# ------------------------------------------------------------------------------ families whose geometry follows the seed

SENSOR_FOVS_DEG = (180.0, 190.0, 240.0, 270.0)  # drawn for sensor='random' (SICK LMS/TiM, Hokuyo URG/UTM)
SENSOR_SPACINGS_DEG = (0.25, 1.0 / 3.0, 0.5, 1.0)


def _stream(seed: int, family: int, part: int) -> np.random.Generator:
    """Independent generators per part (0 building, 1 robot route, 2 people, 3 sensor), so that
    e.g. the static variant of a family, or another sensor, keeps the same building and route."""
    return np.random.default_rng(np.random.SeedSequence([seed, family, part]))


def _drawn_sensor(rng: np.random.Generator, mode: str, *, n_beams: int, fov_deg: float, max_range_m: float,
                  range_noise_m: float, scan_time_s: float, dropout: float, dt_s: float) -> Sensor:
    """The sensor of a family with ``sensor='random'|'default'``: explicit values (n_beams > 0,
    fov_deg > 0, max_range_m > 0, range_noise_m >= 0, scan_time_s >= 0) win over the draw
    ('random': FOV from SENSOR_FOVS_DEG, beam spacing from SENSOR_SPACINGS_DEG, range noise
    0.005-0.03 m, max range 8-30 m, a sweep of 10-100 ms per turn) or over :class:`Sensor`'s
    defaults ('default': 180 beams over 180 deg, 30 m, 0.01 m, no sweep)."""
    if mode not in ("random", "default"):
        raise ConfigError(f"sensor={mode!r}: expected 'random' or 'default'")
    draw = dict(fov=float(rng.choice(SENSOR_FOVS_DEG)), spacing=float(rng.choice(SENSOR_SPACINGS_DEG)),
                max_range=float(rng.uniform(8.0, 30.0)), noise=float(rng.uniform(0.005, 0.03)),
                period=float(rng.uniform(0.01, 0.1)))
    base = Sensor()
    if mode == "default":
        draw = dict(fov=180.0, spacing=180.0 / base.n_beams, max_range=base.max_range_m, noise=base.range_noise_m, period=0.0)
    fov = fov_deg if fov_deg > 0 else draw["fov"]
    if not (0 < fov <= 360):
        raise ConfigError(f"fov_deg={fov}: expected 0 < fov_deg <= 360")
    n = n_beams if n_beams > 0 else int(round(fov / draw["spacing"]))
    sensor = _sensor(n, max_range_m if max_range_m > 0 else draw["max_range"],
                     range_noise_m if range_noise_m >= 0 else draw["noise"], dropout, dt_s)
    sweep = scan_time_s if scan_time_s >= 0 else min(draw["period"] * fov / 360.0, dt_s)
    fov_rad = math.pi if fov == 180.0 else math.radians(fov)
    return dataclasses.replace(sensor, fov_rad=fov_rad, scan_time_s=sweep)


def _faults(dt_s: float, **faults: float) -> dict:
    jitter = faults.get("stamp_jitter_s", 0.0)
    if not (0 <= jitter < dt_s / 2):
        raise ConfigError(f"stamp_jitter_s={jitter}: expected 0 <= stamp_jitter_s < dt_s / 2 = {dt_s / 2:g}")
    return faults


def _n_people(rng: np.random.Generator, lo: int, hi: int) -> int:
    if not (0 <= lo <= hi):
        raise ConfigError(f"min_people={lo}, max_people={hi}: expected 0 <= min_people <= max_people")
    return int(rng.integers(lo, hi + 1))


def _building_scene(name: str, family: int, seed: int, layout: Layout, route: RouteKnobs, *, n_scans: int,
                    dt_s: float, people: tuple[int, int, float, float] | None, sensor: Sensor,
                    odom: OdometryNoise) -> Scene:
    """A scene in a random building: layout and route drawn from ``seed`` (streams of ``family``)."""
    if n_scans < 1:
        raise ConfigError(f"n_scans={n_scans}: expected >= 1")
    building = random_building(_stream(seed, family, 0), layout)
    duration = n_scans * dt_s + 1.0
    traj, entered = robot_route(building, _stream(seed, family, 1), route, duration)
    movers = []
    if people is not None:
        lo, hi, speed, stop_go = people
        rng = _stream(seed, family, 2)
        movers = walkers(building, rng, _n_people(rng, lo, hi), traj, entered, speed_mps=speed, stop_go_p=stop_go)
    world = World(building.segments, pillars=building.pillars, boxes=building.boxes)
    return simulate(world, movers, traj, n_scans=n_scans, seed=seed, sensor=sensor, odom=odom,
                    source=f"<scene {name} seed={seed}>")


ROOMS_LAYOUT = Layout()
TURNING_LAYOUT = Layout(n_horizontal=(2,), n_vertical=(2, 3), length_m=(16.0, 24.0), width_m=(1.6, 2.6),
                        spacing_m=(4.0, 7.0), cross_spacing_m=4.5, stub_m=(3.0, 6.0), open_area_p=0.2)


def _rooms(name: str, seed: int, people, *, n_scans, dt_s, robot_speed_mps, turn_rate_rad_s, p_in_place, sensor,
           n_beams, fov_deg, max_range_m, range_noise_m, scan_time_s, dropout, drift, turn_scale_bias, slip_per_rad,
           lateral_slip_m_per_rad, time_offset_s, stamp_jitter_s) -> Scene:
    sens = _drawn_sensor(_stream(seed, 7, 3), sensor, n_beams=n_beams, fov_deg=fov_deg, max_range_m=max_range_m,
                         range_noise_m=range_noise_m, scan_time_s=scan_time_s, dropout=dropout, dt_s=dt_s)
    odom = _odom(drift, **_faults(dt_s, turn_scale_bias=turn_scale_bias, slip_per_rad=slip_per_rad,
                                  lateral_slip_m_per_rad=lateral_slip_m_per_rad, time_offset_s=time_offset_s,
                                  stamp_jitter_s=stamp_jitter_s))
    knobs = RouteKnobs(speed_mps=robot_speed_mps, turn_rate_rad_s=turn_rate_rad_s, p_in_place=p_in_place)
    return _building_scene(name, 7, seed, ROOMS_LAYOUT, knobs, n_scans=n_scans, dt_s=dt_s, people=people,
                           sensor=sens, odom=odom)


@_family("rooms", "a random building per seed (corridors, rooms, doors, furniture, pillars, open areas), "
                  "2-6 people, a turning robot, a sensor drawn per seed")
def rooms(seed: int, *, n_scans: int = 150, dt_s: float = 0.2, min_people: int = 2, max_people: int = 6,
          speed_mps: float = 1.1, stop_go_p: float = 0.4, robot_speed_mps: float = 0.5, turn_rate_rad_s: float = 1.3,
          p_in_place: float = 0.4, sensor: str = "random", n_beams: int = 0, fov_deg: float = 0.0,
          max_range_m: float = 0.0, range_noise_m: float = -1.0, scan_time_s: float = -1.0, dropout: float = 0.005,
          drift: float = 1.0, turn_scale_bias: float = 0.0, slip_per_rad: float = 0.0,
          lateral_slip_m_per_rad: float = 0.0, time_offset_s: float = 0.0, stamp_jitter_s: float = 0.0) -> Scene:
    """Sensor: ``sensor='random'`` draws FOV, beam spacing, range noise, max range and sweep time
    per seed, ``'default'`` takes :class:`Sensor`'s; n_beams, fov_deg, max_range_m (> 0) and
    range_noise_m, scan_time_s (>= 0) given explicitly win."""
    return _rooms("rooms", seed, (min_people, max_people, speed_mps, stop_go_p), n_scans=n_scans, dt_s=dt_s,
                  robot_speed_mps=robot_speed_mps, turn_rate_rad_s=turn_rate_rad_s, p_in_place=p_in_place,
                  sensor=sensor, n_beams=n_beams, fov_deg=fov_deg, max_range_m=max_range_m,
                  range_noise_m=range_noise_m, scan_time_s=scan_time_s, dropout=dropout, drift=drift,
                  turn_scale_bias=turn_scale_bias, slip_per_rad=slip_per_rad,
                  lateral_slip_m_per_rad=lateral_slip_m_per_rad, time_offset_s=time_offset_s,
                  stamp_jitter_s=stamp_jitter_s)


@_family("rooms_static", "the buildings, robot routes and sensors of 'rooms' (same seed, same world), no movers")
def rooms_static(seed: int, *, n_scans: int = 150, dt_s: float = 0.2, robot_speed_mps: float = 0.5,
                 turn_rate_rad_s: float = 1.3, p_in_place: float = 0.4, sensor: str = "random", n_beams: int = 0,
                 fov_deg: float = 0.0, max_range_m: float = 0.0, range_noise_m: float = -1.0,
                 scan_time_s: float = -1.0, dropout: float = 0.005, drift: float = 1.0, turn_scale_bias: float = 0.0,
                 slip_per_rad: float = 0.0, lateral_slip_m_per_rad: float = 0.0, time_offset_s: float = 0.0,
                 stamp_jitter_s: float = 0.0) -> Scene:
    return _rooms("rooms_static", seed, None, n_scans=n_scans, dt_s=dt_s, robot_speed_mps=robot_speed_mps,
                  turn_rate_rad_s=turn_rate_rad_s, p_in_place=p_in_place, sensor=sensor, n_beams=n_beams,
                  fov_deg=fov_deg, max_range_m=max_range_m, range_noise_m=range_noise_m, scan_time_s=scan_time_s,
                  dropout=dropout, drift=drift, turn_scale_bias=turn_scale_bias, slip_per_rad=slip_per_rad,
                  lateral_slip_m_per_rad=lateral_slip_m_per_rad, time_offset_s=time_offset_s,
                  stamp_jitter_s=stamp_jitter_s)


FURNISHED_LAYOUT = Layout(furniture=(1, 4), legs_p=0.7, chairs=(1, 5))


def _furnished(name: str, seed: int, people, *, n_scans, dt_s, robot_speed_mps, turn_rate_rad_s, p_in_place, sensor,
               dropout, drift, mixed_pixel_p) -> Scene:
    sens = _drawn_sensor(_stream(seed, 10, 3), sensor, n_beams=0, fov_deg=0.0, max_range_m=0.0, range_noise_m=-1.0,
                         scan_time_s=-1.0, dropout=dropout, dt_s=dt_s)
    sens = dataclasses.replace(sens, mixed_pixel_p=mixed_pixel_p)  # checked by simulate
    knobs = RouteKnobs(speed_mps=robot_speed_mps, turn_rate_rad_s=turn_rate_rad_s, p_in_place=p_in_place)
    return _building_scene(name, 10, seed, FURNISHED_LAYOUT, knobs, n_scans=n_scans, dt_s=dt_s, people=people,
                           sensor=sens, odom=_odom(drift))


@_family("furnished", "random buildings whose rooms hold tables on legs and chairs (legs 1.6-5 cm thick, hit by "
                      "some scans only), mixed pixels at depth jumps (robotdata5's clutter), a 10 Hz laser drawn "
                      "per seed, 2-5 people")
def furnished(seed: int, *, n_scans: int = 200, dt_s: float = 0.1, min_people: int = 2, max_people: int = 5,
              speed_mps: float = 1.0, stop_go_p: float = 0.4, robot_speed_mps: float = 0.5,
              turn_rate_rad_s: float = 1.3, p_in_place: float = 0.4, sensor: str = "random", dropout: float = 0.005,
              drift: float = 1.0, mixed_pixel_p: float = 0.3) -> Scene:
    return _furnished("furnished", seed, (min_people, max_people, speed_mps, stop_go_p), n_scans=n_scans, dt_s=dt_s,
                      robot_speed_mps=robot_speed_mps, turn_rate_rad_s=turn_rate_rad_s, p_in_place=p_in_place,
                      sensor=sensor, dropout=dropout, drift=drift, mixed_pixel_p=mixed_pixel_p)


@_family("furnished_static", "the buildings, furniture, routes and sensors of 'furnished' (same seed), no movers")
def furnished_static(seed: int, *, n_scans: int = 200, dt_s: float = 0.1, robot_speed_mps: float = 0.5,
                     turn_rate_rad_s: float = 1.3, p_in_place: float = 0.4, sensor: str = "random",
                     dropout: float = 0.005, drift: float = 1.0, mixed_pixel_p: float = 0.3) -> Scene:
    return _furnished("furnished_static", seed, None, n_scans=n_scans, dt_s=dt_s, robot_speed_mps=robot_speed_mps,
                      turn_rate_rad_s=turn_rate_rad_s, p_in_place=p_in_place, sensor=sensor, dropout=dropout,
                      drift=drift, mixed_pixel_p=mixed_pixel_p)


def _turning(name: str, seed: int, people, *, n_scans, dt_s, robot_speed_mps, turn_rate_rad_s, p_in_place, n_beams,
             max_range_m, range_noise_m, dropout, drift, turn_scale_bias, slip_per_rad, lateral_slip_m_per_rad,
             time_offset_s, stamp_jitter_s) -> Scene:
    sens = _sensor(n_beams, max_range_m, range_noise_m, dropout, dt_s)
    odom = _odom(drift, **_faults(dt_s, turn_scale_bias=turn_scale_bias, slip_per_rad=slip_per_rad,
                                  lateral_slip_m_per_rad=lateral_slip_m_per_rad, time_offset_s=time_offset_s,
                                  stamp_jitter_s=stamp_jitter_s))
    knobs = RouteKnobs(speed_mps=robot_speed_mps, turn_rate_rad_s=turn_rate_rad_s, p_turn=0.9, p_room=0.25,
                       p_in_place=p_in_place, lead_in_m=(1.0, 3.0))
    return _building_scene(name, 9, seed, TURNING_LAYOUT, knobs, n_scans=n_scans, dt_s=dt_s, people=people,
                           sensor=sens, odom=odom)


@_family("turning", "narrow corridor loops, sharp turns and turns in place, a 40 ms laser-odometry offset, "
                    "+-30 ms stamp jitter, turn scale bias and slip (robotdata5's failure), a few people")
def turning(seed: int, *, n_scans: int = 150, dt_s: float = 0.1, min_people: int = 2, max_people: int = 4,
            speed_mps: float = 1.1, stop_go_p: float = 0.3, robot_speed_mps: float = 0.6,
            turn_rate_rad_s: float = 1.3, p_in_place: float = 0.6, n_beams: int = 180, max_range_m: float = 30.0,
            range_noise_m: float = 0.01, dropout: float = 0.005, drift: float = 1.0, turn_scale_bias: float = 0.03,
            slip_per_rad: float = 0.03, lateral_slip_m_per_rad: float = 0.01, time_offset_s: float = 0.04,
            stamp_jitter_s: float = 0.03) -> Scene:
    return _turning("turning", seed, (min_people, max_people, speed_mps, stop_go_p), n_scans=n_scans, dt_s=dt_s,
                    robot_speed_mps=robot_speed_mps, turn_rate_rad_s=turn_rate_rad_s, p_in_place=p_in_place,
                    n_beams=n_beams, max_range_m=max_range_m, range_noise_m=range_noise_m, dropout=dropout,
                    drift=drift, turn_scale_bias=turn_scale_bias, slip_per_rad=slip_per_rad,
                    lateral_slip_m_per_rad=lateral_slip_m_per_rad, time_offset_s=time_offset_s,
                    stamp_jitter_s=stamp_jitter_s)


@_family("turning_static", "the worlds, routes and odometry faults of 'turning' (same seed), no movers")
def turning_static(seed: int, *, n_scans: int = 150, dt_s: float = 0.1, robot_speed_mps: float = 0.6,
                   turn_rate_rad_s: float = 1.3, p_in_place: float = 0.6, n_beams: int = 180,
                   max_range_m: float = 30.0, range_noise_m: float = 0.01, dropout: float = 0.005,
                   drift: float = 1.0, turn_scale_bias: float = 0.03, slip_per_rad: float = 0.03,
                   lateral_slip_m_per_rad: float = 0.01, time_offset_s: float = 0.04,
                   stamp_jitter_s: float = 0.03) -> Scene:
    return _turning("turning_static", seed, None, n_scans=n_scans, dt_s=dt_s, robot_speed_mps=robot_speed_mps,
                    turn_rate_rad_s=turn_rate_rad_s, p_in_place=p_in_place, n_beams=n_beams,
                    max_range_m=max_range_m, range_noise_m=range_noise_m, dropout=dropout, drift=drift,
                    turn_scale_bias=turn_scale_bias, slip_per_rad=slip_per_rad,
                    lateral_slip_m_per_rad=lateral_slip_m_per_rad, time_offset_s=time_offset_s,
                    stamp_jitter_s=stamp_jitter_s)


@_family("hall", "a big hall per seed: walls 15-40 m away, long grazing partitions, rows of pillars, "
                 "a few people; the robot turns in place")
def hall(seed: int, *, n_scans: int = 150, dt_s: float = 0.2, min_people: int = 2, max_people: int = 5,
         speed_mps: float = 1.1, stop_go_p: float = 0.3, robot_speed_mps: float = 0.5, turn_rate_rad_s: float = 1.3,
         p_in_place: float = 0.8, n_beams: int = 360, max_range_m: float = 50.0, range_noise_m: float = 0.02,
         dropout: float = 0.005, drift: float = 1.0, turn_scale_bias: float = 0.0, slip_per_rad: float = 0.0,
         lateral_slip_m_per_rad: float = 0.0, time_offset_s: float = 0.0, stamp_jitter_s: float = 0.0) -> Scene:
    if n_scans < 1:
        raise ConfigError(f"n_scans={n_scans}: expected >= 1")
    sens = _sensor(n_beams, max_range_m, range_noise_m, dropout, dt_s)
    odom = _odom(drift, **_faults(dt_s, turn_scale_bias=turn_scale_bias, slip_per_rad=slip_per_rad,
                                  lateral_slip_m_per_rad=lateral_slip_m_per_rad, time_offset_s=time_offset_s,
                                  stamp_jitter_s=stamp_jitter_s))
    knobs = RouteKnobs(speed_mps=robot_speed_mps, turn_rate_rad_s=turn_rate_rad_s, p_in_place=p_in_place)
    rng = _stream(seed, 8, 0)
    segs, pillars, boxes, traj, people = random_hall(rng, knobs, n_scans * dt_s + 1.0,
                                                     _n_people(rng, min_people, max_people),
                                                     speed_mps=speed_mps, stop_go_p=stop_go_p)
    return simulate(World(segs, pillars=pillars, boxes=boxes), people, traj, n_scans=n_scans, seed=seed, sensor=sens,
                    odom=odom, source=f"<scene hall seed={seed}>")


# ------------------------------------------------------------------------------ families where the two truths part


REVISIT_LAYOUT = Layout(furniture=(1, 4))


def _revisit(name: str, seed: int, changes: bool, *, n_scans, dt_s, robot_speed_mps, turn_rate_rad_s, p_in_place,
             sensor, dropout, drift, people, standing, removed, added, moved, doors) -> Scene:
    if n_scans < 1:
        raise ConfigError(f"n_scans={n_scans}: expected >= 1")
    sens = _drawn_sensor(_stream(seed, 11, 3), sensor, n_beams=0, fov_deg=0.0, max_range_m=0.0, range_noise_m=-1.0,
                         scan_time_s=-1.0, dropout=dropout, dt_s=dt_s)
    building = random_building(_stream(seed, 11, 0), REVISIT_LAYOUT)
    duration = n_scans * dt_s + 1.0
    knobs = RouteKnobs(speed_mps=robot_speed_mps, turn_rate_rad_s=turn_rate_rad_s, p_in_place=p_in_place,
                       p_room=0.3, return_trip=True)
    traj, entered = robot_route(building, _stream(seed, 11, 1), knobs, duration)
    if not changes:
        world = World(building.segments, pillars=building.pillars, boxes=building.boxes)
        return simulate(world, [], traj, n_scans=n_scans, seed=seed, sensor=sens, odom=_odom(drift),
                        source=f"<scene {name} seed={seed}>")
    t_change = duration / 2
    view = route_view(traj, sens.fov_rad, min(sens.max_range_m, 8.0))
    ch = rearrange(building, _stream(seed, 11, 4), REVISIT_LAYOUT, traj, entered, t_change, view, removed=removed,
                   added=added, moved=moved, doors=doors)
    every_box = np.concatenate([ch.boxes, ch.fixtures])
    rng = _stream(seed, 11, 2)
    lo, hi, speed, stop_go = people
    keep_out = list(entered) + list(ch.door_rooms)
    saved, building.boxes = building.boxes, every_box  # walkers keep clear of every box that is ever there
    try:
        movers = walkers(building, rng, _n_people(rng, lo, hi), traj, keep_out, speed_mps=speed, stop_go_p=stop_go)
    finally:
        building.boxes = saved
    movers += standers(building, _stream(seed, 11, 5), _n_people(rng, *standing), traj, keep_out, t_change, view,
                       boxes=every_box)
    world = World(building.segments, pillars=building.pillars, boxes=ch.boxes, fixtures=ch.fixtures,
                  fixture_times=ch.fixture_times)
    return simulate(world, movers, traj, n_scans=n_scans, seed=seed, sensor=sens, odom=_odom(drift),
                    source=f"<scene {name} seed={seed}>")


@_family("revisit", "a random building driven through twice (out and back); between the visits furniture is "
                    "removed, brought in and moved and a door opens or shuts; people stand for a long time "
                    "and then leave (or arrive and stand), others walk; a sensor drawn per seed")
def revisit(seed: int, *, n_scans: int = 300, dt_s: float = 0.2, min_people: int = 1, max_people: int = 3,
            speed_mps: float = 1.1, stop_go_p: float = 0.3, min_standing: int = 1, max_standing: int = 3,
            removed: int = 1, added: int = 1, moved: int = 1, doors: int = 1, robot_speed_mps: float = 0.5,
            turn_rate_rad_s: float = 1.3, p_in_place: float = 0.4, sensor: str = "random", dropout: float = 0.005,
            drift: float = 1.0) -> Scene:
    """Map truth: everything that moves at some time (walkers, standers) and every piece of
    furniture or door leaf there for only one of the visits is not permanent; the instantaneous
    truth calls a stander static while it stands."""
    return _revisit("revisit", seed, True, n_scans=n_scans, dt_s=dt_s, robot_speed_mps=robot_speed_mps,
                    turn_rate_rad_s=turn_rate_rad_s, p_in_place=p_in_place, sensor=sensor, dropout=dropout,
                    drift=drift, people=(min_people, max_people, speed_mps, stop_go_p),
                    standing=(min_standing, max_standing), removed=removed, added=added, moved=moved, doors=doors)


@_family("revisit_static", "the buildings, routes and sensors of 'revisit' (same seed), nothing moved between the "
                           "visits and nobody there: every beam permanent")
def revisit_static(seed: int, *, n_scans: int = 300, dt_s: float = 0.2, robot_speed_mps: float = 0.5,
                   turn_rate_rad_s: float = 1.3, p_in_place: float = 0.4, sensor: str = "random",
                   dropout: float = 0.005, drift: float = 1.0) -> Scene:
    return _revisit("revisit_static", seed, False, n_scans=n_scans, dt_s=dt_s, robot_speed_mps=robot_speed_mps,
                    turn_rate_rad_s=turn_rate_rad_s, p_in_place=p_in_place, sensor=sensor, dropout=dropout,
                    drift=drift, people=None, standing=None, removed=0, added=0, moved=0, doors=0)


CAR_HALF_M = (2.25, 0.9)
PARK_Y_M = 5.2  # parked cars' centre lines (either side)
LANE_Y_M = 2.6  # traffic lanes' centre lines


def _manoeuvre(x_spot: float, side: float, out_m: float = 7.0, away_m: float = 80.0) -> np.ndarray:
    """The path of a car pulling out of a parallel parking space at (x_spot, side * PARK_Y_M) into
    its lane (an S-curve over ``out_m``), then driving ``away_m`` along it; cars on the +y side
    drive towards -x."""
    u = np.linspace(0.0, 1.0, 15)
    d = -side  # a car on the +y side faces -x
    x = x_spot + d * out_m * u
    y = side * (PARK_Y_M - (PARK_Y_M - LANE_Y_M) * (3 * u**2 - 2 * u**3))
    tail = np.array([[x[-1] + d * away_m, side * LANE_Y_M]])
    return np.concatenate([np.stack([x, y], axis=1), tail])


def _drive_schedule(t0: float, length_m: float, *, slow_mps: float, slow_m: float, fast_mps: float,
                    accel_mps2: float = 0.6, step_s: float = 0.25) -> tuple[tuple[float, ...], tuple[float, ...]]:
    """Timetable from standing at t0: accelerate to ``slow_mps`` for the first ``slow_m`` (the
    manoeuvre), then to ``fast_mps`` for the rest of ``length_m``."""
    ts, ss, v, s, t = [t0], [0.0], 0.0, 0.0, t0
    while s < length_m:
        target = slow_mps if s < slow_m else fast_mps
        v = min(target, v + accel_mps2 * step_s) if v < target else target
        s = min(length_m, s + v * step_s)
        t += step_s
        ts.append(t)
        ss.append(s)
    return tuple(ts), tuple(ss)


@_family("parking", "a street of parallel-parked cars driven along and back; cars pull out slowly and leave, "
                    "others arrive and park, one cruises beside the robot (long sides that slide along themselves), "
                    "people on the pavements")
def parking(seed: int, *, n_scans: int = 260, dt_s: float = 0.2, length_m: float = 24.0, robot_speed_mps: float = 1.0,
            leaving: int = 2, arriving: int = 2, cruising: int = 1, n_people: int = 3, manoeuvre_mps: float = 0.8,
            n_beams: int = 180, max_range_m: float = 30.0, range_noise_m: float = 0.02, dropout: float = 0.01,
            drift: float = 1.0) -> Scene:
    """Map truth: every car that moves at some time (leaving, arriving, cruising) and the people;
    the cars that stay parked are permanent. The instantaneous truth: a car while it moves."""
    if n_scans < 1 or length_m < 12:
        raise ConfigError(f"n_scans={n_scans}, length_m={length_m}: expected n_scans >= 1 and length_m >= 12")
    rng = np.random.default_rng(np.random.SeedSequence([seed, 12]))
    duration = n_scans * dt_s + 1.0
    segs = []
    for side in (-1, 1):  # facades with side streets
        x = -30.0
        while x < length_m + 30.0:
            run = rng.uniform(8.0, 20.0)
            y = side * (8.5 + rng.uniform(0.0, 1.0))
            segs.append((x, y, x + run, y))
            x += run + rng.uniform(4.0, 8.0)
    spots = [(x, side) for side in (-1.0, 1.0) for x in np.arange(-8.0, length_m + 8.0, 7.0) + rng.uniform(-0.5, 0.5)]
    order = rng.permutation(len(spots))
    n_move = min(leaving + arriving, len(spots))
    movers, parked = [], []
    for rank, k in enumerate(order):
        x, side = spots[int(k)]
        if rank < leaving:  # parked at the start, pulls out at a random time and leaves
            path = _manoeuvre(x, side)
            total = float(np.linalg.norm(np.diff(path, axis=0), axis=1).sum())
            sched = _drive_schedule(rng.uniform(0.1, 0.8) * duration, total, slow_mps=manoeuvre_mps * rng.uniform(0.8, 1.2),
                                    slow_m=8.0, fast_mps=rng.uniform(4.0, 7.0))
            movers.append(Mover("car", path, 1.0, schedule_s=sched[0], schedule_m=sched[1], half_size_m=CAR_HALF_M))
        elif rank < n_move:  # drives in along its lane and parks at a random time, then stands
            path = _manoeuvre(x, side)[::-1]  # from far along the lane into the space (reversing the pull-out)
            total = float(np.linalg.norm(np.diff(path, axis=0), axis=1).sum())
            fwd = _drive_schedule(0.0, total, slow_mps=manoeuvre_mps * rng.uniform(0.8, 1.2), slow_m=8.0,
                                  fast_mps=rng.uniform(4.0, 7.0))
            t_park = rng.uniform(0.2, 0.9) * duration
            # run the pull-out timetable backwards: the car slows into the space, arriving at t_park
            ts = tuple(t_park - t for t in fwd[0][::-1])
            ss = tuple(total - m for m in fwd[1][::-1])
            movers.append(Mover("car", path, 1.0, schedule_s=ts, schedule_m=ss, half_size_m=CAR_HALF_M))
        elif rng.random() < 0.6:  # stays parked: part of the world
            parked.append([x, side * PARK_Y_M, 0.0 if side < 0 else math.pi, *CAR_HALF_M])
    for j in range(cruising):  # a long vehicle at about the robot's speed in the lane beside it
        side = -1.0 if j % 2 == 0 else 1.0
        half = (rng.uniform(2.5, 5.0), rng.uniform(0.9, 1.2))
        speed = robot_speed_mps * rng.uniform(0.6, 1.6)
        if side < 0:  # beside the robot on its way out (+x) ...
            x0 = rng.uniform(-10.0, 5.0)
            path = np.array([[x0, -LANE_Y_M], [x0 + 400.0, -LANE_Y_M]])
        else:  # ... or on its way back (-x): near the far end when the robot turns round
            x0 = length_m + speed * (length_m / robot_speed_mps + 4.0) + rng.uniform(-5.0, 5.0)
            path = np.array([[x0, LANE_Y_M], [x0 - 400.0, LANE_Y_M]])
        movers.append(Mover("car", path, speed, half_size_m=half))
    for _ in range(n_people):  # along the pavements
        side = rng.choice([-1.0, 1.0])
        y = side * rng.uniform(6.7, 7.6)
        x0 = rng.uniform(-5.0, length_m)
        movers.append(Mover("person", np.array([[x0, y], [x0 + rng.choice([-1, 1]) * 25.0, y]]), rng.uniform(0.9, 1.5),
                            start_m=rng.uniform(0, 20)))
    route = np.array([[0.5, 0.0], [length_m, 0.0], [0.5, 0.0]])
    traj = drive(route, speed_mps=robot_speed_mps, in_place=np.array([False, True, False]),
                 turn_rates_rad_s=np.full(3, 1.0), duration_s=duration)
    sens = _sensor(n_beams, max_range_m, range_noise_m, dropout, dt_s)
    world = World(np.array(segs, float), boxes=np.array(parked, float).reshape(-1, 5))
    return simulate(world, movers, traj, n_scans=n_scans, seed=seed, sensor=sens, odom=_odom(drift),
                    source=f"<scene parking seed={seed}>")
