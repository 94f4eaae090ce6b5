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
from .visits import RouteKnobs, robot_route, walkers
from .demo import Scene
from .raycast import box_segments
from .world import Mover, OdometryNoise, Sensor, World, simulate

__all__ = ["SCENES", "SceneFamily", "make_scene", "scene_params", "scene_family", "drawn_sensor", "odometry_noise",
           "people_count", "seed_stream", "sensor_of"]


class SceneFamily(NamedTuple):
    name: str
    fn: Callable[..., Scene]
    doc: str


SCENES: dict[str, SceneFamily] = {}


def scene_family(name: str, doc: str):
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


def sensor_of(n_beams: int, max_range_m: float, range_noise_m: float, dropout: float, dt_s: float) -> Sensor:
    if not (0 < max_range_m < 80):
        raise ConfigError(f"max_range_m={max_range_m}: expected 0 < max_range_m < 80 (the log's no-return reading)")
    if not (0 <= dropout < 1) or range_noise_m < 0 or n_beams < 1 or dt_s <= 0:
        raise ConfigError("expected 0 <= dropout < 1, range_noise_m >= 0, n_beams >= 1, dt_s > 0")
    return Sensor(n_beams=n_beams, max_range_m=max_range_m, range_noise_m=range_noise_m, dropout=dropout, dt_s=dt_s)


_DRIFT_FIELDS = ("trans_sigma_m_per_sqrt_m", "rot_sigma_rad_per_sqrt_m", "turn_sigma_rad_per_sqrt_rad", "rot_bias_rad_per_m")


def odometry_noise(drift: float, **faults: float) -> OdometryNoise:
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


@scene_family("corridor", "a corridor with door recesses and pillars, no movers")
def corridor(seed: int, *, n_scans: int = 120, length_m: float = 30.0, width_m: float = 2.6,
             robot_speed_mps: float = 0.5, n_beams: int = 180, max_range_m: float = 30.0,
             range_noise_m: float = 0.01, dropout: float = 0.005, drift: float = 1.0, dt_s: float = 0.2) -> Scene:
    rng = np.random.default_rng(np.random.SeedSequence([seed, 1]))
    segs = _corridor_walls(length_m, width_m, rng)
    pillars = np.array([[x, rng.choice([-1, 1]) * (width_m / 2 - 0.25), 0.15] for x in np.arange(4.0, length_m, 7.0)])
    world = World(np.array(segs, float), pillars=pillars)
    return simulate(world, [], np.array([[0.0, 0.0], [length_m, 0.0]]), robot_speed_mps=robot_speed_mps,
                    n_scans=n_scans, seed=seed, sensor=sensor_of(n_beams, max_range_m, range_noise_m, dropout, dt_s),
                    odom=odometry_noise(drift), source=f"<scene corridor seed={seed}>")


@scene_family("crowd", "a hall full of walking people, some passing close: movers are most beams of some scans")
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
                    sensor=sensor_of(n_beams, max_range_m, range_noise_m, dropout, dt_s), odom=odometry_noise(drift),
                    source=f"<scene crowd seed={seed}>")


@scene_family("street", "a street with fast cars at long range, parked cars and pedestrians; the robot on the pavement")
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
                    seed=seed, sensor=sensor_of(n_beams, max_range_m, range_noise_m, dropout, dt_s),
                    odom=odometry_noise(drift), source=f"<scene street seed={seed}>")


@scene_family("stop_and_go", "a room where people walk a few seconds, stand a few seconds, and walk on")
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
                    sensor=sensor_of(n_beams, max_range_m, range_noise_m, dropout, dt_s), odom=odometry_noise(drift),
                    source=f"<scene stop_and_go seed={seed}>")


@scene_family("follow", "a person walking just ahead of the robot at its speed (still relative to it, moving in the world)")
def follow(seed: int, *, n_scans: int = 120, gap_m: float = 1.5, offset_m: float = 0.3, speed_mps: float = 0.6,
           n_beams: int = 180, max_range_m: float = 30.0, range_noise_m: float = 0.01, dropout: float = 0.005,
           drift: float = 1.0, dt_s: float = 0.2) -> Scene:
    rng = np.random.default_rng(np.random.SeedSequence([seed, 5]))
    length = speed_mps * n_scans * dt_s + gap_m + 8.0
    segs = _corridor_walls(length, 3.0, rng)
    path = np.array([[0.0, 0.0], [length, 0.0]])
    person = Mover("person", path + [0.0, offset_m], speed_mps, start_m=gap_m)
    return simulate(World(np.array(segs, float)), [person], path, robot_speed_mps=speed_mps, n_scans=n_scans,
                    seed=seed, sensor=sensor_of(n_beams, max_range_m, range_noise_m, dropout, dt_s),
                    odom=odometry_noise(drift), source=f"<scene follow seed={seed}>")


@scene_family("office", "rooms off a corridor; a few people walk in and out of the rooms")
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
                    sensor=sensor_of(n_beams, max_range_m, range_noise_m, dropout, dt_s), odom=odometry_noise(drift),
                    source=f"<scene office seed={seed}>")


# ------------------------------------------------------------------------------ families whose geometry follows the seed

SENSOR_FOVS_DEG = (180.0, 190.0, 240.0, 270.0)  # drawn for sensor='random' (SICK LMS/TiM, Hokuyo URG/UTM)
SENSOR_SPACINGS_DEG = (0.25, 1.0 / 3.0, 0.5, 1.0)


def seed_stream(seed: int, family: int, part: int) -> np.random.Generator:
    """Independent generators per part (0 building, 1 robot route, 2 people, 3 sensor), so that
    e.g. the static variant of a family, or another sensor, keeps the same building and route."""
    return np.random.default_rng(np.random.SeedSequence([seed, family, part]))


def drawn_sensor(rng: np.random.Generator, mode: str, *, n_beams: int, fov_deg: float, max_range_m: float,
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
    sensor = sensor_of(n, max_range_m if max_range_m > 0 else draw["max_range"],
                     range_noise_m if range_noise_m >= 0 else draw["noise"], dropout, dt_s)
    sweep = scan_time_s if scan_time_s >= 0 else min(draw["period"] * fov / 360.0, dt_s)
    fov_rad = math.pi if fov == 180.0 else math.radians(fov)
    return dataclasses.replace(sensor, fov_rad=fov_rad, scan_time_s=sweep)


def _faults(dt_s: float, **faults: float) -> dict:
    jitter = faults.get("stamp_jitter_s", 0.0)
    if not (0 <= jitter < dt_s / 2):
        raise ConfigError(f"stamp_jitter_s={jitter}: expected 0 <= stamp_jitter_s < dt_s / 2 = {dt_s / 2:g}")
    return faults


def people_count(rng: np.random.Generator, lo: int, hi: int) -> int:
    if not (0 <= lo <= hi):
        raise ConfigError(f"min_people={lo}, max_people={hi}: expected 0 <= min_people <= max_people")
    return int(rng.integers(lo, hi + 1))


def _building_scene(name: str, family: int, seed: int, layout: Layout, route: RouteKnobs, *, n_scans: int,
                    dt_s: float, people: tuple[int, int, float, float] | None, sensor: Sensor,
                    odom: OdometryNoise) -> Scene:
    """A scene in a random building: layout and route drawn from ``seed`` (streams of ``family``)."""
    if n_scans < 1:
        raise ConfigError(f"n_scans={n_scans}: expected >= 1")
    building = random_building(seed_stream(seed, family, 0), layout)
    duration = n_scans * dt_s + 1.0
    traj, entered = robot_route(building, seed_stream(seed, family, 1), route, duration)
    movers = []
    if people is not None:
        lo, hi, speed, stop_go = people
        rng = seed_stream(seed, family, 2)
        movers = walkers(building, rng, people_count(rng, lo, hi), traj, entered, speed_mps=speed, stop_go_p=stop_go)
    world = World(building.segments, pillars=building.pillars, boxes=building.boxes)
    return simulate(world, movers, traj, n_scans=n_scans, seed=seed, sensor=sensor, odom=odom,
                    source=f"<scene {name} seed={seed}>")


ROOMS_LAYOUT = Layout()
TURNING_LAYOUT = Layout(n_horizontal=(2,), n_vertical=(2, 3), length_m=(16.0, 24.0), width_m=(1.6, 2.6),
                        spacing_m=(4.0, 7.0), cross_spacing_m=4.5, stub_m=(3.0, 6.0), open_area_p=0.2)


def _rooms(name: str, seed: int, people, *, n_scans, dt_s, robot_speed_mps, turn_rate_rad_s, p_in_place, sensor,
           n_beams, fov_deg, max_range_m, range_noise_m, scan_time_s, dropout, drift, turn_scale_bias, slip_per_rad,
           lateral_slip_m_per_rad, time_offset_s, stamp_jitter_s) -> Scene:
    sens = drawn_sensor(seed_stream(seed, 7, 3), sensor, n_beams=n_beams, fov_deg=fov_deg, max_range_m=max_range_m,
                         range_noise_m=range_noise_m, scan_time_s=scan_time_s, dropout=dropout, dt_s=dt_s)
    odom = odometry_noise(drift, **_faults(dt_s, turn_scale_bias=turn_scale_bias, slip_per_rad=slip_per_rad,
                                  lateral_slip_m_per_rad=lateral_slip_m_per_rad, time_offset_s=time_offset_s,
                                  stamp_jitter_s=stamp_jitter_s))
    knobs = RouteKnobs(speed_mps=robot_speed_mps, turn_rate_rad_s=turn_rate_rad_s, p_in_place=p_in_place)
    return _building_scene(name, 7, seed, ROOMS_LAYOUT, knobs, n_scans=n_scans, dt_s=dt_s, people=people,
                           sensor=sens, odom=odom)


@scene_family("rooms", "a random building per seed (corridors, rooms, doors, furniture, pillars, open areas), "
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


@scene_family("rooms_static", "the buildings, robot routes and sensors of 'rooms' (same seed, same world), no movers")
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
    sens = drawn_sensor(seed_stream(seed, 10, 3), sensor, n_beams=0, fov_deg=0.0, max_range_m=0.0, range_noise_m=-1.0,
                         scan_time_s=-1.0, dropout=dropout, dt_s=dt_s)
    sens = dataclasses.replace(sens, mixed_pixel_p=mixed_pixel_p)  # checked by simulate
    knobs = RouteKnobs(speed_mps=robot_speed_mps, turn_rate_rad_s=turn_rate_rad_s, p_in_place=p_in_place)
    return _building_scene(name, 10, seed, FURNISHED_LAYOUT, knobs, n_scans=n_scans, dt_s=dt_s, people=people,
                           sensor=sens, odom=odometry_noise(drift))


@scene_family("furnished", "random buildings whose rooms hold tables on legs and chairs (legs 1.6-5 cm thick, hit by "
                      "some scans only), mixed pixels at depth jumps (robotdata5's clutter), a 10 Hz laser drawn "
                      "per seed, 2-5 people")
def furnished(seed: int, *, n_scans: int = 200, dt_s: float = 0.1, min_people: int = 2, max_people: int = 5,
              speed_mps: float = 1.0, stop_go_p: float = 0.4, robot_speed_mps: float = 0.5,
              turn_rate_rad_s: float = 1.3, p_in_place: float = 0.4, sensor: str = "random", dropout: float = 0.005,
              drift: float = 1.0, mixed_pixel_p: float = 0.3) -> Scene:
    return _furnished("furnished", seed, (min_people, max_people, speed_mps, stop_go_p), n_scans=n_scans, dt_s=dt_s,
                      robot_speed_mps=robot_speed_mps, turn_rate_rad_s=turn_rate_rad_s, p_in_place=p_in_place,
                      sensor=sensor, dropout=dropout, drift=drift, mixed_pixel_p=mixed_pixel_p)


@scene_family("furnished_static", "the buildings, furniture, routes and sensors of 'furnished' (same seed), no movers")
def furnished_static(seed: int, *, n_scans: int = 200, dt_s: float = 0.1, robot_speed_mps: float = 0.5,
                     turn_rate_rad_s: float = 1.3, p_in_place: float = 0.4, sensor: str = "random",
                     dropout: float = 0.005, drift: float = 1.0, mixed_pixel_p: float = 0.3) -> Scene:
    return _furnished("furnished_static", seed, None, n_scans=n_scans, dt_s=dt_s, robot_speed_mps=robot_speed_mps,
                      turn_rate_rad_s=turn_rate_rad_s, p_in_place=p_in_place, sensor=sensor, dropout=dropout,
                      drift=drift, mixed_pixel_p=mixed_pixel_p)


def _turning(name: str, seed: int, people, *, n_scans, dt_s, robot_speed_mps, turn_rate_rad_s, p_in_place, n_beams,
             max_range_m, range_noise_m, dropout, drift, turn_scale_bias, slip_per_rad, lateral_slip_m_per_rad,
             time_offset_s, stamp_jitter_s) -> Scene:
    sens = sensor_of(n_beams, max_range_m, range_noise_m, dropout, dt_s)
    odom = odometry_noise(drift, **_faults(dt_s, turn_scale_bias=turn_scale_bias, slip_per_rad=slip_per_rad,
                                  lateral_slip_m_per_rad=lateral_slip_m_per_rad, time_offset_s=time_offset_s,
                                  stamp_jitter_s=stamp_jitter_s))
    knobs = RouteKnobs(speed_mps=robot_speed_mps, turn_rate_rad_s=turn_rate_rad_s, p_turn=0.9, p_room=0.25,
                       p_in_place=p_in_place, lead_in_m=(1.0, 3.0))
    return _building_scene(name, 9, seed, TURNING_LAYOUT, knobs, n_scans=n_scans, dt_s=dt_s, people=people,
                           sensor=sens, odom=odom)


@scene_family("turning", "narrow corridor loops, sharp turns and turns in place, a 40 ms laser-odometry offset, "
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


@scene_family("turning_static", "the worlds, routes and odometry faults of 'turning' (same seed), no movers")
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


@scene_family("hall", "a big hall per seed: walls 15-40 m away, long grazing partitions, rows of pillars, "
                 "a few people; the robot turns in place")
def hall(seed: int, *, n_scans: int = 150, dt_s: float = 0.2, min_people: int = 2, max_people: int = 5,
         speed_mps: float = 1.1, stop_go_p: float = 0.3, robot_speed_mps: float = 0.5, turn_rate_rad_s: float = 1.3,
         p_in_place: float = 0.8, n_beams: int = 360, max_range_m: float = 50.0, range_noise_m: float = 0.02,
         dropout: float = 0.005, drift: float = 1.0, turn_scale_bias: float = 0.0, slip_per_rad: float = 0.0,
         lateral_slip_m_per_rad: float = 0.0, time_offset_s: float = 0.0, stamp_jitter_s: float = 0.0) -> Scene:
    if n_scans < 1:
        raise ConfigError(f"n_scans={n_scans}: expected >= 1")
    sens = sensor_of(n_beams, max_range_m, range_noise_m, dropout, dt_s)
    odom = odometry_noise(drift, **_faults(dt_s, turn_scale_bias=turn_scale_bias, slip_per_rad=slip_per_rad,
                                  lateral_slip_m_per_rad=lateral_slip_m_per_rad, time_offset_s=time_offset_s,
                                  stamp_jitter_s=stamp_jitter_s))
    knobs = RouteKnobs(speed_mps=robot_speed_mps, turn_rate_rad_s=turn_rate_rad_s, p_in_place=p_in_place)
    rng = seed_stream(seed, 8, 0)
    segs, pillars, boxes, traj, people = random_hall(rng, knobs, n_scans * dt_s + 1.0,
                                                     people_count(rng, min_people, max_people),
                                                     speed_mps=speed_mps, stop_go_p=stop_go_p)
    return simulate(World(segs, pillars=pillars, boxes=boxes), people, traj, n_scans=n_scans, seed=seed, sensor=sens,
                    odom=odom, source=f"<scene hall seed={seed}>")
