"""Simulated Jackal: discrete actions, collisions, camera mounting, odometry drift statistics, determinism."""

from __future__ import annotations

import math

import numpy as np
import pytest

from recorders.geometry import invert, is_finite_pose, yaw_of
from recorders.sim.jackal import FORWARD_M, TURN_RAD, Action, Jackal, JackalConfig, OdometryNoise
from recorders.sim.scene import Material, SceneBuilder, World
from tests.helpers.sim_worlds import box_room


def _material() -> Material:
    return Material("m", np.full((256, 256, 3), 128, np.uint8))


@pytest.fixture(scope="module")
def room() -> World:
    """6 x 4 m room, x in [-1, 5], y in [-2, 2], a 0.8 m box in the middle at (2, 0)."""
    return box_room("room")[0].build()


@pytest.fixture(scope="module")
def corridor() -> World:
    """12 x 2 m, long enough for a 10 m straight drive."""
    b = SceneBuilder("corridor")
    m = b.add_material(_material())
    b.add_room((0, 0), (12, 2), 2.5, m, m, m)
    return b.build()


def _disc_clear(world: World, x: float, y: float, r: float) -> bool:
    """The disc's boundary and centre lie on raw (not inflated) free cells."""
    a = np.linspace(0, 2 * np.pi, 72, endpoint=False)
    pts = np.vstack([[x, y], np.column_stack([x + r * np.cos(a), y + r * np.sin(a)])])
    return bool(world.occupancy.is_free(pts).all())


def test_actions_move_a_quarter_metre_and_turn_ten_degrees(room):
    j = Jackal(room, start=(0.0, 0.0, 0.0))
    steps = list(j.execute(Action.FORWARD, 1 / 50))
    assert len(steps) == 25 and not any(steps)  # 0.25 m at 0.5 m/s, sensor-rate steps
    assert j.pose == pytest.approx((FORWARD_M, 0.0, 0.0), abs=1e-9)
    list(j.execute(Action.TURN_LEFT, 1 / 50))
    assert j.yaw == pytest.approx(math.radians(10), abs=1e-9)
    list(j.execute(Action.TURN_RIGHT, 1 / 50))
    list(j.execute(Action.TURN_RIGHT, 1 / 50))
    assert j.yaw == pytest.approx(-TURN_RAD, abs=1e-9)
    list(j.execute(Action.FORWARD, 1 / 30))
    assert j.x == pytest.approx(FORWARD_M + FORWARD_M * math.cos(TURN_RAD), abs=1e-9)
    assert j.y == pytest.approx(-FORWARD_M * math.sin(TURN_RAD), abs=1e-9)
    before, t = j.pose, j.time_s
    assert list(j.execute(Action.STOP, 1 / 50)) == [] and j.pose == before and j.time_s == t


def test_speeds_are_clamped_and_start_must_be_free(room):
    j = Jackal(room, start=(0.0, 0.0, 0.0))
    j.step(5.0, 9.0, 0.1)
    assert j.command == (1.0, 1.5) and j.distance_m == pytest.approx(0.1)
    with pytest.raises(ValueError):
        Jackal(room, start=(2.0, 0.0, 0.0))  # inside the box


def test_driving_into_a_wall_collides_and_never_enters_occupied_space(room):
    for start, v in [((4.0, 1.0, 0.0), 1.0), ((0.5, 0.0, 0.0), 0.8), ((-0.5, -1.0, -math.pi / 2), 0.5)]:
        j = Jackal(room, start=start)
        hits = []
        for _ in range(150):
            hits.append(j.step(v, 0.0, 0.05))
            assert room.is_free(j.x, j.y, 0.25)
            assert _disc_clear(room, j.x, j.y, 0.25 - 1e-3)
        assert any(hits) and j.collisions == sum(hits)
        assert not hits[0]
        # blocked within one collision-check spacing of the obstacle, then stuck in place
        stuck = j.pose
        assert j.step(v, 0.0, 0.05) and j.pose == stuck
        assert j.twist == (0.0, 0.0)
    # the wall at x = 5: the robot stops with its rim 0 to 2 cm + one grid cell before it
    j = Jackal(room, start=(4.0, 1.0, 0.0))
    while not j.step(1.0, 0.0, 0.05):
        pass
    assert 5.0 - 0.25 - 0.12 < j.x < 5.0 - 0.25


def test_camera_mounting(room):
    j = Jackal(room, start=(0.0, 0.0, 0.0))
    T = j.T_world_camera()
    assert is_finite_pose(T) and np.linalg.det(T[:3, :3]) == pytest.approx(1.0)
    pitch = JackalConfig().camera_pitch_rad
    assert T[:3, 2] == pytest.approx([math.cos(pitch), 0.0, math.sin(pitch)], abs=1e-12)  # looks along +x, down
    assert T[:3, 0] == pytest.approx([0.0, -1.0, 0.0], abs=1e-12)  # image x = robot's right
    assert T[2, 1] < -0.99  # image y points down
    assert T[:3, 3] == pytest.approx([0.12, 0.0, 0.5], abs=1e-12)
    assert np.allclose(j.T_base_camera(), T)  # at the origin, no jitter
    # the body rocks while moving and settles when stopped
    heights, tilts = [], []
    for _ in range(200):
        j.step(0.5, 0.3, 0.02)
        Tc = j.T_world_camera()
        heights.append(Tc[2, 3])
        tilts.append(math.degrees(math.acos(j.T_world_base()[2, 2])))
    assert 0.002 < np.std(heights) < 0.03 and 0.2 < np.mean(tilts) < 3.0
    for _ in range(150):
        j.step(0.0, 0.0, 0.02)
    assert j.T_world_base()[2, 3] == pytest.approx(0.0, abs=1e-6)
    assert j.T_world_base()[2, 2] == pytest.approx(1.0, abs=1e-9)
    # odometry stays planar whatever the body does
    assert j.T_odom_base()[2, 3] == 0.0 and j.T_odom_base()[2, 2] == 1.0


def _straight_errors(world: World, noise: OdometryNoise, runs: int) -> np.ndarray:
    errs = []
    for seed in range(runs):
        j = Jackal(world, noise=noise, start=(0.5, 1.0, 0.0), seed=seed)
        for _ in range(100):
            j.step(1.0, 0.0, 0.1)
        assert j.x == pytest.approx(10.5)
        errs.append(j.odom[0] - (j.x - 0.5))
    return np.array(errs)


def test_straight_drive_drift_matches_the_model(corridor):
    noise = OdometryNoise()
    errs = _straight_errors(corridor, noise, 200)
    std_expected = noise.expected_std(10.0)[0]
    bias_expected = noise.expected_bias(10.0)[0]
    assert abs(errs.std(ddof=1) / std_expected - 1.0) < 0.2
    # heading noise shortens the along-track reading by about k_td D^2 / 4 (second order)
    tolerance = 3 * std_expected / math.sqrt(len(errs)) + noise.k_td * 10.0 ** 2 / 4
    assert abs(errs.mean() - bias_expected) < tolerance
    # a visibly miscalibrated robot: the mean follows its own scale error
    biased = OdometryNoise(scale_std=0.03, seed=5)
    e_s = biased.systematic()[0]
    assert abs(e_s) > 0.005
    errs_b = _straight_errors(corridor, biased, 60)
    assert abs(errs_b.mean() - 10.0 * e_s) < 3 * std_expected / math.sqrt(60) + noise.k_td * 25


def test_turning_drift_matches_the_model(room):
    noise = OdometryNoise()
    errs = []
    for seed in range(200):
        j = Jackal(room, noise=noise, start=(0.0, 0.0, 0.0), seed=seed)
        for _ in range(40):
            j.step(0.0, 2 * math.pi / 4.0, 0.1)  # one revolution in 4 s
        unwrapped = (j.odom[2] - j.yaw + math.pi) % (2 * math.pi) - math.pi
        errs.append(unwrapped)
    errs = np.array(errs)
    std_expected = noise.expected_std(0.0, 2 * math.pi)[1]
    assert abs(errs.std(ddof=1) / std_expected - 1.0) < 0.2
    assert abs(errs.mean() - noise.expected_bias(0.0, 2 * math.pi)[1]) < 3 * std_expected / math.sqrt(200)


def test_systematic_errors_are_per_robot():
    e = np.array([OdometryNoise(seed=s).systematic() for s in range(2000)])
    assert e.std(axis=0) == pytest.approx([0.005, 0.005], rel=0.1)
    assert OdometryNoise(seed=3).systematic() == OdometryNoise(seed=3).systematic()
    assert OdometryNoise.none().systematic() == (0.0, 0.0)


def _drive(j: Jackal) -> list[np.ndarray]:
    out = []
    for action in [Action.FORWARD, Action.TURN_LEFT, Action.FORWARD, Action.TURN_RIGHT, Action.TURN_RIGHT]:
        for _ in j.execute(action, 0.02):
            out.append(np.concatenate([j.T_world_camera().ravel(), j.odometry(0).T_odom_base.ravel()]))
    for v, w in [(0.4, 0.5), (0.3, -1.0), (0.0, 1.2), (0.5, 0.0)]:
        for _ in range(30):
            j.step(v, w, 0.02)
            out.append(np.concatenate([j.T_world_camera().ravel(), j.odometry(0).T_odom_base.ravel()]))
    return out


def test_perfect_odometry_equals_truth(room):
    j = Jackal(room, noise=OdometryNoise.none(), start=(-0.3, -0.5, 0.7))
    _drive(j)
    truth = invert(j.T_world_odom()) @ j.T_world_base()
    odom = j.T_odom_base()
    assert np.allclose(odom[:2, 3], truth[:2, 3], atol=1e-9)
    assert float(yaw_of(odom)) == pytest.approx(float(yaw_of(truth)), abs=1e-9)
    sample = j.odometry(123)
    assert sample.stamp_ns == 123 and np.allclose(sample.linear_velocity, [0.5, 0, 0])
    assert np.allclose(sample.angular_velocity, 0.0)


def test_same_seed_same_trajectory(room):
    a = _drive(Jackal(room, start=(0.0, 0.0, 0.0), seed=11))
    b = _drive(Jackal(room, start=(0.0, 0.0, 0.0), seed=11))
    c = _drive(Jackal(room, start=(0.0, 0.0, 0.0), seed=12))
    assert all(np.array_equal(x, y) for x, y in zip(a, b, strict=True))
    assert not all(np.array_equal(x, y) for x, y in zip(a, c, strict=True))
