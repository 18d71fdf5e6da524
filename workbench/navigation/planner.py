"""From an estimated pose to the paper's next discrete action: a global path on the planning grid (A*),
a local goal along it, and forward 0.25 m / turn 10 degrees / stop.

Replanning happens when the local goal is reached, when the estimate jumps (the localizer corrected
itself, so the old path starts somewhere else), or when the estimate has drifted off the path.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from recorders.grid_planning import OccupancyGrid, plan_path
from recorders.sim.jackal import Action
from workbench.localization.pose2d import wrap_angle
from workbench.navigation.planning_grid import nearest_free


@dataclass(frozen=True)
class PlannerConfig:
    stop_distance_m: float = 0.30  # the paper: stop when the estimated distance to the goal is below this
    local_goal_max_m: float = 1.5  # the local goal is the next path corner, at most this far along the path
    local_goal_reached_m: float = 0.25
    replan_jump_m: float = 0.5  # estimate moved this much more than the odometry said: replan
    off_path_m: float = 0.5
    heading_tolerance_rad: float = math.radians(15.0)  # drive forward while the local goal lies within this


def path_length(path: np.ndarray) -> float:
    return float(np.hypot(*np.diff(path, axis=0).T).sum()) if len(path) > 1 else 0.0


def point_along(path: np.ndarray, s: float) -> np.ndarray:
    """The point at arc length s along a polyline (its end beyond it)."""
    seg = np.hypot(*np.diff(path, axis=0).T)
    cum = np.concatenate([[0.0], np.cumsum(seg)])
    if s >= cum[-1]:
        return path[-1].copy()
    i = int(np.searchsorted(cum, s, side="right") - 1)
    t = (s - cum[i]) / max(seg[i], 1e-12)
    return path[i] + t * (path[i + 1] - path[i])


def distance_to_path(path: np.ndarray, xy: np.ndarray) -> float:
    a, b = path[:-1], path[1:]
    ab = b - a
    t = np.clip(((xy - a) * ab).sum(1) / np.maximum((ab * ab).sum(1), 1e-12), 0.0, 1.0)
    return float(np.hypot(*(a + t[:, None] * ab - xy).T).min()) if len(path) > 1 else float(np.hypot(*(path[0] - xy)))


class Planner:
    """Holds the current path and local goal; `action(pose, jumped)` decides the next move."""

    def __init__(self, grid: OccupancyGrid, goal_xy: np.ndarray, config: PlannerConfig = PlannerConfig()) -> None:
        self.grid, self.config = grid, config
        self.goal = np.asarray(goal_xy, float)
        self.goal_on_grid = nearest_free(grid, self.goal)  # a goal estimated inside the margin: its nearest free cell
        self.path: np.ndarray | None = None
        self.local_goal: np.ndarray | None = None
        self.replans = 0

    def plan(self, xy: np.ndarray) -> bool:
        """A new path from xy (or the nearest free cell, when the estimate lies in blocked space)."""
        self.replans += 1
        start = nearest_free(self.grid, xy)
        if start is None or self.goal_on_grid is None:
            self.path = self.local_goal = None
            return False
        path = plan_path(self.grid, start, self.goal_on_grid)
        if path is None:
            self.path = self.local_goal = None
            return False
        if not np.allclose(start, xy):
            path = np.vstack([np.asarray(xy, float)[None], path])
        self.path = path
        corner = path[min(1, len(path) - 1)]
        along = min(self.config.local_goal_max_m, float(np.hypot(*(corner - path[0]))))
        self.local_goal = point_along(path, along)
        return True

    def needs_replan(self, xy: np.ndarray, jumped: bool) -> bool:
        if self.path is None or self.local_goal is None or jumped:
            return True
        if float(np.hypot(*(self.local_goal - xy))) < self.config.local_goal_reached_m:
            return True
        return distance_to_path(self.path, xy) > self.config.off_path_m

    def action(self, pose: np.ndarray, jumped: bool = False) -> tuple[Action, bool]:
        """(next action, whether a path exists) for the robot's estimated base pose (x, y, yaw)."""
        xy = pose[:2]
        if float(np.hypot(*(self.goal - xy))) < self.config.stop_distance_m:
            return Action.STOP, True
        # a goal estimated inside the safety margin is reached at its nearest free cell (else the robot would
        # circle there until the step limit)
        if self.goal_on_grid is not None and float(np.hypot(*(self.goal_on_grid - xy))) < self.config.stop_distance_m:
            return Action.STOP, True
        if self.needs_replan(xy, jumped) and not self.plan(xy):
            return Action.STOP, False
        target = self.local_goal
        err = float(wrap_angle(math.atan2(target[1] - xy[1], target[0] - xy[0]) - pose[2]))
        if abs(err) <= self.config.heading_tolerance_rad:
            return Action.FORWARD, True
        return (Action.TURN_LEFT if err > 0 else Action.TURN_RIGHT), True
