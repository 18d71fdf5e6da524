"""The pinhole camera, defined once: the Kinect v1 factory colour intrinsics, building and scaling K,
and back-projection of pixels (optical frame: x right, y down, z forward).

Pixel centres sit at integer coordinates, so scaling an image by s moves a centre c to (c + 0.5) s - 0.5.
"""

from __future__ import annotations

import numpy as np

KINECT_V1_SIZE = (640, 480)
KINECT_V1_COLOR = (525.0, 525.0, 319.5, 239.5)  # fx, fy, cx, cy at 640x480 (the ROS / TUM default)


def intrinsics_matrix(fx: float, fy: float, cx: float, cy: float) -> np.ndarray:
    return np.array([[fx, 0.0, cx], [0.0, fy, cy], [0.0, 0.0, 1.0]])


def scale_intrinsics(K: np.ndarray, sx: float, sy: float | None = None) -> np.ndarray:
    """K of the same camera on an image resized by (sx, sy); pixel centres kept."""
    sy = sx if sy is None else sy
    out = np.array(K, dtype=np.float64, copy=True)
    out[0, 0] *= sx
    out[1, 1] *= sy
    out[0, 2] = (K[0, 2] + 0.5) * sx - 0.5
    out[1, 2] = (K[1, 2] + 0.5) * sy - 0.5
    return out


def kinect_v1_K(width: int = KINECT_V1_SIZE[0], height: int = KINECT_V1_SIZE[1]) -> np.ndarray:
    """The Kinect v1 factory colour intrinsics at any resolution of the same field of view."""
    return scale_intrinsics(intrinsics_matrix(*KINECT_V1_COLOR), width / KINECT_V1_SIZE[0], height / KINECT_V1_SIZE[1])


def unproject(uv: np.ndarray, z: np.ndarray, K: np.ndarray) -> np.ndarray:
    """Points (N, 3) in the camera's optical frame of pixels uv (N, 2) at depth z (N,)."""
    return np.stack([(uv[:, 0] - K[0, 2]) / K[0, 0] * z, (uv[:, 1] - K[1, 2]) / K[1, 1] * z, z], axis=1)


def ray_grid(K: np.ndarray, height: int, width: int) -> np.ndarray:
    """(height, width, 3) directions with z = 1 through every pixel centre."""
    v, u = np.mgrid[0:height, 0:width].astype(np.float64)
    return np.stack([(u - K[0, 2]) / K[0, 0], (v - K[1, 2]) / K[1, 1], np.ones_like(u)], axis=-1)


def backproject(depth_m: np.ndarray, K: np.ndarray, T_world_camera: np.ndarray | None = None, stride: int = 1) -> np.ndarray:
    """(P, 3) points of the valid (> 0) pixels of `depth_m`, in the world when T is given. With `stride`,
    `depth_m` is a [::stride, ::stride] subsample of the image K describes."""
    v, u = np.nonzero(depth_m > 0)
    pts = unproject(np.stack([u * stride, v * stride], axis=1).astype(np.float64), depth_m[v, u].astype(np.float64), K)
    return pts if T_world_camera is None else pts @ T_world_camera[:3, :3].T + T_world_camera[:3, 3]
