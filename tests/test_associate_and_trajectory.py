"""Time association (TUM semantics) and pose sampling, on hand-checkable cases and a reference."""

from __future__ import annotations

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from recorders import geometry
from recorders.session.associate import associate
from recorders.trajectory import Trajectory, interpolate_many

MS = 1_000_000


def tum_reference(a: list[int], b: list[int], tol: int) -> list[tuple[int, int]]:
    """TUM associate.py, transcribed: all candidates under tolerance, greedy by difference."""
    cands = sorted((abs(x - y), i, j) for i, x in enumerate(a) for j, y in enumerate(b) if abs(x - y) < tol)
    used_a, used_b, out = set(), set(), []
    for _, i, j in cands:
        if i not in used_a and j not in used_b:
            used_a.add(i)
            used_b.add(j)
            out.append((i, j))
    return sorted(out)


def test_associate_hand_case():
    a = [0, 33 * MS, 66 * MS, 100 * MS]
    b = [1 * MS, 30 * MS, 140 * MS]
    # 0~1 ms and 33~30 ms pair; 66 ms has nothing within 20 ms; 100 ms vs 140 ms is 40 ms apart.
    assert associate(np.array(a), np.array(b), 20 * MS) == [(0, 0), (1, 1)]


def test_associate_greedy_takes_closest_first():
    # b[0] is 5 ms from a[0] and 1 ms from a[1]: a[1] wins, a[0] is left unmatched.
    assert associate(np.array([0, 6 * MS]), np.array([5 * MS]), 20 * MS) == [(1, 0)]


@settings(max_examples=200, deadline=None)
@given(st.lists(st.integers(0, 2000), min_size=0, max_size=30, unique=True),
       st.lists(st.integers(0, 2000), min_size=0, max_size=30, unique=True),
       st.integers(1, 100))
def test_associate_matches_tum_reference(a, b, tol):
    a, b = sorted(a), sorted(b)
    assert associate(np.array(a, dtype=np.int64), np.array(b, dtype=np.int64), tol) == tum_reference(a, b, tol)


def _yaw_pose(x: float, yaw: float) -> np.ndarray:
    return geometry.pose_matrix(np.array([x, 0.0, 0.0]), np.array([0, 0, np.sin(yaw / 2), np.cos(yaw / 2)]))


def test_interpolate_halfway_translation_and_rotation():
    T = interpolate_many(_yaw_pose(0.0, 0.0)[None], _yaw_pose(2.0, np.pi / 2)[None], np.array([0.5]))[0]
    assert np.allclose(T[:3, 3], [1.0, 0, 0])
    assert np.isclose(geometry.yaw_of(T), np.pi / 4)


def test_trajectory_sample_tolerance_and_interpolation():
    traj = Trajectory.from_lists([0, 10 * MS, 20 * MS], [_yaw_pose(0, 0), _yaw_pose(1, 0), _yaw_pose(2, 0)])
    poses, valid = traj.sample(np.array([5 * MS, 20 * MS, 21 * MS, 60 * MS, -3 * MS]), tolerance_ns=2 * MS)
    # 5 ms is 5 ms from both neighbours: outside 2 ms tolerance.
    assert valid.tolist() == [False, True, True, False, False]
    assert np.allclose(poses[1][:3, 3], [2, 0, 0]) and np.allclose(poses[2][:3, 3], [2, 0, 0])
    poses, valid = traj.sample(np.array([5 * MS]), tolerance_ns=5 * MS)
    assert valid[0] and np.allclose(poses[0][:3, 3], [0.5, 0, 0])


def test_quaternion_matrix_round_trip():
    rng = np.random.default_rng(1)
    q = rng.normal(size=(50, 4))
    q /= np.linalg.norm(q, axis=1, keepdims=True)
    q[q[:, 3] < 0] *= -1
    assert np.allclose(geometry.matrix_to_quat(geometry.quat_to_matrix(q)), q, atol=1e-9)
    T = geometry.pose_matrix(rng.normal(size=(50, 3)), q)
    assert np.allclose(geometry.invert(T) @ T, np.eye(4), atol=1e-12)
