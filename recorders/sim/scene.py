"""SceneBuilder -> World: a textured triangle mesh, its free space and its named landmarks.

Worlds are built from quads, boxes, rooms and wall segments. Every face carries texture
coordinates in repeats of its material (a material repeats every `metres_per_repeat` metres, a
poster is stretched once over its quad), so the renderer can look the texture up through the
barycentric coordinates of each ray hit. The free space is a 2-D occupancy grid of everything
the robot's body could hit (obstacles whose footprint reaches below OBSTACLE_TOP_M).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import cv2
import numpy as np

from recorders.grid_planning import OccupancyGrid  # noqa: F401 - re-exported: worlds expose their free space as one

TEXTURE_SIZE = 256
OBSTACLE_TOP_M = 0.6  # anything that starts below this height blocks the robot's body
GRID_RESOLUTION_M = 0.05


@dataclass(frozen=True)
class Material:
    name: str
    texture: np.ndarray  # (TEXTURE_SIZE, TEXTURE_SIZE, 3) uint8 RGB
    metres_per_repeat: float = 1.0  # tiling period; ignored when `stretch`
    stretch: bool = False  # posters: one copy over the whole quad


@dataclass(frozen=True)
class Landmark:
    """A named, visually distinct place: `position` (3,) on its surface, `normal` (3,) facing the room."""

    name: str
    position: np.ndarray
    normal: np.ndarray

    def viewpoint(self, distance_m: float = 1.5) -> tuple[float, float, float]:
        """(x, y, yaw_rad) of a robot `distance_m` in front of the landmark, facing it."""
        n = np.array([self.normal[0], self.normal[1]], dtype=float)
        n /= max(1e-9, float(np.linalg.norm(n)))
        x, y = self.position[:2] + distance_m * n
        return float(x), float(y), float(np.arctan2(-n[1], -n[0]))


@dataclass
class World:
    """Everything the renderer, the robot and the route planner need to know about a world."""

    name: str
    vertices: np.ndarray  # (V, 3) float32, world frame, z up, floor at z = 0
    triangles: np.ndarray  # (T, 3) int32
    tri_uv: np.ndarray  # (T, 3, 2) float32 texture coordinates, in repeats
    tri_material: np.ndarray  # (T,) int32 index into `materials`
    materials: list[Material]
    occupancy: OccupancyGrid  # what the body can hit, not inflated
    landmarks: list[Landmark] = field(default_factory=list)
    _free: dict[float, OccupancyGrid] = field(default_factory=dict, repr=False)

    @property
    def tri_normals(self) -> np.ndarray:
        """(T, 3) unit normals, pointing to the side the face is seen from."""
        v = self.vertices[self.triangles].astype(np.float64)
        n = np.cross(v[:, 1] - v[:, 0], v[:, 2] - v[:, 0])
        return (n / np.maximum(1e-12, np.linalg.norm(n, axis=1, keepdims=True))).astype(np.float32)

    def free_space(self, robot_radius_m: float) -> OccupancyGrid:
        if robot_radius_m not in self._free:
            self._free[robot_radius_m] = self.occupancy.inflated(robot_radius_m)
        return self._free[robot_radius_m]

    def is_free(self, x: float, y: float, robot_radius_m: float) -> bool:
        return bool(self.free_space(robot_radius_m).is_free(np.array([[x, y]]))[0])

    def sample_free(self, rng: np.random.Generator, robot_radius_m: float) -> tuple[float, float]:
        grid = self.free_space(robot_radius_m)
        iy, ix = np.nonzero(~grid.occupied)
        k = int(rng.integers(len(iy)))
        x, y = grid.center_of(iy[k], ix[k])
        return float(x), float(y)

    def landmark(self, name: str) -> Landmark:
        for lm in self.landmarks:
            if lm.name == name:
                return lm
        raise KeyError(f"world {self.name!r} has no landmark {name!r}")


class SceneBuilder:
    """Accumulates faces, footprints and landmarks; `build()` returns the World."""

    def __init__(self, name: str) -> None:
        self.name = name
        self._materials: list[Material] = []
        self._quads: list[tuple[np.ndarray, int]] = []
        self._floors: list[tuple[np.ndarray, np.ndarray]] = []  # walkable rectangles (min_xy, max_xy)
        self._obstacles: list[np.ndarray] = []  # footprint polygons (K, 2)
        self._landmarks: list[Landmark] = []

    def add_material(self, material: Material) -> int:
        if material.texture.shape != (TEXTURE_SIZE, TEXTURE_SIZE, 3) or material.texture.dtype != np.uint8:
            raise ValueError(f"material {material.name}: texture must be {TEXTURE_SIZE}x{TEXTURE_SIZE}x3 uint8")
        self._materials.append(material)
        return len(self._materials) - 1

    def add_quad(self, corners: np.ndarray, material: int) -> None:
        """Corners (4, 3) counter-clockwise as seen from the visible side: c0 -> c1 is the texture's
        left-to-right (+u), c0 -> c3 its bottom-to-top (+v); the normal u x v faces the viewer."""
        self._quads.append((np.asarray(corners, dtype=np.float64), material))

    def add_box(self, lo: np.ndarray, hi: np.ndarray, material: int, top: int | None = None,
                bottom: bool = False) -> None:
        """An axis-aligned box seen from outside; blocks the robot if it starts below OBSTACLE_TOP_M."""
        (x0, y0, z0), (x1, y1, z1) = np.asarray(lo, float), np.asarray(hi, float)
        c = lambda x, y, z: (x, y, z)  # noqa: E731
        faces = [
            [c(x0, y0, z0), c(x1, y0, z0), c(x1, y0, z1), c(x0, y0, z1)],  # -y
            [c(x1, y0, z0), c(x1, y1, z0), c(x1, y1, z1), c(x1, y0, z1)],  # +x
            [c(x1, y1, z0), c(x0, y1, z0), c(x0, y1, z1), c(x1, y1, z1)],  # +y
            [c(x0, y1, z0), c(x0, y0, z0), c(x0, y0, z1), c(x0, y1, z1)],  # -x
            [c(x0, y0, z1), c(x1, y0, z1), c(x1, y1, z1), c(x0, y1, z1)],  # top
        ]
        for i, f in enumerate(faces):
            self.add_quad(np.array(f), top if (i == 4 and top is not None) else material)
        if bottom:
            self.add_quad(np.array([c(x0, y1, z0), c(x1, y1, z0), c(x1, y0, z0), c(x0, y0, z0)]), material)
        if z0 < OBSTACLE_TOP_M:
            self._obstacles.append(np.array([[x0, y0], [x1, y0], [x1, y1], [x0, y1]]))

    def add_room(self, lo_xy: np.ndarray, hi_xy: np.ndarray, height: float, wall: int, floor: int,
                 ceiling: int) -> None:
        """Floor, ceiling and four walls seen from inside; the floor is walkable."""
        (x0, y0), (x1, y1) = np.asarray(lo_xy, float), np.asarray(hi_xy, float)
        h = float(height)
        self.add_quad(np.array([[x0, y0, 0], [x1, y0, 0], [x1, y1, 0], [x0, y1, 0]]), floor)
        self.add_quad(np.array([[x0, y1, h], [x1, y1, h], [x1, y0, h], [x0, y0, h]]), ceiling)
        for p, q in (((x0, y0), (x0, y1)), ((x0, y1), (x1, y1)), ((x1, y1), (x1, y0)), ((x1, y0), (x0, y0))):
            self.add_quad(np.array([[*p, 0], [*q, 0], [*q, h], [*p, h]]), wall)
        self._floors.append((np.array([x0, y0]), np.array([x1, y1])))

    def add_wall(self, p0: np.ndarray, p1: np.ndarray, height: float, thickness: float, material: int,
                 openings: list[tuple[float, float]] = ()) -> None:
        """A wall from p0 to p1 (xy) with door openings given as (start, end) distances along it."""
        p0, p1 = np.asarray(p0, float), np.asarray(p1, float)
        length = float(np.linalg.norm(p1 - p0))
        d = (p1 - p0) / length
        n = np.array([-d[1], d[0]]) * thickness / 2
        cuts = sorted((max(0.0, a), min(length, b)) for a, b in openings)
        start = 0.0
        for a, b in [*cuts, (length, length)]:
            if a - start > 1e-6:
                q0, q1 = p0 + d * start, p0 + d * a
                corners = np.array([q0 - n, q1 - n, q1 + n, q0 + n])
                lo, hi = corners.min(axis=0), corners.max(axis=0)
                if abs(d[0]) < 1e-9 or abs(d[1]) < 1e-9:  # axis-aligned walls are boxes
                    self.add_box(np.array([*lo, 0.0]), np.array([*hi, height]), material)
                else:
                    raise ValueError("only axis-aligned walls are supported")
            start = max(start, b)

    def add_landmark(self, name: str, position: np.ndarray, normal: np.ndarray) -> None:
        n = np.asarray(normal, float)
        self._landmarks.append(Landmark(name, np.asarray(position, float), n / np.linalg.norm(n)))

    def build(self, resolution_m: float = GRID_RESOLUTION_M) -> World:
        if not self._quads:
            raise ValueError("empty scene")
        verts, tris, uvs, mats = [], [], [], []
        for k, (q, m) in enumerate(self._quads):
            mat = self._materials[m]
            if mat.stretch:
                uv = np.array([[0, 0], [1, 0], [1, 1], [0, 1]], float)
            else:
                su = np.linalg.norm(q[1] - q[0]) / mat.metres_per_repeat
                sv = np.linalg.norm(q[3] - q[0]) / mat.metres_per_repeat
                uv = np.array([[0, 0], [su, 0], [su, sv], [0, sv]], float)
            verts.append(q)
            base = 4 * k
            tris += [[base, base + 1, base + 2], [base, base + 2, base + 3]]
            uvs += [uv[[0, 1, 2]], uv[[0, 2, 3]]]
            mats += [m, m]
        vertices = np.concatenate(verts).astype(np.float32)
        return World(self.name, vertices, np.asarray(tris, np.int32), np.asarray(uvs, np.float32),
                     np.asarray(mats, np.int32), list(self._materials), self._occupancy(vertices, resolution_m),
                     list(self._landmarks))

    def _occupancy(self, vertices: np.ndarray, res: float) -> OccupancyGrid:
        lo = vertices[:, :2].astype(np.float64).min(axis=0) - 2 * res
        hi = vertices[:, :2].astype(np.float64).max(axis=0) + 2 * res
        shape = tuple(np.ceil((hi - lo) / res).astype(int))[::-1]  # (NY, NX)
        walkable = np.zeros(shape, np.uint8)
        blocked = np.zeros(shape, np.uint8)
        to_px = lambda p: np.round((np.asarray(p) - lo) / res - 0.5).astype(np.int32)  # noqa: E731
        for a, b in self._floors:  # the cells lying wholly on the floor
            first = np.ceil((a - lo) / res - 1e-6).astype(np.int32)
            last = np.floor((b - lo) / res + 1e-6).astype(np.int32) - 1
            cv2.rectangle(walkable, tuple(int(v) for v in first), tuple(int(v) for v in last), 1, thickness=-1)
        for poly in self._obstacles:
            cv2.fillPoly(blocked, [to_px(poly)], 1)
        return OccupancyGrid(lo, res, (walkable == 0) | (blocked == 1))
