"""`--goal-check confirm`: the heatmap's distinct places, the goal image matched against the robot's view
(and the goal's pose taken from that view), the navigator driving on to the next place when the first one
shows something else, and a goal estimated inside the safety margin reached at its nearest free cell."""

from __future__ import annotations

import math

import numpy as np
import torch

from analyses.navigation_episodes import viewpoints
from recorders.grid_planning import OccupancyGrid
from recorders.sim.jackal import Action, OdometryNoise
from recorders.sim.kinect import KinectConfig
from recorders.sim.robot import SimRobot
from recorders.sim.worlds import make_world
from workbench.localization.heatmap import Heatmap
from workbench.localization.methods import OdometryOnly
from workbench.localization.pose2d import between, planar_pose
from workbench.navigation.goal_confirmation import GoalConfirmation, ViewMatcher
from workbench.navigation.navigator import NavigationConfig, navigate
from workbench.navigation.planner import Planner
from workbench.navigation.planning_grid import ROBOT_RADIUS_M, SAFETY_MARGIN_M, nearest_free
from workbench.rnrmap.config import GridConfig
from workbench.rnrmap.registration import MapFrame

KINECT = KinectConfig(width=160, height=120)


def lab_grid(world) -> OccupancyGrid:
    occ = world.occupancy
    return OccupancyGrid(occ.origin_xy, occ.resolution_m, occ.occupied).inflated(ROBOT_RADIUS_M + SAFETY_MARGIN_M)


def test_distinct_best_takes_the_argmax_first_then_places_apart_from_it():
    frame = MapFrame.centred_on(0.0, 0.0, GridConfig(size_u=16, size_v=16, cell_m=0.25))
    logits = torch.zeros(4, 16, 16)
    logits[1, 5, 5], logits[2, 5, 6], logits[0, 12, 3] = 9.0, 8.0, 7.0  # (5, 6) is (5, 5)'s neighbour
    H = Heatmap(logits, 0, 0, 0, 4, frame)
    places = H.distinct_best(3, separation_m=0.75)
    assert np.allclose(places[0], H.best())
    assert np.allclose(places[1], H.pose_of(np.array([12]), np.array([3]), np.array([0]))[0])
    assert all(math.hypot(*(p[:2] - q[:2])) >= 0.75 for i, p in enumerate(places) for q in places[:i])


def test_the_goal_view_matches_itself_nearby_gives_its_pose_and_rejects_another_place():
    world = make_world("lab")
    (_, a), (_, b) = viewpoints(world)[2], viewpoints(world)[3]
    goal = SimRobot(world, a, 1, KINECT)
    g = goal.observe()
    matcher = ViewMatcher(g.rgb, g.K)
    # the robot 0.2 m behind and 5 degrees off the goal view
    back = (a[0] - 0.2 * math.cos(a[2]), a[1] - 0.2 * math.sin(a[2]), a[2] + math.radians(5))
    near = SimRobot(world, back, 2, KINECT)
    obs = near.observe()
    assert matcher.matches(obs.rgb)
    matched, rel = matcher.check(obs.rgb, obs.depth_mm)
    truth = between(planar_pose(near.jackal.T_world_camera()), planar_pose(goal.jackal.T_world_camera()))
    assert matched and rel is not None and np.hypot(*(rel[:2] - truth[:2])) < 0.08 and abs(rel[2] - truth[2]) < math.radians(3)
    other = SimRobot(world, b, 3, KINECT).observe()  # another landmark's view
    assert not matcher.matches(other.rgb) and matcher.check(other.rgb, other.depth_mm) == (False, None)


def test_the_navigator_rejects_a_place_that_looks_different_and_stops_at_the_goal_it_confirms():
    """Perfect wheels, dead reckoning from the true start: the first place offered is another landmark's
    viewpoint, the second is near the true goal. The robot must turn down the first and stop at the goal."""
    world = make_world("lab")
    points = viewpoints(world)
    (_, start), (_, goal), (_, decoy) = points[1], points[2], points[3]
    sim = SimRobot(world, start, 0, KINECT, odometry_noise=OdometryNoise.none())
    goal_robot = SimRobot(world, goal, 1, KINECT)
    goal_cam = planar_pose(goal_robot.jackal.T_world_camera())
    decoy_cam = planar_pose(SimRobot(world, decoy, 1, KINECT).jackal.T_world_camera())
    offered = goal_cam + np.array([0.35, -0.3, math.radians(8)])  # the right place, roughly
    g = goal_robot.observe()
    confirm = GoalConfirmation([offered], ViewMatcher(g.rgb, g.K))
    ep = navigate(sim, OdometryOnly(), lab_grid(world), decoy_cam, 1.0, NavigationConfig(max_steps=400),
                  prior=planar_pose(sim.jackal.T_world_camera()), confirm=confirm)
    assert ep.outcome == "stopped" and sim.jackal.collisions == 0
    assert ep.goal_visits == 2 and ep.goal_confirmed is True
    assert math.hypot(sim.jackal.x - goal[0], sim.jackal.y - goal[1]) < 0.3  # closer than the place offered
    # without confirmation it stops at the decoy
    sim2 = SimRobot(world, start, 0, KINECT, odometry_noise=OdometryNoise.none())
    ep2 = navigate(sim2, OdometryOnly(), lab_grid(world), decoy_cam, 1.0, NavigationConfig(max_steps=400),
                   prior=planar_pose(sim2.jackal.T_world_camera()))
    assert ep2.goal_confirmed is None and math.hypot(sim2.jackal.x - decoy[0], sim2.jackal.y - decoy[1]) < 0.5


def test_a_goal_inside_the_margin_is_reached_at_its_nearest_free_cell_instead_of_circling():
    world = make_world("lab")
    grid = lab_grid(world)
    (_, start), (_, goal) = viewpoints(world)[0], viewpoints(world)[1]
    blocked = None
    for dx in np.arange(-1.5, 1.51, 0.05):
        for dy in np.arange(-1.5, 1.51, 0.05):
            p = np.array([goal[0] + dx, goal[1] + dy])
            free = nearest_free(grid, p)
            if free is not None and 0.4 < np.hypot(*(free - p)) < 1.0:
                blocked = p
                break
        if blocked is not None:
            break
    assert blocked is not None
    planner = Planner(grid, blocked)
    assert planner.goal_on_grid is not None and np.hypot(*(planner.goal_on_grid - blocked)) > 0.3
    assert planner.action(np.array([*planner.goal_on_grid, 0.0])) == (Action.STOP, True)
    assert planner.action(np.array([start[0], start[1], 0.0]))[0] is not Action.STOP
