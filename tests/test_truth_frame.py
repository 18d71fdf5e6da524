"""Where ground truth lies in a map of recovered poses: fitted across clocks, refused when it cannot be."""

from __future__ import annotations

import math
from types import SimpleNamespace

import numpy as np
import pytest

from recorders import geometry
from recorders.trajectory import Trajectory
from workbench.truth_frame import fit_ground_truth


def _reader(truth: Trajectory, est: Trajectory) -> SimpleNamespace:
    sources = {"ground_truth": truth, "orb": est}
    return SimpleNamespace(pose_sources=lambda: list(sources), trajectory=lambda s: sources[s])


def _loop(n: int = 60) -> tuple[np.ndarray, np.ndarray]:
    stamps = np.arange(n, dtype=np.int64) * 33_333_333
    a = np.linspace(0, 2 * math.pi, n, endpoint=False)
    poses = np.tile(np.eye(4), (n, 1, 1))
    poses[:, 0, 3], poses[:, 1, 3] = 2 * np.cos(a), np.sin(a)
    return stamps, poses


def test_truth_on_its_own_clock_is_fitted_to_the_recovered_poses():
    """Mocap stamps 5 ms off the camera's: no stamp is shared, the fit still finds the motion."""
    stamps, poses = _loop()
    c, s = math.cos(0.7), math.sin(0.7)
    move = np.array([[c, -s, 0, 1.5], [s, c, 0, -2.0], [0, 0, 1, 0.3], [0, 0, 0, 1]])
    fit = fit_ground_truth(_reader(Trajectory(stamps + 5_000_000, poses), Trajectory(stamps, move @ poses)), "orb")
    assert fit is not None and fit["frames"] >= 55 and fit["rmse_m"] < 0.05
    assert np.allclose(np.asarray(fit["T"]), move, atol=0.05)


def test_a_survey_along_one_line_has_no_fit_rather_than_a_traceback():
    stamps, poses = _loop()
    poses[:, 1, 3] = 0.0
    poses[:, 0, 3] = np.linspace(0, 5, len(poses))
    assert fit_ground_truth(_reader(Trajectory(stamps, poses), Trajectory(stamps, poses)), "orb") is None


@pytest.mark.parametrize("q", [(0.0, 0.0, 0.0, 0.0), (np.nan, 0.0, 0.0, 1.0)])
def test_an_uninitialised_quaternion_gives_a_nan_pose_not_an_error(q):
    T = geometry.pose_matrix(np.zeros(3), np.array(q))
    assert not geometry.is_finite_pose(T)
