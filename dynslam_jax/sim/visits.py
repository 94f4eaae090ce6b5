"""Routes through a building for the robot and for people, and what changes between two
visits of it (furniture moved, doors, people who stand and leave)."""

from __future__ import annotations

import dataclasses
import math
from typing import NamedTuple

import numpy as np

from .trajectory import Trajectory, drive
from .building import (CLEAR_M, PERSON_REACH_M, Building, Layout, box_corners, clearance, furnish, path_nodes,
                       point_box_distance, room_centre, sample_polyline, shortest_paths)
from .kinematics import along, follow_path, travelled
from .world import Mover

__all__ = ["RouteKnobs", "robot_route", "walkers", "draw_walker", "Changes", "View", "route_view", "in_view", "seen_before_and_after",
           "rearrange", "standers"]


@dataclasses.dataclass(frozen=True)
class RouteKnobs:
    """How the robot drives: speed, turn rates, which corners it turns in place."""

    speed_mps: float = 0.5
    turn_rate_rad_s: float = 1.3  # peak turn rate, drawn per corner in [0.8, 1.2] times this
    p_turn: float = 0.6  # at a junction, chance of turning rather than going straight on
    p_room: float = 0.2  # at a door, chance of driving into the room (and out again)
    p_in_place: float = 0.4  # chance that a corner is turned in place
    max_rooms: int = 2
    lead_in_m: tuple[float, float] = (2.0, 8.0)  # the robot starts this far before a junction
    return_trip: bool = False  # half the time out, then back the same way (two passes through every place)


def robot_route(b: Building, rng: np.random.Generator, knobs: RouteKnobs, duration_s: float) -> tuple[Trajectory, list[int]]:
    """The robot's trajectory: a walk along the corridor graph, turning at junctions or into
    rooms, for at least ``duration_s``; and the rooms it enters. It starts ``lead_in_m`` before a
    junction and turns there."""
    corridor_node = b.node_room < 0
    nbrs: list[list[int]] = [[] for _ in b.nodes]
    for a, z in b.edges:
        nbrs[a].append(int(z))
        nbrs[z].append(int(a))
    # Start on a corridor, lead_in_m before a junction (a node with three or more corridor
    # neighbours; or any corridor node if there is none), driving towards it.
    degree = np.array([sum(corridor_node[j] for j in nbrs[i]) if corridor_node[i] else 0 for i in range(len(b.nodes))])
    hubs = np.nonzero(degree >= 3)[0]
    nxt = int(rng.choice(hubs if len(hubs) else np.nonzero(degree >= 1)[0]))
    cur = int(rng.choice([j for j in nbrs[nxt] if corridor_node[j]]))
    away = b.nodes[cur] - b.nodes[nxt]
    lead = min(rng.uniform(*knobs.lead_in_m), max(float(np.linalg.norm(away)) - 0.3, 0.1))
    pts, flags = [b.nodes[nxt] + away / np.linalg.norm(away) * lead], [False]
    visited: list[int] = []
    t_est = 0.0
    room_at = {int(d): r for r, d in enumerate(b.door_node)}

    def heading(p, q):
        return math.atan2(q[1] - p[1], q[0] - p[0])

    out_s = duration_s / 2 if knobs.return_trip else duration_s + 10.0
    while t_est < out_s:
        prev, cur = cur, nxt
        pts.append(b.nodes[cur])
        flags.append(bool(rng.random() < knobs.p_in_place))
        t_est += np.linalg.norm(pts[-1] - pts[-2]) / knobs.speed_mps
        r = room_at.get(cur)
        if r is not None and r not in visited and len(visited) < knobs.max_rooms and rng.random() < knobs.p_room:
            visited.append(r)
            inside = b.nodes[b.inside_node[r]]
            centre = room_centre(b.rooms[r]) if not b.rooms[r].open_area else inside
            flags[-1] = bool(rng.random() < 0.7)
            for p, f in ((inside, False), (centre, True), (inside, False), (b.nodes[cur], bool(rng.random() < 0.7))):
                if np.linalg.norm(p - pts[-1]) > 1e-9:
                    pts.append(p)
                    flags.append(f)
            t_est += 2 * np.linalg.norm(centre - b.nodes[cur]) / knobs.speed_mps + 6.0
        options = [j for j in nbrs[cur] if corridor_node[j] and j != prev]
        if not options:
            nxt = prev  # a dead end: turn round
            t_est += 4.0
            continue
        h_in = heading(b.nodes[prev], b.nodes[cur])
        bend = [abs(math.remainder(heading(b.nodes[cur], b.nodes[j]) - h_in, 2 * math.pi)) for j in options]
        straight = [j for j, a in zip(options, bend) if a < 0.1]
        turning = [j for j, a in zip(options, bend) if a >= 0.1]
        first = len(pts) == 2  # the junction the robot starts before: always turned at
        if turning and (first or not straight or rng.random() < knobs.p_turn):
            nxt = int(rng.choice(turning))
            t_est += 3.0
        else:
            nxt = int(rng.choice(straight))
    if knobs.return_trip:  # turn round in place at the far end and drive back the same way
        flags[-1] = True
        pts, flags = pts + pts[-2::-1], flags + flags[-2::-1]
    pts = np.array(pts)
    rates = knobs.turn_rate_rad_s * rng.uniform(0.8, 1.2, len(pts))
    traj = drive(pts, speed_mps=knobs.speed_mps, in_place=np.array(flags), turn_rates_rad_s=rates,
                 duration_s=duration_s)
    return traj, visited


# ------------------------------------------------------------------------------ people


def _room_target(b: Building, rng: np.random.Generator, r: int) -> np.ndarray | None:
    """A random point of room r that a person can walk to straight from inside its door."""
    x0, y0, x1, y1 = b.rooms[r].rect
    inside = b.nodes[b.inside_node[r]]
    m = PERSON_REACH_M + CLEAR_M
    for _ in range(20):
        p = np.array([rng.uniform(x0 + m, x1 - m), rng.uniform(y0 + m, y1 - m)])
        if clearance(sample_polyline(np.array([inside, p])), b.pillars, b.boxes) >= m:
            return p
    return None


def _person_path(b: Building, rng: np.random.Generator, pred: np.ndarray, dist: np.ndarray, places: list,
                 lane_m: float) -> np.ndarray | None:
    """The walking line through ``places`` (node index, or (room, point)) along the graph."""
    pts: list[np.ndarray] = []
    for a, z in zip(places[:-1], places[1:]):
        na = a if isinstance(a, int) else int(b.inside_node[a[0]])
        nz = z if isinstance(z, int) else int(b.inside_node[z[0]])
        if not np.isfinite(dist[na, nz]):
            return None
        if not isinstance(a, int):  # from a point of a room: back to inside its door first
            pts.append(a[1])
        pts += [b.nodes[n] + lane_m * b.node_lane[n] for n in path_nodes(pred, na, nz)]
        if not isinstance(z, int):
            pts.append(z[1])
    out = [pts[0]]  # the same node ends one leg and starts the next: once
    for p in pts[1:]:
        if np.linalg.norm(p - out[-1]) > 1e-6:
            out.append(p)
    return np.array(out) if len(out) >= 2 else None


def walkers(b: Building, rng: np.random.Generator, n_people: int, robot: Trajectory, robot_rooms: list[int],
            *, speed_mps: float = 1.1, stop_go_p: float = 0.4, min_gap_m: float = 0.45) -> list[Mover]:
    """``n_people`` people walking along the building's graph (some stop and go), each passing
    the robot no closer than ``min_gap_m`` (centre to laser) at any time of ``robot``. The first
    one starts in sight 2-8 m ahead of the robot and walks past it without stopping, so that a
    mover is in view early."""
    dist, pred = shortest_paths(b)
    corridor = [i for i in range(len(b.nodes)) if b.node_room[i] < 0]
    rooms = [r for r in range(len(b.rooms)) if r not in robot_rooms]
    times = np.arange(0.0, robot.duration_s + 1e-9, 0.05)
    robot_xy = robot.at(times)[:, :2]
    start_xy, start_heading = robot.poses[0, :2], robot.poses[0, 2]
    lane_max = b.max_lane_m()
    # The first person starts at a corridor node 2-8 m in front of the robot, in sight (8 m:
    # the shortest range a drawn sensor has), as seen from where the robot is in its first
    # 3 s (it may turn first), and walks towards a node behind the robot, past it.
    near: list[int] = []
    for x, y, heading in robot.at(np.arange(4.0)):
        rel = b.nodes[corridor] - (x, y)
        d0 = np.linalg.norm(rel, axis=1)
        bearing = np.abs(np.angle(np.exp(1j * (np.arctan2(rel[:, 1], rel[:, 0]) - heading))))
        near += [corridor[i] for i in np.nonzero((d0 > 2.0) & (d0 < 8.0) & (bearing < math.radians(70)))[0]
                 if corridor[i] not in near
                 and b.is_free(sample_polyline(np.array([(x, y), b.nodes[corridor[i]]]), 0.05)).all()]
    rel = b.nodes[corridor] - start_xy
    d0 = np.linalg.norm(rel, axis=1)
    bearing = np.abs(np.angle(np.exp(1j * (np.arctan2(rel[:, 1], rel[:, 0]) - start_heading))))
    behind = [corridor[i] for i in np.argsort(d0) if bearing[i] > math.radians(110)][:3]
    people: list[Mover] = []
    for k in range(n_people):
        for _ in range(40):
            n_places = int(rng.integers(2, 5))
            places: list = []
            for j in range(n_places):
                if rooms and rng.random() < 0.5:
                    r = int(rng.choice(rooms))
                    p = _room_target(b, rng, r)
                    places.append((r, p) if p is not None else int(rng.choice(corridor)))
                else:
                    places.append(int(rng.choice(corridor)))
            if k == 0 and near:  # begin in view of the robot
                places[0] = int(rng.choice(near))
                if behind:
                    places[1] = int(rng.choice(behind))
            lane = rng.choice([-1.0, 1.0]) * rng.uniform(min(0.5, lane_max), lane_max)
            path = _person_path(b, rng, pred, dist, places, lane)
            if path is None:
                continue
            mover = draw_walker(rng, path, k, speed_mps, stop_go_p, times, robot_xy, min_gap_m)
            if mover is not None:
                people.append(mover)
                break
    return people


def draw_walker(rng: np.random.Generator, path: np.ndarray, k: int, speed_mps: float, stop_go_p: float,
                times: np.ndarray, robot_xy: np.ndarray, min_gap_m: float) -> Mover | None:
    """Person ``k`` on ``path``: its speed (``speed_mps`` +-25 %), where on the path it starts
    (the first near the start, the others anywhere on twice its length) and, with probability
    ``stop_go_p`` (never the first), a walk-and-stand rhythm; None if it ever comes within
    ``min_gap_m`` of the robot (positions ``robot_xy`` at ``times``)."""
    speed = speed_mps * rng.uniform(0.75, 1.25)
    total = float(np.linalg.norm(np.diff(path, axis=0), axis=1).sum())
    start = rng.uniform(0.0, 1.0) if k == 0 else rng.uniform(0.0, 2 * total)
    if rng.random() < stop_go_p and k > 0:  # the first one keeps walking
        walk, stop = rng.uniform(2.0, 6.0), rng.uniform(1.0, 4.0)
        mover = Mover("person", path, speed, start_m=start, walk_s=walk, stop_s=stop,
                      phase_s=rng.uniform(0.0, walk + stop))
    else:
        mover = Mover("person", path, speed, start_m=start)
    s, _ = travelled(times, mover.speed_mps, mover.walk_s, mover.stop_s, mover.phase_s)
    xy, _ = follow_path(mover.path, mover.start_m + s, loop=False)
    return mover if np.linalg.norm(xy - robot_xy, axis=1).min() >= min_gap_m else None


# ------------------------------------------------------------------------------ what changes between visits


class Changes(NamedTuple):
    """What :func:`rearrange` changes in a building at time ``t_change_s``."""

    boxes: np.ndarray  # (K, 5) the furniture that stays put (permanent)
    fixtures: np.ndarray  # (F, 5) boxes there for part of the log: removed, brought in, moved, door leaves
    fixture_times: np.ndarray  # (F, 2) seconds: there from [f, 0] until [f, 1]
    kinds: tuple[str, ...]  # (F,) 'removed', 'added', 'moved from', 'moved to', 'door'
    door_rooms: tuple[int, ...]  # rooms whose door opens or shuts (no walker is sent into them)


def _seen_from(points: np.ndarray, robot_xy: np.ndarray, reach_m: float) -> np.ndarray:
    """(N,) whether each point comes within ``reach_m`` of the robot at some time."""
    return (np.linalg.norm(points[:, None, :] - robot_xy[None, ::10, :], axis=-1) < reach_m).any(axis=1)


class View(NamedTuple):
    """What the laser can see from the robot's route: its poses at some times, field of view and range."""

    t: np.ndarray  # (T,) seconds
    poses: np.ndarray  # (T, 3) true laser poses
    fov_rad: float
    reach_m: float


def route_view(robot: Trajectory, fov_rad: float, reach_m: float, step_s: float = 0.4) -> View:
    t = np.arange(0.0, robot.duration_s + 1e-9, step_s)
    return View(t, robot.at(t), fov_rad, reach_m)


def in_view(b: Building, view: View, points: np.ndarray, boxes: np.ndarray | None = None,
            box_times: np.ndarray | None = None) -> np.ndarray:
    """(N, T) bool: points (N, 2) inside the laser's field of view and reach at each time of
    ``view``, with no wall between, nor one of ``boxes`` (K, 5) there at that time (``box_times``
    (K, 2) [from, until); default always)."""
    from .raycast import cast_boxes, cast_segments

    d = points[:, None, :] - view.poses[None, :, :2]  # (N, T, 2)
    dist = np.linalg.norm(d, axis=-1)
    bearing = np.angle(np.exp(1j * (np.arctan2(d[..., 1], d[..., 0]) - view.poses[None, :, 2])))
    ok = (dist <= view.reach_m) & (dist > 0.1) & (np.abs(bearing) <= view.fov_rad / 2)
    out = np.zeros(ok.shape, bool)
    i, j = np.nonzero(ok)
    if len(i):
        dirs = d[i, j] / dist[i, j, None]
        hit = cast_segments(view.poses[j, :2], dirs, b.segments)
        if boxes is not None and len(boxes):
            spans = np.tile([-np.inf, np.inf], (len(boxes), 1)) if box_times is None else box_times
            there = (view.t[j, None] >= spans[None, :, 0]) & (view.t[j, None] < spans[None, :, 1])  # (R, K)
            centres = np.where(there[..., None], boxes[None, :, :2], 1e9)
            heads = np.broadcast_to(boxes[None, :, 2], there.shape)
            d_box, _ = cast_boxes(view.poses[j, None, :2], dirs[:, None, :], centres, heads, boxes[:, 3:5])
            hit = np.minimum(hit, d_box[:, 0])
        out[i, j] = hit >= dist[i, j] - 0.05
    return out


def seen_before_and_after(b: Building, view: View, points: np.ndarray, t_change_s: float, least: int = 5,
                          boxes: np.ndarray | None = None, box_times: np.ndarray | None = None) -> np.ndarray:
    """(N,) whether the laser sees each point (N, 2) at ``least`` times of ``view`` before
    ``t_change_s`` and at ``least`` after (walls and ``boxes``, see :func:`in_view`, in the way):
    a change there can be told from the log."""
    seen = in_view(b, view, points, boxes, box_times)
    before = view.t[None, :] < t_change_s
    return ((seen & before).sum(axis=1) >= least) & ((seen & ~before).sum(axis=1) >= least)


def _room_of(b: Building, xy: np.ndarray) -> int:
    for r, room in enumerate(b.rooms):
        x0, y0, x1, y1 = room.rect
        if x0 <= xy[0] <= x1 and y0 <= xy[1] <= y1:
            return r
    return -1


def _room_keep_out(b: Building, r: int) -> np.ndarray:
    """The walking line from a room's door to its centre (furniture keeps clear of it)."""
    return sample_polyline(np.array([b.nodes[b.door_node[r]], b.nodes[b.inside_node[r]], room_centre(b.rooms[r])]))


def _box_fits(b: Building, box: np.ndarray, others: np.ndarray, robot_xy: np.ndarray, r: int) -> bool:
    """A box inside room r, clear of the other boxes, the pillars, the room's walking line and the robot."""
    x0, y0, x1, y1 = b.rooms[r].rect
    corners = box_corners(box)
    if not (np.all(corners[:, 0] > x0 + 0.03) and np.all(corners[:, 0] < x1 - 0.03)
            and np.all(corners[:, 1] > y0 + 0.03) and np.all(corners[:, 1] < y1 - 0.03)):
        return False
    others = others.reshape(-1, 5)
    outline = sample_polyline(np.concatenate([corners, corners[:1]]), 0.05)
    if clearance(outline, b.pillars, others) < 0.3:
        return False
    if len(others) and any(point_box_distance(sample_polyline(np.concatenate([c, c[:1]]), 0.05), box[None]).min() < 0.3
                           for c in map(box_corners, others)):  # crossing boxes: each outline clear of the other
        return False
    if point_box_distance(_room_keep_out(b, r), box[None]).min() < PERSON_REACH_M + CLEAR_M:
        return False
    return bool(point_box_distance(robot_xy, box[None]).min() >= 0.6)


def _visible(b: Building, view: View, box: np.ndarray, t_change_s: float, boxes: np.ndarray | None = None,
             box_times: np.ndarray | None = None) -> bool:
    """Whether the laser sees the middle of one of a box's faces before and after the change,
    with the walls and ``boxes`` (the furniture there then, :func:`in_view`) in the way; the box
    itself does not hide its own face's middle (a point a hair outside it is tested)."""
    corners = box_corners(box)
    faces = 0.5 * (corners + np.roll(corners, -1, axis=0))
    faces = faces + 0.03 * (faces - box[:2]) / np.linalg.norm(faces - box[:2], axis=1, keepdims=True)
    return bool(seen_before_and_after(b, view, faces, t_change_s, boxes=boxes, box_times=box_times).any())


def rearrange(b: Building, rng: np.random.Generator, lay: Layout, robot: Trajectory, robot_rooms: list[int],
              t_change_s: float, view: View, *, removed: int = 1, added: int = 1, moved: int = 1,
              doors: int = 1) -> Changes:
    """Furniture removed, brought in and moved, and doors that open or shut, at ``t_change_s``:
    chosen where the laser (``view``) sees them before and after the change (at least one face
    in view, with no wall between, at several times of each visit), so that the log can tell.
    Each change happens before or after at random (a door shut first, then open, or the
    reverse). Rooms the robot drives into keep their doors open."""
    times = np.arange(0.0, robot.duration_s + 1e-9, 0.05)
    robot_xy = robot.at(times)[:, :2]
    boxes = b.boxes.copy()
    seen = [int(k) for k in rng.permutation(len(boxes))
            if _room_of(b, boxes[k, :2]) >= 0 and _visible(b, view, boxes[k], t_change_s, np.delete(boxes, k, axis=0))]
    fixtures, spans, kinds = [], [], []
    before, after = (-np.inf, t_change_s), (t_change_s, np.inf)
    gone = []
    for k in seen[:removed]:
        fixtures.append(boxes[k]), spans.append(before), kinds.append("removed")
        gone.append(k)
    for k in seen[removed:removed + moved]:
        r = _room_of(b, boxes[k, :2])
        others = np.delete(boxes, gone, axis=0)  # the box's own first place too: moved clear of it
        for _ in range(30):
            ang = rng.uniform(0, 2 * math.pi)
            new = boxes[k].copy()
            new[:2] += rng.uniform(0.6, 1.5) * np.array([math.cos(ang), math.sin(ang)])
            new[2] += rng.choice([0.0, math.pi / 2]) + rng.uniform(-0.2, 0.2)
            first, second = (before, after) if rng.random() < 0.5 else (after, before)
            # each place seen in both states, with the rest of the furniture and the box at its
            # other place (while it is there) in the way
            rest = np.delete(boxes, gone + [k], axis=0)
            always = [[-np.inf, np.inf]] * len(rest)
            if (_box_fits(b, new, others, robot_xy, r)
                    and _visible(b, view, new, t_change_s, np.concatenate([rest, boxes[k][None]]), np.array(always + [first]))
                    and _visible(b, view, boxes[k], t_change_s, np.concatenate([rest, new[None]]),
                                 np.array(always + [second]))):
                fixtures += [boxes[k], new]
                spans += [first, second]
                kinds += ["moved from", "moved to"]
                gone.append(k)
                break
    kept = np.delete(boxes, gone, axis=0)
    near_rooms = [r for r, room in enumerate(b.rooms) if _seen_from(room_centre(room)[None], robot_xy, view.reach_m)[0]]
    placed = 0
    for r in rng.permutation(near_rooms):
        if placed >= added:
            break
        cand, _ = furnish(rng, dataclasses.replace(lay, legs_p=0.0, chairs=(0, 0)), b.rooms[int(r)],
                           _room_keep_out(b, int(r)))
        for box in cand:
            if placed < added and _box_fits(b, box, np.concatenate([kept] + [np.array(fixtures).reshape(-1, 5)]),
                                            robot_xy, int(r)) and _visible(b, view, box, t_change_s, kept):
                fixtures.append(box), spans.append(after if rng.random() < 0.5 else before), kinds.append("added")
                placed += 1
    door_rooms = []
    doorable = [r for r, room in enumerate(b.rooms) if not room.open_area and r not in robot_rooms]
    for r in rng.permutation(doorable):
        if len(door_rooms) >= doors:
            break
        room = b.rooms[int(r)]
        nx, ny = room.normal
        centre = np.array(room.door) + np.array(room.normal) * (b.wall_m / 2)
        leaf = np.array([centre[0], centre[1], math.atan2(-nx, ny), room.door_width_m / 2 + 0.02, b.wall_m / 2])
        # seen from the corridor side (a point just in front of the leaf), before and after
        front = np.array(room.door) - np.array(room.normal) * 0.05
        if not seen_before_and_after(b, view, front[None], t_change_s)[0]:
            continue
        fixtures.append(leaf), spans.append(before if rng.random() < 0.5 else after), kinds.append("door")
        door_rooms.append(int(r))
    return Changes(kept, np.array(fixtures, float).reshape(-1, 5), np.array(spans, float).reshape(-1, 2),
                   tuple(kinds), tuple(door_rooms))


def standers(b: Building, rng: np.random.Generator, n_people: int, robot: Trajectory, excluded_rooms: list[int],
             t_change_s: float, view: View, *, stand_m: tuple[float, float] = (1.5, 6.0), speed_mps: float = 1.0,
             min_gap_m: float = 0.6, boxes: np.ndarray | None = None) -> list[Mover]:
    """``n_people`` who stand still for a long time where the robot sees them, then walk away
    (from the start until about ``t_change_s``), or walk in and stand until the end: a stander is
    static in the instantaneous truth while standing and not permanent in the map truth. Each
    stands ``stand_m`` from the robot's route at the closest, in a corridor lane or a room, where
    the laser (``view``) sees the spot both while they stand and while it is empty."""
    dist, pred = shortest_paths(b)
    corridor = [i for i in range(len(b.nodes)) if b.node_room[i] < 0]
    rooms = [r for r in range(len(b.rooms)) if r not in excluded_rooms]
    times = np.arange(0.0, robot.duration_s + 1e-9, 0.05)
    robot_xy = robot.at(times)[:, :2]
    lane_max = b.max_lane_m()
    saved = b.boxes
    if boxes is not None:  # room targets clear of every box that is ever there
        b.boxes = boxes
    people: list[Mover] = []
    try:
        for _ in range(n_people):
            for _ in range(60):
                if rooms and rng.random() < 0.5:
                    r = int(rng.choice(rooms))
                    p = _room_target(b, rng, r)
                    if p is None:
                        continue
                    spot: object = (r, p)
                else:
                    spot = int(rng.choice(corridor))
                away = int(rng.choice(corridor))
                lane = rng.choice([-1.0, 1.0]) * rng.uniform(min(0.5, lane_max), lane_max)
                leaves = rng.random() < 0.5
                path = _person_path(b, rng, pred, dist, [spot, away] if leaves else [away, spot], lane)
                if path is None:
                    continue
                xy = path[0] if leaves else path[-1]
                closest = float(np.linalg.norm(robot_xy - xy, axis=1).min())
                if not (stand_m[0] <= closest <= stand_m[1]):
                    continue
                total = float(np.linalg.norm(np.diff(path, axis=0), axis=1).sum())
                speed = speed_mps * rng.uniform(0.8, 1.2)
                t_move = t_change_s * rng.uniform(0.8, 1.2)
                if not seen_before_and_after(b, view, xy[None], t_move)[0]:
                    continue
                if leaves:  # stands at the start of its path until t_move, then walks it
                    sched = ((t_move, t_move + total / speed), (0.0, total))
                else:  # walks its path to arrive at t_move, then stands at its end
                    sched = ((t_move - total / speed, t_move), (0.0, total))
                mover = Mover("person", path, speed, schedule_s=sched[0], schedule_m=sched[1])
                s, _ = mover.arc_at(times)
                pos, _ = along(path, s)
                if np.linalg.norm(pos - robot_xy, axis=1).min() >= min_gap_m:
                    people.append(mover)
                    break
    finally:
        b.boxes = saved
    return people


