"""Random buildings: corridors, rooms with doors, open areas, furniture and pillars, a graph of
walkable places (the robot's and people's routes along it: :mod:`.visits`; halls:
:mod:`.hall`).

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

import numpy as np

from .world import HIP_HALF_WIDTH_M, LEG_RADIUS_M

__all__ = ["Building", "Layout", "RES_M", "CLEAR_M", "PERSON_REACH_M", "random_building", "wall_segments", "point_box_distance",
           "point_segment_distance", "box_corners", "clearance", "furnish", "path_nodes", "room_centre", "sample_polyline",
           "shortest_paths"]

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


def box_corners(box: np.ndarray) -> np.ndarray:
    c, s = math.cos(box[2]), math.sin(box[2])
    local = np.array([[-1, -1], [1, -1], [1, 1], [-1, 1]]) * box[3:5]
    return local @ np.array([[c, s], [-s, c]]) + box[:2]


def sample_polyline(pts: np.ndarray, step: float = 0.1) -> np.ndarray:
    out = [pts[:1]]
    for p, q in zip(pts[:-1], pts[1:]):
        n = max(1, int(math.ceil(np.linalg.norm(q - p) / step)))
        out.append(p + (q - p) * (np.arange(1, n + 1) / n)[:, None])
    return np.concatenate(out)


def clearance(points: np.ndarray, pillars: np.ndarray, boxes: np.ndarray) -> float:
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


def furnish(rng: np.random.Generator, lay: Layout, room: Room, keep_out: np.ndarray) -> tuple[list, list]:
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
        corners = box_corners(box)
        if not (np.all(corners[:, 0] > x0 + 0.03) and np.all(corners[:, 0] < x1 - 0.03)
                and np.all(corners[:, 1] > y0 + 0.03) and np.all(corners[:, 1] < y1 - 0.03)):
            continue
        if point_box_distance(keep_out, box[None]).min() < margin:
            continue
        if boxes and clearance(corners, np.zeros((0, 3)), np.array(boxes)) < 0.3:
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
                    not boxes or clearance(box_corners(box), np.zeros((0, 3)), np.array(boxes)) >= 0.3):
                boxes.append(box)
    if room.open_area:
        for _ in range(int(rng.integers(1, 5)) * 6):
            if len(pillars) >= 4:
                break
            r = rng.uniform(0.15, 0.35)
            p = np.array([rng.uniform(x0 + 0.8, x1 - 0.8), rng.uniform(y0 + 0.8, y1 - 0.8), r])
            if np.linalg.norm(keep_out - p[:2], axis=1).min() - r < margin:
                continue
            if clearance(p[None, :2], np.array(pillars).reshape(-1, 3), np.array(boxes).reshape(-1, 5)) < r + 1.0:
                continue
            pillars.append(p)
    if lay.legs_p > 0 or lay.chairs[1] > 0:  # (no draws otherwise: the other families stay as they were)
        boxes, pillars = _legs(rng, lay, room, keep_out, boxes, pillars)
    return boxes, pillars


def _leg_square(centre: np.ndarray, heading: float, hl: float, hw: float, r: np.ndarray) -> list:
    """Four legs (x y r) at the corners of a rectangle (centre, heading, half sizes), inset by the
    thickest one's radius."""
    inset = float(r.max())
    corners = box_corners(np.array([centre[0], centre[1], heading, hl - inset, hw - inset]))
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
        if clearance(centre[None], np.array(pillars).reshape(-1, 3), np.array(kept).reshape(-1, 5)) < half * 1.5 + 0.05:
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
        keep = sample_polyline(np.array([b.nodes[b.door_node[r]], b.nodes[b.inside_node[r]], room_centre(room)]))
        bx, pl = furnish(rng, lay, room, keep)
        boxes += bx
        extra += pl
    b.boxes = np.array(boxes, float).reshape(-1, 5)
    b.pillars = np.concatenate([b.pillars, np.array(extra, float).reshape(-1, 3)])
    return b


def room_centre(room: Room) -> np.ndarray:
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


def shortest_paths(b: Building):
    """All-pairs shortest paths of the graph: (dist (V, V), predecessors (V, V))."""
    from scipy.sparse import coo_matrix
    from scipy.sparse.csgraph import shortest_path

    n = len(b.nodes)
    w = np.linalg.norm(b.nodes[b.edges[:, 0]] - b.nodes[b.edges[:, 1]], axis=1)
    m = coo_matrix((w, (b.edges[:, 0], b.edges[:, 1])), shape=(n, n))
    return shortest_path(m, directed=False, return_predecessors=True)


def path_nodes(pred: np.ndarray, a: int, z: int) -> list[int]:
    out = [z]
    while out[-1] != a:
        p = pred[a, out[-1]]
        if p < 0:
            return []
        out.append(int(p))
    return out[::-1]
