"""Turning a map's world so the building's walls run along the grid's axes (`build-map --align-walls`).

A map built from recovered poses lies in the odometry's frame, whose x axis is wherever the robot happened
to face at the start: the walls then cross the grid at an arbitrary angle. The localizer does worse there
than on a grid that follows the walls (docs/poses.md measures it), so for such sessions the map's world can
be turned about z by the building's dominant wall direction, found from the depth images: the horizontal
directions of the vertical surfaces' normals, folded modulo 90 degrees (most buildings are rectangular:
the "Manhattan world" of the vision literature), averaged on the circle.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from recorders.pinhole import ray_grid

VERTICAL_MAX_NZ = 0.2  # a normal this close to horizontal belongs to a wall, a door, a cupboard's side
MAX_STEP_M = 0.1  # neighbouring pixels farther apart than this straddle a depth edge: no normal there
MIN_STRENGTH = 0.3  # |mean of exp(4 i theta)| below this: no dominant wall direction, the world is kept
MIN_NORMALS = 500
FRAMES_USED = 60
PIXEL_STRIDE = 2


@dataclass(frozen=True)
class WallDirection:
    """The walls' direction modulo 90 degrees, in (-45, 45] degrees, and how clearly the normals agree (0-1)."""

    yaw_rad: float
    strength: float
    normals: int

    @property
    def found(self) -> bool:
        return self.normals >= MIN_NORMALS and self.strength >= MIN_STRENGTH


def wall_normals(depth_m: np.ndarray, K: np.ndarray, T_world_camera: np.ndarray,
                 stride: int = PIXEL_STRIDE) -> np.ndarray:
    """(n, 2) horizontal unit normals of the vertical surfaces one depth image sees, in the world (z up)."""
    d = depth_m[::stride, ::stride].astype(np.float64)
    Ks = K.astype(np.float64).copy()
    Ks[:2] /= stride  # pixel (i, j) of the subsample is pixel (i, j) x stride of the image
    P = ray_grid(Ks, d.shape[0], d.shape[1]) * d[..., None]  # camera-frame points (h, w, 3)
    dx, dy = P[1:-1, 2:] - P[1:-1, :-2], P[2:, 1:-1] - P[:-2, 1:-1]
    valid = (d[1:-1, 2:] > 0) & (d[1:-1, :-2] > 0) & (d[2:, 1:-1] > 0) & (d[:-2, 1:-1] > 0)
    valid &= (np.linalg.norm(dx, axis=-1) < 2 * MAX_STEP_M) & (np.linalg.norm(dy, axis=-1) < 2 * MAX_STEP_M)
    n = np.cross(dx[valid], dy[valid]) @ T_world_camera[:3, :3].T
    norm = np.linalg.norm(n, axis=1)
    n = n[norm > 1e-12] / norm[norm > 1e-12, None]
    n = n[np.abs(n[:, 2]) < VERTICAL_MAX_NZ, :2]
    return n / np.linalg.norm(n, axis=1, keepdims=True)


def wall_direction(frames: list[tuple]) -> WallDirection:
    """From gravity-aligned frames (rgb, depth, K, T): up to FRAMES_USED of them, evenly spread."""
    step = max(1, math.ceil(len(frames) / FRAMES_USED))
    normals = [wall_normals(depth, K, T) for _, depth, K, T in frames[::step]]
    n = np.concatenate(normals) if normals else np.zeros((0, 2))
    if len(n) == 0:
        return WallDirection(0.0, 0.0, 0)
    theta = np.arctan2(n[:, 1], n[:, 0])
    z = np.exp(4j * theta).mean()  # a wall at yaw phi and the ones at right angles to it all map to 4 phi
    return WallDirection(float(np.angle(z) / 4), float(abs(z)), len(n))


def turn_about_z(yaw_rad: float) -> np.ndarray:
    """The 4 x 4 turning the world by yaw_rad about its z axis (counter-clockwise seen from above)."""
    c, s = math.cos(yaw_rad), math.sin(yaw_rad)
    T = np.eye(4)
    T[:2, :2] = [[c, -s], [s, c]]
    return T
