"""One top-down picture per episode: the inflated planning grid, the planned paths, the true and the
estimated trajectories, the goal as localized and as it truly was (cv2 drawing; no plotting library)."""

from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np

from recorders.grid_planning import OccupancyGrid

PX_PER_CELL = 3
COLOURS = {  # BGR
    "blocked": (60, 60, 60), "free": (245, 245, 245), "path": (0, 170, 255), "truth": (60, 180, 60),
    "estimate": (220, 120, 40), "goal": (40, 40, 220), "goal_estimate": (200, 40, 200), "start": (0, 0, 0),
}


def draw_episode(path: Path, grid: OccupancyGrid, paths: list[np.ndarray], truth_xy: np.ndarray,
                 estimate_xy: np.ndarray, goal_xy: np.ndarray, goal_estimate_xy: np.ndarray, title: str) -> Path:
    """Write a PNG (y up) cropped to the free space plus everything drawn; all coordinates in the map's world."""
    ny, nx = grid.occupied.shape
    img = np.where(grid.occupied[..., None], np.array(COLOURS["blocked"], np.uint8),
                   np.array(COLOURS["free"], np.uint8)).astype(np.uint8)
    img = cv2.resize(img, (nx * PX_PER_CELL, ny * PX_PER_CELL), interpolation=cv2.INTER_NEAREST)

    def px(xy: np.ndarray) -> np.ndarray:
        xy = np.atleast_2d(np.asarray(xy, float))
        return np.round((xy - grid.origin_xy) / grid.resolution_m * PX_PER_CELL).astype(np.int32)

    for p in paths:
        cv2.polylines(img, [px(p)], False, COLOURS["path"], 1, cv2.LINE_AA)
    for xy, name in ((truth_xy, "truth"), (estimate_xy, "estimate")):
        if len(xy) > 1:
            cv2.polylines(img, [px(xy)], False, COLOURS[name], 2, cv2.LINE_AA)
    r05 = int(round(0.5 / grid.resolution_m * PX_PER_CELL))
    cv2.circle(img, tuple(px(goal_xy)[0]), r05, COLOURS["goal"], 1, cv2.LINE_AA)  # the 0.5 m success radius
    cv2.circle(img, tuple(px(goal_xy)[0]), 4, COLOURS["goal"], -1)
    cv2.drawMarker(img, tuple(px(goal_estimate_xy)[0]), COLOURS["goal_estimate"], cv2.MARKER_TILTED_CROSS, 12, 2)
    if len(truth_xy):
        cv2.circle(img, tuple(px(truth_xy[0])[0]), 4, COLOURS["start"], -1)
    free_y, free_x = np.nonzero(~grid.occupied)
    pts = [np.column_stack([free_x, free_y]) * PX_PER_CELL] + [px(a) for a in (truth_xy, estimate_xy, goal_xy,
                                                                             goal_estimate_xy) if len(a)]
    allp = np.concatenate(pts)
    pad = 20
    x0, y0 = np.maximum(allp.min(0) - pad, 0)
    x1, y1 = np.minimum(allp.max(0) + pad, [img.shape[1], img.shape[0]])
    img = np.ascontiguousarray(img[y0:y1, x0:x1][::-1])  # y up
    cv2.putText(img, title, (6, 16), cv2.FONT_HERSHEY_SIMPLEX, 0.45, (0, 0, 0), 1, cv2.LINE_AA)
    cv2.imwrite(str(path), img)
    return path
