"""`apartment:SEED`: seeded random furnished apartments, for training data with endless variety.

A rectangular footprint is split by recursive axis-aligned partition into 2-5 rooms; every split wall
gets one door, so the rooms form a tree and all are reachable. Furniture stands against the walls,
flush with its neighbours or at least MIN_GAP_M away (no slivers the robot could not use), never in
front of a door. After building, the inflated free space is checked: a pocket cut off by furniture
loses the piece that closes it, doors are widened if a room is cut off, until the robot's free space
is one connected component. Posters on the walls are the landmarks that routes can visit.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import cv2
import numpy as np

from recorders.sim import materials as mt
from recorders.sim.scene import Material, SceneBuilder, World
from recorders.sim.worlds import furniture
from recorders.sim.worlds.furniture import Box

WALL_T = 0.1
DOOR_H = 2.05
ROBOT_RADIUS_M = 0.25
MIN_ROOM_M = 2.4
MIN_GAP_M = 0.65  # gaps between furniture and walls are flush (< FLUSH_M) or at least this wide
FLUSH_M = 0.03
DOOR_CLEAR_M = 1.0  # nothing stands within this distance of a doorway, on either side
POSTER_OFFSET_M = 0.01
FINISH_OFFSET_M = 0.003  # room-specific wall finish in front of the shared wall boxes
VIEW_M = 1.5  # posters get a free viewpoint this far in front of them (Landmark.viewpoint's default)

Rect = tuple[float, float, float, float]  # x0, y0, x1, y1


@dataclass
class Door:
    axis: int  # 0: its wall runs along x (constant y); 1: along y (constant x)
    coord: float  # the wall's centre line
    a: float  # the opening spans [a, b] along the wall
    b: float


@dataclass
class Wall:
    axis: int
    coord: float
    start: float
    end: float
    door: Door


@dataclass
class Room:
    rect: Rect  # between wall centre lines (or the footprint's edges)
    inner: Rect  # the floor between the wall faces
    kind: str = "room"


@dataclass
class Piece:
    """One piece of furniture: world-frame boxes and the rectangle they stand on."""

    kind: str
    room: int
    footprint: Rect
    boxes: list[Box]
    height: float
    uid: int = 0
    parent: int | None = None  # chairs belong to their table: dropped together


@dataclass
class WallItem:
    """A flat picture on a wall: a poster (landmark), a window or the (closed) entrance door."""

    kind: str
    room: int
    side: int
    along: tuple[float, float]
    z: tuple[float, float]
    material: str


@dataclass
class ApartmentPlan:
    seed: int
    size: tuple[float, float]
    height: float
    rooms: list[Room]
    walls: list[Wall]
    pieces: list[Piece] = field(default_factory=list)
    items: list[WallItem] = field(default_factory=list)
    rugs: list[Rect] = field(default_factory=list)
    repairs: list[str] = field(default_factory=list)  # what the connectivity check changed


# --- geometry helpers -------------------------------------------------------------------------------


def _side(inner: Rect, s: int) -> tuple[float, np.ndarray, int, float, float]:
    """Side s of a room (0: x0, 1: y0, 2: x1, 3: y1): face coordinate, inward normal, along axis, span."""
    x0, y0, x1, y1 = inner
    return [(x0, np.array([1.0, 0.0]), 1, y0, y1), (y0, np.array([0.0, 1.0]), 0, x0, x1),
            (x1, np.array([-1.0, 0.0]), 1, y0, y1), (y1, np.array([0.0, -1.0]), 0, x0, x1)][s]


def _on_side(inner: Rect, s: int, a: float, b: float, d0: float, d1: float) -> Rect:
    """The rectangle [a, b] along side s, from d0 to d1 in front of its face."""
    c, n, along, _, _ = _side(inner, s)
    lo, hi = sorted((c + n[1 - along] * d0, c + n[1 - along] * d1))
    return (a, lo, b, hi) if along == 0 else (lo, a, hi, b)


def _gap(p: Rect, q: Rect) -> float:
    dx = max(0.0, q[0] - p[2], p[0] - q[2])
    dy = max(0.0, q[1] - p[3], p[1] - q[3])
    return float(np.hypot(dx, dy))


def _overlap(p: Rect, q: Rect, eps: float = 1e-6) -> bool:
    return p[0] < q[2] - eps and q[0] < p[2] - eps and p[1] < q[3] - eps and q[1] < p[3] - eps


def _area(r: Rect) -> float:
    return (r[2] - r[0]) * (r[3] - r[1])


def _grow(r: Rect, m: float) -> Rect:
    return (r[0] - m, r[1] - m, r[2] + m, r[3] + m)


def _place(local: tuple[float, float, list[Box]], rect: Rect, facing: np.ndarray) -> list[Box]:
    """Local boxes (x' along the piece's width, y' away from its back, z up) into the world rectangle."""
    w, d, boxes = local
    f = np.asarray(facing, float)
    r = np.array([f[1], -f[0]])
    c = np.array([(rect[0] + rect[2]) / 2, (rect[1] + rect[3]) / 2])
    out = []
    for x0, y0, z0, x1, y1, z1, key, top, bottom in boxes:
        pts = np.array([c + (x - w / 2) * r + (y - d / 2) * f for x in (x0, x1) for y in (y0, y1)])
        (ax, ay), (bx, by) = pts.min(axis=0), pts.max(axis=0)
        out.append((ax, ay, z0, bx, by, z1, key, top, bottom))
    return out


FLOOR_KINDS = {"kitchen": "tiles", "dining": None, "bedroom": None, "office": None, "living": None}


# --- layout -----------------------------------------------------------------------------------------


def _partition(rng: np.random.Generator, W: float, D: float, n: int) -> tuple[list[Rect], list[Wall]]:
    """Split the largest splittable rectangle until there are n rooms; each split wall has one door."""
    rects, walls = [(0.0, 0.0, W, D)], []
    while len(rects) < n:
        for i in sorted(range(len(rects)), key=lambda k: -_area(rects[k])):
            split = _split(rng, rects[i], walls)
            if split is not None:
                rects[i:i + 1], wall = split
                walls.append(wall)
                break
        else:
            break
    return rects, walls


def _split(rng: np.random.Generator, r: Rect, walls: list[Wall]) -> tuple[list[Rect], Wall] | None:
    x0, y0, x1, y1 = r
    w, h = x1 - x0, y1 - y0
    for axis in ((1, 0) if w >= h else (0, 1)):  # wall along y (axis 1) cuts the width
        lo, length = (x0, w) if axis == 1 else (y0, h)
        s0, s1 = (y0, y1) if axis == 1 else (x0, x1)
        if length < 2 * MIN_ROOM_M:
            continue
        for _ in range(12):
            t = rng.uniform(max(MIN_ROOM_M, 0.35 * length), min(length - MIN_ROOM_M, 0.65 * length))
            c = lo + round(t / 0.05) * 0.05
            ends_on = [v for v in walls if v.axis != axis and min(abs(v.coord - s0), abs(v.coord - s1)) < 1e-6
                       and v.start < c < v.end]
            if any(v.door.a - 0.35 < c < v.door.b + 0.35 for v in ends_on):
                continue  # the new wall would end inside an existing doorway
            dw = float(rng.uniform(0.8, 1.0))
            a = float(rng.uniform(s0 + 0.4, s1 - 0.4 - dw))
            wall = Wall(axis, c, s0, s1, Door(axis, c, a, a + dw))
            halves = [(x0, y0, c, y1), (c, y0, x1, y1)] if axis == 1 else [(x0, y0, x1, c), (x0, c, x1, y1)]
            return halves, wall
    return None


def _inner(r: Rect, W: float, D: float) -> Rect:
    t = WALL_T / 2
    return (r[0] + (t if r[0] > 1e-6 else 0), r[1] + (t if r[1] > 1e-6 else 0),
            r[2] - (t if r[2] < W - 1e-6 else 0), r[3] - (t if r[3] < D - 1e-6 else 0))


def _line(room: Room, s: int) -> float:
    """The wall centre line (or footprint edge) behind side s."""
    return room.rect[s]


def _doors_on(plan: ApartmentPlan, i: int, s: int) -> list[tuple[float, float]]:
    along, line = _side(plan.rooms[i].inner, s)[2], _line(plan.rooms[i], s)
    return [(w.door.a, w.door.b) for w in plan.walls if w.axis == along and abs(w.coord - line) < 1e-6]


def _solid(spans: list[tuple[float, float]], lo: float, hi: float) -> list[tuple[float, float]]:
    """[lo, hi] minus the given spans."""
    out, start = [], lo
    for a, b in sorted(spans):
        if a > start + 1e-6:
            out.append((start, min(a, hi)))
        start = max(start, b)
    if hi > start + 1e-6:
        out.append((start, hi))
    return [(a, b) for a, b in out if b - a > 1e-6]


class _Planner:
    """Places furniture, the entrance, windows and posters into a partitioned plan."""

    def __init__(self, rng: np.random.Generator, plan: ApartmentPlan) -> None:
        self.rng, self.plan, self.uid = rng, plan, 0
        self.zones: list[Rect] = []  # kept clear of furniture: both sides of every doorway, the entrance
        for w in plan.walls:
            a, b, c = w.door.a - 0.15, w.door.b + 0.15, w.coord
            self.zones.append((a, c - DOOR_CLEAR_M, b, c + DOOR_CLEAR_M) if w.axis == 0
                              else (c - DOOR_CLEAR_M, a, c + DOOR_CLEAR_M, b))

    def fits(self, i: int, rect: Rect, exempt: tuple[int, ...] = ()) -> bool:
        x0, y0, x1, y1 = self.plan.rooms[i].inner
        if rect[0] < x0 - 1e-6 or rect[1] < y0 - 1e-6 or rect[2] > x1 + 1e-6 or rect[3] > y1 + 1e-6:
            return False
        for d in (rect[0] - x0, rect[1] - y0, x1 - rect[2], y1 - rect[3]):
            if FLUSH_M < d < MIN_GAP_M:
                return False
        if any(_overlap(rect, z) for z in self.zones):
            return False
        for p in self.plan.pieces:
            if p.uid in exempt or p.parent in exempt or p.room != i:
                continue
            g = _gap(rect, p.footprint)
            if _overlap(rect, p.footprint) or FLUSH_M < g < MIN_GAP_M:
                return False
        return True

    def add(self, kind: str, i: int, rect: Rect, local: tuple[float, float, list[Box]], facing: np.ndarray,
            parent: int | None = None) -> Piece:
        self.uid += 1
        boxes = _place(local, rect, facing)
        p = Piece(kind, i, rect, boxes, max(bx[5] for bx in boxes), self.uid, parent)
        self.plan.pieces.append(p)
        return p

    def against_wall(self, i: int, local: tuple[float, float, list[Box]], sides: list[int] | None = None,
                     depth: float | None = None) -> tuple[Rect, np.ndarray, int, float] | None:
        """A spot with the piece's back to a wall: next to a neighbour, in a corner, or anywhere."""
        w, d = local[0], depth if depth is not None else local[1]
        inner = self.plan.rooms[i].inner
        for s in (sides if sides is not None else [int(k) for k in self.rng.permutation(4)]):
            c, n, along, lo, hi = _side(inner, s)
            if hi - lo < w + 0.02:
                continue
            flush = []
            for p in self.plan.pieces:
                fp = p.footprint
                if p.room == i and min(abs(fp[1 - along] - c), abs(fp[3 - along] - c)) < 0.05:
                    flush += [fp[2 + along] + 0.005, fp[along] - 0.005 - w]
            cands = [*self.rng.permutation(flush), *self.rng.permutation([lo + 0.01, hi - 0.01 - w]),
                     *self.rng.uniform(lo + 0.01, hi - 0.01 - w, 3)]
            for a in cands:
                rect = _on_side(inner, s, float(a), float(a) + w, 0.01, 0.01 + d)
                if self.fits(i, rect):
                    return rect, n, s, float(a)
        return None

    def furnish(self, i: int) -> None:
        room, rng = self.plan.rooms[i], self.rng
        x0, y0, x1, y1 = room.inner
        budget, sofa_side = 0.3 * (x1 - x0) * (y1 - y0), None
        for kind, prob in furniture.MENUS[room.kind]:
            used = sum(_area(p.footprint) for p in self.plan.pieces if p.room == i)
            if rng.random() > prob or used > budget:
                continue
            if kind == "sofa":
                local = furniture.sofa(rng, float(rng.uniform(1.6, 2.4)))
                spot = self.against_wall(i, local)
                if spot is None:
                    continue
                rect, n, sofa_side, a = spot
                sofa = self.add(kind, i, rect, local, n)
                tw, td = float(rng.uniform(0.9, 1.2)), float(rng.uniform(0.5, 0.6))
                ca = a + local[0] / 2
                crect = _on_side(room.inner, sofa_side, ca - tw / 2, ca + tw / 2, 1.31, 1.31 + td)
                if rng.random() < 0.8 and self.fits(i, crect, (sofa.uid,)):
                    self.add("coffee_table", i, crect, furniture.table(rng, tw, td, 0.42), n, sofa.uid)
                    self.plan.rugs.append(_clip(_grow(crect, 0.45), room.inner))
            elif kind == "desk":
                w, d = float(rng.uniform(1.1, 1.5)), float(rng.uniform(0.55, 0.62))  # shallow: no pocket under it
                spot = self.against_wall(i, (w, d, []), depth=d + 0.35)  # room for the chair
                if spot is not None:
                    rect, n, s, a = spot
                    rect = _on_side(room.inner, s, a, a + w, 0.01, 0.01 + d)
                    desk = self.add(kind, i, rect, furniture.table(rng, w, d, 0.75), n)
                    ca = a + w / 2 + float(rng.uniform(-0.05, 0.05))
                    chair = _on_side(room.inner, s, ca - 0.225, ca + 0.225, d - 0.17, d + 0.3)
                    self.add("chair", i, chair, furniture.chair(rng), -n, desk.uid)
            elif kind == "dining":
                self.dining(i)
            elif kind == "counter":
                for s in [int(k) for k in rng.permutation(4)]:
                    _, _, _, lo, hi = _side(room.inner, s)
                    length = min(float(rng.uniform(1.8, 3.2)), hi - lo - 0.02)
                    while length >= 1.2:
                        spot = self.against_wall(i, (length, 0.62, []), sides=[s])
                        if spot is not None:
                            self.add(kind, i, spot[0], furniture.counter(rng, length), spot[1])
                            break
                        length -= 0.3
                    if length >= 1.2:
                        break
            else:
                local = furniture.FURNITURE[kind](rng)
                sides = None
                if kind == "tv_stand" and sofa_side is not None:
                    sides = [(sofa_side + 2) % 4, *[k for k in range(4) if k != (sofa_side + 2) % 4]]
                spot = self.against_wall(i, local, sides)
                if spot is not None:
                    self.add(kind, i, spot[0], local, spot[1])

    def dining(self, i: int) -> None:
        """A table with chairs tucked in: in the middle of the room, else with one long side to a wall."""
        rng, inner = self.rng, self.plan.rooms[i].inner
        w, d = float(rng.uniform(1.2, 1.8)), float(rng.uniform(0.8, 0.95))
        long_x = (inner[2] - inner[0]) >= (inner[3] - inner[1])
        lx, ly = (w, d) if long_x else (d, w)
        cx = (inner[0] + inner[2]) / 2 + float(rng.uniform(-0.3, 0.3))
        cy = (inner[1] + inner[3]) / 2 + float(rng.uniform(-0.3, 0.3))
        table = (cx - lx / 2, cy - ly / 2, cx + lx / 2, cy + ly / 2)
        ext = 0.32
        if not self.fits(i, _grow(table, ext)):
            spot = self.against_wall(i, (w + 2 * ext, d + ext, []))
            if spot is None:
                return
            rect, n, s, a = spot
            table = _on_side(inner, s, a + ext, a + ext + w, 0.01, 0.01 + d)
        t = self.add("dining_table", i, table, furniture.table(rng, table[2] - table[0], table[3] - table[1], 0.75),
                     np.array([0.0, 1.0]))
        tx0, ty0, tx1, ty1 = table
        seats: list[tuple[Rect, np.ndarray]] = []
        long_axis = 0 if tx1 - tx0 >= ty1 - ty0 else 1
        ends = rng.random() < 0.5  # chairs at the heads too (they may close the space under the table)
        for axis in (0, 1) if ends else (long_axis,):  # chairs along the sides parallel to `axis`, facing it
            lo, hi = (tx0, tx1) if axis == 0 else (ty0, ty1)
            k = max(1, int((hi - lo) // 0.65))
            for c in lo + (np.arange(k) + 0.5) * (hi - lo) / k:
                for sgn in (-1, 1):
                    edge = (ty0 if sgn < 0 else ty1) if axis == 0 else (tx0 if sgn < 0 else tx1)
                    a0, a1 = sorted((edge - sgn * 0.15, edge + sgn * 0.32))
                    rect = (c - 0.225, a0, c + 0.225, a1) if axis == 0 else (a0, c - 0.225, a1, c + 0.225)
                    facing = np.array([0.0, -sgn]) if axis == 0 else np.array([-sgn, 0.0])
                    seats.append((rect, facing))
        for rect, facing in seats:
            if self.fits(i, rect, (t.uid,)):
                self.add("chair", i, rect, furniture.chair(rng), facing, t.uid)
        self.plan.rugs.append(_clip(_grow(table, 0.6), inner))

    def wall_slot(self, i: int, s: int, w: float, z0: float, outer_only: bool = False) -> tuple[float, float] | None:
        """A free stretch of width w on side s: clear of doors, other pictures and furniture reaching z0."""
        room, (W, D) = self.plan.rooms[i], self.plan.size
        c, n, along, lo, hi = _side(room.inner, s)
        line = _line(room, s)
        if outer_only and not (abs(line) < 1e-6 or abs(line - (W if along == 1 else D)) < 1e-6):
            return None
        blocked = [(a - 0.15, b + 0.15) for a, b in _doors_on(self.plan, i, s)]
        blocked += [(it.along[0] - 0.25, it.along[1] + 0.25) for it in self.plan.items if (it.room, it.side) == (i, s)]
        for p in self.plan.pieces:
            fp = p.footprint
            if p.room == i and min(abs(fp[1 - along] - c), abs(fp[3 - along] - c)) < 0.15 and p.height > z0 - 0.05:
                blocked.append((fp[along] - 0.05, fp[2 + along] + 0.05))
        spans = [(a, b) for a, b in _solid(blocked, lo + 0.15, hi - 0.15) if b - a >= w]
        if not spans:
            return None
        a, b = spans[int(self.rng.integers(len(spans)))]
        start = float(self.rng.uniform(a, b - w))
        return start, start + w

    def entrance(self) -> None:
        """A closed front door on an outer wall of the living room, with clearance in front of it."""
        for i in [k for k, r in enumerate(self.plan.rooms) if r.kind == "living"]:
            for s in [int(k) for k in self.rng.permutation(4)]:
                slot = self.wall_slot(i, s, 0.9, 0.0, outer_only=True)
                if slot is not None:
                    self.plan.items.append(WallItem("entrance", i, s, slot, (0.0, DOOR_H), "door"))
                    self.zones.append(_on_side(self.plan.rooms[i].inner, s, slot[0] - 0.15, slot[1] + 0.15, 0.0,
                                               DOOR_CLEAR_M))
                    return

    def windows(self, i: int) -> None:
        top = min(2.2, self.plan.height - 0.25)
        for s in [int(k) for k in self.rng.permutation(4)]:
            if sum(it.kind == "window" and it.room == i for it in self.plan.items) >= 2 or self.rng.random() < 0.3:
                continue
            slot = self.wall_slot(i, s, float(self.rng.uniform(0.8, 1.6)), 0.9, outer_only=True)
            if slot is not None:
                self.plan.items.append(WallItem("window", i, s, slot, (0.9, top), "window"))

    def poster(self, k: int) -> bool:
        """Poster k on a wall with a clear viewpoint VIEW_M in front of it (checked again after building).

        Hung low (centre 1.05-1.35 m) so that a Kinect on the Jackal, about 0.5 m up, sees it from there.
        """
        rng, rooms = self.rng, self.plan.rooms
        for _ in range(40):
            i, s = int(rng.integers(len(rooms))), int(rng.integers(4))
            w, h, zc = float(rng.uniform(0.45, 0.9)), float(rng.uniform(0.5, 0.9)), float(rng.uniform(1.05, 1.35))
            z = (zc - h / 2, min(zc + h / 2, self.plan.height - 0.15))
            slot = self.wall_slot(i, s, w, z[0])
            if slot is None:
                continue
            c, n, along, _, _ = _side(rooms[i].inner, s)
            mid = (slot[0] + slot[1]) / 2
            view = (np.array([mid, c]) if along == 0 else np.array([c, mid])) + VIEW_M * n
            inner = _grow(rooms[i].inner, -0.35)
            inside = inner[0] < view[0] < inner[2] and inner[1] < view[1] < inner[3]
            if inside and all(_gap((*view, *view), p.footprint) > 0.35 for p in self.plan.pieces):
                self.plan.items.append(WallItem("poster", i, s, slot, z, f"poster{k}"))
                return True
        return False


def _clip(r: Rect, bound: Rect) -> Rect:
    return (max(r[0], bound[0]), max(r[1], bound[1]), min(r[2], bound[2]), min(r[3], bound[3]))


def _window_texture(rng: np.random.Generator) -> np.ndarray:
    """Sky and a blurred far facade behind a white frame with mullions: bright, for the camera."""
    n = mt.N
    y = np.linspace(0, 1, n)[:, None, None]
    sky = np.array([150.0, 190, 235]) * (1 - y) + np.array([225.0, 235, 245]) * y
    sky = sky + 6 * mt.smooth_noise(rng, 12)[..., None]
    img = np.broadcast_to(sky, (n, n, 3)).copy()
    for _ in range(int(rng.integers(2, 5))):  # distant buildings in the lower part
        x0, x1 = sorted(rng.integers(0, n, 2))
        img[int(rng.integers(n // 2, n - 20)):, x0:x1] = mt.PALETTES["concrete"][int(rng.integers(4))]
    img = cv2.GaussianBlur(img, (0, 0), 2.0)
    f, m = n // 18, n // 36
    img[:f], img[-f:], img[:, :f], img[:, -f:] = 245, 245, 245, 245
    img[:, n // 2 - m:n // 2 + m] = 245
    if rng.random() < 0.5:
        img[n // 3 - m:n // 3 + m] = 245
    return np.clip(img, 0, 255).astype(np.uint8)


def _materials(rng: np.random.Generator, plan: ApartmentPlan) -> dict[str, Material]:
    """All materials of one apartment, drawn from their own generator so repairs never change them."""
    rm = mt.random_material
    m = {"ceiling": rm(rng, "ceiling")}  # wall boxes show only in doorways: trim jambs, a door-material sill
    for i, room in enumerate(plan.rooms):
        m[f"wall{i}"] = rm(rng, "wall")
        m[f"floor{i}"] = rm(rng, "floor", FLOOR_KINDS.get(room.kind))
    m.update(body_a=rm(rng, "furniture", "wood"), body_b=rm(rng, "furniture"),
             metal=Material("metal", mt.metal(rng), 0.6), top=rm(rng, "furniture", str(rng.choice(["marble", "wood"]))),
             fabric_a=rm(rng, "fabric", "fabric"), fabric_b=rm(rng, "fabric", "fabric"), rug=rm(rng, "fabric"),
             door=rm(rng, "door"), trim=Material("trim", mt.paint(rng, (236, 234, 228)), 1.0),
             leaves=Material("leaves", mt.carpet(rng, (70, 120, 60)), 0.3),
             pot=Material("pot", mt.concrete(rng, (170, 95, 70)), 0.5),
             window=Material("window", _window_texture(rng), stretch=True),
             screen=mt.flat((18, 18, 22), "screen"), plinth=mt.flat((40, 40, 42), "plinth"),
             lamp=mt.flat((250, 250, 244), "lamp"))
    for k in range(4):
        m[f"book{k}"] = mt.flat(mt.PALETTES["accent"][int(rng.integers(len(mt.PALETTES["accent"])))], f"book{k}")
    for k in range(4):
        m[f"poster{k}"] = Material(f"poster{k}", mt.poster(rng), stretch=True)
    return m


def _wall_quad(inner: Rect, s: int, a: float, b: float, z0: float, z1: float, offset: float) -> np.ndarray:
    """Corners counter-clockwise seen from the room, `offset` in front of side s, over [a, b] x [z0, z1]."""
    c, n, along, _, _ = _side(inner, s)
    u = np.array([-n[1], n[0]])
    p, q = (a, b) if u[along] > 0 else (b, a)
    pt = (lambda t: (t, c + n[1] * offset)) if along == 0 else (lambda t: (c + n[0] * offset, t))
    return np.array([[*pt(p), z0], [*pt(q), z0], [*pt(q), z1], [*pt(p), z1]])


def _build(plan: ApartmentPlan, mats: dict[str, Material]) -> World:
    b = SceneBuilder(f"apartment_{plan.seed}")
    idx = {k: b.add_material(m) for k, m in mats.items()}
    (W, D), H = plan.size, plan.height
    b.add_room(np.array([0.0, 0.0]), np.array([W, D]), H, idx["trim"], idx["door"], idx["ceiling"])
    t = WALL_T / 2
    for w in plan.walls:
        pt = (lambda v: np.array([v, w.coord])) if w.axis == 0 else (lambda v: np.array([w.coord, v]))
        b.add_wall(pt(w.start), pt(w.end), H, WALL_T, idx["trim"], [(w.door.a - w.start, w.door.b - w.start)])
        half = np.array([0.0, t]) if w.axis == 0 else np.array([t, 0.0])
        lo, hi = pt(w.door.a) - half, pt(w.door.b) + half
        b.add_box(np.array([*lo, DOOR_H]), np.array([*hi, H]), idx["trim"], bottom=True)  # lintel
    for i, room in enumerate(plan.rooms):
        x0, y0, x1, y1 = room.inner
        b.add_quad(np.array([[x0, y0, 0.002], [x1, y0, 0.002], [x1, y1, 0.002], [x0, y1, 0.002]]), idx[f"floor{i}"])
        for s in range(4):
            _, _, _, lo, hi = _side(room.inner, s)
            doors = _doors_on(plan, i, s)
            for a, c in _solid(doors, lo, hi):
                b.add_quad(_wall_quad(room.inner, s, a, c, 0.0, H, FINISH_OFFSET_M), idx[f"wall{i}"])
            front = [it.along for it in plan.items if it.kind == "entrance" and (it.room, it.side) == (i, s)]
            for a, c in _solid(doors + front, lo, hi):
                r = _on_side(room.inner, s, a, c, FINISH_OFFSET_M, FINISH_OFFSET_M + 0.015)
                b.add_box(np.array([r[0], r[1], 0.0]), np.array([r[2], r[3], 0.08]), idx["trim"])  # skirting
        cx, cy = (x0 + x1) / 2, (y0 + y1) / 2
        b.add_box(np.array([cx - 0.25, cy - 0.25, H - 0.05]), np.array([cx + 0.25, cy + 0.25, H]), idx["lamp"],
                  bottom=True)
    for p in plan.pieces:
        for x0, y0, z0, x1, y1, z1, key, top, bottom in p.boxes:
            b.add_box(np.array([x0, y0, z0]), np.array([x1, y1, z1]), idx[key], None if top is None else idx[top],
                      bottom)
    for x0, y0, x1, y1 in plan.rugs:
        b.add_quad(np.array([[x0, y0, 0.006], [x1, y0, 0.006], [x1, y1, 0.006], [x0, y1, 0.006]]), idx["rug"])
    for it in plan.items:
        inner = plan.rooms[it.room].inner
        quad = _wall_quad(inner, it.side, *it.along, *it.z, POSTER_OFFSET_M)
        b.add_quad(quad, idx[it.material])
        if it.kind == "poster":
            n = _side(inner, it.side)[1]
            b.add_landmark(f"poster_{it.material[-1]}", quad.mean(axis=0), np.array([n[0], n[1], 0.0]))
    return b.build()


def _check(plan: ApartmentPlan, world: World, planner: _Planner) -> str | None:
    """None if the free space is one component, roomy enough and every poster is visible from it;
    otherwise make one deterministic change to the plan and say what it was."""
    grid = world.free_space(ROBOT_RADIUS_M)
    free = (~grid.occupied).astype(np.uint8)
    count, labels, stats, cents = cv2.connectedComponentsWithStats(free, connectivity=4)
    main = 1 + int(np.argmax(stats[1:, cv2.CC_STAT_AREA]))
    if count > 2:
        small = min((k for k in range(1, count) if k != main), key=lambda k: (stats[k, cv2.CC_STAT_AREA], k))
        iy, ix = np.nonzero(labels == small)
        cells = grid.center_of(iy, ix)
        centre = grid.origin_xy + (cents[small] + 0.5) * grid.resolution_m
        near = [p for p in plan.pieces if np.any(
            (cells[:, 0] > p.footprint[0] - 0.4) & (cells[:, 0] < p.footprint[2] + 0.4)
            & (cells[:, 1] > p.footprint[1] - 0.4) & (cells[:, 1] < p.footprint[3] + 0.4))]
        if near:  # chairs first: a table or desk without one chair still looks right
            p = min(near, key=lambda q: (q.kind != "chair", _gap((*centre, *centre), q.footprint), -q.uid))
            _drop(plan, p)
            return f"dropped {p.kind} closing a pocket"
        if plan.walls:  # a room cut off at its door: widen the nearest door, short of wall junctions
            w = min(plan.walls, key=lambda v: abs(v.coord - centre[1 - v.axis]) + abs((v.door.a + v.door.b) / 2
                                                                                     - centre[v.axis]))
            joints = [v.coord for v in plan.walls if v.axis != w.axis and w.start < v.coord < w.end
                      and min(abs(v.start - w.coord), abs(v.end - w.coord)) < 1e-6]
            a = max([w.door.a - 0.1, w.start + 0.3, *[j + 0.2 for j in joints if j < w.door.a]])
            b = min([w.door.b + 0.1, w.end - 0.3, *[j - 0.2 for j in joints if j > w.door.b]])
            if (a, b) != (w.door.a, w.door.b):
                w.door.a, w.door.b = a, b
                return "widened a door"
        if not plan.pieces:
            raise RuntimeError(f"apartment {plan.seed}: free space disconnected without furniture")
        p = min(plan.pieces, key=lambda q: (_gap((*centre, *centre), q.footprint), -q.uid))
        _drop(plan, p)
        return f"dropped {p.kind} near a cut-off region"
    fraction = float(free.sum()) * grid.resolution_m ** 2 / (plan.size[0] * plan.size[1])
    if fraction < 0.42 and plan.pieces:
        p = max(plan.pieces, key=lambda q: (_area(q.footprint), q.uid))
        _drop(plan, p)
        return f"dropped {p.kind} for free space"
    for lm in world.landmarks:
        x, y, _ = lm.viewpoint(VIEW_M)
        iy, ix = grid.cell_of(np.array([x, y]))
        if not (0 <= iy[0] < labels.shape[0] and 0 <= ix[0] < labels.shape[1] and labels[iy[0], ix[0]] == main):
            plan.items = [it for it in plan.items if f"poster_{it.material[-1]}" != lm.name or it.kind != "poster"]
            planner.poster(int(lm.name[-1]))
            return f"moved {lm.name}"
    if len(world.landmarks) < 2:  # a moved poster found no new place: hang another one
        for k in sorted({0, 1, 2, 3} - {int(lm.name[-1]) for lm in world.landmarks}):
            if planner.poster(k):
                return f"added poster_{k}"
    return None


def _drop(plan: ApartmentPlan, piece: Piece) -> None:
    plan.pieces = [p for p in plan.pieces if p.uid != piece.uid and p.parent != piece.uid]


def _plan(seed: int) -> tuple[ApartmentPlan, _Planner, np.random.Generator]:
    """The layout of apartment `seed` before the connectivity check, and the generator for textures."""
    layout, textures = (np.random.default_rng(s) for s in np.random.SeedSequence(seed).spawn(2))
    W, D = round(float(layout.uniform(7.0, 14.0)), 2), round(float(layout.uniform(6.0, 10.0)), 2)
    H = round(float(layout.uniform(2.4, 2.8)), 2)
    n = int(np.clip(round(W * D / layout.uniform(14.0, 24.0)), 2, 5))
    rects, walls = _partition(layout, W, D, n)
    order = sorted(range(len(rects)), key=lambda k: -_area(rects[k]))
    second = ["kitchen", "bedroom"] if len(rects) > 2 else [str(layout.choice(["bedroom", "kitchen", "office"]))]
    kinds = ["living", *second, *[str(k) for k in layout.permutation(["office", "bedroom", "dining"])]]
    rooms = [Room(r, _inner(r, W, D)) for r in rects]
    for kind, k in zip(kinds, order):
        rooms[k].kind = kind
    plan = ApartmentPlan(seed, (W, D), H, rooms, walls)
    planner = _Planner(layout, plan)
    planner.entrance()
    for i in range(len(rooms)):
        planner.furnish(i)
    for i in range(len(rooms)):
        planner.windows(i)
    for k in range(int(layout.integers(2, 5))):
        planner.poster(k)
    return plan, planner, textures


def generate_apartment(seed: int) -> tuple[World, ApartmentPlan]:
    """The world and its final plan (after the connectivity repairs, listed in `plan.repairs`)."""
    plan, planner, textures = _plan(seed)
    mats = _materials(textures, plan)
    for _ in range(80):
        world = _build(plan, mats)
        change = _check(plan, world, planner)
        if change is None:
            return world, plan
        plan.repairs.append(change)
    raise RuntimeError(f"apartment {seed}: free space still disconnected after {len(plan.repairs)} repairs")


def make_apartment(seed: int) -> World:
    """Seeded random apartment `apartment_{seed}`: 2-5 furnished rooms, connected free space, posters."""
    return generate_apartment(seed)[0]
