"""The closed loop: observe, localize, plan, act, on any `Robot` (the simulated Jackal here, a live ROS 2
Jackal later). It sees only what a robot gives it (camera frames, wheel odometry, the camera mount) and
never a ground-truth pose: the goal comes from localizing the goal image on the map, the current pose
from the localization method fed with odometry increments.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass
from typing import Callable, Protocol

import numpy as np
import torch

from recorders.grid_planning import OccupancyGrid
from recorders.sim.jackal import Action
from recorders.sim.robot import Observation as RobotObservation
from recorders.sim.robot import Robot
from workbench.localization.methods import Observation, StepResult
from workbench.localization.pose2d import between, compose, planar_pose, wrap_angle
from workbench.navigation.goal_confirmation import GoalConfirmation
from workbench.navigation.planner import Planner, PlannerConfig
from workbench.rnrmap.camera import standardize

MAX_STEPS = 500  # as NRNS: give up after this many actions
# Confirming a goal on arrival (goal_confirmation.py): turn until the estimated heading is within this of the
# goal's (turns are 10 degrees), at most this many turns, then compare the view.
ALIGN_RAD = math.radians(6.0)
MAX_ALIGN_TURNS = 18


class Tracker(Protocol):
    """A localization method of workbench/localization/methods.py."""

    def start(self, obs: Observation, prior: np.ndarray | None) -> StepResult: ...

    def step(self, obs: Observation, d: np.ndarray) -> StepResult: ...


def camera_offset(T_base_camera: np.ndarray) -> np.ndarray:
    """The mount as a planar pose: where the camera's floor point and heading lie in the base frame."""
    return planar_pose(T_base_camera)


def base_of(camera_pose: np.ndarray, offset: np.ndarray) -> np.ndarray:
    """The base's planar pose from the camera's (the localizer estimates the camera)."""
    return compose(camera_pose, between(offset, np.zeros(3)))


def to_observation(obs: RobotObservation, T_base_camera: np.ndarray) -> Observation:
    """A robot frame as the localizers take it: standardised, with the mount as its height and tilt (the
    floor is z = 0 in the map's world and the base stands on it; x, y and heading are what is estimated)."""
    rgb, depth, K = standardize(obs.rgb, obs.depth_mm.astype(np.float32) / 1000.0, obs.K)
    return Observation(torch.from_numpy(np.ascontiguousarray(rgb.transpose(2, 0, 1)))[None].float() / 255.0,
                       torch.from_numpy(depth)[None], torch.from_numpy(K).float()[None], T_base_camera)


@dataclass
class Step:
    """One action of an episode and what the loop believed when it chose it."""

    index: int
    action: Action
    estimate: np.ndarray  # camera (x, y, yaw) in the map's world, before the action
    base: np.ndarray  # base (x, y, yaw) from that estimate
    replanned: bool
    loc_ms: float  # the localization of the frame that led to this action
    path: np.ndarray | None = None  # the new global path, when this step replanned


@dataclass
class Episode:
    goal_camera: np.ndarray
    goal_base: np.ndarray
    goal_score: float
    steps: list[Step]
    outcome: str  # "stopped" (by itself), "no_path", "step_limit", "interrupted" (on_step said stop)
    paths: list[np.ndarray]
    goal_visits: int = 1  # places driven to (more than one only when confirming the goal on arrival)
    goal_confirmed: bool | None = None  # None: not checked; False: no place matched the goal image


@dataclass(frozen=True)
class NavigationConfig:
    planner: PlannerConfig = PlannerConfig()
    max_steps: int = MAX_STEPS


class GoalPursuit:
    """Where the robot drives, and, with a GoalConfirmation, what it does on arriving there: turn to the
    goal's heading, compare its view with the goal image, take the goal's pose from a matching view (once),
    or drive on to the heatmap's next-best place (and stop after the last)."""

    def __init__(self, grid: OccupancyGrid, goal_camera: np.ndarray, offset: np.ndarray, config: PlannerConfig,
                 confirm: GoalConfirmation | None) -> None:
        self.grid, self.offset, self.config, self.confirm = grid, offset, config, confirm
        self.alternatives = list(confirm.alternatives) if confirm is not None else []
        self.visits, self.align_turns = 1, 0
        self.confirmed: bool | None = None  # None: not checked; False: no place matched the goal image
        self.refined = False  # the goal was taken from the goal's own view
        self._aim(goal_camera)

    def _aim(self, goal_camera: np.ndarray) -> None:
        self.goal_camera = np.asarray(goal_camera, float)
        self.goal_base = base_of(self.goal_camera, self.offset)
        self.planner = Planner(self.grid, self.goal_base[:2], self.config)

    def action(self, est: np.ndarray, base: np.ndarray, jumped: bool, obs: RobotObservation
               ) -> tuple[Action, bool, bool]:
        """The next action, whether the goal is reachable, and whether the robot took a new goal (a new path)."""
        action, reachable = self.planner.action(base, jumped)
        switched = False
        # arrived, with the goal to confirm (or the next place cannot be reached): is this the goal?
        while self.confirm is not None and action is Action.STOP and (reachable or (switched and self.alternatives)):
            if self.refined and not reachable:  # the goal its own view gave lies out of reach: stop here
                break
            if reachable:
                turn = float(wrap_angle(self.goal_base[2] - base[2]))
                if abs(turn) > ALIGN_RAD and self.align_turns < MAX_ALIGN_TURNS:
                    self.align_turns += 1
                    return (Action.TURN_LEFT if turn > 0 else Action.TURN_RIGHT), reachable, switched
                if self.refined:  # arrived where the goal image's own view put the goal
                    break
                matched, rel = self.confirm.matcher.check(obs.rgb, obs.depth_mm)
                if rel is not None:  # the goal's own view: take the goal from it, once
                    self.confirmed, self.refined = True, True
                    self._aim(compose(est, rel))
                    switched = True
                    action, reachable = self.planner.action(base, False)
                    continue
                if matched:  # the same view, but no pose from it: stop here
                    self.confirmed = True
                    break
            if not self.alternatives:
                self.confirmed = False
                break
            self._aim(self.alternatives.pop(0))  # the heatmap's next-best place
            self.visits, self.align_turns, switched = self.visits + 1, 0, True
            action, reachable = self.planner.action(base, False)
        return action, reachable, switched


def navigate(robot: Robot, tracker: Tracker, grid: OccupancyGrid, goal_camera: np.ndarray, goal_score: float,
             config: NavigationConfig = NavigationConfig(), prior: np.ndarray | None = None,
             on_step: Callable[[Step], bool] | None = None, confirm: GoalConfirmation | None = None) -> Episode:
    """Drive to the goal (the goal image's camera pose as localized on the map). `prior` is a start pose for
    methods that need one (odometry alone); `on_step` sees every step and may end the episode (False).
    With `confirm`, arriving is not enough (GoalPursuit)."""
    mount = robot.camera_mount()
    offset = camera_offset(mount)
    pursuit = GoalPursuit(grid, goal_camera, offset, config.planner, confirm)
    odom_cam = planar_pose(robot.act(Action.STOP).T_odom_base @ mount)  # STOP does not move: the odometry now
    obs = robot.observe()
    t0 = time.perf_counter()
    res = tracker.start(to_observation(obs, mount), prior)
    loc_ms = 1000 * (time.perf_counter() - t0)
    steps: list[Step] = []
    paths: list[np.ndarray] = []
    predicted = None
    outcome = "step_limit"
    for k in range(config.max_steps):
        est = np.asarray(res.estimate, float)
        base = base_of(est, offset)
        jumped = predicted is not None and float(np.hypot(*(est[:2] - predicted[:2]))) > config.planner.replan_jump_m
        before = pursuit.planner.replans
        action, reachable, switched = pursuit.action(est, base, jumped, obs)
        planner = pursuit.planner
        replanned = switched or planner.replans > before
        new_path = planner.path.copy() if replanned and planner.path is not None else None
        if new_path is not None:
            paths.append(new_path)
        step = Step(k, action, est, base, replanned, loc_ms, new_path)
        steps.append(step)
        if action is Action.STOP:
            outcome = "stopped" if reachable else "no_path"
            if on_step is not None:
                on_step(step)
            break
        odom = robot.act(action)
        cam_odom = planar_pose(odom.T_odom_base @ mount)
        d = between(odom_cam, cam_odom)
        odom_cam = cam_odom
        obs = robot.observe()
        predicted = compose(est, d)
        t0 = time.perf_counter()
        res = tracker.step(to_observation(obs, mount), d)
        loc_ms = 1000 * (time.perf_counter() - t0)
        if on_step is not None and on_step(step) is False:
            outcome = "interrupted"
            break
    return Episode(pursuit.goal_camera, pursuit.goal_base, float(goal_score), steps, outcome, paths, pursuit.visits,
                   pursuit.confirmed)
