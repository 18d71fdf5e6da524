"""The grid the robot plans on, from the map-building session's occupancy: unknown space is blocked,
obstacles are grown by the Jackal's radius plus a safety margin (the paper keeps away from obstacles).

Depth sampled every n-th frame leaves unseen speckles inside floor that was seen all around; gaps narrower
than CLOSE_GAPS_M inside seen floor are closed before anything else, otherwise the free space would be a
sieve. Nothing seen as an obstacle is ever closed over.
"""

from __future__ import annotations

import math

import cv2
import numpy as np

from recorders.grid_planning import OccupancyGrid
from workbench.rnrmap.mapfile import OCC_FREE, OCC_OCCUPIED, RNRMap

ROBOT_RADIUS_M = 0.25  # the Jackal
SAFETY_MARGIN_M = 0.10
CLOSE_GAPS_M = 0.25


def seen_free(occupancy: np.ndarray, resolution_m: float, close_gaps_m: float = CLOSE_GAPS_M) -> np.ndarray:
    """(Y, X) bool: floor seen free, small unseen gaps inside it closed, obstacles kept."""
    free = (occupancy == OCC_FREE).astype(np.uint8)
    k = max(1, int(math.ceil(close_gaps_m / resolution_m)))
    k += 1 - k % 2
    closed = cv2.morphologyEx(free, cv2.MORPH_CLOSE, cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (k, k)))
    return (closed > 0) & (occupancy != OCC_OCCUPIED)


def planning_grid(rnrmap: RNRMap, robot_radius_m: float = ROBOT_RADIUS_M, margin_m: float = SAFETY_MARGIN_M,
                  close_gaps_m: float = CLOSE_GAPS_M) -> OccupancyGrid:
    """The configuration space in the map's world: True = the robot's centre may not be there."""
    occ = rnrmap.occupancy.numpy()
    free = seen_free(occ, rnrmap.occupancy_resolution_m, close_gaps_m)
    grid = OccupancyGrid(np.asarray(rnrmap.occupancy_origin, float), rnrmap.occupancy_resolution_m, ~free)
    return grid.inflated(robot_radius_m + margin_m)


def nearest_free(grid: OccupancyGrid, xy: np.ndarray, max_m: float = 1.5) -> np.ndarray | None:
    """The centre of the free cell nearest to xy (xy itself when free); None when none lies within max_m."""
    xy = np.asarray(xy, float)
    if grid.is_free(xy[None])[0]:
        return xy
    iy, ix = grid.cell_of(xy)
    r = int(math.ceil(max_m / grid.resolution_m))
    ny, nx = grid.occupied.shape
    y0, y1, x0, x1 = max(0, iy[0] - r), min(ny, iy[0] + r + 1), max(0, ix[0] - r), min(nx, ix[0] + r + 1)
    fy, fx = np.nonzero(~grid.occupied[y0:y1, x0:x1])
    if len(fy) == 0:
        return None
    centres = grid.center_of(fy + y0, fx + x0)
    d = np.hypot(*(centres - xy).T)
    k = int(np.argmin(d))
    return centres[k] if d[k] <= max_m else None
