"""A 2-D occupancy grid and A* on it: what the simulator's autopilot and the navigation planner both plan on.

The grid is a configuration space once inflated by the robot's radius; paths are 8-connected A* with
line-of-sight shortcuts, so a path is a short polyline a robot can follow segment by segment.
"""

from __future__ import annotations

import heapq
import math
from dataclasses import dataclass

import cv2
import numpy as np

_SQRT2 = math.sqrt(2.0)


@dataclass(frozen=True)
class OccupancyGrid:
    """`occupied[iy, ix]` over cells of `resolution_m`, cell (0, 0) spanning `origin_xy` upward."""

    origin_xy: np.ndarray  # (2,)
    resolution_m: float
    occupied: np.ndarray  # (NY, NX) bool

    def cell_of(self, xy: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        xy = np.atleast_2d(np.asarray(xy, dtype=float))
        ij = np.floor((xy - self.origin_xy) / self.resolution_m).astype(int)
        return ij[:, 1], ij[:, 0]  # (iy, ix)

    def center_of(self, iy: np.ndarray, ix: np.ndarray) -> np.ndarray:
        return self.origin_xy + (np.stack([ix, iy], axis=-1) + 0.5) * self.resolution_m

    def is_free(self, xy: np.ndarray) -> np.ndarray:
        """(N,) bool for points (N, 2); outside the grid counts as occupied."""
        iy, ix = self.cell_of(xy)
        ny, nx = self.occupied.shape
        inside = (iy >= 0) & (iy < ny) & (ix >= 0) & (ix < nx)
        out = np.zeros(len(iy), dtype=bool)
        out[inside] = ~self.occupied[iy[inside], ix[inside]]
        return out

    def inflated(self, radius_m: float) -> "OccupancyGrid":
        """Configuration space of a disc robot of `radius_m`: obstacles grown by the radius plus half a
        cell diagonal, since the robot may stand anywhere inside a free cell."""
        r = int(np.ceil((radius_m + self.resolution_m * np.sqrt(0.5)) / self.resolution_m))
        if r <= 0:
            return self
        kernel = cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (2 * r + 1, 2 * r + 1))
        grown = cv2.dilate(self.occupied.astype(np.uint8), kernel, borderType=cv2.BORDER_CONSTANT, borderValue=1)
        return OccupancyGrid(self.origin_xy, self.resolution_m, grown.astype(bool))



def _cell(grid: OccupancyGrid, xy) -> tuple[int, int] | None:
    """(iy, ix) of a point, None outside the grid or on an occupied cell."""
    iy, ix = grid.cell_of(np.asarray(xy, float))
    iy, ix = int(iy[0]), int(ix[0])
    ny, nx = grid.occupied.shape
    if not (0 <= iy < ny and 0 <= ix < nx) or grid.occupied[iy, ix]:
        return None
    return iy, ix


def segment_free(grid: OccupancyGrid, a: np.ndarray, b: np.ndarray) -> bool:
    """Exact line of sight: True when every cell the segment a-b passes through is free.

    The segment is cut at every cell boundary it crosses and one point per piece is tested, so no
    cell is skipped (touching a cell only at a corner does not count)."""
    a, b = np.asarray(a, float), np.asarray(b, float)
    p, q = (a - grid.origin_xy) / grid.resolution_m, (b - grid.origin_xy) / grid.resolution_m
    ts = [np.array([0.0, 1.0])]
    for k in range(2):
        if q[k] != p[k]:
            lo, hi = sorted((p[k], q[k]))
            bounds = np.arange(math.floor(lo) + 1, math.ceil(hi))
            ts.append((bounds - p[k]) / (q[k] - p[k]))
    t = np.unique(np.concatenate(ts))
    mid = 0.5 * (t[:-1] + t[1:]) if len(t) > 1 else t
    pts = a + (b - a) * np.concatenate([[0.0], mid, [1.0]])[:, None]
    return bool(grid.is_free(pts).all())


def _shortcut(grid: OccupancyGrid, path: np.ndarray) -> np.ndarray:
    """Greedy string pulling: keep a vertex only where the straight line from the last kept one breaks."""
    out = [path[0]]
    anchor, i = 0, 1
    while i < len(path):
        if i - anchor > 1 and not segment_free(grid, path[anchor], path[i]):
            anchor = i - 1
            out.append(path[anchor])
        else:
            i += 1
    out.append(path[-1])
    return np.array(out)


def plan_path(grid: OccupancyGrid, start_xy, goal_xy) -> np.ndarray | None:
    """(N, 2) collision-free polyline from start to goal on `grid` (the inflated free space), None if unreachable.

    A* over 8-connected cells (diagonals may not cut an occupied corner), octile heuristic, then
    line-of-sight shortcutting. The polyline starts and ends at the exact given points."""
    s, g = _cell(grid, start_xy), _cell(grid, goal_xy)
    if s is None or g is None:
        return None
    ny, nx = grid.occupied.shape
    w = nx + 2  # padded with an occupied border: no bounds checks in the inner loop
    free = (~np.pad(grid.occupied, 1, constant_values=True)).ravel().tolist()
    start, goal = (s[0] + 1) * w + s[1] + 1, (g[0] + 1) * w + g[1] + 1
    gy, gx = divmod(goal, w)

    def h(k: int) -> float:
        dy, dx = abs(k // w - gy), abs(k % w - gx)
        return dx + dy + (_SQRT2 - 2.0) * min(dx, dy)

    straight = ((1, 0, 1), (-1, 0, -1), (w, w, 0), (-w, -w, 0))  # offset, (side cells for diagonals)
    diagonal = ((w + 1, w, 1), (w - 1, w, -1), (-w + 1, -w, 1), (-w - 1, -w, -1))
    cost = {start: 0.0}
    parent = {start: -1}
    closed = set()
    heap = [(h(start), 0.0, start)]
    while heap:
        _, gc, cur = heapq.heappop(heap)
        if cur == goal:
            break
        if cur in closed:
            continue
        closed.add(cur)
        for off, _, _ in straight:
            k = cur + off
            if free[k] and k not in closed and gc + 1.0 < cost.get(k, math.inf):
                cost[k], parent[k] = gc + 1.0, cur
                heapq.heappush(heap, (gc + 1.0 + h(k), gc + 1.0, k))
        for off, side_a, side_b in diagonal:
            k = cur + off
            if (free[k] and free[cur + side_a] and free[cur + side_b] and k not in closed
                    and gc + _SQRT2 < cost.get(k, math.inf)):
                cost[k], parent[k] = gc + _SQRT2, cur
                heapq.heappush(heap, (gc + _SQRT2 + h(k), gc + _SQRT2, k))
    else:
        return None
    cells = []
    k = goal
    while k != -1:
        cells.append(divmod(k, w))
        k = parent[k]
    iy, ix = np.array(cells[::-1]).T - 1
    centers = grid.center_of(iy, ix)
    path = np.vstack([np.asarray(start_xy, float)[None], centers, np.asarray(goal_xy, float)[None]])
    keep = np.concatenate([[True], np.any(np.diff(path, axis=0) != 0, axis=1)])
    return _shortcut(grid, path[keep])
