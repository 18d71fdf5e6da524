"""Routes: A* with shortcutting, survey coverage, collision-free survey / random driving, landmark visits."""

from __future__ import annotations

import math

import numpy as np
import pytest

from recorders.sim import routes
from recorders.sim.jackal import Jackal, wrap_angle
from recorders.sim.scene import World
from tests.helpers.sim_worlds import box_room

R = 0.25


@pytest.fixture(scope="module")
def room() -> World:
    """6 x 4 m room, x in [-1, 5], y in [-2, 2], a 0.8 m box in the middle at (2, 0), two posters."""
    b, m = box_room("room")
    b.add_landmark("west", (-1.0, 0.0, 1.0), (1, 0, 0))
    b.add_landmark("north", (4.0, 2.0, 1.0), (0, -1, 0))
    return b.build()


@pytest.fixture(scope="module")
def pen() -> World:
    """The same room with a closed pen of thin walls in the south-east corner."""
    b, m = box_room("pen")
    corners = [(3.0, -1.8), (4.6, -1.8), (4.6, -0.2), (3.0, -0.2)]
    for p, q in zip(corners, corners[1:] + corners[:1]):
        b.add_wall(p, q, 1.0, 0.1, m)
    return b.build()


def _polyline_free(grid, path: np.ndarray) -> bool:
    pts = [np.linspace(a, b, max(2, int(np.linalg.norm(b - a) / 0.005) + 2)) for a, b in zip(path[:-1], path[1:])]
    return bool(grid.is_free(np.vstack(pts)).all())


def test_plan_path_goes_around_the_box(room):
    grid = room.free_space(R)
    path = routes.plan_path(grid, (0.5, 0.0), (3.5, 0.0))
    assert path is not None and path.shape[1] == 2
    assert path[0] == pytest.approx([0.5, 0.0]) and path[-1] == pytest.approx([3.5, 0.0])
    assert _polyline_free(grid, path)
    assert all(routes.segment_free(grid, a, b) for a, b in zip(path[:-1], path[1:]))
    length = np.linalg.norm(np.diff(path, axis=0), axis=1).sum()
    assert 3.0 + 0.2 < length < 4.5 and len(path) <= 6  # a detour, but shortcut to a few segments
    assert np.max(np.abs(path[:, 1])) > 0.4 + R  # passes beside the box, not through it


def test_plan_path_refuses_unreachable_goals(room, pen):
    assert routes.plan_path(pen.free_space(R), (0.0, 0.0), (3.8, -1.0)) is None  # inside the closed pen
    assert pen.is_free(3.8, -1.0, R)  # ... although the goal itself is free
    assert routes.plan_path(room.free_space(R), (0.0, 0.0), (2.0, 0.0)) is None  # inside the box
    assert routes.plan_path(room.free_space(R), (0.0, 0.0), (9.0, 0.0)) is None  # outside the world
    assert routes.plan_path(room.free_space(R), (0.0, 0.0), (0.0, 0.0)) is not None


def test_survey_goals_cover_the_room(room, pen):
    goals = routes.survey_goals(room, R)
    grid = room.free_space(R)
    g = np.array(goals)
    assert 8 <= len(goals) <= 30 and all(room.is_free(x, y, R) for x, y in goals)
    iy, ix = np.nonzero(~grid.occupied)
    cells = grid.center_of(iy, ix)
    nearest = np.min(np.linalg.norm(cells[:, None, :] - g[None], axis=2), axis=1)
    assert nearest.max() < 1.2
    for goal in goals[1:]:
        assert routes.plan_path(grid, goals[0], goal) is not None
    # boustrophedon: rows of increasing y, alternating direction, short hops
    rows = np.round((g[:, 1] - g[0, 1]) / 1.5).astype(int)
    assert np.all(np.diff(rows) >= 0) and len(set(rows)) >= 3
    for r in sorted(set(rows)):
        dx = np.diff(g[rows == r, 0])
        assert np.all(dx > 0) if r % 2 == 0 else np.all(dx < 0)
    assert np.linalg.norm(np.diff(g, axis=0), axis=1).max() < 2.5
    # goals never land in the pen, which cannot be reached from the room
    pen_goals = np.array(routes.survey_goals(pen, R))
    inside = (pen_goals[:, 0] > 3.0) & (pen_goals[:, 0] < 4.6) & (pen_goals[:, 1] > -1.8) & (pen_goals[:, 1] < -0.2)
    assert not inside.any()


def _drive(world: World, route: str, seconds: float, dt: float = 0.05, start=(0.0, -1.0, 0.0)):
    j = Jackal(world, start=start, seed=1)
    rng = np.random.default_rng(2)
    poses = []
    for k, _ in enumerate(routes.route_commands(world, j, route, rng, dt)):
        poses.append(j.pose)
        assert world.is_free(j.x, j.y, R)
        if (k + 1) * dt >= seconds:
            break
    return j, np.array(poses)


def test_survey_route_is_collision_free_and_moves(room):
    j, poses = _drive(room, "survey", 60.0)
    assert len(poses) == 1200 and j.time_s == pytest.approx(60.0)
    assert j.distance_m > 10.0
    assert j.collisions == 0
    turned = np.abs(np.diff(np.unwrap(poses[:, 2]))).sum()
    assert turned > 4 * 2 * math.pi  # spins at the goals


def test_random_route_is_collision_free(room):
    j, poses = _drive(room, "random", 40.0)
    assert len(poses) == 800 and j.distance_m > 5.0 and j.collisions == 0


def test_landmark_route_reaches_each_viewpoint(room):
    goals = routes.landmark_goals(room, radius_m=R)
    assert np.array(goals)[:, :2] == pytest.approx(np.array([[0.5, 0.0], [4.0, 0.5]]), abs=1e-9)
    assert [abs(wrap_angle(g[2] - yaw)) for g, yaw in zip(goals, (math.pi, math.pi / 2))] == pytest.approx([0, 0])
    j = Jackal(room, start=(3.0, -1.5, 0.0), seed=3)
    seen = [0] * len(goals)  # steps spent at each viewpoint, facing the landmark
    for k, _ in enumerate(routes.route_commands(room, j, "landmarks", np.random.default_rng(0), 0.05, repeat=False)):
        assert room.is_free(j.x, j.y, R)
        for i, (x, y, yaw) in enumerate(goals):
            if math.hypot(j.x - x, j.y - y) < 0.1 and abs(wrap_angle(j.yaw - yaw)) < 1e-3:
                seen[i] += 1
        assert k < 120 / 0.05, "landmark tour did not finish"
    assert all(s >= 19 for s in seen), seen  # ~1 s pause at each


def _wall_ahead_m(world: World, x: float, y: float, yaw: float) -> float:
    return next((s for s in np.arange(0.3, 3.05, 0.05)
                 if not world.is_free(x + s * math.cos(yaw), y + s * math.sin(yaw), 0.0)), math.inf)


def test_wall_view_faces_an_obstacle_within_its_band(room):
    rng = np.random.default_rng(4)
    views = [routes.wall_view(room, rng, R) for _ in range(20)]
    assert all(v is not None and room.is_free(v[0], v[1], R) for v in views)
    assert all(1.0 <= _wall_ahead_m(room, *v) <= 2.0 for v in views)
    assert len({round(v[2], 3) for v in views}) == 20  # drawn, not one pose
    assert routes.wall_view(room, rng, R, near_m=7.5, far_m=8.0, tries=50) is None  # a 6 x 4 room has none


def test_views_route_holds_goal_like_views(room):
    """The landmarks first, then wall views: far more of its time faces a wall 1-2 m ahead than a random drive's."""
    def facing_share(poses: np.ndarray) -> float:
        return float(np.mean([1.0 <= _wall_ahead_m(room, *p) <= 2.0 for p in poses[::5]]))

    j, poses = _drive(room, "views", 40.0)
    assert j.collisions == 0
    goals = routes.landmark_goals(room, radius_m=R)
    for x, y, yaw in goals:  # each landmark's viewpoint held for about a second
        at = (np.hypot(poses[:, 0] - x, poses[:, 1] - y) < 0.1) & (np.abs(np.angle(np.exp(1j * (poses[:, 2] - yaw)))) < 1e-3)
        assert at.sum() >= 19
    _, random_poses = _drive(room, "random", 40.0)
    assert facing_share(poses) > 0.4 and facing_share(poses) > facing_share(random_poses) + 0.1


def test_landmark_viewpoints_are_nudged_out_of_obstacles(room):
    (x, y, yaw), _ = routes.landmark_goals(room, distance_m=3.0, radius_m=R)  # (2, 0) is inside the box
    assert room.is_free(x, y, R) and math.hypot(x - 2.0, y) < 1.2  # the nearest free place
    assert yaw == pytest.approx(math.atan2(0.0 - y, -1.0 - x))


def test_follow_path_gives_up_instead_of_looping(room):
    j = Jackal(room, start=(0.0, 0.0, 0.0))
    steps = sum(1 for _ in routes.follow_path(j, np.array([[0.0, 0.0], [2.0, 0.0]]), 0.05))  # straight into the box
    assert steps < 20.0 / 0.05 + 4 * 2.0 / 0.4 / 0.05 + 1
    assert j.collisions > 0 and room.is_free(j.x, j.y, R)


def test_spin_turns_exactly(room):
    j = Jackal(room, start=(0.0, 0.0, 0.3))
    n = sum(1 for _ in routes.spin(j, 0.05, math.pi / 2))
    assert n == math.ceil(math.pi / 2 / (j.config.action_turn_rps * 0.05))
    assert j.yaw == pytest.approx(0.3 + math.pi / 2) and j.distance_m == 0.0


def test_unknown_route_lists_the_routes(room):
    j = Jackal(room, start=(0.0, 0.0, 0.0))
    with pytest.raises(ValueError, match="survey, random, landmarks"):
        routes.route_commands(room, j, "zigzag", np.random.default_rng(0), 0.05)
