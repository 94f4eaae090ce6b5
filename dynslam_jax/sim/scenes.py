"""Parameterised scene families, by name in :data:`SCENES`; :func:`make_scene` builds one.

Every family is a function ``fn(seed, **params) -> Scene`` whose keyword parameters (with
their defaults, listed by :func:`scene_params`) set the density and speed of the movers, the
sensor range and the noise. The same name, seed and parameters give the same scene.
"""

from __future__ import annotations

import dataclasses
import inspect
from typing import Callable, NamedTuple

import numpy as np

from ..errors import ConfigError
from .demo import Scene
from .raycast import box_segments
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


def _odom(drift: float) -> OdometryNoise:
    """Odometry noise scaled by ``drift`` (1 = the defaults of :class:`OdometryNoise`)."""
    base = OdometryNoise()
    return dataclasses.replace(
        base, **{f.name: getattr(base, f.name) * drift for f in dataclasses.fields(base) if f.name != "scale_bias"}
    )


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
