"""A random hall: walls 15-40 m away, long grazing partitions, pillars, a few people."""

from __future__ import annotations

import math

import numpy as np

from .building import CLEAR_M, PERSON_REACH_M, clearance, point_box_distance, sample_polyline
from .trajectory import drive
from .visits import RouteKnobs, draw_walker

__all__ = ["random_hall"]


def _recessed_wall(p: np.ndarray, q: np.ndarray, inward: np.ndarray, rng: np.random.Generator) -> list:
    """A straight wall from p to q with a few doorway niches (1-2 m wide, 1.5 m deep, away
    from ``inward``)."""
    length = float(np.linalg.norm(q - p))
    u = (q - p) / length
    segs, at = [], 0.0
    while True:
        gap = at + rng.uniform(6.0, 20.0)
        if gap > length - 4.0:
            break
        width = rng.uniform(1.0, 2.0)
        a, z = p + at * u, p + gap * u
        out = -inward * 1.5
        segs += [np.r_[a, z], np.r_[z, z + out], np.r_[z + out, z + out + width * u], np.r_[z + out + width * u, z + width * u]]
        at = gap + width
    segs.append(np.r_[p + at * u, q])
    return segs


def random_hall(rng: np.random.Generator, knobs: RouteKnobs, duration_s: float, n_people: int, *,
                speed_mps: float, stop_go_p: float, min_gap_m: float = 0.6):
    """A big hall: walls 15-40 m from the robot's area, one or two long partitions beside it
    (grazing), rows of pillars, a few people; the robot drives legs of 3-8 m inside its area
    and turns (mostly in place). Returns (segments (S, 4), pillars (P, 3), boxes (K, 5),
    trajectory, people)."""
    rx, ry = rng.uniform(4.0, 7.0), rng.uniform(2.0, 4.0)  # half sizes of the robot's area
    left, right = rng.uniform(15.0, 40.0 - 2 * rx, 2)
    down, up = rng.uniform(15.0, 40.0 - 2 * ry, 2)
    x0, x1, y0, y1 = -rx - left, rx + right, -ry - down, ry + up
    corners = np.array([[x0, y0], [x1, y0], [x1, y1], [x0, y1]])
    inward = [np.array([0.0, 1.0]), np.array([-1.0, 0.0]), np.array([0.0, -1.0]), np.array([1.0, 0.0])]
    segs = []
    for i in range(4):
        segs += _recessed_wall(corners[i], corners[(i + 1) % 4], inward[i], rng)
    # The robot's legs: turn by 60-180 deg (either way), drive 3-8 m, staying in its area.
    pts = [np.array([rng.uniform(-rx, rx), rng.uniform(-ry, ry)])]
    head = rng.uniform(-math.pi, math.pi)
    t_est = 0.0
    while t_est < duration_s + 10.0:
        for _ in range(50):
            h = head + rng.choice([-1.0, 1.0]) * rng.uniform(math.radians(60), math.pi) if len(pts) > 1 else head
            step = rng.uniform(3.0, 8.0)
            q = pts[-1] + step * np.array([math.cos(h), math.sin(h)])
            if abs(q[0]) <= rx and abs(q[1]) <= ry:
                break
            head = rng.uniform(-math.pi, math.pi)
        else:
            q = np.array([0.0, 0.0])
            h = math.atan2(q[1] - pts[-1][1], q[0] - pts[-1][0])
        pts.append(q)
        head = h
        t_est += float(np.linalg.norm(pts[-1] - pts[-2])) / knobs.speed_mps + 3.0
    pts = np.array(pts)
    flags = rng.random(len(pts)) < knobs.p_in_place
    traj = drive(pts, speed_mps=knobs.speed_mps, in_place=flags,
                 turn_rates_rad_s=knobs.turn_rate_rad_s * rng.uniform(0.8, 1.2, len(pts)), duration_s=duration_s)
    route = sample_polyline(traj.poses[:: 10, :2], 0.2)
    # Long partitions (0.2 m thick) beside the robot's area, parallel to its long side.
    boxes = []
    for side in rng.permutation([-1.0, 1.0])[: int(rng.integers(1, 3))]:
        half = rng.uniform(7.5, 15.0)
        y = side * (ry + rng.uniform(2.5, 6.0))
        boxes.append([rng.uniform(-5.0, 5.0), y, 0.0, half, 0.1])
    boxes = np.array(boxes, float).reshape(-1, 5)
    sx, sy = rng.uniform(6.0, 10.0, 2)
    gx = np.arange(x0 + 2.0 + rng.uniform(0, sx), x1 - 2.0, sx)
    gy = np.arange(y0 + 2.0 + rng.uniform(0, sy), y1 - 2.0, sy)
    pil = np.array([[x, y, r] for x in gx for y in gy for r in [rng.uniform(0.2, 0.4)]]).reshape(-1, 3)
    keep = (np.linalg.norm(pil[:, None, :2] - route[None], axis=-1).min(axis=1) - pil[:, 2] > 1.2)
    if len(boxes):
        keep &= point_box_distance(pil[:, :2], boxes).min(axis=1) - pil[:, 2] > 1.0
    pil = pil[keep]
    # People: back and forth through 3-5 random points near the robot's area, clear of pillars.
    times = np.arange(0.0, traj.duration_s + 1e-9, 0.05)
    robot_xy = traj.at(times)[:, :2]
    lo, hi = np.array([max(x0 + 1.0, -rx - 12.0), max(y0 + 1.0, -ry - 12.0)]), np.array([min(x1 - 1.0, rx + 12.0), min(y1 - 1.0, ry + 12.0)])
    people = []
    for k in range(n_people):
        for _ in range(60):
            path = rng.uniform(lo, hi, size=(int(rng.integers(3, 6)), 2))
            if k == 0:  # begin in view of the robot
                path[0] = pts[0] + rng.uniform(3.0, 8.0) * np.array([math.cos(traj.poses[0, 2] + rng.uniform(-1, 1)),
                                                                     math.sin(traj.poses[0, 2] + rng.uniform(-1, 1))])
            if clearance(sample_polyline(path), pil, boxes) < PERSON_REACH_M + CLEAR_M:
                continue
            mover = draw_walker(rng, path, k, speed_mps, stop_go_p, times, robot_xy, min_gap_m)
            if mover is not None:
                people.append(mover)
                break
    return np.array(segs, float), pil, boxes, traj, people
