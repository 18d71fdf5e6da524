"""The 3-DoF pose being estimated: the camera's position on the floor plane and the heading of its optical
axis projected on it, in the gravity-aligned world of the map (x, y in metres, yaw in radians)."""

from __future__ import annotations

import math

import numpy as np


def planar_pose(T_world_camera: np.ndarray) -> np.ndarray:
    """(x, y, yaw) of a camera pose (4, 4) in a z-up world: yaw is the heading of the optical axis (z)."""
    z_axis = T_world_camera[:3, 2]
    return np.array([T_world_camera[0, 3], T_world_camera[1, 3], math.atan2(z_axis[1], z_axis[0])])


def egocentric(T_world_camera: np.ndarray) -> np.ndarray:
    """The same camera with its planar pose removed: above the origin, heading along +x, its height, roll
    and pitch kept (the gravity alignment gives those; they are not what is estimated)."""
    x, y, yaw = planar_pose(T_world_camera)
    c, s = math.cos(-yaw), math.sin(-yaw)
    Rz = np.array([[c, -s, 0], [s, c, 0], [0, 0, 1.0]])
    T = np.eye(4)
    T[:3, :3] = Rz @ T_world_camera[:3, :3]
    T[2, 3] = T_world_camera[2, 3]
    return T


def wrap_angle(a: np.ndarray | float) -> np.ndarray | float:
    return (np.asarray(a) + np.pi) % (2 * np.pi) - np.pi


def compose(p: np.ndarray, d: np.ndarray) -> np.ndarray:
    """p (..., 3) followed by the increment d (..., 3) expressed in p's frame."""
    c, s = np.cos(p[..., 2]), np.sin(p[..., 2])
    return np.stack([p[..., 0] + c * d[..., 0] - s * d[..., 1], p[..., 1] + s * d[..., 0] + c * d[..., 1],
                     wrap_angle(p[..., 2] + d[..., 2])], axis=-1)


def between(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """The increment d with compose(a, d) = b."""
    dx, dy = b[..., 0] - a[..., 0], b[..., 1] - a[..., 1]
    c, s = np.cos(a[..., 2]), np.sin(a[..., 2])
    return np.stack([c * dx + s * dy, -s * dx + c * dy, wrap_angle(b[..., 2] - a[..., 2])], axis=-1)
