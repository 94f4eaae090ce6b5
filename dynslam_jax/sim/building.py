"""Random buildings: corridors, rooms with doors, open areas, furniture and pillars, a graph of
walkable places, and routes along it for the robot and for people.

The layout is carved into an occupancy grid of :data:`RES_M` cells (free space = corridors,
rooms, door openings, open areas; everything else is wall mass), so that walls have a
thickness, rooms never overlap and every wall face is exactly the boundary between free and
solid cells; :func:`wall_segments` turns that boundary into segments for the ray caster.
Corridors are axis-aligned; rooms are placed along their sides where the grid has space.

People walk along the graph: corridor centrelines shifted sideways by a per-person lane
(so that they pass the robot, which drives on the centrelines, instead of walking through
it), straight through the middle of doors, to random points inside rooms and open areas
(clear of furniture). Every random draw comes from the generator passed in.
"""

from __future__ import annotations

import dataclasses
import math
from typing import NamedTuple

import numpy as np

from .trajectory import Trajectory, drive
from .world import HIP_HALF_WIDTH_M, LEG_RADIUS_M, Mover, along, follow_path, travelled

__all__ = ["Building", "Layout", "RouteKnobs", "RES_M", "random_building", "wall_segments", "robot_route", "walkers",
           "point_box_distance", "point_segment_distance", "random_hall", "Changes", "rearrange", "standers", "View",
           "route_view", "in_view", "seen_before_and_after"]

RES_M = 0.05  # grid cell, metres: every wall coordinate is a multiple of it
END_MARGIN_M = 0.8  # corridor and room nodes stay this far from end walls
PERSON_REACH_M = HIP_HALF_WIDTH_M + LEG_RADIUS_M  # half the width a walking person takes
CLEAR_M = 0.25  # free space kept between a walking line and furniture, beyond PERSON_REACH_M


def _c(metres: float) -> int:
    return int(round(metres / RES_M))


@dataclasses.dataclass(frozen=True)
class Corridor:
    """An axis-aligned corridor, in cells: along ``axis`` ('x' or 'y') from u0 to u1, centre
    line at ``c``, half width ``hw``."""

    axis: str
    c: int
    hw: int
    u0: int
    u1: int
    dead_ends: tuple[bool, bool]  # whether each end is a wall (not a junction)
    pillars: bool = False


@dataclasses.dataclass(frozen=True)
class Room:
    """A room (or an open area, ``open_area``) off a corridor, metres: rect x0 y0 x1 y1, the
    door's centre and the unit normal pointing into the room, the door width."""

    rect: tuple[float, float, float, float]
    door: tuple[float, float]
    normal: tuple[float, float]
    door_width_m: float
    corridor: int
    open_area: bool = False


@dataclasses.dataclass(frozen=True)
class Layout:
    """Knobs of :func:`random_building` (metres)."""

    n_horizontal: tuple[int, ...] = (1, 1, 2)  # corridors along x: drawn from these
    n_vertical: tuple[int, ...] = (1, 2, 2, 3)  # corridors along y
    length_m: tuple[float, float] = (26.0, 40.0)  # of the corridors along x
    width_m: tuple[float, float] = (1.6, 4.0)  # corridor widths
    spacing_m: tuple[float, float] = (7.0, 12.0)  # between corridors along x (when two), beyond widths
    cross_spacing_m: float = 7.0  # least distance between the centre lines of corridors along y
    stub_m: tuple[float, float] = (5.0, 12.0)  # corridors along y beyond the others
    room_width_m: tuple[float, float] = (2.5, 6.0)
    room_depth_m: tuple[float, float] = (3.0, 6.0)
    door_m: tuple[float, float] = (0.8, 1.2)
    wall_m: tuple[float, ...] = (0.1, 0.15, 0.2)
    open_area_p: float = 0.4  # chance of one open area (no wall to the corridor) per building
    furniture: tuple[int, int] = (0, 3)  # boxes per room
    corridor_pillar_p: float = 0.5  # chance that a corridor of width >= 3 m has pillars by its walls
    legs_p: float = 0.0  # chance that a piece of furniture is a table on four legs, not a solid box
    leg_radius_m: tuple[float, float] = (0.012, 0.025)  # of table legs
    chairs: tuple[int, int] = (0, 0)  # chairs per room: four legs each, thinner than the beam spacing
    chair_leg_radius_m: tuple[float, float] = (0.008, 0.015)


@dataclasses.dataclass
class Building:
    """A random building (see the module docstring).

    Attributes:
      free: (H, W) bool occupancy, True where free; cell (i, j) covers metres
        x in [(lo[0] + j) RES_M, +RES_M), y in [(lo[1] + i) RES_M, +RES_M).
      lo: (2,) int cell index of free[0, 0].
      segments: (S, 4) wall faces x0 y0 x1 y1; pillars (P, 3) x y r; boxes (K, 5) x y heading hl hw.
      corridors, rooms: the layout; wall_m: the wall thickness.
      nodes: (V, 2) places of the walking graph, metres; edges: (E, 2) node indices;
        node_lane: (V, 2) the direction a lane shifts a node (0 for room and open-area nodes);
        node_room: (V,) the room a node lies in, -1 for corridor nodes; door_node: (R,) the
        corridor node in front of each room's door; inside_node: (R,) the node just inside it.
    """

    free: np.ndarray
    lo: np.ndarray
    segments: np.ndarray
    pillars: np.ndarray
    boxes: np.ndarray
    corridors: list[Corridor]
    rooms: list[Room]
    wall_m: float
    nodes: np.ndarray = None
    edges: np.ndarray = None
    node_lane: np.ndarray = None
    node_room: np.ndarray = None
    door_node: np.ndarray = None
    inside_node: np.ndarray = None

    def is_free(self, xy: np.ndarray) -> np.ndarray:
        """(N,) whether points (N, 2) metres lie in free cells (outside the grid: False)."""
        ij = np.floor(np.asarray(xy) / RES_M).astype(int) - self.lo
        ok = (ij[:, 0] >= 0) & (ij[:, 1] >= 0) & (ij[:, 0] < self.free.shape[1]) & (ij[:, 1] < self.free.shape[0])
        out = np.zeros(len(ij), bool)
        out[ok] = self.free[ij[ok, 1], ij[ok, 0]]
        return out

    def max_lane_m(self) -> float:
        """The widest sideways shift of a walking line that keeps a person clear of the walls
        (and of the pillars by the walls) of every corridor."""
        return min((c.hw * RES_M - (0.8 if c.pillars else 0.3)) for c in self.corridors)


# ------------------------------------------------------------------------------ grid


class _Grid:
    def __init__(self, lo: tuple[int, int], hi: tuple[int, int]):
        self.lo = np.array(lo)
        self.free = np.zeros((hi[1] - lo[1], hi[0] - lo[0]), bool)

    def _sl(self, x0, y0, x1, y1):
        lx, ly = self.lo
        h, w = self.free.shape
        return (slice(min(max(y0 - ly, 0), h), min(max(y1 - ly, 0), h)),
                slice(min(max(x0 - lx, 0), w), min(max(x1 - lx, 0), w)))

    def carve(self, x0: int, y0: int, x1: int, y1: int) -> None:
        """Free the cells [x0, x1) x [y0, y1)."""
        self.free[self._sl(x0, y0, x1, y1)] = True

    def any_free(self, x0: int, y0: int, x1: int, y1: int) -> bool:
        return bool(self.free[self._sl(x0, y0, x1, y1)].any())

    def inside(self, x0: int, y0: int, x1: int, y1: int) -> bool:
        lx, ly = self.lo
        h, w = self.free.shape
        return x0 - lx >= 1 and y0 - ly >= 1 and x1 - lx <= w - 1 and y1 - ly <= h - 1


def _runs(edges: np.ndarray):
    """Maximal runs of True along axis 1 of (R, C): row, start, stop (exclusive)."""
    pad = np.zeros((edges.shape[0], edges.shape[1] + 2), np.int8)
    pad[:, 1:-1] = edges
    d = np.diff(pad, axis=1)
    rows, starts = np.nonzero(d == 1)
    _, stops = np.nonzero(d == -1)
    return rows, starts, stops


def wall_segments(free: np.ndarray, lo: np.ndarray) -> np.ndarray:
    """(S, 4) segments, metres, along the boundary between free and solid cells of ``free``
    (H, W) whose cell (0, 0) has index ``lo``; collinear neighbouring edges are merged."""
    lx, ly = lo
    rows, a, b = _runs(free[1:, :] != free[:-1, :])  # horizontal faces at y = ly + row + 1
    y = (ly + rows + 1) * RES_M
    horiz = np.stack([(lx + a) * RES_M, y, (lx + b) * RES_M, y], axis=1)
    cols, a, b = _runs((free[:, 1:] != free[:, :-1]).T)  # vertical faces at x = lx + col + 1
    x = (lx + cols + 1) * RES_M
    vert = np.stack([x, (ly + a) * RES_M, x, (ly + b) * RES_M], axis=1)
    return np.concatenate([horiz, vert]).astype(np.float64)


# ------------------------------------------------------------------------------ geometry helpers


def point_segment_distance(p: np.ndarray, seg: np.ndarray) -> np.ndarray:
    """(N, S) distances from points (N, 2) to segments (S, 4)."""
    a, b = seg[None, :, :2], seg[None, :, 2:]
    ab = b - a
    t = np.clip(np.einsum("nsk,nsk->ns", p[:, None, :] - a, ab) / np.maximum(np.einsum("nsk,nsk->ns", ab, ab), 1e-12), 0, 1)
    return np.linalg.norm(p[:, None, :] - (a + t[..., None] * ab), axis=-1)


def point_box_distance(p: np.ndarray, boxes: np.ndarray) -> np.ndarray:
    """(N, K) distances from points (N, 2) to oriented boxes (K, 5) x y heading hl hw (0 inside)."""
    if len(boxes) == 0:
        return np.full((len(p), 0), np.inf)
    w = p[:, None, :] - boxes[None, :, :2]
    c, s = np.cos(boxes[:, 2]), np.sin(boxes[:, 2])
    lx = np.abs(c * w[..., 0] + s * w[..., 1]) - boxes[:, 3]
    ly = np.abs(-s * w[..., 0] + c * w[..., 1]) - boxes[:, 4]
    return np.hypot(np.maximum(lx, 0), np.maximum(ly, 0))


def _box_corners(box: np.ndarray) -> np.ndarray:
    c, s = math.cos(box[2]), math.sin(box[2])
    local = np.array([[-1, -1], [1, -1], [1, 1], [-1, 1]]) * box[3:5]
    return local @ np.array([[c, s], [-s, c]]) + box[:2]


def _sample_polyline(pts: np.ndarray, step: float = 0.1) -> np.ndarray:
    out = [pts[:1]]
    for p, q in zip(pts[:-1], pts[1:]):
        n = max(1, int(math.ceil(np.linalg.norm(q - p) / step)))
        out.append(p + (q - p) * (np.arange(1, n + 1) / n)[:, None])
    return np.concatenate(out)


def _clearance(points: np.ndarray, pillars: np.ndarray, boxes: np.ndarray) -> float:
    """Smallest distance from points (N, 2) to the surface of any pillar or box."""
    d = np.inf
    if len(pillars):
        d = min(d, float((np.linalg.norm(points[:, None] - pillars[None, :, :2], axis=-1) - pillars[:, 2]).min()))
    if len(boxes):
        d = min(d, float(point_box_distance(points, boxes).min()))
    return d


# ------------------------------------------------------------------------------ layout


def _uv_rect(cor: Corridor, u0: int, v0: int, u1: int, v1: int) -> tuple[int, int, int, int]:
    """A rectangle given along (u) and across (v) a corridor, as grid x0 y0 x1 y1 (sorted)."""
    if cor.axis == "x":
        return min(u0, u1), min(v0, v1), max(u0, u1), max(v0, v1)
    return min(v0, v1), min(u0, u1), max(v0, v1), max(u0, u1)


def _xy(cor: Corridor, u: float, v: float) -> tuple[float, float]:
    return (u, v) if cor.axis == "x" else (v, u)


def _corridors(rng: np.random.Generator, lay: Layout) -> list[Corridor]:
    nh = int(rng.choice(lay.n_horizontal))
    nv = int(rng.choice(lay.n_vertical))
    length = _c(rng.uniform(*lay.length_m))
    hws = [_c(rng.uniform(*lay.width_m) / 2) for _ in range(nh)]
    ys = [0]
    if nh == 2:
        ys.append(hws[0] + hws[1] + _c(rng.uniform(*lay.spacing_m)))
    # Corridors along y at distinct positions, 4 m in from the ends.
    xs: list[int] = []
    for _ in range(50):
        if len(xs) == nv:
            break
        x = _c(rng.uniform(4.0, length * RES_M - 4.0))
        if all(abs(x - o) >= _c(lay.cross_spacing_m) for o in xs):
            xs.append(x)
    xs.sort()
    out = [Corridor("x", y, hw, 0, length, (True, True)) for y, hw in zip(ys, hws)]
    for x in xs:
        hw = _c(rng.uniform(*lay.width_m) / 2)
        lo, hi = ys[0], ys[-1]
        down = nh == 1 and rng.random() < 0.5 or nh == 2 and rng.random() < 0.3
        up = nh == 1 and (not down or rng.random() < 0.5) or nh == 2 and rng.random() < 0.3
        v0 = lo - _c(rng.uniform(*lay.stub_m)) if down else lo
        v1 = hi + _c(rng.uniform(*lay.stub_m)) if up else hi
        if v0 == v1:  # one corridor along x and neither stub drawn: a stub up
            v1 = hi + _c(rng.uniform(*lay.stub_m))
            up = True
        out.append(Corridor("y", x, hw, v0, v1, (down, up)))
    return out


def _carve_corridors(grid: _Grid, cors: list[Corridor]) -> None:
    for cor in cors:
        # a corridor ending on another corridor's centre line runs into it (a junction)
        grid.carve(*_uv_rect(cor, cor.u0, cor.c - cor.hw, cor.u1, cor.c + cor.hw))


def _rooms_along(grid: _Grid, rng: np.random.Generator, lay: Layout, k: int, cor: Corridor, side: int,
                 wall: int, open_left: list[int]) -> list[Room]:
    """Rooms (and at most ``open_left[0]`` open areas) along one side of a corridor."""
    rooms = []
    face = cor.c + side * cor.hw  # the corridor's free edge on this side
    v_room = face + side * wall  # rooms start behind a wall
    depth_want = _c(rng.uniform(*lay.room_depth_m))
    u = cor.u0 + wall
    while u < cor.u1 - _c(2.5):
        is_open = open_left[0] > 0 and rng.random() < 0.25
        width = _c(rng.uniform(6.0, 10.0) if is_open else rng.uniform(*lay.room_width_m))
        u_end = min(u + width, cor.u1 - wall)
        if u_end - u < _c(2.5):
            break
        # The wall between corridor and room must be solid (no junction), and the room plus a
        # wall around it must not touch free space.
        band = _uv_rect(cor, u, face, u_end, v_room)
        if grid.any_free(*band):
            u += _c(0.5)
            continue
        depth = 0
        limit = depth_want + (_c(2.0) if is_open else 0)
        step = _c(0.25)
        while depth + step <= limit:
            probe = _uv_rect(cor, u - wall, v_room, u_end + wall, v_room + side * (depth + step + wall))
            if grid.any_free(*probe) or not grid.inside(*probe):
                break
            depth += step
        need = _c(4.0) if is_open else _c(2.5)
        if depth < need:
            u += _c(0.5)
            continue
        rect = _uv_rect(cor, u, v_room, u_end, v_room + side * depth)
        if is_open:
            grid.carve(*_uv_rect(cor, u, face, u_end, v_room + side * depth))
            open_left[0] -= 1
            door_u, door_w = (u + u_end) / 2, (u_end - u)
        else:
            grid.carve(*rect)
            door_w = _c(rng.uniform(*lay.door_m))
            d0 = int(rng.integers(u + _c(0.3), max(u + _c(0.3) + 1, u_end - _c(0.3) - door_w + 1)))
            grid.carve(*_uv_rect(cor, d0, face, d0 + door_w, v_room))
            door_u = d0 + door_w / 2
        normal = _xy(cor, 0.0, float(side))
        rooms.append(Room(tuple(float(v) * RES_M for v in rect), tuple(float(v) * RES_M for v in _xy(cor, door_u, face)),
                          normal, door_w * RES_M, k, is_open))
        u = u_end + wall
    return rooms


def _furnish(rng: np.random.Generator, lay: Layout, room: Room, keep_out: np.ndarray) -> tuple[list, list]:
    """Boxes (desks, cupboards, a partial partition) and pillars (open areas) in a room, clear of
    ``keep_out`` (M, 2) points (the walking lines to the room's centre) by a person's width."""
    x0, y0, x1, y1 = room.rect
    boxes, pillars = [], []
    margin = PERSON_REACH_M + CLEAR_M
    lo_n, hi_n = lay.furniture
    for _ in range(int(rng.integers(lo_n, hi_n + 1)) * 8):  # tries
        if len(boxes) >= hi_n:
            break
        hl, hw = rng.uniform(0.3, 0.9), rng.uniform(0.25, 0.5)
        heading = rng.choice([0.0, math.pi / 2]) + rng.uniform(-0.15, 0.15)
        wall = int(rng.integers(4))  # against which wall
        gap = rng.uniform(0.05, 0.3)
        along = hl if abs(math.cos(heading)) > 0.5 else hw  # extent along x
        across = hw if abs(math.cos(heading)) > 0.5 else hl
        if wall in (0, 1):  # bottom / top
            x = rng.uniform(x0 + along + 0.1, max(x0 + along + 0.11, x1 - along - 0.1))
            y = y0 + across + gap if wall == 0 else y1 - across - gap
        else:
            y = rng.uniform(y0 + across + 0.1, max(y0 + across + 0.11, y1 - across - 0.1))
            x = x0 + along + gap if wall == 2 else x1 - along - gap
        box = np.array([x, y, heading, hl, hw])
        corners = _box_corners(box)
        if not (np.all(corners[:, 0] > x0 + 0.03) and np.all(corners[:, 0] < x1 - 0.03)
                and np.all(corners[:, 1] > y0 + 0.03) and np.all(corners[:, 1] < y1 - 0.03)):
            continue
        if point_box_distance(keep_out, box[None]).min() < margin:
            continue
        if boxes and _clearance(corners, np.zeros((0, 3)), np.array(boxes)) < 0.3:
            continue
        boxes.append(box)
    if not room.open_area and rng.random() < 0.3:  # a partial partition from the back wall
        nx, ny = room.normal
        back = np.array([x0 if nx < 0 else x1, y0 if ny < 0 else y1])
        depth = (x1 - x0) if nx else (y1 - y0)
        width = (y1 - y0) if nx else (x1 - x0)
        if width > 4.5:
            frac = rng.uniform(0.4, 0.6)
            along = rng.uniform(0.3, 0.7)
            half = depth * frac / 2
            if nx:
                box = np.array([back[0] - nx * half, y0 + along * width, 0.0, half, 0.05])
            else:
                box = np.array([x0 + along * width, back[1] - ny * half, 0.0, 0.05, half])
            if point_box_distance(keep_out, box[None]).min() >= margin and (
                    not boxes or _clearance(_box_corners(box), np.zeros((0, 3)), np.array(boxes)) >= 0.3):
                boxes.append(box)
    if room.open_area:
        for _ in range(int(rng.integers(1, 5)) * 6):
            if len(pillars) >= 4:
                break
            r = rng.uniform(0.15, 0.35)
            p = np.array([rng.uniform(x0 + 0.8, x1 - 0.8), rng.uniform(y0 + 0.8, y1 - 0.8), r])
            if np.linalg.norm(keep_out - p[:2], axis=1).min() - r < margin:
                continue
            if _clearance(p[None, :2], np.array(pillars).reshape(-1, 3), np.array(boxes).reshape(-1, 5)) < r + 1.0:
                continue
            pillars.append(p)
    if lay.legs_p > 0 or lay.chairs[1] > 0:  # (no draws otherwise: the other families stay as they were)
        boxes, pillars = _legs(rng, lay, room, keep_out, boxes, pillars)
    return boxes, pillars


def _leg_square(centre: np.ndarray, heading: float, hl: float, hw: float, r: np.ndarray) -> list:
    """Four legs (x y r) at the corners of a rectangle (centre, heading, half sizes), inset by the
    thickest one's radius."""
    inset = float(r.max())
    corners = _box_corners(np.array([centre[0], centre[1], heading, hl - inset, hw - inset]))
    return [np.array([x, y, rk]) for (x, y), rk in zip(corners, r)]


def _legs(rng: np.random.Generator, lay: Layout, room: Room, keep_out: np.ndarray, boxes: list,
          pillars: list) -> tuple[list, list]:
    """Tables on legs instead of some boxes (a thin partition stays a box), and chairs: legs a few
    centimetres thick, which a laser with a degree between beams hits in some scans only."""
    x0, y0, x1, y1 = room.rect
    margin = PERSON_REACH_M + CLEAR_M
    kept = []
    for box in boxes:
        if min(box[3], box[4]) > 0.1 and rng.random() < lay.legs_p:
            pillars += _leg_square(box[:2], box[2], box[3], box[4], rng.uniform(*lay.leg_radius_m, size=4))
        else:
            kept.append(box)
    n_chairs = int(rng.integers(lay.chairs[0], lay.chairs[1] + 1))
    placed = 0
    for _ in range(n_chairs * 10):  # tries
        if placed >= n_chairs:
            break
        half = rng.uniform(0.2, 0.25)
        centre = np.array([rng.uniform(x0 + half + 0.1, max(x0 + half + 0.11, x1 - half - 0.1)),
                           rng.uniform(y0 + half + 0.1, max(y0 + half + 0.11, y1 - half - 0.1))])
        if np.linalg.norm(keep_out - centre, axis=1).min() - half * math.sqrt(2) < margin:
            continue
        if _clearance(centre[None], np.array(pillars).reshape(-1, 3), np.array(kept).reshape(-1, 5)) < half * 1.5 + 0.05:
            continue
        pillars += _leg_square(centre, rng.uniform(0, math.pi / 2), half, half,
                               rng.uniform(*lay.chair_leg_radius_m, size=4))
        placed += 1
    return kept, pillars


def _corridor_pillars(grid: _Grid, rng: np.random.Generator, cor: Corridor, wall: int) -> list:
    """Pillars against the walls of a wide corridor, where the wall behind them is solid."""
    out = []
    for side in (-1, 1):
        u = cor.u0 + _c(rng.uniform(2.0, 5.0))
        while u < cor.u1 - _c(1.5):
            r = rng.uniform(0.15, 0.25)
            face = cor.c + side * cor.hw
            behind = _uv_rect(cor, u - _c(r + 0.4), face, u + _c(r + 0.4), face + side * wall)
            if not grid.any_free(*behind):
                v = (face - side * _c(r + 0.03)) * RES_M
                x, y = _xy(cor, u * RES_M, v)
                out.append([x, y, r])
            u += _c(rng.uniform(5.0, 9.0))
    return out


def random_building(rng: np.random.Generator, layout: Layout = Layout()) -> Building:
    """A random building drawn with ``rng`` (see the module docstring)."""
    lay = layout
    wall = _c(float(rng.choice(lay.wall_m)))
    cors = _corridors(rng, lay)
    margin = _c(lay.room_depth_m[1] + 4.0)
    xs = [v for c in cors for v in ((c.u0, c.u1) if c.axis == "x" else (c.c - c.hw, c.c + c.hw))]
    ys = [v for c in cors for v in ((c.c - c.hw, c.c + c.hw) if c.axis == "x" else (c.u0, c.u1))]
    grid = _Grid((min(xs) - margin, min(ys) - margin), (max(xs) + margin, max(ys) + margin))
    _carve_corridors(grid, cors)
    cors = [dataclasses.replace(c, pillars=bool(c.hw * RES_M >= 1.5 and rng.random() < lay.corridor_pillar_p)) for c in cors]
    rooms: list[Room] = []
    open_left = [1 if rng.random() < lay.open_area_p else 0]
    order = [(k, side) for k in range(len(cors)) for side in (-1, 1)]
    for i in rng.permutation(len(order)):
        k, side = order[i]
        rooms += _rooms_along(grid, rng, lay, k, cors[k], side, wall, open_left)
    pillars = []  # after the doors are cut: a pillar stands only in front of a solid wall
    for cor in cors:
        if cor.pillars:
            pillars += _corridor_pillars(grid, rng, cor, wall)
    b = Building(grid.free, grid.lo, wall_segments(grid.free, grid.lo), np.array(pillars, float).reshape(-1, 3),
                 np.zeros((0, 5)), cors, rooms, wall * RES_M)
    _graph(b)
    boxes, extra = [], []
    for r, room in enumerate(b.rooms):
        keep = _sample_polyline(np.array([b.nodes[b.door_node[r]], b.nodes[b.inside_node[r]], _room_centre(room)]))
        bx, pl = _furnish(rng, lay, room, keep)
        boxes += bx
        extra += pl
    b.boxes = np.array(boxes, float).reshape(-1, 5)
    b.pillars = np.concatenate([b.pillars, np.array(extra, float).reshape(-1, 3)])
    return b


def _room_centre(room: Room) -> np.ndarray:
    x0, y0, x1, y1 = room.rect
    return np.array([(x0 + x1) / 2, (y0 + y1) / 2])


# ------------------------------------------------------------------------------ graph


def _graph(b: Building) -> None:
    """Nodes and edges of the walking graph (see :class:`Building`)."""
    nodes: list[tuple[float, float]] = []
    lane: list[tuple[float, float]] = []
    room_of: list[int] = []
    key: dict = {}

    def node(k, xy, ln, room=-1):
        if k not in key:
            key[k] = len(nodes)
            nodes.append(xy)
            lane.append(ln)
            room_of.append(room)
        return key[k]

    along: list[list[tuple[float, int]]] = [[] for _ in b.corridors]
    perp = [(0.0, 1.0) if c.axis == "x" else (1.0, 0.0) for c in b.corridors]
    for i, ci in enumerate(b.corridors):  # junctions
        for j, cj in enumerate(b.corridors):
            if j <= i or ci.axis == cj.axis:
                continue
            if ci.u0 <= cj.c <= ci.u1 and cj.u0 <= ci.c <= cj.u1:
                xy = _xy(ci, cj.c * RES_M, ci.c * RES_M)
                n = node(("j", i, j), xy, (perp[i][0] + perp[j][0], perp[i][1] + perp[j][1]))
                along[i].append((cj.c * RES_M, n))
                along[j].append((ci.c * RES_M, n))
    for i, c in enumerate(b.corridors):  # dead ends
        for end, u in ((0, c.u0 * RES_M + END_MARGIN_M), (1, c.u1 * RES_M - END_MARGIN_M)):
            if c.dead_ends[end]:
                along[i].append((u, node(("e", i, end), _xy(c, u, c.c * RES_M), perp[i])))
    door_node, inside_node = [], []
    for r, room in enumerate(b.rooms):
        c = b.corridors[room.corridor]
        u = room.door[0] if c.axis == "x" else room.door[1]
        front = node(("d", r), _xy(c, u, c.c * RES_M), perp[room.corridor])
        along[room.corridor].append((u, front))
        depth = 1.0 if room.open_area else 0.8
        inside = node(("i", r), (room.door[0] + room.normal[0] * (depth + (0 if room.open_area else b.wall_m)),
                                 room.door[1] + room.normal[1] * (depth + (0 if room.open_area else b.wall_m))), (0.0, 0.0), r)
        door_node.append(front)
        inside_node.append(inside)
    edges = []
    for i, lst in enumerate(along):
        lst.sort()
        for (ua, a), (ub, bn) in zip(lst[:-1], lst[1:]):
            if a != bn:
                edges.append((a, bn))
    for r in range(len(b.rooms)):
        edges.append((door_node[r], inside_node[r]))
    b.nodes = np.array(nodes, float)
    b.edges = np.array(edges, int).reshape(-1, 2)
    b.node_lane = np.array(lane, float)
    b.node_room = np.array(room_of, int)
    b.door_node = np.array(door_node, int)
    b.inside_node = np.array(inside_node, int)


def _shortest(b: Building):
    """All-pairs shortest paths of the graph: (dist (V, V), predecessors (V, V))."""
    from scipy.sparse import coo_matrix
    from scipy.sparse.csgraph import shortest_path

    n = len(b.nodes)
    w = np.linalg.norm(b.nodes[b.edges[:, 0]] - b.nodes[b.edges[:, 1]], axis=1)
    m = coo_matrix((w, (b.edges[:, 0], b.edges[:, 1])), shape=(n, n))
    return shortest_path(m, directed=False, return_predecessors=True)


def _path(pred: np.ndarray, a: int, z: int) -> list[int]:
    out = [z]
    while out[-1] != a:
        p = pred[a, out[-1]]
        if p < 0:
            return []
        out.append(int(p))
    return out[::-1]


# ------------------------------------------------------------------------------ robot route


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
            centre = _room_centre(b.rooms[r]) if not b.rooms[r].open_area else inside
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
        if _clearance(_sample_polyline(np.array([inside, p])), b.pillars, b.boxes) >= m:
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
        pts += [b.nodes[n] + lane_m * b.node_lane[n] for n in _path(pred, na, nz)]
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
    dist, pred = _shortest(b)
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
                 and b.is_free(_sample_polyline(np.array([(x, y), b.nodes[corridor[i]]]), 0.05)).all()]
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
            if np.linalg.norm(xy - robot_xy, axis=1).min() >= min_gap_m:
                people.append(mover)
                break
    return people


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
    return _sample_polyline(np.array([b.nodes[b.door_node[r]], b.nodes[b.inside_node[r]], _room_centre(b.rooms[r])]))


def _box_fits(b: Building, box: np.ndarray, others: np.ndarray, robot_xy: np.ndarray, r: int) -> bool:
    """A box inside room r, clear of the other boxes, the pillars, the room's walking line and the robot."""
    x0, y0, x1, y1 = b.rooms[r].rect
    corners = _box_corners(box)
    if not (np.all(corners[:, 0] > x0 + 0.03) and np.all(corners[:, 0] < x1 - 0.03)
            and np.all(corners[:, 1] > y0 + 0.03) and np.all(corners[:, 1] < y1 - 0.03)):
        return False
    others = others.reshape(-1, 5)
    outline = _sample_polyline(np.concatenate([corners, corners[:1]]), 0.05)
    if _clearance(outline, b.pillars, others) < 0.3:
        return False
    if len(others) and any(point_box_distance(_sample_polyline(np.concatenate([c, c[:1]]), 0.05), box[None]).min() < 0.3
                           for c in map(_box_corners, others)):  # crossing boxes: each outline clear of the other
        return False
    if point_box_distance(_room_keep_out(b, r), box[None]).min() < PERSON_REACH_M + CLEAR_M:
        return False
    return bool(point_box_distance(robot_xy, box[None]).min() >= 0.6)


def _visible(b: Building, view: View, box: np.ndarray, t_change_s: float, boxes: np.ndarray | None = None,
             box_times: np.ndarray | None = None) -> bool:
    """Whether the laser sees the middle of one of a box's faces before and after the change,
    with the walls and ``boxes`` (the furniture there then, :func:`in_view`) in the way; the box
    itself does not hide its own face's middle (a point a hair outside it is tested)."""
    corners = _box_corners(box)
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
    near_rooms = [r for r, room in enumerate(b.rooms) if _seen_from(_room_centre(room)[None], robot_xy, view.reach_m)[0]]
    placed = 0
    for r in rng.permutation(near_rooms):
        if placed >= added:
            break
        cand, _ = _furnish(rng, dataclasses.replace(lay, legs_p=0.0, chairs=(0, 0)), b.rooms[int(r)],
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
    dist, pred = _shortest(b)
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


# ------------------------------------------------------------------------------ hall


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
    route = _sample_polyline(traj.poses[:: 10, :2], 0.2)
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
            if _clearance(_sample_polyline(path), pil, boxes) < PERSON_REACH_M + CLEAR_M:
                continue
            speed = speed_mps * rng.uniform(0.75, 1.25)
            total = float(np.linalg.norm(np.diff(path, axis=0), axis=1).sum())
            start = rng.uniform(0.0, 1.0) if k == 0 else rng.uniform(0.0, 2 * total)
            if rng.random() < stop_go_p and k > 0:  # the first one keeps walking
                walk, stop = rng.uniform(2.0, 6.0), rng.uniform(1.0, 4.0)
                mover = Mover("person", path, speed, start_m=start, walk_s=walk, stop_s=stop, phase_s=rng.uniform(0, walk + stop))
            else:
                mover = Mover("person", path, speed, start_m=start)
            s, _ = travelled(times, mover.speed_mps, mover.walk_s, mover.stop_s, mover.phase_s)
            xy, _ = follow_path(mover.path, mover.start_m + s, loop=False)
            if np.linalg.norm(xy - robot_xy, axis=1).min() >= min_gap_m:
                people.append(mover)
                break
    return np.array(segs, float), pil, boxes, traj, people
