"""Umeyama alignment of one trajectory onto another: the one fit `eval-traj` scores with and the
viewers draw with, so a displayed overlay and a reported ATE mean the same thing.

A recovered trajectory starts at the identity (the first camera) while the ground truth lives in the
data set's world: drawn in one frame without alignment they differ by any rotation and offset
(154 degrees and 2.75 m on teddy), and the overlay means nothing.
"""

from __future__ import annotations

import numpy as np

from recorders.trajectory import Trajectory

DISPLAY_TOLERANCE_NS = 20_000_000  # pairs for the display fit: poses within 0.02 s (TUM's association)


class DegenerateAlignmentError(ValueError):
    """Too few or collinear positions to determine a rotation."""


def umeyama(src: np.ndarray, dst: np.ndarray, with_scale: bool = False) -> tuple[np.ndarray, np.ndarray, float]:
    """Least-squares (R, t, s) with dst ~ s * R @ src + t (Umeyama, PAMI 1991; evo's
    geometry.umeyama_alignment). src, dst: (N, D) points, usually D = 3; R (D, D) proper rotation."""
    x = np.asarray(src, dtype=np.float64)
    y = np.asarray(dst, dtype=np.float64)
    if x.shape != y.shape or x.ndim != 2:
        raise ValueError(f"src and dst must be (N, D) of the same shape, got {x.shape} and {y.shape}")
    n, m = x.shape
    mean_x, mean_y = x.mean(axis=0), y.mean(axis=0)
    xc, yc = x - mean_x, y - mean_y
    sigma_x = float(np.sum(xc**2)) / n  # eq. 36
    cov = yc.T @ xc / n  # eq. 38
    u, d, vt = np.linalg.svd(cov)
    if np.count_nonzero(d > np.finfo(d.dtype).eps) < m - 1:
        raise DegenerateAlignmentError(
            f"degenerate point sets ({n} positions, covariance rank {np.count_nonzero(d > np.finfo(d.dtype).eps)} "
            f"< {m - 1}): cannot align; too few poses or all on a line")
    s_mat = np.eye(m)
    if np.linalg.det(u) * np.linalg.det(vt) < 0.0:  # eq. 43: a rotation, never a reflection
        s_mat[m - 1, m - 1] = -1.0
    r = u @ s_mat @ vt  # eq. 40
    scale = float(np.trace(np.diag(d) @ s_mat) / sigma_x) if with_scale else 1.0  # eq. 42
    t = mean_y - scale * (r @ mean_x)  # eq. 41
    return r, t, scale


def display_alignment(est: Trajectory, ref: Trajectory, tolerance_ns: int = DISPLAY_TOLERANCE_NS) -> np.ndarray | None:
    """T_ref_est (4, 4), the SE(3) Umeyama fit of `est`'s positions onto `ref`'s at the same times
    (`ref` interpolated at `est`'s stamps), or None when fewer than 3 poses pair up or they are degenerate."""
    if len(est) < 3 or len(ref) < 2:
        return None
    at, valid = ref.sample(est.stamps_ns, tolerance_ns)
    if int(valid.sum()) < 3:
        return None
    try:
        r, t, _ = umeyama(est.positions[valid], at[valid][:, :3, 3])
    except DegenerateAlignmentError:
        return None
    T = np.eye(4)
    T[:3, :3], T[:3, 3] = r, t
    return T
