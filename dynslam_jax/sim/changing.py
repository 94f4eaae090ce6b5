"""Scene families where the two truths part: ``revisit`` (a building driven through twice,
furniture, doors and standing people changed between the visits), ``revisit_static`` and
``parking`` (cars that pull out and leave, arrive and park, one cruising beside the robot).
Registered in :data:`dynslam_jax.sim.scenes.SCENES` like the others."""

from __future__ import annotations

import math

import numpy as np

from ..errors import ConfigError
from .building import Layout, random_building
from .visits import RouteKnobs, rearrange, robot_route, route_view, standers, walkers
from .demo import Scene
from .trajectory import drive
from .world import Mover, World, simulate

from .scenes import drawn_sensor, odometry_noise, people_count, scene_family, seed_stream, sensor_of

__all__ = ["revisit", "revisit_static", "parking", "REVISIT_LAYOUT"]


REVISIT_LAYOUT = Layout(furniture=(1, 4))


def _revisit(name: str, seed: int, changes: bool, *, n_scans, dt_s, robot_speed_mps, turn_rate_rad_s, p_in_place,
             sensor, dropout, drift, people, standing, removed, added, moved, doors) -> Scene:
    if n_scans < 1:
        raise ConfigError(f"n_scans={n_scans}: expected >= 1")
    sens = drawn_sensor(seed_stream(seed, 11, 3), sensor, n_beams=0, fov_deg=0.0, max_range_m=0.0, range_noise_m=-1.0,
                         scan_time_s=-1.0, dropout=dropout, dt_s=dt_s)
    building = random_building(seed_stream(seed, 11, 0), REVISIT_LAYOUT)
    duration = n_scans * dt_s + 1.0
    knobs = RouteKnobs(speed_mps=robot_speed_mps, turn_rate_rad_s=turn_rate_rad_s, p_in_place=p_in_place,
                       p_room=0.3, return_trip=True)
    traj, entered = robot_route(building, seed_stream(seed, 11, 1), knobs, duration)
    if not changes:
        world = World(building.segments, pillars=building.pillars, boxes=building.boxes)
        return simulate(world, [], traj, n_scans=n_scans, seed=seed, sensor=sens, odom=odometry_noise(drift),
                        source=f"<scene {name} seed={seed}>")
    t_change = duration / 2
    view = route_view(traj, sens.fov_rad, min(sens.max_range_m, 8.0))
    ch = rearrange(building, seed_stream(seed, 11, 4), REVISIT_LAYOUT, traj, entered, t_change, view, removed=removed,
                   added=added, moved=moved, doors=doors)
    every_box = np.concatenate([ch.boxes, ch.fixtures])
    rng = seed_stream(seed, 11, 2)
    lo, hi, speed, stop_go = people
    keep_out = list(entered) + list(ch.door_rooms)
    saved, building.boxes = building.boxes, every_box  # walkers keep clear of every box that is ever there
    try:
        movers = walkers(building, rng, people_count(rng, lo, hi), traj, keep_out, speed_mps=speed, stop_go_p=stop_go)
    finally:
        building.boxes = saved
    movers += standers(building, seed_stream(seed, 11, 5), people_count(rng, *standing), traj, keep_out, t_change, view,
                       boxes=every_box)
    world = World(building.segments, pillars=building.pillars, boxes=ch.boxes, fixtures=ch.fixtures,
                  fixture_times=ch.fixture_times)
    return simulate(world, movers, traj, n_scans=n_scans, seed=seed, sensor=sens, odom=odometry_noise(drift),
                    source=f"<scene {name} seed={seed}>")


@scene_family("revisit", "a random building driven through twice (out and back); between the visits furniture is "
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


@scene_family("revisit_static", "the buildings, routes and sensors of 'revisit' (same seed), nothing moved between the "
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


@scene_family("parking", "a street of parallel-parked cars driven along and back; cars pull out slowly and leave, "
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
    sens = sensor_of(n_beams, max_range_m, range_noise_m, dropout, dt_s)
    world = World(np.array(segs, float), boxes=np.array(parked, float).reshape(-1, 5))
    return simulate(world, movers, traj, n_scans=n_scans, seed=seed, sensor=sens, odom=odometry_noise(drift),
                    source=f"<scene parking seed={seed}>")
