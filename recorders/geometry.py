"""Rigid-body helpers on 4x4 homogeneous matrices (float64). Quaternions are (x, y, z, w) as in ROS."""

from __future__ import annotations

import numpy as np
from scipy.spatial.transform import Rotation  # quaternions and slerp: scipy's, not ours


def quat_to_matrix(q_xyzw: np.ndarray) -> np.ndarray:
    """(..., 4) quaternions (x, y, z, w) -> (..., 3, 3) rotation matrices; normalises first (scipy)."""
    q = np.asarray(q_xyzw, dtype=np.float64).reshape(-1, 4)
    n = np.linalg.norm(q, axis=1)
    good = np.isfinite(n) & (n > 0)  # a zero or NaN quaternion (an uninitialised pose) -> a NaN matrix
    out = np.full((len(q), 3, 3), np.nan)
    if good.any():
        out[good] = Rotation.from_quat(q[good]).as_matrix()
    return out.reshape(np.shape(q_xyzw)[:-1] + (3, 3))


def matrix_to_quat(r: np.ndarray) -> np.ndarray:
    """(..., 3, 3) rotation matrices -> (..., 4) unit quaternions (x, y, z, w) with w >= 0 (scipy)."""
    r = np.asarray(r, dtype=np.float64)
    q = Rotation.from_matrix(r.reshape(-1, 3, 3)).as_quat(canonical=True)
    return q.reshape(r.shape[:-2] + (4,))


def slerp(R0: np.ndarray, R1: np.ndarray, alpha: np.ndarray) -> np.ndarray:
    """(N, 3, 3) rotations part `alpha` (N,) of the shortest way from R0 to R1."""
    a, b = Rotation.from_matrix(R0), Rotation.from_matrix(R1)
    return (a * Rotation.from_rotvec((a.inv() * b).as_rotvec() * np.asarray(alpha, float)[:, None])).as_matrix()


def pose_matrix(translation: np.ndarray, q_xyzw: np.ndarray) -> np.ndarray:
    """Translation (..., 3) and quaternion (..., 4) -> (..., 4, 4) homogeneous transforms."""
    t = np.asarray(translation, dtype=np.float64)
    out = np.zeros(t.shape[:-1] + (4, 4))
    out[..., :3, :3] = quat_to_matrix(q_xyzw)
    out[..., :3, 3] = t
    out[..., 3, 3] = 1.0
    return out


def split_pose(T: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(..., 4, 4) -> translation (..., 3), quaternion (..., 4) (x, y, z, w)."""
    T = np.asarray(T, dtype=np.float64)
    return T[..., :3, 3].copy(), matrix_to_quat(T[..., :3, :3])


def invert(T: np.ndarray) -> np.ndarray:
    """Inverse of rigid transforms (..., 4, 4) without a general matrix inverse."""
    T = np.asarray(T, dtype=np.float64)
    out = np.zeros_like(T)
    rt = np.swapaxes(T[..., :3, :3], -1, -2)
    out[..., :3, :3] = rt
    out[..., :3, 3] = -(rt @ T[..., :3, 3, None])[..., 0]
    out[..., 3, 3] = 1.0
    return out


def is_finite_pose(T: np.ndarray) -> bool:
    """True when every entry is finite and the rotation block is orthonormal to 1e-3."""
    T = np.asarray(T)
    if T.shape != (4, 4) or not np.all(np.isfinite(T)):
        return False
    r = T[:3, :3]
    return bool(np.allclose(r @ r.T, np.eye(3), atol=1e-3))


def yaw_of(T: np.ndarray) -> np.ndarray:
    """Heading about the world z axis (radians) of transforms (..., 4, 4)."""
    T = np.asarray(T)
    return np.arctan2(T[..., 1, 0], T[..., 0, 0])
