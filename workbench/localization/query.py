"""The query map (section III-B): one RGB-D frame registered egocentrically, the camera at the centre of a
32 x 32-cell grid heading along +x (with query_history.py, the frames just before it beside it, where the
odometry places them), then turned into R discrete headings with eq. 7 before F_q."""

from __future__ import annotations

import math

import numpy as np
import torch

from recorders.sim.jackal import planar_matrix
from workbench.rnrmap.config import GridConfig
from workbench.rnrmap.model import RNRMapModel
from workbench.rnrmap.registration import MapFrame, fuse, normalized, rotate_map
from workbench.localization.pose2d import egocentric

QUERY_CELLS = 32  # 8 x 8 m at 0.25 m cells


def query_frame(cell_m: float, cells: int = QUERY_CELLS) -> MapFrame:
    """The egocentric grid: the camera (x = y = 0) sits at its centre point (cell coordinate cells / 2),
    which is also the point eq. 7 rotates about."""
    half = cells / 2 * cell_m
    return MapFrame(-half, -half, GridConfig(cells, cells, cell_m))


@torch.no_grad()
def query_map(model: RNRMapModel, rgb: torch.Tensor, depth: torch.Tensor, K: torch.Tensor,
              T_world_camera: np.ndarray, cells: int = QUERY_CELLS, placed: np.ndarray | None = None
              ) -> tuple[torch.Tensor, torch.Tensor]:
    """M_q (D, cells, cells), N_q (cells, cells) of B standardised frames (rgb (B, 3, H, W), depth (B, H, W),
    K (B, 3, 3)), fused. T_world_camera (4, 4) or (B, 4, 4) gives each one's height, roll and pitch (the
    gravity alignment); placed (B, 3) each one's planar pose in the egocentric grid (None: one frame, at
    its centre heading along +x)."""
    T_all = np.asarray(T_world_camera, float).reshape(-1, 4, 4)
    if placed is None:
        placed = np.zeros((len(T_all), 3))
    T = torch.from_numpy(np.stack([planar_matrix(*p) @ egocentric(t) for p, t in zip(placed, T_all)])).float()
    S, N = fuse(*model.local_maps(rgb, depth, K, T, query_frame(model.config.grid.cell_m, cells)))
    return normalized(S, N), N


def headings(R: int) -> torch.Tensor:
    """The R discrete headings 2 pi r / R (radians); bin r of the heatmap is heading r * 2 pi / R."""
    return torch.arange(R, dtype=torch.float32) * (2 * math.pi / R)


def rotated_queries(M_q: torch.Tensor, N_q: torch.Tensor, angles: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
    """Eq. 7 for every angle at once: (D, c, c), (c, c), (A,) -> (A, D, c, c), (A, c, c). The map turned by
    heading a is what the camera sees when its optical axis points along a in the world."""
    A = angles.shape[0]
    return rotate_map(M_q[None].expand(A, -1, -1, -1), N_q[None].expand(A, -1, -1), angles)
