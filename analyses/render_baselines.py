"""The trivial and classical references every rendering figure stands beside (Table I analog).

- *mean-colour*: the Seen frames' mean colour everywhere: what a model scores by knowing nothing.
- *nearest-seen*: image-based rendering: the closest Seen frame (another one than the target), warped
  through its own depth into the target camera with a z-buffer; holes take the mean colour.
"""

from __future__ import annotations

import math

import numpy as np

from recorders.pinhole import backproject

BASELINES = ("mean-colour", "nearest-seen")
ROTATION_WEIGHT_M = 0.5  # metres of camera travel that count as much as a radian of turning


def mean_colour(seen_rgb: list[np.ndarray]) -> np.ndarray:
    """(3,) float in [0, 1]: the mean colour over every pixel of the Seen frames."""
    return np.mean([img.reshape(-1, 3).mean(0) for img in seen_rgb], axis=0) / 255.0


def constant_image(colour: np.ndarray, height: int, width: int) -> np.ndarray:
    return np.broadcast_to(colour.astype(np.float32), (height, width, 3)).copy()


def pose_distance(T_a: np.ndarray, T_b: np.ndarray) -> float:
    """Camera travel plus weighted turning between two camera-to-world poses."""
    R = T_a[:3, :3].T @ T_b[:3, :3]
    angle = math.acos(float(np.clip((np.trace(R) - 1) / 2, -1.0, 1.0)))
    return float(np.linalg.norm(T_a[:3, 3] - T_b[:3, 3])) + ROTATION_WEIGHT_M * angle


def nearest(target_T: np.ndarray, candidates: list[tuple[int, np.ndarray]], exclude: int) -> int | None:
    """Index of the closest candidate pose other than `exclude` (None when there is no other)."""
    others = [(pose_distance(target_T, T), i) for i, T in candidates if i != exclude]
    return min(others)[1] if others else None


def reproject(rgb: np.ndarray, depth_m: np.ndarray, K_src: np.ndarray, T_src: np.ndarray, K_dst: np.ndarray,
              T_dst: np.ndarray, height: int, width: int, fill: np.ndarray) -> np.ndarray:
    """(height, width, 3) float in [0, 1]: the source frame seen from the target camera (nearest surface
    wins, each point splatted to the 2 x 2 pixels around it to close cracks); pixels nothing lands on get `fill`."""
    pts = backproject(depth_m, K_src, T_src)
    colours = rgb[depth_m > 0].astype(np.float32) / 255.0
    T_cw = np.linalg.inv(T_dst)
    cam = pts @ T_cw[:3, :3].T + T_cw[:3, 3]
    front = cam[:, 2] > 1e-3
    cam, colours = cam[front], colours[front]
    u = cam[:, 0] / cam[:, 2] * K_dst[0, 0] + K_dst[0, 2]
    v = cam[:, 1] / cam[:, 2] * K_dst[1, 1] + K_dst[1, 2]
    zbuf = np.full(height * width, np.inf)
    out = constant_image(fill, height, width).reshape(-1, 3)
    order = np.argsort(-cam[:, 2])  # far first, so nearer points overwrite them
    u0, v0 = np.floor(u[order]).astype(np.int64), np.floor(v[order]).astype(np.int64)
    for du, dv in ((0, 0), (1, 0), (0, 1), (1, 1)):  # the four pixel centres around the point
        ui, vi = u0 + du, v0 + dv
        ok = (ui >= 0) & (ui < width) & (vi >= 0) & (vi < height)
        idx = vi[ok] * width + ui[ok]
        z = cam[order, 2][ok]
        closer = z <= zbuf[idx]
        # numpy assignment keeps the last write per index: points are sorted far to near
        zbuf[idx[closer]] = z[closer]
        out[idx[closer]] = colours[order][ok][closer]
    return out.reshape(height, width, 3)
