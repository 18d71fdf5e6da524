"""The depth check: a frame's obstacle points placed at its true planar pose fit the map's occupancy better
than at a shifted or turned pose, and the floor or the ceiling do not count as obstacles."""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np
import torch

from workbench.localization.depth_scan import DepthScan
from workbench.localization.methods import Observation
from workbench.rnrmap.mapfile import OCC_FREE, OCC_OCCUPIED

RES = 0.05


def corner_room() -> SimpleNamespace:
    """A 6 x 6 m occupancy with a wall at x = 2 m and another at y = 1 m (origin at (-3, -3))."""
    occ = np.full((120, 120), OCC_FREE, np.uint8)
    occ[:, int((2.0 + 3) / RES)] = OCC_OCCUPIED
    occ[int((1.0 + 3) / RES), :] = OCC_OCCUPIED
    return SimpleNamespace(occupancy=torch.from_numpy(occ), occupancy_resolution_m=RES, occupancy_origin=(-3.0, -3.0))


def facing_the_wall(height: float = 0.5) -> Observation:
    """A camera at (0, 0, height) looking along +x at the wall 2 m away: depth 2 m everywhere, except the
    image's left edge, which sees the y = 1 m wall."""
    K = np.array([[60.0, 0, 40], [0, 60.0, 30], [0, 0, 1]])
    u = np.arange(80) + 0.5
    lateral = (u - 40) / 60.0  # x / z in the camera: right is world -y
    depth = np.full((60, 80), 2.0, np.float32)
    left = -lateral * 2.0 > 1.0  # these columns would hit y = 1 before x = 2
    depth[:, left] = (1.0 / -lateral[left]).astype(np.float32)
    T = np.eye(4)
    T[:3, :3] = [[0, 0, 1], [-1, 0, 0], [0, -1, 0]]
    T[2, 3] = height
    return Observation(torch.zeros(1, 3, 60, 80), torch.from_numpy(depth)[None], torch.from_numpy(K).float()[None], T)


def test_the_true_pose_explains_the_depth_best():
    scan = DepthScan(corner_room())
    obs = facing_the_wall()
    pts = scan.points(obs)
    assert len(pts) > 50
    poses = np.array([[0.0, 0.0, 0.0], [0.5, 0.0, 0.0], [0.0, -0.6, 0.0], [0.0, 0.0, np.pi / 2], [0.0, 0.0, 0.3]])
    ll = scan.log_likelihood(pts, poses)
    assert int(np.argmax(ll)) == 0 and np.all(ll[1:] < ll[0] - 0.5)


def test_only_the_obstacle_band_counts():
    scan = DepthScan(corner_room())
    obs = facing_the_wall(height=0.5)
    pts = scan.points(obs)
    # rows of the image look at the wall from 0.1 m to 1.2 m up: the rest of the wall (floor level and
    # above the band) is dropped, so fewer points than pixels sampled, all on the two walls
    sampled = len(range(0, 60, 3)) * len(range(0, 80, 3))
    assert 0.3 * sampled < len(pts) < 0.7 * sampled  # about 1.1 m of a wall seen 2 m high
    on_wall = (np.abs(pts[:, 0] - 2.0) < 0.06) | (np.abs(pts[:, 1] - 1.0) < 0.06)
    assert on_wall.mean() > 0.95
